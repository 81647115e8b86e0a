"""A real X display for windows on a headless machine: the current one, or a private Xvfb.

Used by the test fixtures, ``vrc demo`` and the viewer benchmark. Xvfb chooses a free display
number itself (``-displayfd``: it takes the display's lock file atomically), so processes that
start an Xvfb at the same moment never pick the same number.
"""
from __future__ import annotations

import os
import select
import shutil
import socket
import struct
import subprocess
import time
from contextlib import contextmanager

from stimuli.errors import StimuliError

# The X11 connection set-up request: little-endian, protocol 11.0, no authorisation.
_SETUP = struct.pack("<cxHHHHxx", b"l", 11, 0, 0, 0)


def _read_display_number(fd: int, proc: subprocess.Popen, deadline: float) -> str:
    """The number Xvfb writes to ``fd`` ("N\\n") once it listens; '' if it exits or times out."""
    # Read to the end: Xvfb writes the number and the newline separately, and exits ("Cannot
    # write display number") if the pipe is closed between the two.
    data = b""
    while not data.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0:
            return ""
        ready, _, _ = select.select([fd], [], [], min(left, 0.5))
        if not ready:
            if proc.poll() is not None:
                return ""
            continue
        chunk = os.read(fd, 64)
        if not chunk:                 # EOF: Xvfb exited (or closed the fd) without a number
            break
        data += chunk
    return data.decode("ascii", "replace").strip()


def _accepts(num: str) -> bool:
    """Whether the server on the socket /tmp/.X11-unix/X<num> answers an X connection set-up."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(2.0)
            s.connect(f"/tmp/.X11-unix/X{num}")
            s.sendall(_SETUP)
            return s.recv(1) == b"\x01"           # 1 = Success (0 = Failed, 2 = Authenticate)
    except OSError:
        return False


def start_xvfb(width: int = 1920, height: int = 1080, timeout: float = 20.0) -> tuple[subprocess.Popen, str]:
    """Start Xvfb on a display it chooses; returns the process and the display name (':N')."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise StimuliError("no X display and no Xvfb: install it (apt-get install xvfb xauth) "
                           "or run on a machine with a screen")
    read_fd, write_fd = os.pipe()
    try:
        # -noreset: no server reset (refusing connections for a moment) each time the last
        # client, e.g. a child process, disconnects. Xvfb tells whether a number is free by its
        # abstract socket, so "-nolisten local" must not be given.
        proc = subprocess.Popen([xvfb, "-displayfd", str(write_fd), "-screen", "0",
                                 f"{width}x{height}x24", "-noreset", "-nolisten", "tcp"],
                                pass_fds=(write_fd,), stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    finally:
        os.close(write_fd)            # ours only: Xvfb holds its own copy
    deadline = time.monotonic() + timeout
    try:
        num = _read_display_number(read_fd, proc, deadline)
    finally:
        os.close(read_fd)
    while num.isdigit() and not _accepts(num):
        if proc.poll() is not None or time.monotonic() > deadline:
            num = ""
            break
        time.sleep(0.05)
    if not num.isdigit():
        status = proc.poll()
        proc.kill()
        proc.wait()
        why = f"exited with status {status}" if status is not None else f"not ready within {timeout:.0f} s"
        raise StimuliError(f"Xvfb did not start: {why}")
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
