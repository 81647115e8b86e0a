"""Data safety of `vrc stimuli build` (issue 15): render workers killed for real during a build
(the build recovers; only a clip that keeps killing its worker stops it, with one line), the
manifest kept while inputs are checked, no empty videos/ after a failed build, `vrc stimuli
verify` refusing extra clips and paths outside the set, a log given as a directory."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOGS = ROOT / "data" / "logs"
ONE_LOG = LOGS / "g01_Chaser_6-vs-Zoner_32.rcg.gz"           # 2 teams: 2 sequences x 4 = 8 clips


def _vrc(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "vrc", *map(str, args)], cwd=ROOT,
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
    assert not (out / "manifest.json").exists()            # it could claim a missing clip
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
