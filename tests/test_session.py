"""experiment.session through `vrc session run`: real PsychoPy windows under Xvfb, a real (tiny)
stimulus set, the simulated participant injecting key and mouse events into the window.

Every session runs in its own process (``python -m vrc``), as an experimenter would run it, so
the SIGKILL test kills a real session.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import forkserver
from experiment import defaults
from experiment.design import Trial, make_trials
from experiment.responders import SimulatedParticipant
from experiment.stimset import load_stimulus_set
from experiment.store import FRAME_COLUMNS, TRIAL_COLUMNS
from stimset_fixture import make_stimulus_set

ROOT = Path(__file__).resolve().parents[1]
SPEED = "20"
pytestmark = [pytest.mark.xvfb]


@pytest.fixture(scope="module")
def full_set(tmp_path_factory):
    """The real builder's set: 12 sequences x 4 conditions, 40 frames (2 s) per clip."""
    return make_stimulus_set(tmp_path_factory.mktemp("full") / "stim", frames=40)


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    """2 sequences x 4 conditions: quick sessions for Esc and refusal tests."""
    return make_stimulus_set(tmp_path_factory.mktemp("small") / "stim", frames=40, n_sequences=2)


def _cmd(stim, data, participant, *extra):
    return [sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(stim),
            "--participant", participant, "--data", str(data), "--windowed",
            "--window-size", "480x270", "--simulate", "--speed", SPEED, *extra]


def _run(*args, timeout=400):
    return forkserver.run(_cmd(*args), cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def _rows(folder):
    with open(folder / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _check_rows_against_model(rows, sset, sim_seed=defaults.SIM_SEED):
    """Every row holds exactly what the simulated participant meant to enter through the UI."""
    sim = SimulatedParticipant(sim_seed, sset.n_teams)
    by_key = {c.key: c for c in sset.clips}
    for r in rows:
        clip = by_key[(r["sequence_id"], r["condition"])]
        t = Trial(trial=int(r["trial"]), phase=r["phase"], phase_trial=int(r["phase_trial"]),
                  sequence_id=r["sequence_id"], condition=r["condition"], file=clip.file,
                  sha256=clip.sha256, frames=clip.frames, team_a=clip.team_a, team_b=clip.team_b,
                  rank_a=clip.rank_a, rank_b=clip.rank_b)
        a = sim.answers(t)
        got = (r["choice"], int(r["grade_a"]), int(r["grade_b"]), int(r["reviews"]))
        assert got == (a.choice, a.grade_a, a.grade_b, a.reviews), f"trial {r['trial']}"
        assert (r["device_choice"], r["device_grade_a"], r["device_grade_b"]) == (
            a.choice_device, *a.grade_devices)
        assert (r["team_a"], r["team_b"]) == (clip.team_a, clip.team_b)
        assert r["stimulus_sha256"] == clip.sha256 and r["stimulus_file"] == clip.file
        assert int(r["frames_expected"]) == clip.frames
        # the frame-locked player shows every frame (a late frame is held, never skipped)
        assert int(r["frames_shown"]) == clip.frames and int(r["frames_dropped"]) == 0
        assert int(r["frames_late"]) >= 0 and float(r["max_flip_interval_ms"]) > 0
        assert float(r["refresh_hz"]) >= 2 * clip.fps


def _check_frame_log(folder, rows, interrupted=()):
    """frames.csv agrees with trials.csv: every trial with a row has its complete frame log
    (every viewing; first viewing: one line per flip, every frame in order, late as counted);
    frames of a (trial, run) without a row come only from the ``interrupted`` trials."""
    from collections import defaultdict
    with open(folder / "frames.csv", newline="") as fh:
        frames = list(csv.DictReader(fh))
    assert list(frames[0]) == list(FRAME_COLUMNS)
    by = defaultdict(list)
    for f in frames:
        by[(f["trial"], f["run"], f["viewing"])].append(f)
    for r in rows:
        first = by[(r["trial"], r["run"], "0")]
        assert [int(f["flip"]) for f in first] == list(range(int(r["flips"])))
        shown = [int(f["video_frame"]) for f in first]
        assert shown == sorted(shown) and set(shown) == set(range(int(r["frames_expected"])))
        assert sum(int(f["late"]) for f in first) == int(r["frames_late"])
        assert all(int(f["late"]) == int(f["video_frame"] != f["scheduled_frame"]) for f in first)
        views = {v for (t, ru, v) in by if (t, ru) == (r["trial"], r["run"])}
        assert views == {str(v) for v in range(int(r["reviews"]) + 1)}, r["trial"]
    orphans = {(t, ru) for (t, ru, _) in by} - {(r["trial"], r["run"]) for r in rows}
    assert orphans <= set(interrupted), orphans


def test_full_session(full_set, tmp_path, xdisplay):
    res = _run(full_set, tmp_path, "SIM1")
    assert res.returncode == 0, res.stderr[-3000:]
    folder = tmp_path / "SIM1"
    assert "session complete" in res.stdout and str(folder) in res.stdout
    rows = _rows(folder)
    sset = load_stimulus_set(full_set)
    assert [int(r["trial"]) for r in rows] == list(range(1, 59))
    assert Counter(r["phase"] for r in rows) == {"practice": 10, "main": 48}
    main = [(r["sequence_id"], r["condition"]) for r in rows if r["phase"] == "main"]
    assert sorted(main) == sorted(c.key for c in sset.clips)
    _check_rows_against_model(rows, sset)
    # both input paths were used: slider clicks (mouse) and arrow keys
    devices = Counter(r["device_grade_a"] for r in rows) + Counter(r["device_grade_b"] for r in rows)
    assert devices["mouse"] > 10 and devices["keys"] > 10
    assert sum(int(r["reviews"]) for r in rows) > 0
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "complete" and info["trials_done"] == 58
    expected, seed = make_trials(sset, "SIM1", defaults.EXPERIMENT_SEED, 10)
    assert info["participant_seed"] == seed
    assert [Trial.from_dict(t) for t in info["trial_order"]] == expected
    assert [(r["sequence_id"], r["condition"]) for r in rows] == [
        (t.sequence_id, t.condition) for t in expected]
    assert info["screen"]["size"] == [480, 270] and info["software"]["psychopy"] == "2026.2.5"
    doc = (ROOT / "docs" / "session.md").read_text()
    keys = set(info) | set(info["runs"][0]) | set(info["settings"]) | set(info["stimuli"])
    assert not [k for k in keys if f"`{k}`" not in doc], "docs/session.md lacks keys"
    deb = json.loads((folder / "debrief.json").read_text())
    assert [a["answer"] for a in deb["answers"]] == list(defaults.SIM_DEBRIEF)  # typed in TextBox2
    with open(folder / "frames.csv", newline="") as fh:
        frames = list(csv.DictReader(fh))
    assert list(frames[0]) == list(FRAME_COLUMNS)
    first = [f for f in frames if f["viewing"] == "0"]
    assert {int(f["trial"]) for f in first} == set(range(1, 59))
    for r in rows[:5]:
        n = len([f for f in first if f["trial"] == r["trial"]])
        assert n == int(r["flips"])
    _check_frame_log(folder, rows)
    scr = info["screen"]      # Xvfb has no vsync: the player paces to the nominal 60 Hz
    assert scr["pacing"] == "vsync" or (scr["pacing"] == "player" and scr["refresh_hz"] == 60)
    with open(folder / "sub-SIM1_task-skill_beh.tsv") as fh:
        tsv = list(csv.DictReader(fh, delimiter="\t"))
    assert len(tsv) == 58 and list(tsv[0]) == list(TRIAL_COLUMNS)
    side = json.loads((folder / "sub-SIM1_task-skill_beh.json").read_text())
    assert all("Description" in side[c] for c in TRIAL_COLUMNS)
    with open(folder / "psychopy" / "SIM1_skill_run1.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 58


def test_sigkill_and_resume(full_set, tmp_path, xdisplay):
    rng = np.random.default_rng()
    kill_after = int(rng.integers(2, 49))          # a random trial of the 50
    folder = tmp_path / "K1"
    proc = forkserver.popen(_cmd(full_set, tmp_path, "K1", "--practice", "2"), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    try:
        while time.time() < deadline:
            if (folder / "trials.csv").exists() and len(_rows(folder)) >= kill_after:
                break
            assert proc.poll() is None, proc.stderr.read()[-3000:]
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    before = (folder / "trials.csv").read_bytes()
    n_before = len(_rows(folder))
    assert n_before >= kill_after, f"killed after trial {kill_after}"
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "in_progress"
    # without --resume the folder is refused
    again = _run(full_set, tmp_path, "K1", "--practice", "2")
    assert again.returncode == 2 and "--resume" in again.stderr
    res = _run(full_set, tmp_path, "K1", "--practice", "2", "--resume")
    assert res.returncode == 0, res.stderr[-3000:]
    after = (folder / "trials.csv").read_bytes()
    assert after.startswith(before[: before.rfind(b"\n") + 1]), "rows of the killed run changed"
    rows = _rows(folder)
    assert sorted(int(r["trial"]) for r in rows) == list(range(1, 51)), f"kill after {kill_after}"
    assert {r["run"] for r in rows[:n_before]} == {"1"} and {r["run"] for r in rows[n_before:]} == {"2"}
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "complete"
    assert [r["status"] for r in info["runs"]] == ["killed", "complete"]
    assert info["runs"][1]["first_trial"] == n_before + 1
    _check_rows_against_model(rows, load_stimulus_set(full_set))
    # the frame log survived the kill: complete for every row; the killed trial's viewings
    # (if any reached the disk) stay under run 1, its second showing is under run 2
    _check_frame_log(folder, rows, interrupted={(str(n_before + 1), "1")})


def test_escape_confirm_saves_and_quits(small_set, tmp_path, xdisplay):
    res = _run(small_set, tmp_path, "E1", "--practice", "1", "--simulate-abort-at", "4",
               "--lang", "de")
    assert res.returncode == 3, res.stderr[-3000:]
    assert "session aborted" in res.stdout and "--resume" in res.stdout
    folder = tmp_path / "E1"
    assert [r["trial"] for r in _rows(folder)] == ["1", "2", "3"]
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "aborted" and info["runs"][0]["status"] == "aborted"
    assert info["runs"][0]["lang"] == "de"
    assert not (folder / "debrief.json").exists()
    assert len(list(csv.reader(open(folder / "sub-E1_task-skill_beh.tsv")))) == 4
    # resumed: the interrupted trial 4 is shown again; every trial exactly once. In trial 6 Esc
    # is pressed on the choice screen and the quit declined: the trial goes on normally.
    res = _run(small_set, tmp_path, "E1", "--practice", "1", "--resume", "--simulate-cancel-at", "6")
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows(folder)
    assert [int(r["trial"]) for r in rows] == list(range(1, 10))
    assert [r["run"] for r in rows] == ["1"] * 3 + ["2"] * 6
    _check_rows_against_model(rows, load_stimulus_set(small_set))
    assert [int(r["interruptions"]) for r in rows] == [0] * 5 + [1] + [0] * 3
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "complete" and [r["status"] for r in info["runs"]] == ["aborted", "complete"]
    # a complete session cannot be resumed
    res = _run(small_set, tmp_path, "E1", "--resume")
    assert res.returncode == 2 and "already complete" in res.stderr


def _tree_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode() + p.read_bytes())
    return h.hexdigest()


def test_refusals(small_set, tmp_path, xdisplay):
    res = _run(small_set, tmp_path, "R1", "--practice", "0", "--simulate-abort-at", "2")
    assert res.returncode == 3, res.stderr[-3000:]
    digest = _tree_digest(tmp_path / "R1")
    res = _run(small_set, tmp_path, "R1", "--practice", "0")
    assert res.returncode == 2 and "already has data" in res.stderr and "Traceback" not in res.stderr
    assert _tree_digest(tmp_path / "R1") == digest
    res = _run(small_set, tmp_path, "NEW", "--resume")
    assert res.returncode == 2 and "no data" in res.stderr and not (tmp_path / "NEW").exists()
    res = _run(small_set, tmp_path, "bad/id")
    assert res.returncode == 2 and "letters and digits" in res.stderr
    # a damaged clip stops the session before any window or folder
    import shutil
    bad = tmp_path / "badset"
    shutil.copytree(small_set, bad)
    with open(bad / "videos" / "s01_run.mp4", "ab") as fh:
        fh.write(b"x")
    res = _run(bad, tmp_path, "R2")
    assert res.returncode == 2 and "s01_run.mp4" in res.stderr and not (tmp_path / "R2").exists()


def _start_session(stim, data, participant, rows):
    """A simulated session in a child process, once ``rows`` trials are saved."""
    folder = data / participant
    proc = forkserver.popen(_cmd(stim, data, participant, "--practice", "0"), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (
            (folder / "trials.csv").exists() and len(_rows(folder)) >= rows):
        assert proc.poll() is None
        time.sleep(0.01)
    return folder, proc


def test_interrupts_wait_for_writes_and_never_cut_the_ending():
    """The session's signal guard: a SIGTERM inside a write waits for the write's end; after
    the first interrupt, further signals are ignored; the old handlers come back."""
    from experiment.session import _Interrupts
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    guard = _Interrupts()
    guard.install()
    try:
        done = []
        with pytest.raises(KeyboardInterrupt):
            with guard.held():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)               # the handler has run: no interrupt in here
                done.append("row written")
        assert done == ["row written"]
        os.kill(os.getpid(), signal.SIGINT)    # a second Ctrl+C while saving: ignored
        time.sleep(0.05)
    finally:
        guard.restore()
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    guard = _Interrupts()
    guard.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
        guard.ending()
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
    finally:
        guard.restore()


def test_repeated_sigterm_saves_and_quits(small_set, tmp_path, xdisplay):
    """kill, kill, kill in quick succession (a shutdown script, an impatient experimenter):
    still exit code 3, every trial row complete with its frame log, status aborted."""
    folder, proc = _start_session(small_set, tmp_path, "T2", rows=1)
    for _ in range(5):
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.02)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, err[-3000:]
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "aborted"
    rows = _rows(folder)
    assert info["trials_done"] == len(rows) >= 1
    assert (folder / "trials.csv").read_bytes().endswith(b"\n")


def test_sigterm_saves_and_quits(small_set, tmp_path, xdisplay):
    folder, proc = _start_session(small_set, tmp_path, "T1", rows=2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, err[-3000:]
    assert "session aborted" in out and "--resume" in out
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "aborted" and "SIGTERM" in " ".join(info["runs"][0]["notes"])
    n = len(_rows(folder))
    assert 2 <= n < 8 and info["trials_done"] == n
    assert (folder / "sub-T1_task-skill_beh.tsv").is_file()


def test_continue_line_repeats_every_option(small_set, tmp_path, xdisplay):
    """After an abort, the printed command continues the session with every option given
    (issue 27: it dropped --simulate, --speed, ...); run as printed, it completes."""
    import shlex
    import shutil
    texts = tmp_path / "texts"
    shutil.copytree(ROOT / "experiment" / "texts", texts)
    data = tmp_path / "data dir"                      # a space: the command is quoted
    opts = ["--practice", "1", "--break-every", "0", "--lang", "de", "--texts", str(texts),
            "--session", "=S1", "--simulate-seed", "7", "--refresh-hz", "50",
            "--late-policy", "catch-up"]
    res = _run(small_set, data, "K1", *opts, "--simulate-abort-at", "3")
    assert res.returncode == 3, res.stderr[-3000:]
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("to continue: "))
    words = shlex.split(line[len("to continue: "):])
    assert words[:3] == ["vrc", "session", "run"] and words[-1] == "--resume"
    given, i = {}, 3
    while i < len(words):
        value = words[i + 1] if i + 1 < len(words) and not words[i + 1].startswith("--") else None
        given[words[i]] = value
        i += 2 if value is not None else 1
    for opt, value in [("--stimuli", str(small_set)), ("--participant", "K1"), ("--data", str(data)),
                       ("--window-size", "480x270"), ("--speed", SPEED), *zip(opts[::2], opts[1::2])]:
        assert given.get(opt) == value, (opt, line)
    assert "--simulate" in given and "--windowed" in given and "--resume" in given
    assert "--simulate-abort-at" not in words       # one-off test event: would stop again
    folder = data / "K1"
    raw = (folder / "trials.csv").read_text()
    assert "\n'=S1," not in raw and ",'=S1," in raw     # the free-text label escaped (OWASP)
    res = forkserver.run([sys.executable, "-m", "vrc", *words[1:]],
                         cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows(folder)
    assert [int(r["trial"]) for r in rows] == list(range(1, 10))
    assert {r["session"] for r in rows} == {"'=S1"}       # csv reads the raw cell
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "complete" and [r["lang"] for r in info["runs"]] == ["de", "de"]
    assert [r["simulate_seed"] for r in info["runs"]] == [7, 7]


def test_sigterm_during_the_start_up_check(small_set, tmp_path, xdisplay):
    """SIGTERM while the clips are hashed (before the window): one line, exit 3, no folder
    (issue 27: a silent exit 143)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = forkserver.popen(_cmd(small_set, tmp_path, "ST1", "--practice", "0"), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = proc.stdout.readline()
        assert first.startswith("checking the stimulus set"), first
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 3, (proc.returncode, err[-3000:])
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("vrc: ")]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    assert "SIGTERM" in lines[0] and "start-up check" in lines[0]
    assert "session aborted" not in out and not (tmp_path / "ST1").exists()


def test_resume_refuses_a_repeated_row(small_set, tmp_path, xdisplay):
    """A trials.csv with one trial twice is refused on --resume in one line that says how to
    repair it (issue 27: it resumed to "complete" with an extra row); repaired, it resumes."""
    res = _run(small_set, tmp_path, "DU1", "--practice", "0", "--simulate-abort-at", "3")
    assert res.returncode == 3, res.stderr[-3000:]
    path = tmp_path / "DU1" / "trials.csv"
    good = path.read_bytes()
    lines = good.splitlines(keepends=True)
    assert len(lines) == 3                              # header, trials 1 and 2
    path.write_bytes(good + lines[1])                   # trial 1 copied in again
    before = (tmp_path / "DU1" / "session.json").read_bytes()
    res = _run(small_set, tmp_path, "DU1", "--practice", "0", "--resume")
    assert res.returncode == 2, res.stderr[-3000:]
    err = [ln for ln in res.stderr.splitlines() if ln.startswith("vrc: error: ")]
    assert len(err) == 1 and "Traceback" not in res.stderr
    assert f"{path}, line 4: trial 1 is there twice (also line 2)" in err[0]
    assert "remove the rows" in err[0] and "--resume" in err[0]
    assert path.read_bytes() == good + lines[1]         # nothing changed
    assert (tmp_path / "DU1" / "session.json").read_bytes() == before
    path.write_bytes(good)                              # repaired as the line says
    res = _run(small_set, tmp_path, "DU1", "--practice", "0", "--resume")
    assert res.returncode == 0, res.stderr[-3000:]
    assert [int(r["trial"]) for r in _rows(tmp_path / "DU1")] == list(range(1, 9))
