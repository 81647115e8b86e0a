"""`vrc analyze` and the data readers on damaged or odd input (issue 15): a participant folder
without a readable trials.csv is named, a 10 MB field, non-integer grades, --out on a file or a
read-only folder - one line naming the file and the place, exit 2, never a traceback."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from analysis.errors import AnalysisError
from analysis.load import load_trials, read_teams_csv
from analysis.simulate import simulate_sessions
from experiment.errors import SessionError
from experiment.store import SessionStore

ROOT = Path(__file__).resolve().parents[1]
TEAMS = "team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n"


@pytest.fixture()
def teams(tmp_path) -> Path:
    p = tmp_path / "teams.csv"
    p.write_text(TEAMS)
    return p


@pytest.fixture()
def data(tmp_path, teams) -> Path:
    d = tmp_path / "data"
    simulate_sessions(d, 3, read_teams_csv(teams), seed=5)
    return d


def _analyze(data, teams, out):
    return subprocess.run([sys.executable, "-m", "vrc", "analyze", str(data), "--teams",
                           str(teams), "--out", str(out)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def _one_line(res) -> str:
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr[-3000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("vrc: error: ")]
    assert len(lines) == 1, res.stderr       # (other lines: e.g. matplotlib's first-run notice)
    return lines[0]


def test_folder_without_readable_trials_is_listed_with_the_reason(data, teams, tmp_path):
    session = (data / "sim01" / "session.json").read_text()
    (data / "P09").mkdir()
    (data / "P09" / "session.json").write_text(session)
    (data / "P10").mkdir()
    (data / "P10" / "session.json").write_text(session)
    (data / "P10" / "trials.csv").mkdir()
    td = load_trials(data, read_teams_csv(teams))
    assert set(td.unreadable) == {"P09", "P10"}
    assert "trials.csv: missing" in td.unreadable["P09"]
    assert "trials.csv: not a file" in td.unreadable["P10"]
    assert any(n.startswith("participant folder P09 left out: ") for n in td.notes)
    res = _analyze(data, teams, tmp_path / "report")
    assert res.returncode == 0, res.stderr[-3000:]
    assert "left out of the ANOVA: P09: " in res.stdout and "left out of the ANOVA: P10: " in res.stdout
    results = json.loads((tmp_path / "report" / "results.json").read_text())
    assert {"P09", "P10"} <= set(results["participants_left_out"])


def test_a_10_mb_field_names_the_line(data, teams, tmp_path):
    p = data / "sim02" / "trials.csv"
    t = pd.read_csv(p, dtype=str, keep_default_na=False)
    t.loc[3, "team_a"] = "x" * (10 << 20)
    t.to_csv(p, index=False)
    with pytest.raises(AnalysisError, match=r"trials.csv, line 5: not a readable CSV row"):
        load_trials(data, read_teams_csv(teams))
    line = _one_line(_analyze(data, teams, tmp_path / "report"))
    assert f"{p}, line 5" in line
    # the session's reader (--resume) refuses it in one line too
    shutil.copyfile(p, tmp_path / "trials.csv")
    with pytest.raises(SessionError, match=r"trials.csv: line 5: not a trials.csv row"):
        SessionStore(tmp_path).read_trials()


def test_non_integer_grade_is_refused(data, teams, tmp_path):
    p = data / "sim01" / "trials.csv"
    t = pd.read_csv(p, dtype=str, keep_default_na=False)
    i = int(t.index[t["phase"] == "main"][0])
    t.loc[i, "grade_b"] = "6.5"
    t.to_csv(p, index=False)
    line = _one_line(_analyze(data, teams, tmp_path / "report"))
    assert f"{p}, line {i + 2}: grade_b = '6.5'; expected a whole number" in line


def test_out_on_a_file_or_a_read_only_folder(data, teams, tmp_path):
    afile = tmp_path / "report.txt"
    afile.write_text("keep me")
    line = _one_line(_analyze(data, teams, afile))
    assert f"--out {afile}: exists and is not a folder" in line
    assert afile.read_text() == "keep me"
    line = _one_line(_analyze(data, teams, afile / "sub"))
    assert f"--out {afile / 'sub'}: cannot write there" in line
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = False
    if os.geteuid() == 0:     # root writes anywhere: a read-only file system it is
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)],
                                 capture_output=True).returncode == 0
        if not mounted:
            pytest.skip("running as root without mount: a read-only folder cannot be made")
    else:
        ro.chmod(0o555)
    try:
        line = _one_line(_analyze(data, teams, ro / "report"))
        assert f"--out {ro / 'report'}: cannot write there" in line
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(ro)], capture_output=True)
        else:
            ro.chmod(0o755)
