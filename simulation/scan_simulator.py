"""The synthetic rig: writes a complete scan of a known object.

A part in its own frame is placed on a turntable (``part_to_world``), a camera of
known intrinsics takes one or more rings of views, and each view becomes a
radiometric float32 frame in °C (the surface temperature where a pixel's ray hits
the part, ambient elsewhere), with optional Gaussian sensor noise, optical blur and
cooling between the press opening and each shot (:mod:`.cooling`: the sheet's heat
equation or Newton's law); the exact silhouettes become the views' masks.
``truth.json`` beside ``scan.json`` records everything needed to check a result.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..camera import Ring, TurntableRig, axis_angle_matrix, look_at
from ..errors import SimulationError
from ..filters.pipeline import write_polydata
from ..jsonio import dumps
from ..outputs import folder_written_whole
from ..radiometry import SURFACES, apply_directional
from ..scan import Intrinsics, Scan, View, save_scan, write_frame, write_mask
from ..vtkglue.arrays import add_array, polydata
from .cooling import COOLING_MODELS, SimulatedCooling
from .cup import DeepDrawnCup, write_fea_vtu
from .objects import OBJECTS
from .panel import DrawnPanel, write_panel_fea_vtu
from .shapes import CappedCylinder, Defect, Sphere, Torus

__all__ = ["RingSpec", "SimulationSettings", "make_object", "default_rig", "simulate_scan", "write_fea_vtu", "parse_defect", "parse_size", "parse_rings"]

EMISSIVITY = 0.95  # the simulated part's (and the scan's environment.emissivity)


@dataclass
class RingSpec:
    """A ring of views: camera elevation above the horizontal (degrees), distance from
    the turntable axis point to the camera (mm), number of views."""

    elevation_deg: float = 0.0
    distance: float = 340.0
    n_views: int = 18


@dataclass
class SimulationSettings:
    size: tuple = (320, 240)
    focal: float | None = None
    rings: list = field(default_factory=lambda: [RingSpec()])
    noise: float = 0.1
    blur: float = 0.0
    cooling_tau: float | None = None
    shot_interval: float = 20.0
    transfer_delay: float = 0.0
    cooling_model: str = "auto"
    surface: str = "none"
    seed: int = 0
    ambient: float = 22.0
    step_deg: float | None = None
    rig: object = None  # a TurntableRig (rig.json: ``thermocarve plan``'s suggestion) instead of the rings

    def __post_init__(self):
        def bad(name, rule):
            msg = f"simulation setting {name} = {getattr(self, name)!r}: {rule}"
            raise SimulationError(msg)

        w, h = self.size
        if not (int(w) == w and int(h) == h and w > 0 and h > 0):
            bad("size", "must be positive whole pixels")
        for name in ("noise", "blur"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                bad(name, "must be a non-negative number")
        if not (np.isfinite(self.shot_interval) and self.shot_interval >= 0):
            bad("shot_interval", "must be a non-negative number of seconds")
        if self.cooling_tau is not None and not (np.isfinite(self.cooling_tau) and self.cooling_tau > 0):
            bad("cooling_tau", "must be a positive number of seconds (or None: no cooling)")
        if not (np.isfinite(self.transfer_delay) and self.transfer_delay >= 0):
            bad("transfer_delay", "must be a non-negative number of seconds")
        if self.cooling_model not in COOLING_MODELS:
            bad("cooling_model", f"must be one of {COOLING_MODELS}")
        if self.surface not in SURFACES:
            bad("surface", f"must be one of {sorted(SURFACES)}")
        if self.focal is not None and not (np.isfinite(self.focal) and self.focal > 0):
            bad("focal", "must be a positive number of pixels")
        if not np.isfinite(self.ambient):
            bad("ambient", "must be a finite temperature")


def parse_size(text):
    try:
        w, h = (int(x) for x in str(text).lower().split("x"))
    except ValueError as exc:
        msg = f"--size must look like 320x240, got {text!r}"
        raise SimulationError(msg) from exc
    if w < 16 or h < 16 or w > 8192 or h > 8192:
        msg = f"--size must be between 16 and 8192 pixels a side, got {text!r}"
        raise SimulationError(msg)
    return w, h


def parse_defect(text):
    """``ANGLE_DEG:HEIGHT_MM:RADIUS_MM:DELTA_C`` to a tuple of floats."""
    parts = str(text).split(":")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4:
        msg = f"--defect must be ANGLE_DEG:HEIGHT_MM:RADIUS_MM:DELTA_C, got {text!r}"
        raise SimulationError(msg)
    return values


def parse_rings(text, n_views=18, distance=340.0):
    """``"0,35"`` (elevations in degrees; each ring gets n_views) or
    ``"0:18,45:12"`` (elevation:views)."""
    rings = []
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        bits = item.split(":")
        try:
            elev = float(bits[0])
            count = int(bits[1]) if len(bits) > 1 else n_views
        except ValueError as exc:
            msg = f"--rings must be ELEV[:VIEWS],... in degrees, got {text!r}"
            raise SimulationError(msg) from exc
        if not -89 <= elev <= 89 or count < 1:
            msg = f"--rings: elevation must be within ±89° and views >= 1, got {item!r}"
            raise SimulationError(msg)
        rings.append(RingSpec(elev, distance, count))
    if not rings:
        msg = "--rings needs at least one ring"
        raise SimulationError(msg)
    return rings


def make_object(kind="cup", *, defect=None, ambient=22.0):
    """A simulator object by name. ``defect`` is ``(angle_deg, height_mm, radius_mm,
    delta_c)``: for the cup, a point on the outer wall; for the others, a point on the
    surface found by casting a horizontal ray at that angle and height."""
    if kind == "cup":
        obj = DeepDrawnCup(ambient=ambient)
    elif kind == "sphere":
        obj = Sphere(center=(0.0, 0.0, 50.0), radius=50.0, ambient=ambient)
    elif kind == "cylinder":
        obj = CappedCylinder(40.0, 80.0, ambient=ambient)
    elif kind == "torus":
        obj = Torus(center=(0.0, 0.0, 20.0), major=50.0, minor=20.0, ambient=ambient)
    elif kind == "panel":
        obj = DrawnPanel(ambient=ambient)
    else:
        msg = f"unknown object {kind!r}; choose one of {OBJECTS}"
        raise SimulationError(msg)
    if defect is not None:
        angle, height, radius, delta = defect
        if isinstance(obj, DeepDrawnCup):
            if not 0 <= height <= obj.height:
                msg = f"defect height {height} mm is outside the cup (0..{obj.height} mm)"
                raise SimulationError(msg)
            center = obj.wall_point(angle, height)
        else:
            a = np.deg2rad(angle)
            direction = -np.array([[np.cos(a), np.sin(a), 0.0]])
            origin = np.array([[0.0, 0.0, height]]) - 1000.0 * direction
            s, hit = obj.intersect(origin, direction)
            if not np.isfinite(s[0]):
                msg = f"defect at angle {angle}°, height {height} mm misses the {kind}"
                raise SimulationError(msg)
            center = hit[0]
        obj.defect = Defect(center, radius, delta)
    return obj


def part_to_world_matrix(*, nominal=False):
    """Where the part sits on the turntable: part z becomes world +Y (up), turned about
    the axis and a little off it, as a real part never sits exactly where the fixture
    says. ``nominal=True`` gives the fixture's placement (30°, centred), which a scan
    records as ``part_placement``; the truth is 30.5° and (2, 0, -1.5) mm off."""
    # part (x, y, z) -> world (x, z, -y) maps part z to world Y and keeps handedness
    base = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    turn = axis_angle_matrix([0.0, 1.0, 0.0], np.deg2rad(30.0 if nominal else 30.5))
    M = np.eye(4)
    M[:3, :3] = turn @ base
    M[:3, 3] = [0.0, 0.0, 0.0] if nominal else [2.0, 0.0, -1.5]
    return M


def default_rig(settings, object_height, look_height):
    """The rig of the simulator: turntable axis world Y through the origin, one camera
    (focal from the image width unless given), rings at the given elevations looking at
    the axis at ``look_height``."""
    w, h = settings.size
    f = settings.focal if settings.focal is not None else 1.25 * w
    K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    step = settings.step_deg
    rings = []
    for i, spec in enumerate(settings.rings):
        e = np.deg2rad(spec.elevation_deg)
        target = np.array([0.0, look_height, 0.0])
        eye = target + spec.distance * np.array([0.0, np.sin(e), -np.cos(e)])
        R, t = look_at(eye, target, up=(0.0, 1.0, 0.0))
        ring_step = step if step is not None else 360.0 / spec.n_views
        rings.append(Ring(name=f"ring{i}", R=R, t=t, n_views=spec.n_views, step_deg=ring_step))
    return TurntableRig(K=K, rings=rings, width=w, height=h)


def world_bounds(obj, part_to_world):
    """The lowest and highest corner (3,) each of the object's box placed on the table."""
    b = obj.bounds()
    corners = np.array([[x, y, z] for x in b[:2] for y in b[2:4] for z in b[4:]])
    wc = corners @ part_to_world[:3, :3].T + part_to_world[:3, 3]
    return wc.min(axis=0), wc.max(axis=0)


def simulated_rig(obj, settings=None):
    """The simulator's rig for ``obj`` (rings of ``settings``) and where the part sits:
    ``(TurntableRig, part_to_world 4x4)``."""
    settings = settings or SimulationSettings()
    part_to_world = part_to_world_matrix()
    lo, hi = world_bounds(obj, part_to_world)
    return default_rig(settings, hi[1] - lo[1], 0.5 * (lo[1] + hi[1])), part_to_world


def render_frame(obj, camera, part_to_world, *, ambient=22.0):
    """One radiometric frame (H, W) °C of ``obj`` seen by ``camera`` (ambient where no
    ray meets it) and its silhouette (H, W) bool: no noise, blur or cooling."""
    hit, points = _render(obj, camera, part_to_world)
    frame = np.full(hit.shape, ambient, dtype=np.float64)
    if hit.any():
        frame[hit] = obj.temperature(points[hit.ravel()])
    return frame, hit


def view_cosines(hit, points, camera, part_to_world):
    """|cos| of the angle between each hit point's surface normal and its pixel's ray
    (H, W), the normals from the hit points' grid (central differences); 1 where the
    grid gives none (the outline)."""
    H, W = hit.shape
    P = np.where(hit.reshape(H, W, 1), points.reshape(H, W, 3), np.nan)
    du = 0.5 * (np.roll(P, -1, axis=1) - np.roll(P, 1, axis=1))
    dv = 0.5 * (np.roll(P, -1, axis=0) - np.roll(P, 1, axis=0))
    n = np.cross(du, dv)
    _, dirs = camera.pixel_rays()
    d = (dirs @ np.linalg.inv(part_to_world)[:3, :3].T).reshape(H, W, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.abs(np.einsum("ijk,ijk->ij", n, d)) / (np.linalg.norm(n, axis=2) * np.linalg.norm(d, axis=2))
    return np.where(np.isfinite(c), np.clip(c, 0.0, 1.0), 1.0)


def _render(obj, camera, part_to_world):
    """Ray cast one view: (hit mask (H, W), part-frame hit points (H*W, 3))."""
    if getattr(obj, "render_with_depth_buffer", False):
        return obj.render_view(camera, part_to_world)
    origins, dirs = camera.pixel_rays()
    inv = np.linalg.inv(part_to_world)
    o = origins @ inv[:3, :3].T + inv[:3, 3]
    d = dirs @ inv[:3, :3].T
    s, points = obj.intersect(o, d)
    hit = np.isfinite(s)
    return hit.reshape(camera.height, camera.width), points


def simulate_scan(out_dir, *, kind="cup", defect=None, settings=None, name=None, progress=None, write_fea=True):
    """Write a complete synthetic scan into ``out_dir``.

    Parameters
    ----------
    out_dir : folder to create; an existing one is replaced whole once the new scan is
        complete (an interrupted run leaves it as it was, never old and new frames mixed).
    kind : ``cup``, ``sphere``, ``cylinder``, ``torus`` or ``panel`` (the 1.2 m drawn panel), or a ready object from
        :mod:`thermocarve.simulation` (a shape, the cup, a triangle mesh).
    defect : ``(angle_deg, height_mm, radius_mm, delta_c)`` or ``None``.
    settings : :class:`SimulationSettings`.
    progress : callable ``progress(done, total)``.

    Returns
    -------
    Path of ``scan.json``.
    """
    with folder_written_whole(out_dir) as staging:
        _simulate_into(staging, kind=kind, defect=defect, settings=settings, name=name, progress=progress, write_fea=write_fea)
    return Path(out_dir) / "scan.json"


def _simulate_into(out, *, kind, defect, settings, name, progress, write_fea):
    settings = settings or SimulationSettings()
    out = Path(out)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    (out / "masks").mkdir(parents=True, exist_ok=True)
    obj = make_object(kind, defect=defect, ambient=settings.ambient) if isinstance(kind, str) else kind
    label = kind if isinstance(kind, str) else getattr(obj, "kind", "object")
    part_to_world = part_to_world_matrix()
    lo, hi = world_bounds(obj, part_to_world)
    if settings.rig is not None:
        rig = settings.rig
        if rig.width is None or rig.height is None:
            msg = "the rig gives no image size (width, height)"
            raise SimulationError(msg)
    else:
        rig = default_rig(settings, hi[1] - lo[1], 0.5 * (lo[1] + hi[1]))
    rng = np.random.default_rng(settings.seed)
    views = []
    cams = rig.cameras()
    times = np.arange(len(cams)) * settings.shot_interval
    cooling = None
    if settings.cooling_tau:
        cooling = SimulatedCooling(obj, times, tau_s=settings.cooling_tau, delay_s=settings.transfer_delay, model=settings.cooling_model,
                                   ambient=settings.ambient, emissivity=EMISSIVITY)

    def surface_of(view):
        """The pixels that see the part, where (part frame) and their temperatures at the
        end of forming (before cooling and noise)."""
        hit, points = _render(obj, view[2], part_to_world)
        where = points[hit.ravel()]
        cosine = view_cosines(hit, points, view[2], part_to_world)[hit] if settings.surface != "none" else None
        return hit, where, obj.temperature(where) if hit.any() else np.zeros(0), cosine

    # the views ray cast side by side (numpy releases the GIL in its array loops); noise,
    # blur and files follow in view order, so the result does not depend on the threads
    workers = min(len(cams), os.cpu_count() or 1, 4) if getattr(obj, "thread_safe", False) else 1
    with ThreadPoolExecutor(max_workers=workers) as pool:
        surfaces = pool.map(surface_of, cams)
        for index, ((ring_index, i, cam), (hit, where, temps, cosine)) in enumerate(zip(cams, surfaces)):
            view_id = f"r{ring_index}-{i:02d}"
            time = float(times[index])
            frame = np.full(hit.shape, settings.ambient, dtype=np.float64)
            if hit.any():
                if cooling is not None:
                    temps = cooling.apply(index, where, temps)
                if cosine is not None:
                    # the surface's emissivity changes with the viewing angle; the camera reads
                    # it with the normal emissivity (the scan's environment.emissivity)
                    temps = apply_directional(temps, cosine, settings.surface, settings.ambient)
                frame[hit] = temps
            if settings.blur and settings.blur > 0:
                frame = cv2.GaussianBlur(frame, (0, 0), settings.blur)
            if settings.noise and settings.noise > 0:
                frame = frame + rng.normal(0.0, settings.noise, frame.shape)
            write_frame(out / "frames" / f"{view_id}.tiff", frame.astype(np.float32), "thermal")
            write_mask(out / "masks" / f"{view_id}.png", hit)
            views.append(View(view_id, f"frames/{view_id}.tiff", "ir", cam.R, cam.t, time, ring_index, f"masks/{view_id}.png"))
            if progress is not None:
                progress(index + 1, len(cams))
    margin = 0.15 * (hi - lo).max()  # room for the visual hull, which overshoots the part
    # a part that lies flat on the table is bounded by the table below: views from above
    # never carve the cone under it
    bottom = lo[1] - (0.01 * (hi - lo).max() if getattr(obj, "bounded_by_table", False) else margin)
    bounds = [lo[0] - margin, hi[0] + margin, bottom, hi[1] + margin, lo[2] - margin, hi[2] + margin]
    w, h = (rig.width, rig.height) if settings.rig is not None else settings.size
    scan = Scan(
        name=name or f"synthetic-{label}",
        cameras={"ir": Intrinsics("thermal", w, h, rig.K, rig.distortion)},
        views=views,
        root=out,
        bounds=bounds,
        environment={"ambient": settings.ambient, "reflected": settings.ambient, "emissivity": EMISSIVITY,
                     **({"surface": settings.surface} if settings.surface != "none" else {})},
        rig={
            "turntable_axis": {"point": rig.axis_point.tolist(), "direction": rig.axis_direction.tolist()},
            "step_deg": rig.rings[0].step_deg,
            "rings": [r.to_dict() for r in rig.rings],
        },
        extra={"part_placement": {"to_world": part_to_world_matrix(nominal=True).tolist(),
                                  "note": "nominal placement of the part's own frame on the turntable (the fixture's)"},
               **({"table_face": "ymin"} if getattr(obj, "bounded_by_table", False) else {})},
    )
    path = save_scan(scan, out)
    truth = {
        "object": obj.to_dict(),
        "part_to_world": part_to_world.tolist(),
        "units": {"length": "mm", "temperature": "degC", "time": "s"},
        "defect": None if obj.defect is None else {**obj.defect.to_dict(), "frame": "part"},
        "noise_sigma": float(settings.noise or 0.0),
        "blur_sigma_px": float(settings.blur or 0.0),
        "surface": settings.surface,
        "cooling": {**(cooling.to_dict() if cooling is not None else {"model": None, "tau_s": None, "delay_s": settings.transfer_delay}),
                    "shot_interval_s": settings.shot_interval},
        "ambient": settings.ambient,
        "seed": settings.seed,
        "rig": rig.to_dict(),
    }
    if cooling is not None and cooling.model == "heat":
        # the truth in time: the sheet's field at the press opening and at the first shot
        write_truth_field(out / "truth-field.vtp", cooling)
        truth["cooling"]["truth_field"] = "truth-field.vtp"
        truth["cooling"]["reference_time_s"] = float(cooling.delay_s)
    if write_fea and isinstance(obj, (DeepDrawnCup, DrawnPanel)):
        fea = out / "fea_nominal.vtu"
        (write_fea_vtu if isinstance(obj, DeepDrawnCup) else write_panel_fea_vtu)(obj, fea)
        truth["fea_file"] = fea.name
    with open(out / "truth.json", "w", encoding="utf-8") as fh:
        fh.write(dumps(truth, indent=1))
    return path


def write_truth_field(path, cooling):
    """The heat model's sheet (part frame, mm) with ``TemperatureAtPressOpening`` and
    ``TemperatureAtFirstShot`` (°C) and, in field data, the delay."""
    poly = polydata(cooling.shell_points, cooling.shell_triangles)
    add_array(poly.GetPointData(), "TemperatureAtPressOpening", cooling.initial)
    add_array(poly.GetPointData(), "TemperatureAtFirstShot", cooling.field_at(cooling.delay_s))
    add_array(poly.GetFieldData(), "TransferDelay", [cooling.delay_s])
    write_polydata(poly, path)
