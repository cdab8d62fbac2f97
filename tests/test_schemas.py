"""The published JSON Schemas (docs/schemas) against the readers: every file the project
writes is valid, no file a reader accepts is refused by its schema, and whatever a
schema refuses the reader refuses too. What only the reader checks is listed here."""
import copy
import json
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from referencing import Registry, Resource

from thermocarve.camera import Ring, TurntableRig
from thermocarve.scan import load_scan
from thermocarve.simulation.scan_simulator import RingSpec, SimulationSettings, simulate_scan

from .test_attack import SCAN_CASES, TRANSFORMS

SCHEMAS = Path(__file__).resolve().parents[1] / "docs" / "schemas"

# the broken scan.json cases of the attack suite that a schema cannot express: the reader
# refuses them (tests/test_attack.py), the schema lets them through
READER_ONLY = {
    "K-lower": "K upper triangular",
    "K-negative-focal": "positive focal lengths",
    "K22": "K[2][2] = 1",
    "K-missing": "K, unless every view of the camera gives P",
    "width-not-frames": "the frames' size against the camera's",
    "view-camera-unknown": "a view's camera among the cameras",
    "view-R-not-rotation": "R a rotation",
    "view-R-mirror": "R a rotation (det +1)",
    "view-P-rank": "P of rank 3",
    "view-image-missing": "the frame exists",
    "view-image-outside": "paths inside the folder",
    "view-image-absolute": "paths inside the folder",
    "view-mask-missing": "the mask exists",
    "view-id-duplicate": "unique view ids",
    "bounds-inverted": "bounds min < max",
    "placement-scaled": "the placement a rigid motion",
}


def _registry():
    resources = []
    for path in SCHEMAS.glob("*.schema.json"):
        schema = json.loads(path.read_text())
        resources.append((schema["$id"], Resource.from_contents(schema)))
        resources.append((path.name, Resource.from_contents(schema)))
    return Registry().with_resources(resources)


def validator(name):
    schema = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
    return Draft202012Validator(schema, registry=_registry())


def strict_load(text):
    """JSON as the standard has it: NaN and Infinity are not JSON."""

    def refuse(constant):
        raise ValueError(constant)

    return json.loads(text, parse_constant=refuse)


def schema_accepts(name, text):
    try:
        data = strict_load(text)
    except ValueError:
        return False
    return validator(name).is_valid(data)


def test_the_schemas_are_valid_draft_2020_12():
    for path in SCHEMAS.glob("*.schema.json"):
        Draft202012Validator.check_schema(json.loads(path.read_text()))
    assert {p.name.split(".")[0] for p in SCHEMAS.glob("*.schema.json")} >= {"scan", "camera", "rig", "transform", "placement", "common"}


@pytest.fixture(scope="module")
def scan_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("schemas") / "scan"
    simulate_scan(root, kind="cup", settings=SimulationSettings(size=(64, 48), rings=[RingSpec(0.0, 340.0, 4), RingSpec(40.0, 340.0, 3)], noise=0.0))
    return root


def test_a_written_scan_is_valid_and_so_is_what_save_scan_writes(scan_dir, tmp_path):
    from thermocarve.scan import save_scan

    text = (scan_dir / "scan.json").read_text()
    errors = list(validator("scan").iter_errors(strict_load(text)))
    assert not errors, [e.message for e in errors]
    assert "part_placement" in strict_load(text)  # the placement's own schema is used too
    scan = load_scan(scan_dir)
    save_scan(scan, scan_dir)
    assert validator("scan").is_valid(strict_load((scan_dir / "scan.json").read_text()))


@pytest.mark.parametrize("case, change, words", SCAN_CASES, ids=[c[0] for c in SCAN_CASES])
def test_the_scan_schema_refuses_what_the_reader_refuses_but_for_the_listed_checks(scan_dir, case, change, words):
    data = change(copy.deepcopy(json.loads((scan_dir / "scan.json").read_text())))
    accepted = schema_accepts("scan", json.dumps(data))
    # the reader refuses every one of these cases (the attack suite asserts it)
    assert accepted == (case in READER_ONLY), f"{case}: the schema {'accepts' if accepted else 'refuses'} it"


def test_a_view_given_by_P_is_valid():
    view = {"id": "v", "image": "frames/v.tiff", "P": [[100, 0, 32, 0], [0, 100, 24, 0], [0, 0, 1, 340]], "size": [64, 48]}
    scan = {"format": "thermocarve.scan", "version": 1, "cameras": {"ir": {"modality": "thermal", "width": 64, "height": 48,
            "K": [[100, 0, 32], [0, 100, 24], [0, 0, 1]]}}, "views": [view]}
    assert validator("scan").is_valid(scan)
    both = dict(view, camera="ir", R=np.eye(3).tolist(), t=[0, 0, 1])
    assert validator("scan").is_valid(dict(scan, views=[dict(view, camera="ir")]))
    assert not validator("scan").is_valid(dict(scan, views=[{k: v for k, v in both.items() if k not in ("P", "R")}]))
    # a camera without K, its views given by P: valid for the reader and the schema
    cameraless = dict(scan, cameras={"ir": {"modality": "thermal", "width": 64, "height": 48}}, views=[dict(view, camera="ir")])
    assert validator("scan").is_valid(cameraless)


def test_camera_and_rig_files_written_are_valid_and_broken_ones_are_not(tmp_path):
    from .test_attack import CAMERA_FILES, RIG_FILES

    K = [[400.0, 0.0, 159.5], [0.0, 400.0, 119.5], [0.0, 0.0, 1.0]]
    rig = TurntableRig(K=K, width=320, height=240, rings=[Ring("r0", np.eye(3), [0.0, 0.0, 340.0], 18, 20.0)])
    rig.save(tmp_path / "rig.json")
    assert validator("rig").is_valid(strict_load((tmp_path / "rig.json").read_text()))
    assert TurntableRig.load(tmp_path / "rig.json").rings[0].n_views == 18
    camera = {"format": "thermocarve.camera", "version": 1, "K": K, "distortion": [0.01, 0, 0, 0, 0], "image_size": [320, 240], "rms": 0.2}
    assert validator("camera").is_valid(camera)
    for case, text, _ in CAMERA_FILES:
        assert not schema_accepts("camera", text), case
    for case, text in RIG_FILES:
        assert not schema_accepts("rig", text), case


def test_transform_files(tmp_path):
    eye = np.eye(4).tolist()
    for ok in (eye, {"transform": eye}, {"registration": {"transform": eye, "rms": 0.3}}):
        assert validator("transform").is_valid(ok)
    accepted = {case for case, text in TRANSFORMS if schema_accepts("transform", text)}
    # a sheared or mirrored block is a 4x4 of numbers with the last row 0 0 0 1: only the reader refuses it
    assert accepted == {"shear", "mirror"}
