"""Octree carving against dense centre-test carving and geometry."""
import numpy as np
import pytest

from thermocarve.filters.carving import CarvingError, CarvingWarning, octree_carve
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

from .reference import dense_carve, monte_carlo_hull_volume


def _scan(tmp_path_factory, kind, size=(320, 240), rings=None):
    out = tmp_path_factory.mktemp(kind)
    simulate_scan(out, kind=kind, settings=SimulationSettings(size=size, rings=rings or [RingSpec(0.0, 340.0, 18)], noise=0.0))
    scan = load_scan(out)
    return scan, [scan.mask(v) for v in scan.views], [scan.camera(v) for v in scan.views]


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    return _scan(tmp_path_factory, "sphere")


@pytest.fixture(scope="module")
def sphere_dense8(sphere):
    """The sphere's dense centre-test hull at level 8, made once for both carving paths."""
    scan, masks, cams = sphere
    return dense_carve(masks, cams, scan.bounds, 8)


@pytest.fixture(params=["compiled", "numpy"])
def kernel(request, monkeypatch):
    """Both carving paths: the compiled kernels and their numpy references."""
    if request.param == "numpy":
        monkeypatch.setenv("THERMOCARVE_KERNELS", "numpy")
    return request.param


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_sphere_level8_equals_dense_centre_test(sphere, sphere_dense8, kernel):
    scan, masks, cams = sphere
    result = octree_carve(masks, cams, scan.bounds, max_level=8)
    dense, h = sphere_dense8
    assert result.spacing == pytest.approx(h)
    assert np.array_equal(result.full_occupancy(), dense)
    # per-level statistics add up: tested = outside + inside + ambiguous; 8 children per ambiguous cube
    for this, nxt in zip(result.stats, result.stats[1:]):
        assert this["tested"] == this["outside"] + this["inside"] + this["ambiguous"]
        assert nxt["tested"] == 8 * this["ambiguous"]


def test_sphere_volume_matches_pixel_exact_hull(sphere, rng):
    scan, masks, cams = sphere
    result = octree_carve(masks, cams, scan.bounds, max_level=8)
    expected, err = monte_carlo_hull_volume(masks, cams, scan.bounds, 2_000_000, rng)
    assert err / expected < 0.003
    assert abs(result.volume - expected) / expected < 0.02
    # and the hull contains the sphere: 4/3 pi r^3 = 523599 mm^3, hull is larger
    assert result.volume > 4 / 3 * np.pi * 50.0**3


@pytest.mark.parametrize("kind", ["torus", "cup"])
def test_torus_and_cup_iou_against_dense(tmp_path_factory, kind):
    scan, masks, cams = _scan(tmp_path_factory, kind, rings=[RingSpec(0.0, 340.0, 18), RingSpec(40.0, 340.0, 9)])
    result = octree_carve(masks, cams, scan.bounds, max_level=7)
    dense, _ = dense_carve(masks, cams, scan.bounds, 7)
    assert iou(result.full_occupancy(), dense) >= 0.999


def test_tolerance_forgives_a_broken_mask(sphere, kernel):
    scan, masks, cams = sphere
    broken = [m.copy() for m in masks]
    vs, us = np.nonzero(broken[3])
    broken[3][vs.min() : vs.min() + 40, us.min() : us.max()] = False  # a bite out of one silhouette
    strict = octree_carve(broken, cams, scan.bounds, max_level=6)
    tolerant = octree_carve(broken, cams, scan.bounds, max_level=6, tolerance=2)
    reference = octree_carve(masks, cams, scan.bounds, max_level=6)
    assert strict.volume < reference.volume * 0.99
    dense2, _ = dense_carve(broken, cams, scan.bounds, 6, tolerance=2)
    assert np.array_equal(tolerant.full_occupancy(), dense2)
    assert tolerant.volume >= reference.volume


def test_views_that_cannot_see_do_not_carve(sphere, kernel):
    scan, masks, cams = sphere
    cropped = [m.copy() for m in masks]
    # view 0 loses its left half: its silhouette now touches the image border
    H, W = cropped[0].shape
    cut = cropped[0].nonzero()[1].min() + 30
    cropped[0] = cropped[0][:, cut:]
    K = cams[0].K.copy()
    K[0, 2] -= cut
    cams2 = list(cams)
    cams2[0] = type(cams[0])(K=K, R=cams[0].R, t=cams[0].t, width=W - cut, height=H)
    auto = octree_carve(cropped, cams2, scan.bounds, max_level=6)
    full = octree_carve(masks, cams, scan.bounds, max_level=6)
    carve = octree_carve(cropped, cams2, scan.bounds, max_level=6, outside_image="carve")
    assert np.all(auto.full_occupancy()[full.full_occupancy()])  # nothing of the hull is lost
    assert carve.volume < full.volume  # carving what it cannot see loses part of the object
    dense_keep, _ = dense_carve(cropped, cams2, scan.bounds, 6, keep_outside=[True] + [False] * 17)
    assert np.array_equal(auto.full_occupancy(), dense_keep)


def test_invalid_input(sphere):
    scan, masks, cams = sphere
    cases = [
        (([], [], scan.bounds), "at least one view"),
        ((masks[:3], cams[:2], scan.bounds), "3 masks but 2 cameras"),
        (([m[:, :-1] for m in masks], cams, scan.bounds), "mask 0 is 319x240"),
        (([np.zeros_like(m) for m in masks], cams, scan.bounds), "every silhouette is empty"),
        ((masks, cams, [1000, 1100, 1000, 1100, 1000, 1100]), "every voxel was carved away"),
        ((masks, cams, [1, 0, 0, 1, 0, 1]), "min < max"),
    ]
    for args, message in cases:
        with pytest.raises(CarvingError, match=message):
            octree_carve(*args, max_level=5)
    with pytest.raises(CarvingError, match="tolerance"):
        octree_carve(masks, cams, scan.bounds, max_level=5, tolerance=40)
    # bounds that cut the object: a warning that names the faces
    b = list(scan.bounds)
    b[3] = 0.5 * (b[2] + b[3])
    with pytest.warns(CarvingWarning, match="touches the bounds at ymax"):
        octree_carve(masks, cams, b, max_level=5)


def test_a_level_cut_into_chunks_on_threads_gives_the_dense_hull(sphere, sphere_dense8, kernel, monkeypatch):
    """Every level cut into chunks classified side by side (three threads, uneven
    chunks): the same hull as the dense centre test, and the same cubes, statistics and
    tree as one thread."""
    from thermocarve.filters import carving

    scan, masks, cams = sphere
    monkeypatch.setenv("THERMOCARVE_THREADS", "1")
    one = octree_carve(masks, cams, scan.bounds, max_level=8, record_tree=True)
    monkeypatch.setenv("THERMOCARVE_THREADS", "3")
    monkeypatch.setattr(carving, "LEVEL_CUBES_ON_THREADS", 1)
    many = octree_carve(masks, cams, scan.bounds, max_level=8, record_tree=True)
    assert np.array_equal(many.full_occupancy(), sphere_dense8[0])
    assert many.stats == one.stats

    def kept(result, level):
        return np.concatenate([c for lv, c in result.cubes if lv == level] or [np.zeros((0, 3), dtype=np.int32)])

    for level in range(9):
        assert np.array_equal(kept(many, level), kept(one, level))
    for (la, sa), (lb, sb) in zip(many.tree["levels"], one.tree["levels"]):
        assert la == lb and np.array_equal(sa, sb)
