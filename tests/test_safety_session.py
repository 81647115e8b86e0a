"""Data safety of `vrc session run` under lab accidents (issue 15): the participant-folder lock
(two real processes), a clip swapped in the middle of a session, a full disk (a small tmpfs when
the tests run as root, injected ENOSPC for the store otherwise), the trials of a killed run.

Sessions run as real processes (``python -m vrc session run``) with real PsychoPy windows under
Xvfb, on a small synthetic stimulus set (real H.264 files), so only the session code is tested.
"""
from __future__ import annotations

import csv
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import forkserver
from experiment import defaults
from experiment.design import make_trials
from experiment.errors import SessionError
from experiment.stimset import load_stimulus_set
from experiment.store import LOCK_FILE, SessionStore, write_json_atomic
from formats.files import append_synced
from stimset_fixture import make_synthetic_set

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    """3 sequences x 4 conditions of 20 frames: 12 trials without practice."""
    return make_synthetic_set(tmp_path_factory.mktemp("synth") / "stim", frames=20, n_sequences=3)


def _cmd(stim, data, participant, *extra):
    return [sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(stim),
            "--participant", participant, "--data", str(data), "--windowed",
            "--window-size", "320x180", "--simulate", "--speed", "10", "--practice", "0", *extra]


def _run(*args, timeout=300):
    return forkserver.run(_cmd(*args), cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def _rows(folder: Path) -> list[dict]:
    if not (folder / "trials.csv").is_file():
        return []
    with open(folder / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _start(stim, data, participant, *extra):
    return forkserver.popen(_cmd(stim, data, participant, *extra), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_rows(proc, folder: Path, n: int, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while len(_rows(folder)) < n:
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        assert time.time() < deadline, "the session did not get going"
        time.sleep(0.02)


def _one_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.startswith("vrc: error:")]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr[-3000:]
    return lines[0]


@pytest.mark.xvfb
def test_second_run_is_refused_while_the_first_runs(synth, tmp_path, xdisplay):
    folder = tmp_path / "L1"
    first = _start(synth, tmp_path, "L1", "--speed", "1")     # real time: it is still running
    try:
        _wait_rows(first, folder, 2)
        before = (folder / "trials.csv").read_bytes()
        info_before = json.loads((folder / "session.json").read_text())
        second = _run(synth, tmp_path, "L1", "--resume", timeout=120)
        assert second.returncode == 2
        line = _one_line(second.stderr)
        assert "in use by another run" in line and f"PID {first.pid}" in line
        assert "host " in line and "started 20" in line
        again = _run(synth, tmp_path, "L1", timeout=120)       # a new session: refused too
        assert again.returncode == 2 and "already has data" in again.stderr
        info = json.loads((folder / "session.json").read_text())
        assert [r["status"] for r in info["runs"]] == ["in_progress"]     # not marked killed
        assert info["runs"] == info_before["runs"]
        assert (folder / "trials.csv").read_bytes().startswith(before)
        os.kill(first.pid, signal.SIGKILL)       # the kernel drops the lock with the process
    finally:
        first.kill()
        first.communicate(timeout=30)
    n_killed = len(_rows(folder))
    res = _run(synth, tmp_path, "L1", "--resume")
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows(folder)
    assert sorted(int(r["trial"]) for r in rows) == list(range(1, 13))
    info = json.loads((folder / "session.json").read_text())
    assert [(r["run"], r["status"]) for r in info["runs"]] == [(1, "killed"), (2, "complete")]
    assert info["runs"][0]["trials_done"] == n_killed > 0          # counted from trials.csv
    assert info["runs"][1]["trials_done"] == 12 - n_killed
    assert sorted(p.name for p in (folder / "psychopy").glob("*.csv")) == [
        "L1_skill_run2.csv"]
    lock = json.loads((folder / LOCK_FILE).read_text())
    assert lock["pid"] != first.pid and lock["host"]


def test_lock_in_two_processes_and_released_by_the_kernel(tmp_path):
    """The lock itself, without a window: a child holds it, this process is refused, the
    child dies (SIGKILL), this process gets it."""
    store = SessionStore(tmp_path / "P9")
    store.folder.mkdir()
    code = ("import sys, time; from experiment.store import SessionStore; "
            "s = SessionStore(sys.argv[1]); s.lock(); print('locked', flush=True); time.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", code, str(store.folder)], cwd=ROOT,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "locked"
        with pytest.raises(SessionError, match=f"PID {child.pid}, started "):
            store.lock()
        child.kill()
        child.wait(timeout=30)
        store.lock()
        store.unlock()
    finally:
        child.kill()
        child.wait(timeout=30)


@pytest.mark.xvfb
def test_clip_swapped_mid_session_stops_cleanly(synth, tmp_path, xdisplay):
    stim = tmp_path / "stim"
    shutil.copytree(synth, stim)
    sset = load_stimulus_set(stim)
    order, _ = make_trials(sset, "C1", defaults.EXPERIMENT_SEED, 0)
    last = order[-1]
    target = stim / last.file
    other = next(stim / t.file for t in order if t.file != last.file)
    original = target.read_bytes()
    folder = tmp_path / "data" / "C1"
    proc = _start(stim, tmp_path / "data", "C1")
    try:
        _wait_rows(proc, folder, 1)                 # the start-up check is over
        shutil.copyfile(other, target)              # the wrong sequence
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 2, err[-3000:]
    line = _one_line(err)
    assert str(target) in line and "does not match the manifest" in line and "--resume" in line
    rows = _rows(folder)
    assert [int(r["trial"]) for r in rows] == list(range(1, len(order)))
    assert last.file not in {r["stimulus_file"] for r in rows}
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "aborted" and info["runs"][0]["status"] == "aborted"
    assert info["runs"][0]["trials_done"] == len(order) - 1
    refused = _run(stim, tmp_path / "data", "C1", "--resume")      # still swapped: refused
    assert refused.returncode == 2 and last.file in refused.stderr
    target.write_bytes(original)                                     # the set fixed
    res = _run(stim, tmp_path / "data", "C1", "--resume")
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows(folder)
    assert [int(r["trial"]) for r in rows] == list(range(1, len(order) + 1))
    assert rows[-1]["stimulus_sha256"] == last.sha256


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.mark.xvfb
def test_full_disk_at_start_and_mid_session(synth, tmp_path, xdisplay, tmpfs):
    small = tmp_path / "small"
    tmpfs(small, "1m")
    try:
        res = _run(synth, small, "D1", timeout=120)
        assert res.returncode == 2
        line = _one_line(res.stderr)
        assert str(small) in line and "MB free" in line
        assert not (small / "D1").exists() and list(small.iterdir()) == []
    finally:
        _umount(small)
    disk = tmp_path / "disk"
    tmpfs(disk, "24m")
    try:
        folder = disk / "D2"
        proc = _start(synth, disk, "D2")
        try:
            _wait_rows(proc, folder, 2)
            with open(disk / "filler", "wb") as fh:       # the disk fills up mid-session
                try:
                    while True:
                        fh.write(bytes(1 << 16))
                        fh.flush()
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
            out, err = proc.communicate(timeout=300)
        finally:
            proc.kill()
        assert proc.returncode == 2, err[-3000:]
        line = _one_line(err)
        assert "disk is full" in line and "--resume" in line
        info = json.loads((folder / "session.json").read_text())
        assert info["status"] == "aborted" and info["runs"][0]["status"] == "aborted"
        rows = _rows(folder)
        assert info["runs"][0]["trials_done"] == len(rows) >= 2
        assert (folder / "trials.csv").read_bytes().endswith(b"\n")
        assert (folder / "frames.csv").read_bytes().endswith(b"\n")
        assert not list(folder.glob("*.tmp")) and not (folder / "session.reserve").exists()
        (disk / "filler").unlink()
        res = _run(synth, disk, "D2", "--resume")
        assert res.returncode == 0, res.stderr[-3000:]
        assert sorted(int(r["trial"]) for r in _rows(folder)) == list(range(1, 13))
    finally:
        _umount(disk)


class _FullDisk:
    """os.write that fails with ENOSPC after ``room`` more bytes (an injected full disk)."""

    def __init__(self, monkeypatch, room: int):
        self.room = room
        self.real = os.write
        monkeypatch.setattr(os, "write", self)

    def __call__(self, fd, data):
        if self.room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = self.real(fd, bytes(data)[: self.room])
        self.room -= n
        return n


def test_injected_enospc_never_leaves_half_rows_or_folders(tmp_path, monkeypatch):
    path = tmp_path / "rows.csv"
    append_synced(path, b"a,b\n1,2\n")
    full = _FullDisk(monkeypatch, room=3)
    with pytest.raises(OSError) as exc:
        append_synced(path, b"3,4,5,6\n")                 # 3 bytes get through, then ENOSPC
    assert exc.value.errno == errno.ENOSPC
    assert path.read_bytes() == b"a,b\n1,2\n"               # cut back to the last complete row
    # a new participant folder whose headers do not fit is removed again (never blocks the ID)
    full.room = 100
    store = SessionStore(tmp_path / "NEW")
    with pytest.raises(SessionError, match="nothing was kept"):
        store.create()
    assert not store.folder.exists()
    full.room = 10**6
    store.create()
    assert store.folder.is_dir() and store.discard_new() and not store.folder.exists()


def test_atomic_json_on_a_full_disk_keeps_the_old_version(tmp_path, monkeypatch):
    path = tmp_path / "session.json"
    write_json_atomic(path, {"status": "in_progress"})
    _FullDisk(monkeypatch, room=5)                          # the new version does not fit
    with pytest.raises(OSError):
        write_json_atomic(path, {"status": "aborted"})
    monkeypatch.undo()
    assert json.loads(path.read_text()) == {"status": "in_progress"}
    assert not (tmp_path / "session.json.tmp").exists()


def test_a_rebuilt_set_with_the_same_content_is_the_same_set(synth, tmp_path):
    from experiment.session import _same_set
    from experiment.stimset import manifest_content_sha256
    stim = tmp_path / "stim"
    shutil.copytree(synth, stim)
    sset = load_stimulus_set(stim, check_hashes=False)
    new_style = {"manifest_sha256": sset.manifest_sha256, "created": sset.manifest["created"],
                 "content_sha256": manifest_content_sha256(sset.manifest)}
    old_style = {k: v for k, v in new_style.items() if k != "content_sha256"}  # older session.json
    man = json.loads((stim / "manifest.json").read_text())
    man["created"] = "2031-01-01T00:00:00+00:00"          # a rebuild: only `created` differs
    (stim / "manifest.json").write_text(json.dumps(man, indent=2))
    rebuilt = load_stimulus_set(stim, check_hashes=False)
    assert rebuilt.manifest_sha256 != sset.manifest_sha256
    assert _same_set(new_style, rebuilt) and _same_set(old_style, rebuilt)
    man["clips"][0]["sha256"] = man["clips"][1]["sha256"]  # a different set
    (stim / "manifest.json").write_text(json.dumps(man, indent=2))
    other = load_stimulus_set(stim, check_hashes=False)
    assert not _same_set(new_style, other) and not _same_set(old_style, other)


def test_ids_that_differ_only_in_case_and_reserved_names(synth, tmp_path):
    """`con` beside `CON` is one folder on macOS and Windows; CON, NUL, COM1 ... cannot be
    folders on Windows: refused in one line before anything is written (issue 27)."""
    data = tmp_path / "data"
    (data / "PAB").mkdir(parents=True)
    (data / "PAB" / "keep.txt").write_text("P AB's data")
    for pid, extra in (("pab", ()), ("Pab", ("--resume",))):
        res = _run(synth, data, pid, *extra, timeout=120)
        line = _one_line(res.stderr)
        assert res.returncode == 2 and f"{data / 'PAB'} already exists" in line, line
        assert "--participant PAB" in line and "differ only in case" in line
    assert sorted(p.name for p in data.iterdir()) == ["PAB"]
    assert (data / "PAB" / "keep.txt").read_text() == "P AB's data"
    res = _run(synth, data, "nul", timeout=120)
    line = _one_line(res.stderr)
    assert res.returncode == 2 and "'nul': a name Windows reserves" in line
    assert sorted(p.name for p in data.iterdir()) == ["PAB"]
