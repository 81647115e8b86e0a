"""Study files (stimuli.stimset.study): every key's effect and every refusal; the resampling to
other frame rates; and a 3-condition study built small, run by the simulated participant in the
real window and analysed (one-way ANOVA with df 2).
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import forkserver
from stimuli.errors import StimuliError
from stimuli.stimset import build as B
from stimuli.stimset import manifest as M
from stimuli.stimset.study import (check_study, load_study, loads_study, paper_study,
                                   study_of_manifest, study_toml)

ROOT = Path(__file__).resolve().parents[1]
LOGS = sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))

BASE = """\
[study]
name = "t"
[sequences]
cycles = 20
[[conditions]]
name = "a"
run = false
kick = false
[[conditions]]
name = "b"
run = true
kick = true
"""


def _load(text, tmp_path, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_study(p), p


# --- reading and writing ------------------------------------------------------------------------
def test_paper_study_round_trips_and_init_writes_it(tmp_path):
    paper = paper_study()
    assert paper.names == ["none", "run", "kick", "both"]
    assert [(c.run, c.kick) for c in paper.conditions] == [(False, False), (True, False),
                                                          (False, True), (True, True)]
    assert loads_study(study_toml(paper)) == paper
    out = tmp_path / "study.toml"
    cmd = [sys.executable, "-m", "vrc", "study", "init", "--out", str(out)]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert load_study(out) == paper
    text = out.read_text()
    # every key written (and every key offered in a comment) is documented in docs/study.md
    doc = (ROOT / "docs" / "study.md").read_text()
    keys = {line.lstrip("# ").split(" = ")[0].strip() for line in text.splitlines()
            if " = " in line}
    assert {"cycles", "per_pair", "camera", "fps", "view_span", "grade_min", "anchor_low"} <= keys
    assert not [k for k in keys if f"`{k}`" not in doc]
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and "exists" in again.stderr and "Traceback" not in again.stderr
    assert load_study(out) == paper                           # never overwritten
    seven = subprocess.run(cmd[:-1] + [str(tmp_path / "s7.toml"), "--fps", "7"], cwd=ROOT,
                           capture_output=True, text=True)
    assert seven.returncode == 0 and load_study(tmp_path / "s7.toml").fps == 7


def test_example_studies_load():
    for name, conds, fps in (("paper", ["none", "run", "kick", "both"], 20),
                             ("paper_7fps", ["none", "run", "kick", "both"], 7),
                             ("top_vs_corner", ["top_none", "top_both", "corner_none",
                                                "corner_both"], 20)):
        s = load_study(ROOT / "studies" / f"{name}.toml")
        assert s.names == conds and s.fps == fps
    tvc = load_study(ROOT / "studies" / "top_vs_corner.toml")
    assert [tvc.camera_of(c) for c in tvc.conditions] == ["top", "top", "corner", "corner"]
    assert [(c.run, c.kick) for c in tvc.conditions] == [(False, False), (True, True)] * 2


def test_every_key_reaches_the_study(tmp_path):
    text = """\
[study]
name = "every-key"
description = "all keys set"
[sequences]
cycles = 30
per_pair = 2
[render]
camera = "broadcast"
fps = 12
view_span = 30.0
resolution = "640x360"
antialias = "none"
preset = "ultrafast"
crf = 23
sound = true
mux_sound = true
[[conditions]]
name = "still"
run = false
kick = false
label = "frozen"
[[conditions]]
name = "full_7"
run = true
kick = true
fps = 7
camera = "corner"
view_span = 60
[[conditions]]
name = "top_run"
run = true
kick = false
camera = "top"
[session]
practice = 3
break_every = 5
grade_min = 1
grade_max = 7
anchor_low = "weak"
anchor_high = "strong"
"""
    s, path = _load(text, tmp_path)
    assert (s.name, s.description, s.cycles, s.per_pair) == ("every-key", "all keys set", 30, 2)
    assert (s.camera, s.fps, s.view_span, s.resolution) == ("broadcast", 12, 30.0, (640, 360))
    assert (s.antialias, s.preset, s.crf, s.sound, s.mux_sound) == ("none", "ultrafast", 23,
                                                                    True, True)
    assert (s.practice, s.break_every, s.grade_min, s.grade_max) == (3, 5, 1, 7)
    assert (s.anchor_low, s.anchor_high, s.source) == ("weak", "strong", str(path))
    d = s.to_dict()
    c = {x["name"]: x for x in d["conditions"]}
    # a condition's table: its name and features only (the analysis crosses the features)
    assert c["still"] == {"name": "still", "run": False, "kick": False, "camera": "broadcast",
                          "fps": 12, "view_span": 30.0}
    assert c["full_7"] == {"name": "full_7", "run": True, "kick": True, "camera": "corner",
                           "fps": 7, "view_span": 60.0}
    assert c["top_run"]["camera"] == "top" and c["top_run"]["view_span"] is None
    assert d["labels"] == {"still": "frozen", "full_7": "running + kicking", "top_run": "running"}
    assert [s.frames_of(x) for x in s.conditions] == [36, 21, 36]
    assert d["session"] == {"practice": 3, "break_every": 5, "grade_min": 1, "grade_max": 7,
                            "anchor_low": "weak", "anchor_high": "strong"}
    # the study reads back from its own TOML and from the manifest's copy
    assert loads_study(study_toml(s)) == s
    back = study_of_manifest({"settings": {"study": d}})
    assert back.to_dict() == d
    # the clip jobs the build makes from it: camera, fps, view span, animation per condition
    jobs = {c.name: (s.camera_of(c), s.fps_of(c), s.view_span_of(c)) for c in s.conditions}
    assert jobs == {"still": ("broadcast", 12, 30.0), "full_7": ("corner", 7, 60.0),
                    "top_run": ("top", 12, None)}
    from stimuli.stimset.study import animation_of
    assert [animation_of(c) for c in s.conditions] == ["none", "both", "run"]


def test_options_replace_the_study_and_conditions_pick(tmp_path):
    s, path = _load(BASE, tmp_path)
    r = B.resolve_study(path, fps=7, resolution="320x180", camera="top", crf=30)
    assert (r.fps, r.resolution, r.camera, r.crf, r.cycles) == (7, (320, 180), "top", 30, 20)
    assert B.resolve_study(None).names == ["none", "run", "kick", "both"]
    assert B.resolve_study(None, conditions=("both", "none")).names == ["none", "both"]
    with pytest.raises(StimuliError, match="conditions .*'x'.*expected some of none, run"):
        B.resolve_study(None, conditions=("x",))
    # a condition's own fps is kept when --fps replaces the default
    own = replace(s, conditions=(s.conditions[0], replace(s.conditions[1], fps=10)))
    r = B.resolve_study(own, fps=7)
    assert [r.fps_of(c) for c in r.conditions] == [7, 10]
    assert B.resolve_study(None, mux_sound=True).sound is True


def test_per_pair_picks_more_sequences_in_rounds():
    from stimuli.attacks import select_sequences
    one = select_sequences([str(p) for p in LOGS], cycles=20)
    two = select_sequences([str(p) for p in LOGS], cycles=20, per_pair=2)
    assert len(one.table) == 12 and len(two.table) == 24 and not two.warnings
    pairs = two.table.groupby(["attacker", "defender"]).size()
    assert (pairs == 2).all()
    # the first round is exactly the one-per-pair selection; no two windows overlap
    key = ["log", "start_cycle"]
    assert set(map(tuple, one.table[key].to_numpy())) <= set(map(tuple, two.table[key].to_numpy()))
    for log, g in two.table.groupby("log"):
        w = g.sort_values("start_cycle")[["start_cycle", "end_cycle"]].to_numpy()
        assert (w[1:, 0] >= w[:-1, 1]).all(), log


def test_manifest_settings_follow_the_study():
    from stimuli.attacks import select_sequences
    sel = select_sequences([str(p) for p in LOGS[:2]], cycles=20)
    st = check_study(replace(paper_study(), cycles=20, fps=7, view_span=30.0, per_pair=1))
    s = M.settings(st, sel, gl={})
    assert (s["fps"], s["frames"], s["frames_per_cycle"], s["animation_fps"]) == (7, 14, 0.7, 20)
    assert s["conditions"] == ["none", "run", "kick", "both"]
    assert s["study"] == st.to_dict() and s["camera"]["view_span"] == 30.0
    assert s["selection"]["per_pair"] == 1
    paper = M.settings(check_study(replace(paper_study(), cycles=20)), sel, gl={})
    assert (paper["fps"], paper["frames"], paper["frames_per_cycle"]) == (20, 40, 2)


# --- refusals: one line naming the file, the key and what was expected ---------------------------
def _swap(old, new):
    assert old in BASE
    return BASE.replace(old, new, 1)


REFUSALS = [
    (BASE + "[render]\nzoom = 2\n", r"\[render\] unknown key 'zoom'; expected one of camera, fps"),
    (BASE + "[extras]\nx = 1\n", r"unknown table or key 'extras'; expected \[study\]"),
    (_swap('name = "b"', 'name = "a"'), r"\[\[conditions\]\] #2 \(a\) name = 'a': duplicate "
                                        r"condition name \(also condition #1\)"),
    (_swap('name = "b"', 'name = "b-1"'), r"#2 \(b-1\) name = 'b-1': expected 1-32 letters, "
                                          r"digits or '_'"),
    (_swap('name = "b"', 'name = ""'), r"#2 \(\) name = '': expected 1-32 letters"),
    (_swap('kick = true', 'kick = true\ncamera = "drone"'), r"#2 \(b\) camera: unknown camera "
                                                            r"'drone': expected one of corner"),
    (_swap('kick = true', 'kick = true\ncamera = "player:"'), r"camera: camera 'player:' needs "
                                                              r"an argument"),
    (BASE + "[render]\ncamera = 3\n", r"\[render\] camera = 3: expected a text in quotes"),
    (_swap('kick = true', 'kick = true\nfps = 0'), r"#2 \(b\) fps = 0: expected a whole number "
                                                   r"of frames per second 1 \.\.\. 60"),
    (_swap('kick = true', 'kick = true\nfps = 61'), r"fps = 61: expected a whole number"),
    (_swap('kick = true', 'kick = true\nfps = 7.5'), r"fps = 7.5: expected a whole number"),
    (BASE + "[render]\nfps = \"7\"\n", r"\[render\] fps = '7': expected a whole number"),
    (BASE + "[session]\ngrade_min = 5\ngrade_max = 5\n",
     r"\[session\] grade_min = 5, grade_max = 5: expected grade_min < grade_max"),
    (BASE + "[session]\ngrade_min = 8\ngrade_max = 2\n", r"expected grade_min < grade_max"),
    (BASE + "[session]\ngrade_max = 500\n", r"\[session\] grade_max = 500: expected at most 100"),
    (BASE + "[session]\ngrade_min = 0.5\n", r"\[session\] grade_min = 0.5: expected a whole number"),
    (BASE + "[session]\npractice = -1\n", r"\[session\] practice = -1: expected a whole number >= 0"),
    (BASE + "[session]\nbreak_every = -2\n", r"break_every = -2: expected a whole number >= 0"),
    (BASE.split("[[conditions]]\nname = \"b\"")[0], r"\[\[conditions\]\]: 1 condition\(s\), "
                                                    r"expected at least 2"),
    (BASE.split("[[conditions]]")[0], r"no \[\[conditions\]\]: expected at least 2"),
    (_swap('run = true\n', ''), r"#2: no 'run'; expected name, run and kick"),
    (_swap('run = true', 'run = "yes"'), r"#2 run = 'yes': expected true or false"),
    (_swap('run = true\nkick = true', 'run = false\nkick = false'),
     r"#2 \(b\): the same clips as condition 'a'"),
    (_swap('kick = true', 'kick = true\ncamera = "top"\nview_span = 30'),
     r"#2 \(b\) view_span = 30.0: the top camera has no view span"),
    (_swap('kick = true', 'kick = true\nview_span = 500'), r"view_span = 500.0: expected metres "
                                                           r"across at the ball's distance, 5 \.\.\. 120"),
    (_swap('kick = true', 'kick = true\ncolour = "red"'), r"#2 unknown key 'colour'"),
    (_swap("cycles = 20", "cycles = 5"), r"\[sequences\] cycles = 5: expected a whole number >= 20"),
    (_swap("cycles = 20", "per_pair = 0"), r"\[sequences\] per_pair = 0: expected a whole number 1"),
    (BASE + "[render]\nresolution = \"320x181\"\n", r"\[render\] resolution 320x181: width and "
                                                    r"height must be even"),
    (BASE + "[render]\ncrf = 60\n", r"\[render\] crf = 60: expected a whole number 0"),
    (BASE + "[render]\nantialias = \"msaa8\"\n", r"\[render\] antialias = 'msaa8': expected msaa4"),
    (BASE + "[render]\npreset = \"quick\"\n", r"\[render\] preset = 'quick': expected one of ultrafast"),
    (_swap('name = "t"', 'name = "a b"'), r"\[study\] name = 'a b': expected 1-64 letters"),
    (BASE + "[session]\nanchor_low = 3\n", r"\[session\] anchor_low = 3: expected a text"),
    ("[study\nname = 1", r"not valid TOML"),
    (BASE.replace("[sequences]", "sequences = 3\n[other]"), r"unknown table or key 'other'|"
                                                            r"sequences = 3: expected a table"),
]


@pytest.mark.parametrize("text,message", REFUSALS)
def test_refusals_name_file_key_and_expectation(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(StimuliError, match=message) as exc:
        load_study(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and "\n" not in msg and "expected" in msg


def test_unreadable_study_and_cli_refusal(tmp_path):
    with pytest.raises(StimuliError, match="cannot read the study file"):
        load_study(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text(_swap('name = "b"', 'name = "a"'))
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", "--study", str(bad),
                          str(LOGS[0]), "--out", str(tmp_path / "o")], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"{bad}: [[conditions]] #2 (a) name = 'a': duplicate condition name" in res.stderr
    assert not (tmp_path / "o" / "manifest.json").exists()
    demo = subprocess.run([sys.executable, "-m", "vrc", "demo", "--study", str(bad), "--out",
                           str(tmp_path / "d")], cwd=ROOT, capture_output=True, text=True)
    assert demo.returncode == 2 and "duplicate condition name" in demo.stderr
    assert not (tmp_path / "d").exists()


def test_library_options_are_checked_in_the_same_place(tmp_path):
    for kw, msg in ((dict(fps=0), "fps = 0: expected a whole number of frames per second"),
                    (dict(fps=61), "fps = 61"), (dict(camera="drone"), "unknown camera"),
                    (dict(resolution="10x10"), "resolution 10x10"), (dict(crf=99), "crf 99"),
                    (dict(antialias="x"), "antialias 'x'"), (dict(cycles=3), "cycles")):
        with pytest.raises(StimuliError, match=msg):
            B.build_stimulus_set(LOGS, tmp_path / "o", progress=False, **kw)
    assert not (tmp_path / "o").exists()


# --- other frame rates: the motion sampled at k / fps ---------------------------------------------
def test_resampling_samples_the_motion_at_k_over_fps():
    from stimuli.animation import animate
    from stimuli.rcg import read_game
    from stimuli.render.camera import camera_path
    from stimuli.stimset.resample import resample_motion, resample_path, sample_points

    game = read_game(LOGS[1])
    m = animate(game, 1000, 20, "both")
    assert resample_motion(m, 20) is m                     # the animation's own rate: unchanged
    r = resample_motion(m, 7)
    assert r.n_frames == 14 and np.allclose(r.time, np.arange(14) / 7)
    assert np.allclose(r.cycle, m.cycle[0] + np.arange(14) * 10 / 7)
    r.validate("resampled")
    # frame 7 is at 1.0 s = animation frame 20 exactly; frame 1 at 1/7 s = frame 2 + 6/7
    assert np.array_equal(r.joints[7], m.joints[20]) and np.array_equal(r.ball[7], m.ball[20])
    a = 20 / 7 - 2
    assert np.allclose(r.joints[1], (1 - a) * m.joints[2] + a * m.joints[3], atol=1e-5)
    assert np.allclose(r.root[1], (1 - a) * m.root[2] + a * m.root[3])
    # angles along the shorter arc: 350 -> 10 degrees passes 0, not 180
    h0, h1 = m.heading[2].copy(), m.heading[3].copy()
    m.heading[2], m.heading[3] = 350.0, 10.0
    hr = resample_motion(m, 7).heading[1]
    assert np.allclose((hr + 180) % 360 - 180, -10 + 20 * a)
    m.heading[2], m.heading[3] = h0, h1
    # flags (bool per frame and player) come from the nearer animation frame (2 + 6/7: 3)
    flags = [f for f in ("present",) if isinstance(getattr(m, f, None), np.ndarray)]
    for f in flags:
        getattr(m, f)[2], getattr(m, f)[3] = False, True
        assert getattr(resample_motion(m, 7), f)[1].all()
    # kicks land on the clip frame nearest their time
    assert np.array_equal(r.kicks[:, 0], np.rint(m.kicks[:, 0] * 7 / 20).astype(r.kicks.dtype))
    # the camera is computed at 20 Hz and sampled with the motion
    path = camera_path("corner", m, "l", 16 / 9)
    rp = resample_path(path, 7)
    assert len(rp.eye) == 14 and np.allclose(rp.fov[7], path.fov[20])
    i0, i1, w = sample_points(40, 30)                    # faster than the animation: holds the end
    assert len(i0) == 60 and i0.max() == 39 and (w[i0 == i1] == 0).all()


def test_view_span_zooms_the_camera():
    from stimuli.stimset.clip import ClipJob, clip_camera, clip_motion
    job = ClipJob(log_path=str(LOGS[1]), log=LOGS[1].name, sequence_id="s01", condition="a",
                  start_cycle=1000, cycles=20, defender_side="l", width=320, height=180,
                  camera="corner", antialias="none", preset="ultrafast", crf=18, sound=False,
                  mux_sound=False, animation="none")
    motion, _ = clip_motion(job)
    wide = clip_camera(job, motion)
    close = clip_camera(replace(job, view_span=20.0), motion)
    assert wide.params["view_span"] == 45.0 and close.params["view_span"] == 20.0
    assert (close.fov < wide.fov).all()
    assert job.key("x", {}) != replace(job, view_span=20.0).key("x", {})
    assert job.key("x", {}) != replace(job, fps=7).key("x", {})


# --- a 3-condition study: build, session in the real window, analysis -----------------------------
THREE = """\
[study]
name = "three"
[sequences]
cycles = 20
[render]
resolution = "320x180"
[[conditions]]
name = "none_wide"
run = false
kick = false
view_span = 60.0
[[conditions]]
name = "both7"
run = true
kick = true
fps = 7
[[conditions]]
name = "top_both"
run = true
kick = true
camera = "top"
[session]
practice = 2
break_every = 10
grade_min = 1
grade_max = 7
anchor_low = "clumsy"
anchor_high = "brilliant"
"""


def _build_three(tmp):
    tmp.mkdir(parents=True)
    path = tmp / "three.toml"
    path.write_text(THREE)
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", "--study", str(path),
                          *map(str, LOGS), "--out", str(tmp / "set"), "--jobs", "2",
                          "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "36 clips of 12 sequences x 3 conditions (none_wide, both7, top_both)" in res.stdout


@pytest.fixture()
def three_set(tmp_path):
    """The three-condition set, built once per test run (the tests run on different xdist
    workers); each test gets its own copy (the first rebuilds it in place)."""
    import shutil

    from stimset_fixture import built_once
    src = built_once("three-conditions", _build_three)
    shutil.copytree(src, tmp_path / "three")
    return tmp_path / "three" / "three.toml", tmp_path / "three" / "set"


@pytest.mark.gl
def test_three_condition_set(three_set):
    from stimuli.stimset import verify_stimulus_set
    from stimuli.video import probe
    path, out = three_set
    assert verify_stimulus_set(out) == []
    m = json.loads((out / "manifest.json").read_text())
    s = m["settings"]
    assert s["conditions"] == ["none_wide", "both7", "top_both"]
    assert s["study"] == load_study(path).to_dict() and (s["fps"], s["frames"]) == (20, 40)
    # the copy in the set reads back as the same study
    assert load_study(out / "study.toml") == load_study(path)
    by = {}
    for c in m["clips"]:
        by.setdefault(c["condition"], []).append(c)
        assert set(M.CLIP_KEYS) <= set(c)
    assert {len(v) for v in by.values()} == {12}
    for cond, fps, frames, camera in (("none_wide", 20, 40, "corner"), ("both7", 7, 14, "corner"),
                                      ("top_both", 20, 40, "top")):
        for c in by[cond]:
            assert (c["fps"], c["frames"], c["duration_s"], c["camera"]) == (fps, frames, 2.0, camera)
    assert all(c["view_span"] == 60.0 for c in by["none_wide"])
    assert not any("view_span" in c for c in by["top_both"])
    info = probe(out / by["both7"][0]["file"])
    assert (info["frames"], info["fps"]) == (14, 7.0) and abs(info["duration_s"] - 2.0) < 0.15
    # a rebuild from the set's own study.toml keeps every clip and the manifest byte for byte
    before = (out / "manifest.json").read_bytes()
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", "--study",
                          str(out / "study.toml"), *map(str, LOGS), "--out", str(out), "--jobs",
                          "1", "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    after = json.loads((out / "manifest.json").read_text())
    old = json.loads(before)
    changed = sorted(k for k in set(old) | set(after) if old.get(k) != after.get(k))
    assert (out / "manifest.json").read_bytes() == before, (
        changed, [k for k in old["software"] if old["software"][k] != after["software"].get(k)])


@pytest.mark.gl
@pytest.mark.xvfb
def test_three_condition_session_and_analysis(three_set, tmp_path, xdisplay):
    import csv
    from collections import Counter

    _, out = three_set
    data = tmp_path / "sessions"
    res = forkserver.run([sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(out),
                          "--participant", "SIM1", "--data", str(data), "--windowed",
                          "--window-size", "480x270", "--simulate", "--speed", "20"],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    with open(data / "SIM1" / "trials.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    # trials = practice (the study's 2) + 12 sequences x 3 conditions
    assert Counter(r["phase"] for r in rows) == {"practice": 2, "main": 36}
    main = [r for r in rows if r["phase"] == "main"]
    assert Counter(r["condition"] for r in main) == {"none_wide": 12, "both7": 12, "top_both": 12}
    grades = [int(r[g]) for r in rows for g in ("grade_a", "grade_b")]
    assert min(grades) >= 1 and max(grades) <= 7 and len(set(grades)) > 2     # the study's scale
    for r in main:     # the 7 fps clips: 14 frames, each shown (the player reads the fps)
        want = 14 if r["condition"] == "both7" else 40
        assert int(r["frames_expected"]) == want and int(r["frames_shown"]) == want
    info = json.loads((data / "SIM1" / "session.json").read_text())
    assert info["study"]["name"] == "three"
    assert [c["name"] for c in info["study"]["conditions"]] == ["none_wide", "both7", "top_both"]
    assert (info["settings"]["practice"], info["settings"]["break_every"]) == (2, 10)
    assert (info["settings"]["grade_min"], info["settings"]["grade_max"]) == (1, 7)
    assert info["n_main"] == 36
    # more simulated observers of the same study, then the analysis: one-way ANOVA, df 2
    sim = forkserver.run([sys.executable, "-m", "vrc", "simulate", str(data), "--participants",
                          "5", "--stimuli", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert sim.returncode == 0, sim.stderr[-2000:]
    with open(data / "sim01" / "trials.csv", newline="") as fh:
        assert {r["condition"] for r in csv.DictReader(fh)} == {"none_wide", "both7", "top_both"}
    rep = forkserver.run([sys.executable, "-m", "vrc", "analyze", str(data), "--stimuli", str(out),
                          "--out", str(tmp_path / "report")], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert rep.returncode == 0, rep.stderr[-3000:]
    results = json.loads((tmp_path / "report" / "results.json").read_text())
    a = results["anova"]
    assert (a["ddof1"], a["ddof2"]) == (2, 10)           # 3 conditions, 6 observers
    assert a["F"] > 0 and 0 <= a["p_unc"] <= 1
    assert list(results["condition_means"]) == ["none_wide", "both7", "top_both"]


def test_analysis_equivalence_bound_key():
    base = (Path(__file__).parents[1] / "studies" / "paper.toml").read_text()
    assert loads_study(base).equivalence_bound is None and "analysis" not in loads_study(base).to_dict()
    for value, want in (("0.5", 0.5), ('"0.4 dz"', "0.4 dz"), ('"0.4dz"', "0.4 dz")):
        st = loads_study(base + f"\n[analysis]\nequivalence_bound = {value}\n")
        assert st.equivalence_bound == want
        assert st.to_dict()["analysis"] == {"equivalence_bound": want}
        assert loads_study(study_toml(st)).equivalence_bound == want          # round trip
        assert study_of_manifest({"settings": {"study": st.to_dict()}}).equivalence_bound == want
    for bad in ("-1", "0", '"x"', "true"):
        with pytest.raises(StimuliError, match=r"study.toml: \[analysis\] equivalence_bound = .*expected a "
                                               r"positive number"):
            loads_study(base + f"\n[analysis]\nequivalence_bound = {bad}\n")
    with pytest.raises(StimuliError, match=r"\[analysis\] unknown key 'bound'"):
        loads_study(base + "\n[analysis]\nbound = 1\n")
