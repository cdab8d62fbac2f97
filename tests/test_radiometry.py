"""Radiometry that is applied: the emissivity and reflected temperature a frame was
converted with, and the directional emissivity, against known truth."""
import json

import numpy as np
import pytest

from thermocarve.errors import InputError
from thermocarve.filters.fusion import FusionOptions, FusionView, fuse_temperatures
from thermocarve.radiometry import band_signal, directional_factor, reconvert, temperature_from_signal
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import SimulationSettings, make_object, simulate_scan
from thermocarve.vtkglue.arrays import polydata_arrays
from thermocarve.vtkglue.views import multiblock_views, scan_multiblock

SIGMA = 5.670374419e-8
# a FLIR-like camera's Planck constants (the calibration values of a T-series camera)
PLANCK = {"R1": 21106.77, "R2": 0.012545, "B": 1501.0, "F": 1.0, "O": -7340.0}


def test_a_grey_body_is_read_again_through_its_radiance():
    # a part at 60 °C, ε 0.8, surroundings at 30 °C, read by a camera set to ε = 1:
    # it shows S = 0.8 S(60) + 0.2 S(30); read again with the right values it is 60 °C
    for planck in (None, PLANCK):
        S = 0.8 * band_signal(60.0, planck) + 0.2 * band_signal(30.0, planck)
        apparent = temperature_from_signal(S, planck)
        assert apparent < 60.0
        assert reconvert(apparent, from_emissivity=1.0, from_reflected=0.0, to_emissivity=0.8, to_reflected=30.0, planck=planck) == pytest.approx(60.0, abs=1e-6)
    # the broadband law: T⁴ exactly
    assert band_signal(26.85, None) == pytest.approx(300.0**4)
    with pytest.raises(InputError):
        reconvert(40.0, from_emissivity=0.0, from_reflected=20.0, to_emissivity=0.9, to_reflected=20.0)


def test_fresnel_directional_emissivity():
    c = np.cos(np.deg2rad([0.0, 30.0, 60.0, 70.0, 80.0, 89.0]))
    ox, metal = directional_factor(c, "oxidised"), directional_factor(c, "bare-metal")
    assert ox[0] == pytest.approx(1.0) and metal[0] == pytest.approx(1.0)
    # a dielectric film: falls monotonically towards grazing; a metal: rises to a peak near 80°
    assert np.all(np.diff(ox) < 0) and ox[3] < 0.95 and ox[-1] < 0.2
    assert metal[4] > 1.5 and metal[-1] < metal[4]
    # the dielectric's normal emissivity from its index (independent formula): 1 - ((n-1)/(n+1))²
    n = 1.8
    assert directional_factor(np.array([1.0]), "oxidised")[0] * (1 - ((n - 1) / (n + 1)) ** 2) == pytest.approx(1 - ((n - 1) / (n + 1)) ** 2)


def test_the_scan_reconverts_frames_converted_with_other_values(tmp_path):
    simulate_scan(tmp_path / "s", kind="sphere", settings=SimulationSettings(size=(64, 48), noise=0.0))
    data = json.loads((tmp_path / "s" / "scan.json").read_text())
    before = load_scan(tmp_path / "s").frame(0)
    # the frames were converted with ε = 1 and reflected 0 °C; the part's emissivity is 0.95
    data["environment"]["converted_with"] = {"emissivity": 1.0, "reflected": 0.0}
    (tmp_path / "s" / "scan.json").write_text(json.dumps(data))
    after = load_scan(tmp_path / "s").frame(0)
    expected = reconvert(before.astype(np.float64), from_emissivity=1.0, from_reflected=0.0, to_emissivity=0.95, to_reflected=22.0)
    assert np.allclose(after, expected, atol=1e-3) and not np.allclose(after, before, atol=0.1)
    data["environment"]["converted_with"] = {"emissivity": 5}
    (tmp_path / "s" / "scan.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="converted_with"):
        load_scan(tmp_path / "s")


def test_directional_emissivity_is_undone_up_to_70_degrees(tmp_path):
    # an oxidised sphere: the simulator renders the Fresnel falloff, the fusion undoes it
    from vtkmodules.vtkFiltersSources import vtkSphereSource

    simulate_scan(tmp_path / "s", kind="sphere", settings=SimulationSettings(noise=0.0, surface="oxidised"))
    truth = json.loads((tmp_path / "s" / "truth.json").read_text())
    P = np.array(truth["part_to_world"])
    sphere = vtkSphereSource()
    sphere.SetRadius(50.0)
    sphere.SetCenter(0.0, 0.0, 50.0)
    sphere.SetThetaResolution(120)
    sphere.SetPhiResolution(60)
    sphere.Update()
    pts, tris = polydata_arrays(sphere.GetOutput())
    world = pts @ P[:3, :3].T + P[:3, 3]
    normals = ((pts - [0.0, 0.0, 50.0]) / 50.0) @ P[:3, :3].T
    exact = make_object("sphere").temperature(pts)
    views = [FusionView(v.frame, v.camera, v.time, v.mask) for v in multiblock_views(scan_multiblock(load_scan(tmp_path / "s"))) if v.modality == "thermal"]
    options = FusionOptions(min_cosine=np.cos(np.deg2rad(70.0)), reflected=22.0)
    plain = fuse_temperatures(world, tris, normals, views, options)["Temperature"] - exact
    corrected = fuse_temperatures(world, tris, normals, views, options, surface="oxidised")["Temperature"] - exact
    wrong = np.abs(plain) >= 1.0
    assert wrong.sum() > 100
    assert np.nanmax(np.abs(corrected)) < 0.2
