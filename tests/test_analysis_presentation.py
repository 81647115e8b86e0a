"""analysis.presentation and `vrc analyze`'s presentation section, on hand-made late trials."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from analysis.errors import AnalysisError
from analysis.presentation import presentation_quality
from vrc.cli import main

TEAMS = "team,rank,goals_for,goals_against\nSopra1,1,34,0\nSopra3,2,14,10\nSopra4,3,3,10\nKrislet,4,0,31\n"


def _trials(pid, late, flip=None, hz=60):
    n = len(late)
    return pd.DataFrame({
        "participant": pid, "trial": np.arange(1, n + 1), "sequence_id": [f"s{i:02d}" for i in range(n)],
        "condition": ["none", "run", "kick", "both"] * (n // 4) + ["none"] * (n % 4),
        "frames_expected": "40", "frames_shown": "40",
        "frames_late": [str(x) for x in late],
        "max_flip_interval_ms": [str(x) for x in (flip or [16.7] * n)], "refresh_hz": str(hz)})


def test_quality_per_participant_and_exclusion():
    a = _trials("P1", [0, 0, 3, 0, 12, 0, 0, 0], flip=[16.7, 17, 70, 16.9, 220, 16.6, 16.8, 16.7])
    b = _trials("P2", [0] * 8)
    old = _trials("P3", [0] * 8).drop(columns=["frames_late", "max_flip_interval_ms", "refresh_hz"])
    t = pd.concat([a, b, old], ignore_index=True)
    pres, kept = presentation_quality(t)
    assert kept is t and pres["n_excluded"] == 0 and pres["recorded"]
    p1 = pres["participants"]["P1"]
    assert (p1["trials_on_schedule"], p1["trials_known"], p1["frames_late_total"]) == (6, 8, 15)
    assert p1["share_on_schedule"] == pytest.approx(0.75)
    assert p1["worst_trial"] == {"trial": 5, "sequence_id": "s04", "condition": "none",
                                 "frames_late": 12, "max_flip_interval_ms": 220.0}
    assert p1["max_flip_interval_ms"] == 220.0 and p1["refresh_hz"] == 60.0
    assert pres["participants"]["P2"]["share_on_schedule"] == 1.0
    assert not pres["participants"]["P3"]["recorded"]
    assert any("P3" in n and "not recorded" in n for n in pres["notes"])
    # a trial with a frame not shown is not on schedule even without a late flip
    t2 = b.copy()
    t2.loc[0, "frames_shown"] = "39"
    assert presentation_quality(t2)[0]["participants"]["P2"]["trials_on_schedule"] == 7
    # --exclude-late-trials 2: trials 3 and 5 of P1 go; old trials (unknown) stay
    pres, kept = presentation_quality(t, exclude_late=2)
    assert [(x["participant"], x["trial"], x["frames_late"]) for x in pres["excluded_trials"]] == [
        ("P1", 3, 3), ("P1", 5, 12)]
    assert len(kept) == 22 and set(kept["participant"]) == {"P1", "P2", "P3"}
    assert len(presentation_quality(t, exclude_late=5)[1]) == 23
    assert presentation_quality(t, exclude_late=0)[0]["n_excluded"] == 2
    with pytest.raises(AnalysisError, match="--exclude-late-trials"):
        presentation_quality(t, exclude_late=-1)
    # only old data: nothing recorded, nothing excluded
    pres, kept = presentation_quality(old, exclude_late=0)
    assert not pres["recorded"] and kept is old


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """`vrc simulate` sessions; sim01/sim02 get hand-made late trials, sim03 is 'old' data."""
    d = tmp_path_factory.mktemp("pres")
    (d / "teams.csv").write_text(TEAMS)
    assert main(["simulate", str(d / "data"), "-n", "3", "--teams", str(d / "teams.csv"),
                 "--seed", "5"]) == 0
    for pid, late in (("sim01", {3: 4, 10: 1}), ("sim02", {})):
        p = d / "data" / pid / "trials.csv"
        t = pd.read_csv(p, dtype=str, keep_default_na=False)
        main_rows = t.index[t["phase"] == "main"]
        t["frames_late"] = "0"
        t["max_flip_interval_ms"] = "16.9"
        t["refresh_hz"] = "60"
        for k, n in late.items():
            t.loc[main_rows[k], "frames_late"] = str(n)
            t.loc[main_rows[k], "max_flip_interval_ms"] = f"{16.7 * (n + 1):.1f}"
        t.to_csv(p, index=False)
    p = d / "data" / "sim03" / "trials.csv"             # a session from before the columns
    t = pd.read_csv(p, dtype=str, keep_default_na=False)
    t.drop(columns=["frames_late", "max_flip_interval_ms", "refresh_hz"]).to_csv(p, index=False)
    return d


def _analyze(d, out, *extra):
    assert main(["analyze", str(d / "data"), "--teams", str(d / "teams.csv"), "--out",
                 str(d / out), *extra]) == 0
    return json.loads((d / out / "results.json").read_text()), (d / out / "report.md").read_text()


def test_analyze_reports_presentation(sessions, capsys):
    res, md = _analyze(sessions, "keep")
    pres = res["presentation"]
    assert pres["exclude_late_trials"] is None and pres["n_excluded"] == 0
    s1 = pres["participants"]["sim01"]
    assert (s1["trials_on_schedule"], s1["main_trials"], s1["frames_late_total"]) == (46, 48, 5)
    assert s1["worst_trial"]["frames_late"] == 4
    assert pres["participants"]["sim02"]["share_on_schedule"] == 1.0
    assert not pres["participants"]["sim03"]["recorded"]
    assert res["n_participants"] == 3 and res["n_main_trials"] == 3 * 48   # all kept
    assert "## Presentation quality" in md and "46 of 48 (96 %)" in md and "not recorded" in md
    assert "sim03" in md.split("## Presentation quality")[1].split("## ")[0]
    out = capsys.readouterr().out
    assert "presentation: 94 of 96 main trials on schedule" in out and "sim03" in out


def test_analyze_exclude_late_trials(sessions, capsys):
    res, md = _analyze(sessions, "excl", "--exclude-late-trials", "1")
    pres = res["presentation"]
    assert [(x["participant"], x["frames_late"]) for x in pres["excluded_trials"]] == [("sim01", 4)]
    assert res["n_main_trials"] == 3 * 48 - 1
    # sim01 now lacks a cell trial: named and left out of the ANOVA, as any missing trial
    assert "sim01" in res["participants_left_out"] and res["n_participants"] == 2
    assert "Left out (more than 1 late flips): sim01 trial" in md
    assert "1 trial(s) with more than 1 late flip(s) left out" in capsys.readouterr().out
    res, _ = _analyze(sessions, "excl0", "--exclude-late-trials", "0")
    assert res["presentation"]["n_excluded"] == 2
