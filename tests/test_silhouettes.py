"""Silhouette extraction on frames with known outlines."""
import numpy as np
import pytest

from thermocarve.filters.silhouettes import SilhouetteWarning, evaluate_expression, extract_silhouette, fill_holes_4, morphology, silhouette_stats
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan


@pytest.fixture(scope="module")
def cup(tmp_path_factory):
    out = tmp_path_factory.mktemp("cup")
    simulate_scan(out, kind="cup", settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 3)], noise=0.1))
    return load_scan(out)


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    out = tmp_path_factory.mktemp("sphere")
    simulate_scan(out, kind="sphere", settings=SimulationSettings(size=(160, 120), rings=[RingSpec(0.0, 340.0, 3)], noise=0.1))
    return load_scan(out)


@pytest.mark.parametrize(("method", "part"), [("otsu", "sphere"), ("threshold", "cup"), ("threshold", "sphere"), ("auto-no-mask", "cup")])
def test_thermal_silhouette_matches_exact_mask(request, method, part):
    scan = request.getfixturevalue(part)
    for view in scan.views:
        if method == "auto-no-mask":  # auto without a ready mask: threshold above the known ambient
            mask, stats = extract_silhouette(scan.frame(view), method="auto", ambient=22.0)
            exact = scan.mask(view)
            assert iou(mask, exact) > 0.98
            continue
        mask, stats = extract_silhouette(scan.frame(view), method=method, ambient=22.0, margin=0.8)
        exact = scan.mask(view)
        assert iou(mask, exact) > 0.98
        assert stats.area == mask.sum() and not stats.touches_border


def test_background_subtraction_and_colour(cup):
    frame = cup.frame(0).astype(float)
    background = np.full_like(frame, 22.0) + np.random.default_rng(1).normal(0, 0.1, frame.shape)
    mask, _ = extract_silhouette(frame, method="background", background=background, margin=0.8)
    assert iou(mask, cup.mask(0)) > 0.98
    rgb = np.zeros(frame.shape + (3,), np.uint8)
    rgb[cup.mask(0)] = (200, 180, 40)
    mask, _ = extract_silhouette(rgb, method="color", modality="visual", background_color=(0, 0, 0), opening=0, closing=0)
    assert np.array_equal(mask, cup.mask(0))
    assert np.array_equal(evaluate_expression("(r > 0.5) & (b < 0.5)", rgb), cup.mask(0))


def test_clean_up_fills_holes_and_keeps_the_largest():
    frame = np.full((60, 80), 20.0)
    frame[10:50, 10:50] = 40.0
    frame[25:30, 25:30] = 20.0  # a hole inside
    frame[5:8, 70:73] = 40.0  # a speck of 9 px away from it
    mask, stats = extract_silhouette(frame, method="threshold", threshold=30.0, opening=0, closing=0, keep_largest=True)
    assert mask[10:50, 10:50].all() and mask.sum() == 1600
    mask2, _ = extract_silhouette(frame, method="threshold", threshold=30.0, opening=0, closing=0, fill_holes=False)
    assert mask2.sum() == 1600 - 25 + 9
    assert stats.bbox == (10, 10, 49, 49)


def test_border_empty_and_full():
    frame = np.full((40, 40), 20.0)
    frame[:, :10] = 50.0
    assert silhouette_stats(frame > 30).touches_border
    with pytest.warns(SilhouetteWarning, match="empty"):
        extract_silhouette(np.full((40, 40), 20.0), method="threshold", threshold=30.0)
    with pytest.warns(SilhouetteWarning, match="fills the whole image"):
        extract_silhouette(np.full((40, 40), 50.0), method="threshold", threshold=30.0)


def test_invalid_input():
    frame = np.zeros((10, 10))
    cases = [
        (dict(method="nope"), "method must be one of"),
        (dict(method="threshold"), "needs threshold or ambient"),
        (dict(method="mask"), "needs a ready-made mask"),
        (dict(method="mask", mask=np.zeros((5, 5), bool)), "mask is 5x5"),
        (dict(method="expression", expression="import os"), "does not parse"),
        (dict(method="expression", expression="__import__('os')"), "not allowed"),
        (dict(method="expression", expression="q > 1"), "unknown name"),
        (dict(method="background", background=np.zeros((3, 3))), "differs"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            extract_silhouette(frame, **kwargs)


@pytest.mark.parametrize("density", [0.3, 0.45, 0.55, 0.7, 0.9])
def test_hole_filling_is_scipys(density):
    # scipy's binary_fill_holes (4-connected background) is the reference; random masks
    # have holes of every shape, ones that touch the border and ones that do not
    from scipy.ndimage import binary_fill_holes

    rng = np.random.default_rng(int(density * 100))
    mask = rng.random((67, 91)) < density
    filled = fill_holes_4(mask)
    assert np.array_equal(filled, binary_fill_holes(mask))
    assert filled.sum() > mask.sum()
    # the same mask within a wide frame of background, and cut to touch one or two sides
    framed = np.zeros((120, 150), dtype=bool)
    framed[20:87, 31:122] = mask
    for m in (framed, framed[20:, :], framed[:87, 31:], np.zeros((9, 9), dtype=bool), np.ones((9, 9), dtype=bool)):
        assert np.array_equal(fill_holes_4(m), binary_fill_holes(m))


@pytest.mark.parametrize("radii", [(1, 2, 0, 0), (0, 3, 0, 0), (2, 0, 4, 3), (1, 1, 10, 7), (0, 0, 0, 5)])
def test_morphology_on_the_masks_box_equals_the_whole_image(radii):
    # specks, gaps and blobs inside the image, near its border and across it
    rng = np.random.default_rng(sum(radii))
    yy, xx = np.mgrid[0:90, 0:120]
    mask = np.zeros((90, 120), dtype=bool)
    for cx, cy, r in ((60, 45, 20), (rng.uniform(-5, 10), rng.uniform(20, 70), 12), (100, 80, 3)):
        mask |= (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
    mask ^= rng.random(mask.shape) < 0.03
    inner = np.zeros_like(mask)
    inner[30:60, 40:80] = mask[30:60, 40:80]
    opening, closing, dilate, erode = radii
    for m in (mask, inner, np.zeros_like(mask)):
        a = morphology(m, opening=opening, closing=closing, dilate=dilate, erode=erode)
        assert np.array_equal(a, morphology(m, opening=opening, closing=closing, dilate=dilate, erode=erode, crop=False))


@pytest.mark.parametrize("seed", [0, 1])
def test_silhouette_stats_count_and_box_the_pixels(seed):
    rng = np.random.default_rng(seed)
    mask = np.zeros((70, 90), dtype=bool)
    mask[rng.integers(5, 30) : rng.integers(40, 65), rng.integers(3, 40) : rng.integers(50, 88)] = True
    mask &= rng.random(mask.shape) < 0.6
    vs, us = np.nonzero(mask)
    stats = silhouette_stats(mask)
    assert stats.area == len(vs) and stats.bbox == (us.min(), vs.min(), us.max(), vs.max()) and not stats.touches_border
    empty = silhouette_stats(np.zeros((4, 5), dtype=bool))
    assert empty.area == 0 and empty.empty and empty.bbox == (-1, -1, -1, -1)
