"""Shared fixtures: where the real logs are, and a real X display (Xvfb) for window tests."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA_LOGS = ROOT / "data" / "logs"
# ../shared beside the clone (CI lays it there); read-only.
SHARED = Path(os.environ.get("VRC_SHARED", ROOT.parent / "shared"))
SHARED_LOGS = SHARED / "logs"


@pytest.fixture(scope="session")
def shared_logs() -> Path:
    if not SHARED_LOGS.is_dir():
        pytest.fail(f"the shared logs are missing: expected {SHARED_LOGS} (set VRC_SHARED)")
    return SHARED_LOGS


@pytest.fixture(scope="session")
def data_logs() -> Path:
    return DATA_LOGS


@pytest.fixture(scope="session")
def xdisplay():
    """A real X display: the current one, or an Xvfb started for the test session."""
    from stimuli.xdisplay import x_display

    with x_display(1280, 720) as disp:
        yield disp
