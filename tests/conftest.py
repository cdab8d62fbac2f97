"""Shared fixtures: VTK error events fail a test; paths to the real data in ../shared."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("THERMOCARVE_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared_data(*parts):
    """A path in ../shared/data; a missing file fails the test (the data is part of CI)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.fail(f"test data missing: {path}")
    return path


@pytest.fixture(scope="session", autouse=True)
def _vtk_output_window():
    from vtkmodules.vtkCommonCore import vtkOutputWindow, vtkStringOutputWindow

    window = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(window)
    yield window


@pytest.fixture(autouse=True)
def vtk_errors_fail(_vtk_output_window):
    """Any VTK error or warning message printed during a test fails it."""
    before = len(_vtk_output_window.GetOutput() or "")
    yield
    text = (_vtk_output_window.GetOutput() or "")[before:]
    if "ERROR" in text or "Warning" in text or "WARNING" in text:
        pytest.fail(f"VTK reported an error during the test:\n{text}")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
