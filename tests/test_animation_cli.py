"""`vrc stimuli animate` and `vrc stimuli fidelity` end to end on a bundled log."""
from __future__ import annotations

from stimuli.motion import Motion
from vrc.cli import main

LOG = "g01_Chaser_6-vs-Zoner_32.rcg.gz"


def test_animate_then_fidelity(data_logs, tmp_path, capsys):
    out = tmp_path / "m.npz"
    rc = main(["stimuli", "animate", str(data_logs / LOG), "--start", "2000", "--cycles", "60",
               "--condition", "kick", "--out", str(out), "--bvh", str(tmp_path / "bvh"), "--check"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "120 frames x 10 players" in text and "toe_ball_cm_max" in text
    m = Motion.load(out)
    assert m.condition == "kick" and m.joints.shape[:2] == (120, 10)
    assert len(list((tmp_path / "bvh").glob("*.bvh"))) == 10
    rc = main(["stimuli", "fidelity", str(out), "--log", str(data_logs / LOG)])
    text = capsys.readouterr().out
    assert rc == 0 and "all limits hold" in text
    assert "stance-foot sliding (cm/frame): median" in text and "p95" in text and "p99" in text
    # the running condition: the tail of the sliding is printed and within its limits
    run = tmp_path / "run.npz"
    assert main(["stimuli", "animate", str(data_logs / LOG), "--start", "2000", "--cycles",
                 "60", "--condition", "run", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["stimuli", "fidelity", str(run), "--log", str(data_logs / LOG)]) == 0
    text = capsys.readouterr().out
    assert "slide_cm_p95" in text and "(limit 3.0)" in text and "slide_cm_p99" in text
    rc = main(["stimuli", "fidelity", str(out), "--json"])
    assert rc == 0 and '"failed": []' in capsys.readouterr().out


def test_user_errors_are_one_line(data_logs, tmp_path, capsys):
    rc = main(["stimuli", "animate", str(data_logs / LOG), "--start", "99999",
               "--out", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "outside the log's cycles 1..6000" in err and "Traceback" not in err
    (tmp_path / "bad.npz").write_text("nope")
    assert main(["stimuli", "fidelity", str(tmp_path / "bad.npz")]) == 2
    assert main(["stimuli", "animate", str(tmp_path / "missing.rcg"), "--start", "1"]) == 2
