"""Shared fixtures: where the real logs are, and a real X display (Xvfb) for window tests."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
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
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.fail("window tests need Xvfb (apt-get install xvfb); `make test` installs it as root")
    for num in range(91, 120):
        if not Path(f"/tmp/.X{num}-lock").exists():
            break
    disp = f":{num}"
    proc = subprocess.Popen([xvfb, disp, "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{num}").exists():
            break
        time.sleep(0.05)
    os.environ["DISPLAY"] = disp
    try:
        yield disp
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        os.environ.pop("DISPLAY", None)
