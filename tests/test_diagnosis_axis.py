"""The symmetry axis found from a shape, against shapes of known axes."""
import numpy as np

from thermocarve.filters.diagnosis import diagnose_surface, find_axis


def cylinder(radius=40.0, height=60.0, n=72, m=30):
    """A closed-top cylinder mesh along z (points, triangles)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    z = np.linspace(0, height, m)
    pts = np.array([[radius * np.cos(t), radius * np.sin(t), h] for h in z for t in a])
    tris = []
    for j in range(m - 1):
        for i in range(n):
            p, q = j * n + i, j * n + (i + 1) % n
            tris += [[p, q, q + n], [p, q + n, p + n]]
    return pts, np.array(tris)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_the_axis_of_a_tilted_offset_cylinder_is_found():
    pts, _ = cylinder()
    R = rotation([1.0, 0.3, 0.0], np.deg2rad(70.0))
    moved = pts @ R.T + [5.0, -3.0, 12.0]
    point, axis, spread = find_axis(moved)
    true_axis = R[:, 2] * np.sign(R[1, 2] if abs(R[1, 2]) >= abs(R[2, 2]) else R[2, 2])
    assert axis @ true_axis > np.cos(np.deg2rad(0.5))
    offset = point - np.array([5.0, -3.0, 12.0])
    assert np.linalg.norm(offset - (offset @ true_axis) * true_axis) < 0.2
    assert spread < 0.01


def test_a_hot_sector_of_a_round_part_is_found_against_its_rings():
    pts, tris = cylinder()
    angle = np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) % 360
    temps = 40.0 + 0.2 * pts[:, 2] + np.where((angle > 80) & (angle < 110) & (pts[:, 2] > 20) & (pts[:, 2] < 40), 6.0, 0.0)
    _, summary = diagnose_surface(pts, tris, temps, tolerance=3.0, min_area=20.0)
    assert summary["axis"]["round_part"]
    assert len(summary["regions"]) == 1 and summary["regions"][0]["class"] == "hotter"
    c = summary["regions"][0]["centroid"]
    assert 80 < np.degrees(np.arctan2(c[1], c[0])) < 110 and 20 < c[2] < 40
