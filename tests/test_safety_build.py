"""Data safety of `vrc stimuli build` (issue 15): render workers killed for real during a build
(the build recovers; only a clip that keeps killing its worker stops it, with one line), the
manifest kept while inputs are checked, no empty videos/ after a failed build, `vrc stimuli
verify` refusing extra clips and paths outside the set, a log given as a directory.

Issue 27: a rebuild killed at several moments leaves the old set whole (it verifies and a
session runs on it), two builds into one folder (the second is refused, naming the first), no
process left after kill -9 of a build, a participant's data folder refused as --out."""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import forkserver
from formats.files import sha256_file

ROOT = Path(__file__).resolve().parents[1]
LOGS = ROOT / "data" / "logs"
ONE_LOG = LOGS / "g01_Chaser_6-vs-Zoner_32.rcg.gz"           # 2 teams: 2 sequences x 4 = 8 clips


def _vrc(*args, timeout=600):
    return forkserver.run([sys.executable, "-m", "vrc", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def _build_cmd(out, *logs):
    return [sys.executable, "-m", "vrc", "stimuli", "build", *map(str, logs or [ONE_LOG]),
            "--out", str(out), "--cycles", "20", "--resolution", "320x180", "--jobs", "2",
            "--no-progress"]


def _workers(parent: int) -> list[int]:
    """PIDs of the spawned pool workers among ``parent``'s children (not the resource tracker)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == parent and "spawn_main" in cmd and "resource_tracker" not in cmd:
            out.append(int(d.name))
    return out


class _Killer(threading.Thread):
    """SIGKILLs pool workers of ``proc`` that have lived ``age`` seconds, ``times`` times."""

    def __init__(self, proc, times: int, age: float):
        super().__init__(daemon=True)
        self.proc, self.times, self.age = proc, times, age
        self.killed: list[int] = []
        self.seen: dict[int, float] = {}

    def run(self):
        while self.proc.poll() is None and len(self.killed) < self.times:
            now = time.monotonic()
            for pid in _workers(self.proc.pid):
                born = self.seen.setdefault(pid, now)
                if now - born >= self.age and pid not in self.killed:
                    try:
                        os.kill(pid, signal.SIGKILL)
                        self.killed.append(pid)
                    except ProcessLookupError:
                        pass
                    break
            time.sleep(0.05)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find workers")
def test_worker_killed_during_build_is_survived(tmp_path):
    out = tmp_path / "set"
    proc = subprocess.Popen(_build_cmd(out), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    killer = _Killer(proc, times=1, age=1.0)
    killer.start()
    _, err = proc.communicate(timeout=900)
    killer.join(timeout=10)
    assert killer.killed, "no worker was killed (the build ended first?)"
    assert proc.returncode == 0, err[-3000:]
    assert "render worker process ended unexpectedly" in err and "Traceback" not in err
    man = json.loads((out / "manifest.json").read_text())
    assert len(man["clips"]) == 8
    res = _vrc("stimuli", "verify", out)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find workers")
def test_clip_that_keeps_killing_its_worker_stops_with_one_line(tmp_path):
    from stimuli.stimset.executors import CLIP_KILLS, POOL_RESTARTS
    out = tmp_path / "set"
    proc = subprocess.Popen(_build_cmd(out), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    # enough kills for every pool (2 workers each) and the retries; it stops when the build does
    killer = _Killer(proc, times=2 * (POOL_RESTARTS + 1) + CLIP_KILLS + 10, age=0.3)
    killer.start()
    _, err = proc.communicate(timeout=900)
    killer.join(timeout=10)
    assert proc.returncode == 2, err[-3000:]
    errors = [ln for ln in err.splitlines() if ln.startswith("vrc: error:")]
    assert len(errors) == 1 and "Traceback" not in err, err[-3000:]
    assert "its render worker process died" in errors[0] and "clip s" in errors[0]
    # a new pool after each break, then one job at a time, then the clip is retried once
    assert err.count("render worker process ended unexpectedly") == POOL_RESTARTS + 1
    assert "one at a time" in err
    assert err.count("trying it again") == CLIP_KILLS - 1
    assert not (out / "manifest.json").exists()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A real 8-clip set (one log, 2 sequences x 4 conditions, 40 frames of 320x180)."""
    out = tmp_path_factory.mktemp("built") / "set"
    res = subprocess.run(_build_cmd(out), cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def test_failed_input_checks_keep_the_manifest_and_leave_no_folders(built, tmp_path,
                                                                     shared_logs):
    before = (built / "manifest.json").read_bytes()
    for bad, why in ((tmp_path, "is a directory"), (tmp_path / "nope.rcg", "no such log file"),
                     (Path("/dev/null"), "not a regular file")):
        res = subprocess.run(_build_cmd(built, bad), cwd=ROOT, capture_output=True, text=True)
        assert res.returncode == 2 and f"{bad}: {why}" in res.stderr, res.stderr[-2000:]
        assert "Traceback" not in res.stderr
        assert (built / "manifest.json").read_bytes() == before
    # a log that gives no complete set fails after reading the logs: nothing made in a new folder
    one_team = next((shared_logs / "hitsz-robocup2d").glob("*-vs-null.rcg.gz"))
    fresh = tmp_path / "fresh" / "set"
    res = subprocess.run(_build_cmd(fresh, one_team), cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert "names only one team (HELIOS_base;" in res.stderr
    assert not fresh.exists() and not (fresh.parent).exists()


def test_rebuild_after_a_failed_build_gives_the_same_manifest(built, tmp_path):
    from stimuli.stimset.executors import CLIP_KILLS, POOL_RESTARTS
    out = tmp_path / "set"
    shutil.copytree(built, out)
    before = (out / "manifest.json").read_bytes()
    (out / "videos" / "s01_run.mp4").unlink()                      # one clip to make again
    proc = subprocess.Popen(_build_cmd(out), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    killer = _Killer(proc, times=2 * (POOL_RESTARTS + 1) + CLIP_KILLS + 10, age=0.3)
    killer.start()
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 2 and "s01_run" in err, err[-3000:]
    assert (out / "manifest.json").read_bytes() == before   # a failed build keeps the old one
    res = subprocess.run(_build_cmd(out), cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    assert (out / "manifest.json").read_bytes() == before   # `created` kept: sessions resume


def _verify(folder):
    res = _vrc("stimuli", "verify", folder)
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    return res


def test_verify_refuses_extra_clips_outside_paths_and_bad_numbers(built, tmp_path):
    out = tmp_path / "set"
    shutil.copytree(built, out)
    shutil.copyfile(out / "videos" / "s01_none.mp4", out / "videos" / "s09_none.mp4")
    res = _verify(out)
    assert res.returncode == 1 and "videos/s09_none.mp4: an extra file" in res.stdout
    (out / "videos" / "s09_none.mp4").unlink()
    man = json.loads((out / "manifest.json").read_text())
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copyfile(out / man["clips"][0]["file"], outside / "x.mp4")
    bad = json.loads(json.dumps(man))
    bad["clips"][0]["file"] = "../outside/x.mp4"
    bad["clips"].append(dict(man["clips"][1], sequence_id="s77"))
    (out / "manifest.json").write_text(json.dumps(bad))
    res = _verify(out)
    assert res.returncode == 1
    assert "clips[0] (../outside/x.mp4): the path leads outside" in res.stdout
    assert "clips[8]" in res.stdout and "an extra clip: sequence 's77'" in res.stdout
    forty = json.loads(json.dumps(man))
    forty["clips"][2]["frames"] = "forty"
    (out / "manifest.json").write_text(json.dumps(forty))
    res = _verify(out)
    assert res.returncode == 1 and "clips[2]" in res.stdout and "'frames' is 'forty'" in res.stdout
    # the session refuses the same manifest with one line, before any window
    from experiment.errors import SessionError
    from experiment.stimset import load_stimulus_set
    with pytest.raises(SessionError, match=r"clips\[2\].*'frames' is 'forty', expected a whole"):
        load_stimulus_set(out)
    res = _vrc("session", "run", "--stimuli", out, "--participant", "P1", "--data",
               tmp_path / "data", "--simulate")
    assert res.returncode == 2 and "'frames' is 'forty'" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "data" / "P1").exists()
    (out / "manifest.json").write_text(json.dumps(bad))
    with pytest.raises(SessionError, match="leads outside the set's folder"):
        load_stimulus_set(out)


def _wait_for(cond, proc, what: str, timeout: float = 600.0) -> None:
    """Poll ``cond`` until it holds while ``proc`` runs (fails if the process ends first)."""
    deadline = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None, (f"the build ended before {what}: "
                                     f"{proc.stderr.read()[-2000:] if proc.stderr else ''}")
        assert time.monotonic() < deadline, f"no {what} after {timeout:.0f} s"
        time.sleep(0.05)


def _old_set_is_whole(out: Path, before: bytes) -> None:
    """The old manifest, byte for byte, every file it names intact, `vrc stimuli verify` and
    the session's start-up check (every clip's sha256) pass."""
    from experiment.stimset import load_stimulus_set
    assert (out / "manifest.json").read_bytes() == before
    for c in json.loads(before)["clips"]:
        assert sha256_file(out / c["file"]) == c["sha256"], c["file"]
    res = _verify(out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert len(load_stimulus_set(out).clips) == 8


@pytest.mark.xvfb
def test_killed_rebuild_keeps_the_old_set_whole(built, tmp_path, xdisplay):
    out = tmp_path / "set"
    shutil.copytree(built, out)
    before = (out / "manifest.json").read_bytes()
    # other settings: every clip changes; long enough clips that the second sequence is still
    # being rendered while the old set is checked (the clips of a sequence are made together;
    # one worker: the sequences one after the other)
    cmd = _build_cmd(out) + ["--cycles", "100", "--jobs", "1"]
    state = out / ".build"
    # (the plan: a build that rewrote the old clips in place would show its first .part)
    moments = (("the rebuild's plan", lambda: (state / "pending.json").is_file()
                or any((out / "videos").glob("*.part"))),
               ("its first new frames", lambda: any((out / "videos").glob("*-2.mp4.part"))),
               ("its first sequence's new clips", lambda: len(list(state.glob("*-2.json"))) >= 4))
    for what, ready in moments:
        # no pipes: a worker that outlived the build would keep them open
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            _wait_for(ready, proc, what)
            _old_set_is_whole(out, before)          # while the rebuild goes on
            assert proc.poll() is None, f"the rebuild ended before it was killed ({what})"
        finally:
            proc.kill()
            proc.wait()
        _old_set_is_whole(out, before)
    # a real session runs on the old set (one trial, then Esc), after the killed rebuilds
    res = _vrc("session", "run", "--stimuli", out, "--participant", "P1", "--data",
               tmp_path / "data", "--windowed", "--window-size", "480x270", "--simulate",
               "--speed", "20", "--practice", "0", "--simulate-abort-at", "2")
    assert res.returncode == 3 and "1 of 8 trials done" in res.stdout, res.stderr[-3000:]
    trial = json.loads((tmp_path / "data" / "P1" / "session.json").read_text())
    assert trial["stimuli"]["manifest_sha256"] == hashlib.sha256(before).hexdigest()
    # resumed, the rebuild ends with the new set only: the old clips are gone after the swap
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    man = json.loads((out / "manifest.json").read_text())
    assert man["settings"]["cycles"] == 100 and len(man["clips"]) == 8
    named = {c["file"] for c in man["clips"]}
    assert {f"videos/{p.name}" for p in (out / "videos").iterdir()} == named
    assert not (state / "pending.json").exists()
    assert _verify(out).returncode == 0
    after = (out / "manifest.json").read_bytes()
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0 and (out / "manifest.json").read_bytes() == after


def test_two_builds_into_one_folder_the_second_is_refused(tmp_path):
    out = tmp_path / "set"
    lock = out / ".build" / "build.lock"
    err_file = tmp_path / "first.err"
    with open(err_file, "w") as fh:
        first = subprocess.Popen(_build_cmd(out), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=fh)
    try:
        _wait_for(lambda: lock.is_file() and lock.stat().st_size > 0, first, "its lock")
        res = subprocess.run(_build_cmd(out), cwd=ROOT, capture_output=True, text=True,
                             timeout=600)
        assert first.poll() is None, "the first build ended before the second started"
    except BaseException:
        first.kill()
        first.wait()
        raise
    first.wait(timeout=900)
    err = err_file.read_text()
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr[-3000:]
    assert (f"vrc: error: {out}: in use by another run of `vrc stimuli build` (host "
            f"{socket.gethostname()}, PID {first.pid}, started 20") in res.stderr
    assert first.returncode == 0, err[-3000:]
    assert _verify(out).returncode == 0


def _descendants(root: int) -> dict[int, str]:
    """PID -> start time (/proc/PID/stat field 22) of every live descendant of ``root``."""
    kids: dict[int, list[int]] = {}
    start: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            kids.setdefault(int(f[1]), []).append(int(d.name))
            start[int(d.name)] = f[19]
    out, todo = {}, [root]
    while todo:
        for k in kids.get(todo.pop(), []):
            out[k] = start[k]
            todo.append(k)
    return out


def _alive(pid: int, started: str) -> bool:
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return f[19] == started and f[0] != "Z"        # the same process, not a zombie


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find workers")
def test_kill_9_of_a_build_leaves_no_process(tmp_path):
    out = tmp_path / "set"
    # no pipes: an orphan holding their ends would block reading them
    proc = subprocess.Popen(_build_cmd(out), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:   # both workers rendering: each with its encoder (ffmpeg) beside it
        _wait_for(lambda: sum(any("ffmpeg" in _cmdline(k) for k in _descendants(w))
                              for w in _workers(proc.pid)) == 2, proc, "two workers encoding")
        procs = _descendants(proc.pid)
        names = {pid: _cmdline(pid) for pid in procs}
    finally:
        proc.kill()
        proc.wait()
    assert any("resource_tracker" in c for c in names.values()), names
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p, t) for p, t in procs.items()):
        time.sleep(0.1)
    left = {p: names[p][:100] for p, t in procs.items() if _alive(p, t)}
    assert not left, f"alive 20 s after kill -9 of the build: {left}"


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


@pytest.mark.xvfb
def test_a_participant_data_folder_is_refused_as_out(built, tmp_path, xdisplay):
    data = tmp_path / "data"
    res = _vrc("session", "run", "--stimuli", built, "--participant", "P1", "--data", data,
               "--windowed", "--window-size", "480x270", "--simulate", "--speed", "20",
               "--practice", "0", "--simulate-abort-at", "2")
    assert res.returncode == 3, res.stderr[-3000:]
    digest = {p: p.read_bytes() for p in data.rglob("*") if p.is_file()}
    for target, why in ((data / "P1", "is a participant's data folder (it holds session.json)"),
                        (data, "holds participant data (P1/session.json)"),
                        (data / "P1" / "stim", "is inside")):
        res = subprocess.run(_build_cmd(target), cwd=ROOT, capture_output=True, text=True,
                             timeout=600)
        assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr[-3000:]
        assert f"vrc: error: {target}: {why}" in res.stderr and "choose another --out" in res.stderr
    assert {p: p.read_bytes() for p in data.rglob("*") if p.is_file()} == digest
    assert not (data / "P1" / "stim").exists()
