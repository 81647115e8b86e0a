"""A real X display for windows on a headless machine: the current one, or a private Xvfb.

Used by the test fixtures, ``vrc demo`` and the viewer benchmark. Xvfb picks a free display
number itself (``-displayfd``), so several runs on one machine never collide.
"""
from __future__ import annotations

import os
import select
import shutil
import subprocess
from contextlib import contextmanager

from stimuli.errors import StimuliError


def start_xvfb(width: int = 1920, height: int = 1080, timeout: float = 20.0) -> tuple[subprocess.Popen, str]:
    """Start Xvfb on a free display; returns the process and the display name (':N')."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise StimuliError("no X display and no Xvfb: install it (apt-get install xvfb xauth) "
                           "or run on a machine with a screen")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0", f"{width}x{height}x24",
                             # -noreset: no server reset (refusing connections for a moment)
                             # each time the last client, e.g. a child process, disconnects
                             "-noreset", "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        ready, _, _ = select.select([read_fd], [], [], timeout)
        num = os.read(read_fd, 64).decode().strip() if ready else ""
    finally:
        os.close(read_fd)
    if not num:
        proc.kill()
        raise StimuliError(f"Xvfb did not start within {timeout:.0f} s")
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
