"""The stimulus set: a real build from the bundled logs (small: 320x180, 40 frames a clip),
verification, resuming, bad input, and the Dask executor on a LocalCluster.

Rendering happens in worker processes (jobs=2, Dask workers): no OpenGL context in pytest's.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import forkserver
from stimuli.stimset import CONDITIONS, build_stimulus_set, verify_stimulus_set
from stimuli.errors import StimuliError

ROOT = Path(__file__).resolve().parents[1]
LOGS = sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))
KW = dict(cycles=20, resolution=(320, 180), jobs=2, progress=False)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("set") / "stimuli"
    manifest = build_stimulus_set(LOGS, out, sound=True, mux_sound=True, **KW)
    return out, manifest


def _copy(built, tmp_path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(built[0], dst)
    return dst


@pytest.mark.gl
def test_build_writes_a_complete_set(built):
    out, m = built
    assert verify_stimulus_set(out) == []
    assert m == json.loads((out / "manifest.json").read_text())
    assert m["format"] == "vrc-stimulus-set" and m["format_version"] == 1
    s = m["settings"]
    assert (s["cycles"], s["fps"], s["width"], s["height"], s["frames"]) == (20, 20, 320, 180, 40)
    assert s["conditions"] == list(CONDITIONS) and set(s["colours"]) == {"A", "B"}
    assert s["camera"]["kind"] == "corner" and "height" in s["camera"]
    assert s["render"]["gl"]["renderer"]
    assert m["software"]["numpy"] and m["software"]["ffmpeg"]
    assert len(m["sequences"]) == 12 and len(m["clips"]) == 48
    seqs = {q["sequence_id"]: q for q in m["sequences"]}
    for q in m["sequences"]:
        assert q["end_cycle"] - q["start_cycle"] == 20
        assert q["team_a"] == q["defender"] and q["team_b"] == q["attacker"]
        assert q["defender_side"] != q["attacker_side"]
        assert q["log"] in {p.name for p in LOGS}
    # all 12 ordered pairs of the 4 teams, each attacking each other team once
    assert len({(q["attacker"], q["defender"]) for q in m["sequences"]}) == 12
    for c in m["clips"]:
        assert c["file"] == f"videos/{c['sequence_id']}_{c['condition']}.mp4"
        assert (out / c["file"]).is_file() and c["sequence_id"] in seqs
        assert (c["frames"], c["fps"], c["width"], c["height"], c["duration_s"]) == \
            (40, 20, 320, 180, 2.0)
        assert len(c["sha256"]) == 64 and len(c["frames_sha256"]) == 64
        assert (out / c["sound"]["file"]).is_file() and (out / c["sound"]["video"]).is_file()
    # the four conditions of a sequence differ in their frames (except where nobody moves)
    by_seq = {}
    for c in m["clips"]:
        by_seq.setdefault(c["sequence_id"], set()).add(c["frames_sha256"])
    assert max(len(v) for v in by_seq.values()) == 4
    with open(out / "teams.csv") as f:
        teams = list(csv.DictReader(f))
    assert [t["rank"] for t in teams] == ["1", "2", "3", "4"]
    assert {"team", "rank", "goals_for", "goals_against", "wins", "points"} <= set(teams[0])
    assert [t["team"] for t in m["teams"]] == [t["team"] for t in teams]
    with open(out / "selection.csv") as f:
        assert len(list(csv.DictReader(f))) == 12
    from PIL import Image
    sheet = Image.open(out / "contact_sheet.png")
    assert sheet.width > 4 * 320 and sheet.height > 12 * 180
    assert not list(out.rglob("*.part"))


@pytest.mark.gl
def test_resume_keeps_good_clips_and_rerenders_the_rest(built, tmp_path):
    out = _copy(built, tmp_path)
    m0 = json.loads((out / "manifest.json").read_text())
    damaged, removed = out / "videos" / "s03_run.mp4", out / "videos" / "s07_both.mp4"
    with open(damaged, "ab") as f:
        f.write(b"junk")
    removed.unlink()
    problems = verify_stimulus_set(out)
    assert any("s03_run.mp4: SHA-256" in p for p in problems)
    assert any("s07_both.mp4: missing" in p for p in problems)
    keep = out / "videos" / "s01_none.mp4"
    t_keep = keep.stat().st_mtime_ns
    m1 = build_stimulus_set(LOGS, out, sound=True, mux_sound=True, **KW)
    assert verify_stimulus_set(out) == []
    assert keep.stat().st_mtime_ns == t_keep                     # untouched
    # re-rendered clips are identical, frame for frame and byte for byte (deterministic)
    old = {c["file"]: c for c in m0["clips"]}
    for c in m1["clips"]:
        assert c["frames_sha256"] == old[c["file"]]["frames_sha256"]
        assert c["sha256"] == old[c["file"]]["sha256"]


@pytest.mark.gl
def test_a_player_camera_without_its_player_is_refused_before_the_set_changes(built, tmp_path):
    """5-vs-5 games have no l11: refused with the sequence and log named, before any clip is
    rendered or the old manifest goes (render-time failures: tests/test_safety_build.py)."""
    out = _copy(built, tmp_path)
    before = (out / "manifest.json").read_bytes()
    with pytest.raises(StimuliError, match=r"camera 'player:l11': no player 'l11' in sequence "
                                           r"s01 \(.*\.rcg\.gz, cycles \d+\.\.\d+; players "
                                           r"there: l1, l2, l3, l4, l5, r1"):
        build_stimulus_set(LOGS, out, camera="player:l11", **KW)
    assert (out / "manifest.json").read_bytes() == before
    assert verify_stimulus_set(out) == []
    assert not list(out.rglob("*.part"))
    with pytest.raises(StimuliError, match=r"'l12' is not a player; expected the side and "
                                           r"shirt number, l1\.\.l11 or r1\.\.r11"):
        build_stimulus_set(LOGS, out, camera="player:l12", **KW)


@pytest.mark.gl
def test_verify_command(built, tmp_path):
    out = _copy(built, tmp_path)
    cmd = [sys.executable, "-m", "vrc", "stimuli", "verify", str(out)]
    ok = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0 and "ok (48 clips of 12 sequences)" in ok.stdout
    m = json.loads((out / "manifest.json").read_text())
    m["clips"][0]["frames"] = 41
    m["clips"] = m["clips"][:-1]
    (out / "manifest.json").write_text(json.dumps(m))
    bad = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 1
    assert "40 frames, the manifest says 41" in bad.stdout
    assert f"sequence {m['sequences'][-1]['sequence_id']}: no clip for condition both" in bad.stdout


def test_bad_input_stops_with_a_clear_message(tmp_path):
    with pytest.raises(StimuliError, match="no such log file"):
        build_stimulus_set([tmp_path / "missing.rcg.gz"], tmp_path / "o", **KW)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(StimuliError, match="not a folder"):
        build_stimulus_set(LOGS, blocker, **KW)
    with pytest.raises(StimuliError, match="not writable"):
        build_stimulus_set(LOGS, "/proc/vrc-set", **KW)
    with pytest.raises(StimuliError, match="resolution"):
        build_stimulus_set(LOGS, tmp_path / "o", cycles=20, resolution="320x181")
    with pytest.raises(StimuliError, match="unknown camera"):
        build_stimulus_set(LOGS, tmp_path / "o", camera="drone", **KW)
    # one game of two teams: 2 pairs; a window longer than any stretch of play: none usable
    with pytest.raises(StimuliError, match="no window|do not give a complete set"):
        build_stimulus_set(LOGS[:1], tmp_path / "o2", cycles=2900, resolution=(320, 180),
                           progress=False)
    assert not (tmp_path / "o2" / "manifest.json").exists()
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", str(tmp_path / "no.rcg"),
                          "--out", str(tmp_path / "o3")], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and "no such log file" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.gl
def test_dask_executor_gives_the_same_clips(built, tmp_path):
    from distributed import LocalCluster
    env = dict(os.environ)
    try:
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            address = "dask://" + cluster.scheduler_address.split("://", 1)[1]
            out = tmp_path / "dask"
            m = build_stimulus_set(LOGS, out, cycles=20, resolution=(320, 180), progress=False,
                                   executor=address, conditions=("none",))
    finally:    # distributed's nanny leaves its workers' settings (PYTHONHASHSEED,
        # OMP_NUM_THREADS, MALLOC_TRIM_THRESHOLD_, ...) in this process's environment, where
        # the commands that later tests start would inherit them (and get fork servers of
        # their own, tests/forkserver.py)
        os.environ.clear()
        os.environ.update(env)
    assert verify_stimulus_set(out) == []
    assert len(m["clips"]) == 12
    local = {c["file"]: c for c in built[1]["clips"]}
    for c in m["clips"]:
        assert c["frames_sha256"] == local[c["file"]]["frames_sha256"]
    with pytest.raises(StimuliError, match="cannot connect"):
        build_stimulus_set(LOGS, tmp_path / "d2", cycles=20, resolution=(320, 180),
                           progress=False, executor="dask://127.0.0.1:9", conditions=("none",))


@pytest.mark.gl
def test_fps_renders_the_motion_at_k_over_fps(built, tmp_path):
    """--fps 7 (the paper's rate): 20 cycles = 2 s = 14 frames; frame 0 shows what frame 0 of
    the 20 fps clip shows (the same instant of the same motion)."""
    from stimuli.video import frame_at
    out = tmp_path / "f7"
    m = build_stimulus_set(LOGS, out, cycles=20, resolution=(320, 180), fps=7, progress=False,
                           jobs=2, conditions=("both",))
    assert verify_stimulus_set(out) == []
    s = m["settings"]
    assert (s["fps"], s["frames"], s["frames_per_cycle"]) == (7, 14, 0.7)
    assert s["study"]["render"]["fps"] == 7 and s["conditions"] == ["both"]
    for c in m["clips"]:
        assert (c["fps"], c["frames"], c["duration_s"]) == (7, 14, 2.0)
    c20 = {c["file"]: c for c in built[1]["clips"]}
    clip = m["clips"][0]
    a = frame_at(out / clip["file"], 0).astype(int)
    b = frame_at(built[0] / clip["file"], 0).astype(int)
    assert np.abs(a - b).mean() < 2.0                        # the same picture (codec noise only)
    assert clip["frames_sha256"] != c20[clip["file"]]["frames_sha256"]


# ---------------------------------------------------------------------------------------
# A [procedure] study: every sequence at every level (issue 23 item 4). One game of two teams
# (2 sequences), 2 s, 160x90: small enough for a few seconds' build.
# ---------------------------------------------------------------------------------------
LEVEL_STUDY = """[study]
name = "levels-test"
[sequences]
cycles = 20
[render]
resolution = "160x90"
antialias = "none"
[[conditions]]
name = "corner"
run = true
kick = true
[session]
practice = 1
break_every = 0
[task]
kind = "2ifc"
reference = 1.0
[procedure]
kind = "quest_plus"
axis = "detail"
levels = [0.0, 0.5]
trials = 4
"""
LEVEL_KW = dict(jobs=2, progress=False)


@pytest.fixture(scope="module")
def levelled(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("levels")
    study = tmp / "study.toml"
    study.write_text(LEVEL_STUDY)
    out = tmp / "set"
    return out, build_stimulus_set(LOGS[:1], out, study=study, **LEVEL_KW), study


def _videos(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted((out / "videos").iterdir())}


@pytest.mark.gl
def test_a_procedure_study_is_built_at_every_level(levelled):
    """The levels 0, 0.5 and the 2ifc reference 1.0 of both sequences: the condition's own
    clip (1.0) and one clip per added level, each with its `level`; the session finds them."""
    from experiment.procedures import check_levels
    from experiment.stimset import LevelClips, load_stimulus_set
    out, m, _ = levelled
    assert verify_stimulus_set(out) == []
    assert len(m["sequences"]) == 2 and len(m["clips"]) == 6
    for q in m["sequences"]:
        sid = q["sequence_id"]
        clips = [c for c in m["clips"] if c["sequence_id"] == sid]
        assert [(c["file"], c["level"], c["detail"]) for c in clips] == [
            (f"videos/{sid}_corner.mp4", 1.0, 1.0),
            (f"videos/{sid}_corner_detail0.mp4", 0.0, 0.0),
            (f"videos/{sid}_corner_detail0.5.mp4", 0.5, 0.5)]
        assert all(c["condition"] == "corner" and c["frames"] == 40 for c in clips)
        assert len({c["frames_sha256"] for c in clips}) == 3        # three different motions
    sset = load_stimulus_set(out)
    lc = LevelClips(sset, sset.study, "detail")
    assert lc.levels() == {"corner": [0.0, 0.5, 1.0]}
    assert lc.clip("corner", "s02", 0.5).file == "videos/s02_corner_detail0.5.mp4"
    check_levels(lc.procedure_study(sset.study), lc.levels(), "set")
    # the contact sheet has a column per level
    from PIL import Image
    assert Image.open(out / "contact_sheet.png").width > 3 * 160


def test_the_levels_of_a_sequence_are_one_job():
    """All levels of a sequence go to one worker (one render of their shared layer): 11
    levels x 12 sequences are 12 units of work, not 132."""
    from stimuli.stimset.build import _clip_jobs, level_clips, resolve_study
    from stimuli.stimset.executors import sequence_units
    import pandas as pd
    st = resolve_study(ROOT / "studies" / "detail_threshold_2ifc.toml")
    assert level_clips(st) == {"corner": [x / 10 for x in range(10)]}     # 1.0: its own clip
    table = pd.DataFrame({"log": [LOGS[0].name] * 12, "sequence_id": [f"s{k:02d}" for k in
                                                                        range(1, 13)],
                          "start_cycle": range(100, 1300, 100), "attacker_side": "l"})
    jobs = _clip_jobs(st, table, LOGS, 2)
    units = sequence_units([(j, "") for j in jobs])
    assert len(jobs) == 132 and [len(u) for u in units] == [11] * 12
    assert [j.name for j, _ in units[0]][:3] == ["s01_corner", "s01_corner_detail0",
                                                 "s01_corner_detail0.1"]
    # a condition's own clip keeps the key (and so the clip) it has in a study without levels
    from dataclasses import replace
    plain = _clip_jobs(replace(st, task=None, procedure=None), table, LOGS, 2)
    assert len(plain) == 12 and plain[0].key("x", {}) == jobs[0].key("x", {})
    assert jobs[1].key("x", {}) != replace(jobs[1], axis=None, detail=1.0).key("x", {})


@pytest.mark.gl
def test_a_level_the_set_lacks_is_refused_in_one_line(levelled, tmp_path):
    out = _copy(levelled, tmp_path)
    m = json.loads((out / "manifest.json").read_text())
    m["settings"]["study"]["procedure"]["levels"] = [0.0, 0.25]
    (out / "manifest.json").write_text(json.dumps(m, indent=1))
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}   # refused before a window
    res = forkserver.run([sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(out),
                          "--participant", "P1", "--data", str(tmp_path / "data"),
                          "--simulate"], capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=120)
    assert res.returncode == 2, res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert str(out / "manifest.json") in line and "detail = 0.25" in line
    assert "it holds 0, 0.5, 1" in line and not (tmp_path / "data").exists()


@pytest.mark.gl
def test_a_resumed_level_set_is_the_uninterrupted_one(levelled, tmp_path):
    """An interrupted first build (no manifest yet, some clips missing, one cut short) and a
    rebuild over a damaged set both end byte for byte as the uninterrupted build."""
    out, m0, study = levelled
    before = (out / "manifest.json").read_bytes()
    cut = _copy(levelled, tmp_path)
    (cut / "manifest.json").unlink()
    for stem in ("s02_corner_detail0", "s02_corner_detail0.5"):
        (cut / "videos" / f"{stem}.mp4").unlink()
        (cut / ".build" / f"{stem}.json").unlink()
    (cut / "videos" / "s01_corner_detail0.5.mp4").write_bytes(b"cut short")
    keep = cut / "videos" / "s01_corner_detail0.mp4"
    t_keep = keep.stat().st_mtime_ns
    m1 = build_stimulus_set(LOGS[:1], cut, study=study, **LEVEL_KW)
    assert keep.stat().st_mtime_ns == t_keep                       # finished: not rendered again
    assert {k: v for k, v in m1.items() if k != "created"} == \
        {k: v for k, v in m0.items() if k != "created"}
    assert _videos(cut) == _videos(out) and verify_stimulus_set(cut) == []
    # a rebuild over the whole set with one clip damaged keeps the manifest's bytes
    resumed = (cut / "manifest.json").read_bytes()
    (cut / "videos" / "s02_corner_detail0.mp4").write_bytes(b"junk")
    build_stimulus_set(LOGS[:1], cut, study=study, **LEVEL_KW)
    assert _videos(cut) == _videos(out) and (cut / "manifest.json").read_bytes() == resumed
    assert (out / "manifest.json").read_bytes() == before


@pytest.mark.gl
def test_an_fps_procedure_gets_a_clip_per_frame_rate(tmp_path):
    study = tmp_path / "fps.toml"
    study.write_text(LEVEL_STUDY.replace('kind = "2ifc"\nreference = 1.0', 'kind = "yesno"')
                     .replace('kind = "quest_plus"\naxis = "detail"\nlevels = [0.0, 0.5]\n'
                              'trials = 4', 'kind = "constant"\naxis = "fps"\nlevels = [5, 10]'))
    out = tmp_path / "set"
    m = build_stimulus_set(LOGS[:1], out, study=study, **LEVEL_KW)
    assert verify_stimulus_set(out) == []
    got = [(c["file"], c["level"], c["fps"], c["frames"]) for c in m["clips"][:3]]
    assert got == [("videos/s01_corner.mp4", 20, 20, 40), ("videos/s01_corner_fps5.mp4", 5, 5, 10),
                   ("videos/s01_corner_fps10.mp4", 10, 10, 20)]
