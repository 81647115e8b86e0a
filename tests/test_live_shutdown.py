"""The viewer ends cleanly however it is ended: q / escape / closing the window (status 0),
SIGINT, SIGTERM, SIGHUP (128 + the signal) and the loss of the X display (129): every process
it started is gone, its shared memory is unlinked, no traceback. Also: no server within
--connect-timeout (one line, status 2), --wait, and JSON figures without NaN. Real processes,
a real Xvfb, the replay server over UDP on 127.0.0.1."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stimuli.live.replay import ReplayServer

pytestmark = [pytest.mark.xvfb, pytest.mark.gl]
LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="module")
def server(shared_logs):
    srv = ReplayServer(shared_logs / LOG11, port=0, speed=1.0, start_cycle=2000, loop=True,
                       wait_for_client=False)
    srv.start(max_seconds=900)
    yield srv
    srv.stop()


def _alive(pid: int) -> bool:
    """Running (a zombie, already ended and waiting to be reaped, does not count)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _tree(pid: int) -> set[int]:
    """``pid`` and all its descendants."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        out.add(p)
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    continue
                if ppid == p and int(d.name) not in out:
                    todo.append(int(d.name))
    return out


def _shm_of(pids) -> set[str]:
    """The /dev/shm entries (shared memory, named semaphores) these processes have mapped."""
    out = set()
    for p in pids:
        try:
            maps = Path(f"/proc/{p}/maps").read_text()
        except OSError:
            continue
        out |= {line.split()[-1] for line in maps.splitlines() if "/dev/shm/" in line}
    return out


def _start_viewer(port, display, *extra):
    env = {**os.environ, "DISPLAY": display}
    err = open(Path(os.environ.get("TMPDIR", "/tmp")) / f"vrc-view-{os.getpid()}-{port}.err",
               "w+")
    proc = subprocess.Popen([sys.executable, "-m", "vrc", "view", "--server",
                             f"127.0.0.1:{port}", "--no-sound", "--size", "320x180", *extra],
                            stdout=subprocess.PIPE, stderr=err, text=True, env=env)
    return proc, err


def _wait_for(err, text, proc, timeout=120.0) -> str:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        err.seek(0)
        got = err.read()
        if text in got:
            return got
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    err.seek(0)
    pytest.fail(f"the viewer did not say {text!r}: {err.read()}")


def _end_and_check(proc, err, stop, want_rc):
    """Let the viewer run live, collect what it started, ``stop()`` it, check it all ended."""
    _wait_for(err, "vrc view: live", proc)
    time.sleep(1.0)                                    # drawing the live game
    pids = _tree(proc.pid)
    shm = _shm_of(pids)
    assert len(pids) >= 2 and any("psm_" in s for s in shm), (pids, shm)
    stop()
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        for p in pids:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        pytest.fail("the viewer did not end within 60 s")
    err.seek(0)
    text = err.read()
    err.close()
    assert proc.returncode == want_rc, text
    assert "Traceback" not in text and "leaked" not in text, text
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not [p for p in pids if _alive(p)]            # no process of it is left
    assert not [s for s in shm if Path(s).exists()]      # no /dev/shm entry remains
    return text


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_ends_everything(xdisplay, server, sig):
    proc, err = _start_viewer(server.port, xdisplay)
    text = _end_and_check(proc, err, lambda: proc.send_signal(sig), 128 + sig)
    assert f"stopped by {signal.Signals(sig).name}" in text
    assert text.count("vrc view: live") == 1              # printed once per change


def test_losing_the_display_ends_everything(server):
    from stimuli.xdisplay import start_xvfb

    xvfb, display = start_xvfb(640, 480)
    try:
        proc, err = _start_viewer(server.port, display)
        text = _end_and_check(proc, err, xvfb.kill, 128 + signal.SIGHUP)
        assert "the X display was lost" in text
    finally:
        if xvfb.poll() is None:
            xvfb.kill()
        xvfb.wait(timeout=10)


def test_quit_keys_and_window_close(xdisplay, server):
    """q, escape and closing the window end the draw loop; close() ends the rest."""
    from pyglet.window import key

    from stimuli.live.viewer import Viewer, exit_status

    for how in ("q", "escape", "close"):
        v = Viewer({"server": ("127.0.0.1", server.port)}, size=(320, 180), sound=False,
                   notice=lambda m: None)
        try:
            v.run(frames=3, wait_for_players=60)
            assert v.record["present"].sum() == 22
            pids = _tree(os.getpid()) & {v.proc.pid}
            shm = _shm_of([v.proc.pid])
            if how == "close":
                v.window.on_close()
            else:
                v._on_key(key.Q if how == "q" else key.ESCAPE, 0)
            t0 = time.monotonic()
            stats = v.run()                                 # returns at once: closed
            assert time.monotonic() - t0 < 2.0
            assert stats["exit"] == ("window closed" if how == "close" else "quit")
            assert exit_status(v.exit_signal) == 0
        finally:
            v.close()
        assert pids and not [p for p in pids if _alive(p)]
        assert shm and not [s for s in shm if Path(s).exists()]


def _strict_json(text: str):
    def no_nan(name):
        raise ValueError(f"{name} in the JSON")
    return json.loads(text, parse_constant=no_nan)


def test_no_server_within_the_connect_timeout(xdisplay):
    port = _free_port()
    env = {**os.environ, "DISPLAY": xdisplay}
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "vrc", "view", "--server", f"127.0.0.1:{port}",
                          "--connect-timeout", "2", "--no-sound", "--size", "320x180"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 2, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("vrc: error")]
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "within 2 s" in lines[0]
    assert "Traceback" not in out.stderr
    # --wait: says so once and keeps waiting (here until --seconds); the JSON has no NaN
    out = subprocess.run([sys.executable, "-m", "vrc", "view", "--server", f"127.0.0.1:{port}",
                          "--connect-timeout", "1", "--wait", "--seconds", "4", "--no-sound",
                          "--size", "320x180"],
                         capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("waiting (--wait") == 1, out.stderr
    stats = _strict_json(out.stdout.strip().splitlines()[-1])
    assert stats["delay_s_median"] is None and stats["state"].startswith("connecting")
    assert time.monotonic() - t0 < 110
