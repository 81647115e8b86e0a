"""2ifc and yesno sessions through `vrc session run`: real windows under Xvfb, real stimulus
sets built by `vrc stimuli build --study` with one [[conditions]] per level, the simulated
observer (a Weibull of the distance from the reference) answering through the window.

The resume tests kill a real session (SIGKILL) mid-run and continue it with --resume; the
levels shown must be those of an uninterrupted run with the same simulated answers.
"""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import forkserver
from experiment.procedures import COLUMNS

ROOT = Path(__file__).resolve().parents[1]
SPEED = "20"
OBSERVER = "weibull:threshold=0.5,slope=3,lapse=0.02"
pytestmark = [pytest.mark.xvfb]

_LEVELS = "\n".join(f"""[[conditions]]
name = "d{int(x * 100)}"
run = true
kick = true
detail = {x}
""" for x in (0.0, 0.5, 1.0))


def _study(path: Path, task: str, procedure: str) -> Path:
    path.write_text(f"""[study]
name = "tasks-test"
[sequences]
cycles = 20
[render]
resolution = "160x90"
antialias = "none"
{_LEVELS}
[session]
practice = 1
break_every = 0
{task}
{procedure}
""", encoding="utf-8")
    return path


def _build(tmp: Path, name: str, task: str, procedure: str) -> Path:
    study = _study(tmp / f"{name}.toml", task, procedure)
    out = tmp / name
    logs = sorted(str(p) for p in (ROOT / "data" / "logs").glob("*.rcg.gz"))
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", "--study", str(study),
                          *logs, "--out", str(out), "--jobs", "1", "--no-progress"],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


TASK_2IFC = '[task]\nkind = "2ifc"\nreference = 1.0\nblank_ms = 100\nconfidence = true\n'
STAIRCASE = ('[procedure]\nkind = "staircase"\naxis = "detail"\nlevels = [0.0, 0.5]\n'
             'trials = 6\n')


@pytest.fixture(scope="module")
def set_2ifc(tmp_path_factory):
    """2ifc + staircase over detail 0, 0.5 against the reference 1.0 (clips at 0, 0.5, 1):
    built once per test run (the xdist workers share it), each module gets its own copy."""
    import shutil

    from stimset_fixture import built_once

    def build(dest: Path) -> None:
        dest.mkdir(parents=True)
        _build(dest, "set", TASK_2IFC, STAIRCASE)

    dst = tmp_path_factory.mktemp("t2ifc") / "set"
    shutil.copytree(built_once("tasks-2ifc", build) / "set", dst)
    return dst


def _with_study(src: Path, dst: Path, task: str, procedure: str) -> Path:
    """The same clips under another [task]/[procedure] (settings.study rewritten): a set of
    the levels 0, 0.5, 1 serves every study over them without a rebuild."""
    import json
    import shutil
    import tomllib

    from formats.tasks import parse_task_procedure
    shutil.copytree(src, dst)
    man = json.loads((dst / "manifest.json").read_text())
    t, p = parse_task_procedure(tomllib.loads(task + "\n" + procedure))
    man["settings"]["study"]["task"], man["settings"]["study"]["procedure"] = t, p
    (dst / "manifest.json").write_text(json.dumps(man, indent=1))
    return dst


def _cmd(stim, data, participant, *extra):
    return [sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(stim),
            "--participant", participant, "--data", str(data), "--windowed",
            "--window-size", "480x270", "--simulate", "--speed", SPEED, *extra]


def _run(*args, timeout=300):
    return forkserver.run(_cmd(*args), cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def _rows(folder):
    with open(folder / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _levels(rows):
    return [(r["trial"], r["sequence_id"], r["intensity"], r["test_interval"], r["response"],
             r["estimate"]) for r in rows if r["phase"] == "main"]


def test_2ifc_staircase_session(set_2ifc, tmp_path, xdisplay):
    res = _run(set_2ifc, tmp_path, "S1", "--observer", OBSERVER)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = _rows(tmp_path / "S1")
    main = [r for r in rows if r["phase"] == "main"]
    assert rows[0]["phase"] == "practice" and rows[0]["procedure"] == ""
    assert 6 <= len(main) <= 12
    for r in main:
        assert r["procedure"] == "staircase" and r["axis"] == "detail"
        assert r["intensity"] in ("0.0", "0.5") and r["stair_id"] == "d0"
        assert abs(float(r["distance"]) - (1.0 - float(r["intensity"]))) < 1e-9
        assert r["test_interval"] in ("1", "2")
        # the answer on screen and the procedure's response agree (1 = the reference chosen)
        assert r["response"] == str(int(r["answer"] != r["test_interval"]))
        assert r["confidence"] in ("1", "2", "3", "4") and float(r["rt_confidence_s"]) > 0
        assert r["stimulus_file"] == f"videos/{r['sequence_id']}_d{int(float(r['intensity']) * 100)}.mp4"
    frames = list(csv.DictReader(open(tmp_path / "S1" / "frames.csv")))
    per_trial = {(f["trial"], f["viewing"]) for f in frames}
    assert all((r["trial"], "1") in per_trial for r in main)     # two clips per trial
    assert set(COLUMNS) <= set(rows[0])


def test_yesno_constant_session(set_2ifc, tmp_path, xdisplay):
    stim = _with_study(set_2ifc, tmp_path / "yn", '[task]\nkind = "yesno"\nreference = 1.0\n',
                       '[procedure]\nkind = "constant"\naxis = "detail"\n'
                       'levels = [0.0, 1.0]\nrepeats = 1\n')
    res = _run(stim, tmp_path / "data", "Y1", "--practice", "0", "--observer",
               "weibull:threshold=0.5,slope=3,lapse=0.0,guess=0.1")
    assert res.returncode == 0, res.stderr[-3000:]
    main = [r for r in _rows(tmp_path / "data" / "Y1") if r["phase"] == "main"]
    assert len(main) == 2 * 12               # levels x sequences x repeats
    assert sorted({r["intensity"] for r in main}) == ["0.0", "1.0"]
    for r in main:
        assert r["procedure"] == "constant" and r["test_interval"] == ""
        assert r["response"] == str(int(r["answer"] == "reduced"))
    # the observer: p("reduced") = 0.9 at distance 1, 0.1 at 0
    hits = sum(r["response"] == "1" for r in main if r["intensity"] == "0.0")
    fas = sum(r["response"] == "1" for r in main if r["intensity"] == "1.0")
    assert hits > fas


def _kill_and_resume(stim, data, pid, kill_after_rows):
    proc = forkserver.popen(_cmd(stim, data, pid, "--observer", OBSERVER), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    trials = data / pid / "trials.csv"
    deadline = time.time() + 240
    while time.time() < deadline:
        if trials.is_file() and len(trials.read_text().splitlines()) - 1 >= kill_after_rows:
            break
        if proc.poll() is not None:
            pytest.fail(f"the session ended before the kill: {proc.stderr.read()[-2000:]}")
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    res = _run(stim, data, pid, "--observer", OBSERVER, "--resume")
    assert res.returncode == 0, res.stderr[-3000:]
    return _rows(data / pid)


@pytest.mark.parametrize("procedure", ["staircase", "quest_plus"])
def test_resume_after_sigkill_gives_the_same_levels(set_2ifc, tmp_path, xdisplay, procedure):
    proc = STAIRCASE if procedure == "staircase" else (
        '[procedure]\nkind = "quest_plus"\naxis = "detail"\nlevels = [0.0, 0.5]\ntrials = 6\n')
    stim = set_2ifc if procedure == "staircase" else _with_study(
        set_2ifc, tmp_path / "qp", TASK_2IFC, proc)
    whole = _run(stim, tmp_path / "a", "R1", "--observer", OBSERVER)
    assert whole.returncode == 0, whole.stderr[-3000:]
    resumed = _kill_and_resume(stim, tmp_path / "b", "R1", kill_after_rows=4)
    assert {r["run"] for r in resumed} >= {"1", "2"}
    assert _levels(resumed) == _levels(_rows(tmp_path / "a" / "R1"))


def test_refuses_a_level_not_in_the_set(set_2ifc, tmp_path, xdisplay):
    stim = _with_study(set_2ifc, tmp_path / "lv", TASK_2IFC,
                       '[procedure]\nkind = "constant"\naxis = "detail"\n'
                       'levels = [0.0, 0.25, 0.5]\n')
    res = _run(stim, tmp_path / "data", "X1")
    assert res.returncode == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "detail = 0.25" in err[0] and "manifest.json" in err[0], err
    assert not (tmp_path / "data" / "X1").exists()


def test_refuses_a_task_the_set_cannot_serve(set_2ifc, tmp_path, xdisplay):
    # 2ifc against a reference of 0.75: no clip of the set has that level of detail
    stim = _with_study(set_2ifc, tmp_path / "ref", TASK_2IFC.replace("1.0", "0.75"),
                       '[procedure]\nkind = "constant"\naxis = "detail"\nlevels = [0.0, 0.5]\n')
    res = _run(stim, tmp_path / "data", "X2")
    assert res.returncode == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "reference clip at detail = 0.75" in err[0], err
    # an observer that is not a psychometric function
    res = _run(stim, tmp_path / "data", "X3", "--observer", "weibull:threshold=0,slope=1")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def test_levels_as_clips_of_one_condition(set_2ifc, tmp_path):
    """The form of a set built at every level (issue 23 item 4): one condition, one clip per
    level (the clip records' detail); the loader takes it, the levels are found by `detail`."""
    import json
    import shutil

    from experiment.stimset import LevelClips, load_stimulus_set
    dst = tmp_path / "one"
    shutil.copytree(set_2ifc, dst)
    man = json.loads((dst / "manifest.json").read_text())
    for c in man["clips"]:
        c["condition"] = "d0"
    st = man["settings"]["study"]
    st["conditions"] = [c for c in st["conditions"] if c["name"] == "d0"]
    man["settings"]["conditions"] = ["d0"]
    (dst / "manifest.json").write_text(json.dumps(man, indent=1))
    sset = load_stimulus_set(dst, check_hashes=False)
    lc = LevelClips(sset, sset.study, "detail")
    assert lc.groups == {"d0": ["d0"]}
    assert lc.levels() == {"d0": [0.0, 0.5, 1.0]}
    assert lc.clip("d0", "s03", 0.5).file == "videos/s03_d50.mp4"
    # a rating set keeps refusing a second clip of one sequence and condition
    del st["task"], st["procedure"]
    (dst / "manifest.json").write_text(json.dumps(man, indent=1))
    with pytest.raises(Exception, match="a second clip for s01/d0"):
        load_stimulus_set(dst, check_hashes=False)


# -- parameter recovery through the real window (issue 23, Tests) -------------------------------
# (procedure settings, the observer's true threshold: a distance between the set's 0.5 and
# 1.0). QUEST+ over two levels puts all 30 trials at distance 0.5 for a threshold of exactly
# 0.5 (nothing to fit a function to); at 0.6 it uses both.
RECOVERY = {"constant": ("repeats = 2", 0.5), "staircase": ("trials = 30", 0.5),
            "quest_plus": ("trials = 30", 0.6)}


@pytest.mark.parametrize("procedure", list(RECOVERY))
def test_parameter_recovery_through_the_window(set_2ifc, tmp_path, xdisplay, procedure):
    """A seeded simulated observer of known threshold answers every trial through the window;
    `vrc analyze` recovers the threshold: its 95 % interval covers the true one, which
    session.json records and results.json and the report show beside it."""
    import json

    from vrc.cli import main
    settings, true = RECOVERY[procedure]
    stim = _with_study(set_2ifc, tmp_path / "set", TASK_2IFC.replace("true", "false"),
                       f'[procedure]\nkind = "{procedure}"\naxis = "detail"\n'
                       f'levels = [0.0, 0.5]\n{settings}\n')
    spec = f"weibull:threshold={true},slope=3,lapse=0.02"
    res = _run(stim, tmp_path / "data", "P1", "--practice", "0", "--observer", spec,
               timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((tmp_path / "data" / "P1" / "session.json").read_text())
    assert info["runs"][-1]["observer_model"] == {"threshold": true, "slope": 3.0,
                                                  "lapse": 0.02, "guess": 0.5}
    assert main(["analyze", str(tmp_path / "data"), "--stimuli", str(stim), "--out",
                 str(tmp_path / "out")]) == 0
    r = json.loads((tmp_path / "out" / "results.json").read_text())
    (cond, f), = r["psychometric"]["P1"].items()
    assert f["n_trials"] == len([x for x in _rows(tmp_path / "data" / "P1")
                                 if x["phase"] == "main"])
    assert f["true_threshold"] == true
    assert f["ci_low"] <= true <= f["ci_high"], f
    assert r["psychometric_recovery"] == {"n": 1, "covered": 1}
    assert (f"P1, condition {cond}: true {true:.2f}, recovered {f['threshold']:.2f} (95 % CI "
            f"{f['ci_low']:.2f}-{f['ci_high']:.2f}): covered.") in \
        (tmp_path / "out" / "report.md").read_text()
