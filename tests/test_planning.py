"""Coverage and camera placement: the planner's share of the part seen equals what the
comparison then compares, and its suggested ring raises the demo cup's compared share
from under a half to over 0.8, checked by simulating the suggested rig and comparing."""
import json

import numpy as np
import pytest

from thermocarve.cli import main
from thermocarve.filters.coverage import ring_at_elevation
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, make_object, simulated_rig


def _compared_share(tmp_path, name, rings=None, rig=None):
    scan = tmp_path / name
    views = ["--rig", str(rig)] if rig is not None else ["--rings", rings, "--size", "160x120"]
    assert main(["simulate", str(scan), *views, "--noise", "0"]) == 0
    report = tmp_path / f"{name}-report"
    assert main(["compare", str(scan), str(scan / "fea_nominal.vtu"), "-o", str(report), "--level", "7"]) == 0
    return scan, json.loads((report / "summary.json").read_text())["statistics"]["valid_fraction"]


def test_a_ring_at_another_elevation_is_the_simulators_ring_there():
    obj = make_object("cup")
    rig, _ = simulated_rig(obj, SimulationSettings(rings=[RingSpec(0.0, 340.0, 18)]))
    for elevation in (-20.0, 30.0, 60.0):
        want, _ = simulated_rig(obj, SimulationSettings(rings=[RingSpec(elevation, 340.0, 18)]))
        ring = ring_at_elevation(rig, elevation)
        assert np.allclose(ring.R, want.rings[0].R, atol=1e-12) and np.allclose(ring.t, want.rings[0].t, atol=1e-9)


def test_the_plan_raises_the_compared_share_as_predicted(tmp_path, capsys):
    scan, before = _compared_share(tmp_path, "one-ring", "0:18")
    plan_json, rig_json = tmp_path / "plan.json", tmp_path / "suggested-rig.json"
    assert main(["plan", str(scan / "fea_nominal.vtu"), "--rig", str(scan), "--target", "95", "-o", str(rig_json),
                 "--json", str(plan_json), "--coverage", str(tmp_path / "coverage.vtp")]) == 0
    plan = json.loads(plan_json.read_text())
    # what the planner counts as seen is what the comparison compares
    assert plan["base"] == pytest.approx(before, abs=0.02)
    assert before < 0.6 and plan["share"] >= 0.8
    # the suggested rig file itself drives the simulator (as it drives a capture)
    planned, after = _compared_share(tmp_path, "planned", rig=rig_json)
    assert after >= 0.8 and after == pytest.approx(plan["share"], abs=0.02)
    assert len(json.loads((planned / "scan.json").read_text())["views"]) == sum(r["n_views"] for r in json.loads(rig_json.read_text())["rings"])
    assert "suggested rig" in capsys.readouterr().out and rig_json.exists() and (tmp_path / "coverage.vtp").exists()


def test_plan_refuses_bad_options(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "none.vtu"), "--rig", str(tmp_path), "--target", "150", "-o", str(tmp_path / "r.json")]) == 2
    assert "--target" in capsys.readouterr().err
