"""formats.locks: one writer per folder across processes, the holder named in the refusal."""
import json
import os
import socket
import subprocess
import sys
import time

import pytest

from formats.errors import FormatError
from formats.locks import FolderLock, flock_wait

HOLD = ("import sys, time; from formats.locks import FolderLock; "
        "lock = FolderLock(sys.argv[1]); lock.acquire(); print('locked', flush=True); "
        "time.sleep(float(sys.argv[2]))")


def _holder(path, seconds=60):
    child = subprocess.Popen([sys.executable, "-c", HOLD, str(path), str(seconds)],
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "locked"
    return child


def test_a_second_process_is_refused_in_one_line_naming_the_first(tmp_path):
    path = tmp_path / "data" / "session.lock"
    path.parent.mkdir()
    child = _holder(path)
    try:
        lock = FolderLock(path)
        with pytest.raises(FormatError) as exc:
            lock.acquire()
        msg = str(exc.value)
        assert "\n" not in msg and msg.startswith(f"{path.parent}: in use by another process")
        assert f"PID {child.pid}," in msg and f"host {socket.gethostname()}" in msg
        assert "started 20" in msg and not lock.locked()
        # the holder's record is the one in the file
        rec = json.loads(path.read_text())
        assert rec["pid"] == child.pid
    finally:
        child.kill()
        child.wait()
    lock.acquire()                                     # the kernel dropped the killed holder's lock
    assert lock.locked() and json.loads(path.read_text())["pid"] == os.getpid()
    lock.release()
    assert not lock.locked()


def test_the_refusal_and_error_are_the_callers(tmp_path):
    class MyError(Exception):
        pass
    path = tmp_path / "build.lock"
    child = _holder(path)
    try:
        lock = FolderLock(path, lambda holder: f"busy: {holder}; try later", error=MyError)
        with pytest.raises(MyError, match=rf"^busy: host .*, PID {child.pid}, started .*; try later$"):
            lock.acquire()
    finally:
        child.kill()
        child.wait()


def test_wait_takes_the_lock_once_the_holder_ends(tmp_path):
    path = tmp_path / "session.lock"
    child = _holder(path, seconds=0.5)
    t0 = time.monotonic()
    lock = FolderLock(path)
    lock.acquire(wait_s=20)
    assert lock.locked() and time.monotonic() - t0 < 20
    child.wait()
    lock.release()


def test_made_folders_are_removed_again_by_a_tidy_release(tmp_path):
    out = tmp_path / "set"
    lock = FolderLock(out / ".build" / "build.lock", make_folders=True)
    lock.acquire()
    assert (out / ".build" / "build.lock").is_file()
    lock.release(tidy=True)
    assert not out.exists()
    with FolderLock(tmp_path / "x.lock") as held:           # a context manager too
        assert held.locked()
    assert not held.locked()


def test_a_folder_that_cannot_be_made_is_one_line(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(FormatError, match="cannot create the folder"):
        FolderLock(tmp_path / "file" / "sub" / "x.lock", make_folders=True).acquire()


def test_flock_wait_on_a_folder(tmp_path):
    fd1 = os.open(tmp_path, os.O_RDONLY | os.O_DIRECTORY)
    code = ("import os, sys; from formats.locks import flock_wait; "
            "fd = os.open(sys.argv[1], os.O_RDONLY | os.O_DIRECTORY); "
            "print(flock_wait(fd, float(sys.argv[2])))")
    try:
        assert flock_wait(fd1)
        res = subprocess.run([sys.executable, "-c", code, str(tmp_path), "0.2"],
                             capture_output=True, text=True, timeout=60)
        assert res.stdout.strip() == "False"
    finally:
        os.close(fd1)
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path), "0"],
                         capture_output=True, text=True, timeout=60)
    assert res.stdout.strip() == "True"
