"""A real X display for windows on a headless machine: the current one, or a private Xvfb.

Used by the test fixtures, ``vrc demo`` and the viewer benchmark.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

from stimuli.errors import StimuliError


def start_xvfb(width: int = 1920, height: int = 1080, timeout: float = 20.0) -> tuple[subprocess.Popen, str]:
    """Start Xvfb on a free display; returns the process and the display name (':N')."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise StimuliError("no X display and no Xvfb: install it (apt-get install xvfb xauth) "
                           "or run on a machine with a screen")
    for num in range(91, 200):
        if not Path(f"/tmp/.X{num}-lock").exists() and not Path(f"/tmp/.X11-unix/X{num}").exists():
            break
    else:
        raise StimuliError("no free X display number in :91..:199 for Xvfb")
    # -noreset: no server reset (refusing connections for a moment) each time the last client,
    # e.g. a child process, disconnects
    proc = subprocess.Popen([xvfb, f":{num}", "-screen", "0", f"{width}x{height}x24", "-noreset",
                             "-nolisten", "tcp"], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    while not Path(f"/tmp/.X11-unix/X{num}").exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise StimuliError(f"Xvfb did not start on :{num} within {timeout:.0f} s")
        time.sleep(0.05)
    time.sleep(0.2)  # the socket appears just before the server accepts connections
    return proc, f":{num}"


@contextmanager
def x_display(width: int = 1920, height: int = 1080):
    """Yield a display name, setting $DISPLAY for the duration when an Xvfb had to be started."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    proc, disp = start_xvfb(width, height)
    os.environ["DISPLAY"] = disp
    try:
        yield disp
    finally:
        os.environ.pop("DISPLAY", None)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
