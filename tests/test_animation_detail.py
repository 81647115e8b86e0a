"""Graded animation detail (issue 23, item 1): ``animate(..., detail=)``, the study's
``detail`` key, the build passing it through, the fidelity figures per level.

The figures are measured on held-out windows: the 11-vs-11 log, which the engine was not
tuned on (its tuning used the bundled 5-vs-5 logs)."""
from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stimuli.animation import animate, fidelity
from stimuli.errors import StimuliError
from stimuli.rcg import read_game

ROOT = Path(__file__).resolve().parents[1]
ELEVEN = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"
#: the last commit before graded detail: its engine is "today's full animation"
BEFORE_DETAIL = "3d96dfd259169e82e76ee1b31885846743304044"
LEVELS = (0.1, 0.25, 0.5, 0.75)
FIELDS = ("joints", "root", "heading", "head_yaw", "ball", "kicks", "present", "stamina")


def _digest(m) -> str:
    h = hashlib.sha256()
    for k in FIELDS:
        h.update(np.ascontiguousarray(getattr(m, k)).tobytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def eleven(shared_logs):
    return read_game(shared_logs / ELEVEN)


@pytest.fixture(scope="module")
def motions(eleven):
    return {d: animate(eleven, 1100, 200, "both", detail=d) for d in (0.0,) + LEVELS + (1.0,)}


_REF = """
import hashlib, sys, numpy as np
sys.path.insert(0, sys.argv[1])
from stimuli.animation import animate
from stimuli.rcg import read_game
g = read_game(sys.argv[2])
for cond in ("none", "run", "kick", "both"):
    m = animate(g, int(sys.argv[3]), 200, cond)
    h = hashlib.sha256()
    for k in %r:
        h.update(np.ascontiguousarray(getattr(m, k)).tobytes())
    print(cond, h.hexdigest())
""" % (FIELDS,)


def test_detail_1_is_byte_identical_to_the_engine_before_graded_detail(eleven, shared_logs,
                                                                       tmp_path):
    """The motion arrays at detail 1 (and by default) hash exactly as those of the engine at
    the commit before graded detail (its stimuli/animation/*.py, the rest of stimuli as
    now), in all four conditions."""
    full = next((c for c in (BEFORE_DETAIL, BEFORE_DETAIL[:7]) if subprocess.run(
        ["git", "-C", str(ROOT), "cat-file", "-e", f"{c}^{{commit}}"],
        capture_output=True).returncode == 0), None)
    if full is None:
        pytest.skip(f"commit {BEFORE_DETAIL[:7]} is not in this clone (shallow?)")
    ref = tmp_path / "ref"
    shutil.copytree(ROOT / "stimuli", ref / "stimuli",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for f in (ROOT / "stimuli" / "animation").glob("*.py"):
        old = subprocess.run(["git", "-C", str(ROOT), "show", f"{full}:stimuli/animation/{f.name}"],
                             capture_output=True)
        if old.returncode == 0:
            (ref / "stimuli" / "animation" / f.name).write_bytes(old.stdout)
    out = subprocess.run([sys.executable, "-c", _REF, str(ref), str(shared_logs / ELEVEN), "1100"],
                         capture_output=True, text=True, check=True, cwd=tmp_path).stdout
    want = dict(line.split() for line in out.splitlines())
    for cond in ("none", "run", "kick", "both"):
        assert _digest(animate(eleven, 1100, 200, cond, detail=1.0)) == want[cond], cond
        assert _digest(animate(eleven, 1100, 200, cond)) == want[cond], cond


def test_every_level_keeps_root_heading_ball_and_kick_timing(motions):
    full = motions[1.0]
    for d in LEVELS:
        m = motions[d]
        for k in ("root", "heading", "ball", "kicks", "present", "time", "cycle"):
            np.testing.assert_array_equal(getattr(m, k), getattr(full, k), err_msg=f"{d} {k}")
        assert m.detail == d


def test_level_0_is_the_neutral_pose_of_none(eleven, motions):
    none = animate(eleven, 1100, 200, "none")
    np.testing.assert_array_equal(motions[0.0].joints, none.joints)
    fig = fidelity.measure(motions[0.0], eleven)
    assert fig["detail"] == 0.0 and fig["kicks"] == 0 and fidelity.check(fig) == []


def test_detail_scales_the_movement_towards_the_neutral_pose(motions):
    """The body's movement relative to its own root and heading (arms, legs, trunk) grows
    with the level: its mean distance from the neutral pose strictly increases."""
    def local(m):
        h = np.radians(m.heading)[..., None]
        dx = m.joints[..., 0] - m.root[..., None, 0]
        dy = m.joints[..., 1] - m.root[..., None, 1]
        return np.stack([dx * np.cos(h) + dy * np.sin(h), -dx * np.sin(h) + dy * np.cos(h),
                         m.joints[..., 2]], -1)
    neutral = local(motions[0.0])
    names = list(motions[1.0].joint_names)
    arms = [names.index(n) for n in names if "wrist" in n or "elbow" in n or "hand" in n]
    dev = [np.linalg.norm(local(motions[d]) - neutral, axis=-1).mean()
           for d in (0.0,) + LEVELS + (1.0,)]
    assert all(a < b for a, b in zip(dev, dev[1:])), dev
    # the arms swing in proportion (to within the kicks' and the feet's own rules)
    arm = [np.linalg.norm((local(motions[d]) - neutral)[:, :, arms], axis=-1).mean()
           for d in (0.25, 0.5, 1.0)]
    assert arm[0] / arm[2] == pytest.approx(0.25, abs=0.08)
    assert arm[1] / arm[2] == pytest.approx(0.5, abs=0.08)


def test_planted_feet_stay_planted_at_every_level(eleven, motions):
    """All fidelity limits hold at every level, and the stance feet slide no more than at
    full detail (to within 0.5 cm at the 99th percentile)."""
    full = fidelity.measure(motions[1.0], eleven)
    for d in LEVELS:
        fig = fidelity.measure(motions[d], eleven)
        assert fidelity.check(fig) == [], (d, fig)
        assert fig["slide_cm_median"] <= full["slide_cm_median"] + 0.05, (d, fig)
        assert fig["slide_cm_p99"] <= full["slide_cm_p99"] + 0.5, (d, fig)
        assert fig["steps_per_s_max"] > 0 and fig["kicks"] == full["kicks"]
        assert fig["toe_ball_cm_max"] <= 3.0           # the toe still meets the ball


def test_bad_detail_is_refused_in_one_line(eleven):
    for bad in (-0.1, 1.5, True, "0.5", float("nan")):
        with pytest.raises(StimuliError, match="detail"):
            animate(eleven, 1100, 20, "both", detail=bad)


def test_fidelity_command_reports_every_level(shared_logs):
    res = subprocess.run([str(Path(sys.executable).parent / "vrc"), "stimuli", "fidelity",
                          "--log", str(shared_logs / ELEVEN), "--start", "1100", "--cycles", "60",
                          "--detail", "0,0.5,1"], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = [line.split() for line in res.stdout.splitlines()[1:4]]
    assert [float(r[0]) for r in rows] == [0.0, 0.5, 1.0]
    assert "all limits hold at every level" in res.stdout


# -- the study file and the build ---------------------------------------------------------
STUDY = """
[sequences]
cycles = 20
[render]
resolution = "320x180"
[[conditions]]
name = "full"
run = true
kick = true
[[conditions]]
name = "half"
run = true
kick = true
detail = 0.5
"""


def test_study_detail_key():
    from stimuli.stimset.study import loads_study, paper_study, study_toml
    st = loads_study(STUDY)
    assert [c.detail for c in st.conditions] == [1.0, 0.5]
    assert [c["detail"] for c in st.to_dict()["conditions"]] == [1.0, 0.5]
    assert loads_study(study_toml(st)).conditions == st.conditions
    # a study without detail: its manifest's conditions are unchanged (no detail key)
    assert all("detail" not in c for c in paper_study().to_dict()["conditions"])
    for bad, want in (("1.5", "expected a number from 0.0"), ("true", "expected a number"),
                      ('"x"', "expected a number")):
        with pytest.raises(StimuliError, match=want) as exc:
            loads_study(STUDY.replace("detail = 0.5", f"detail = {bad}"))
        assert "[[conditions]] #2" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(StimuliError, match="the same clips"):
        loads_study(STUDY.replace("detail = 0.5", "detail = 1.0"))


def test_clip_job_key_at_full_detail_is_unchanged():
    """A clip at detail 1 keeps the cache key it had before the field existed."""
    import dataclasses
    import json

    from stimuli.stimset.clip import ClipJob
    from stimuli.stimset import clip as C
    job = ClipJob(log_path="x", log="x", sequence_id="s", condition="both", start_cycle=1,
                  cycles=20, defender_side="l", width=320, height=180, camera="corner",
                  antialias="msaa4", preset="superfast", crf=18, sound=False, mux_sound=False)
    d = dataclasses.asdict(job)
    for k in ("log_path", "threads", "detail", "file_stem", "axis"):   # fields key() leaves out
        d.pop(k)
    d.update(log_sha256="a", software={}, colours=C.D.TEAM_COLOURS,
             camera_settings=C.D.CAMERA_SETTINGS)
    assert job.key("a", {}) == C.sha256_bytes(json.dumps(d, sort_keys=True).encode())
    assert dataclasses.replace(job, detail=0.5).key("a", {}) != job.key("a", {})


@pytest.mark.gl
def test_build_renders_each_conditions_detail(tmp_path):
    from stimuli.stimset import build_stimulus_set, verify_stimulus_set
    from stimuli.stimset.study import loads_study
    logs = sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))
    out = tmp_path / "set"
    m = build_stimulus_set(logs, out, study=loads_study(STUDY), jobs=2, progress=False)
    assert verify_stimulus_set(out) == []
    by = {(c["sequence_id"], c["condition"]): c for c in m["clips"]}
    assert {c["detail"] for c in m["clips"]} == {0.5, 1.0}
    assert [c["detail"] for c in m["settings"]["study"]["conditions"]] == [1.0, 0.5]
    for (seq, cond), c in by.items():
        if cond == "half":
            assert c["detail"] == 0.5
            assert c["frames_sha256"] != by[(seq, "full")]["frames_sha256"]
