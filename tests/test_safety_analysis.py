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

import forkserver
from analysis.errors import AnalysisError
from analysis.load import load_trials, read_teams_csv
from analysis.simulate import simulate_sessions
from experiment.errors import SessionError
from experiment.store import SessionStore
from conftest import TEAMS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def data(tmp_path, teams) -> Path:
    d = tmp_path / "data"
    simulate_sessions(d, 3, read_teams_csv(teams), seed=5)
    return d


def _analyze(data, teams, out):
    return forkserver.run([sys.executable, "-m", "vrc", "analyze", str(data), "--teams",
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


# --- issue 27: the set each session saw, --exclude before parsing, a full disk --------------

def _set(d: Path, created: str = "2026-01-01T00:00:00+00:00") -> Path:
    """A stimulus set's manifest (the analysis reads nothing else): the teams of TEAMS, every
    ordered pair a sequence, a clip per sequence and condition."""
    from itertools import permutations
    d.mkdir(parents=True)
    names = [ln.split(",")[0] for ln in TEAMS.splitlines()[1:]]
    teams = [{"team": t, "rank": i + 1} for i, t in enumerate(names)]
    seqs, clips = [], []
    for k, (att, dfd) in enumerate(permutations(names, 2), start=1):
        seqs.append({"sequence_id": f"s{k:02d}", "attacker": att, "defender": dfd})
        for c in ("none", "run", "kick", "both"):
            clips.append({"file": f"videos/s{k:02d}_{c}.mp4", "sequence_id": f"s{k:02d}",
                          "condition": c, "frames": 400, "sha256": f"{k:02d}{c}".ljust(64, "0")})
    (d / "manifest.json").write_text(json.dumps(
        {"format": "vrc-stimulus-set", "format_version": 1, "created": created, "teams": teams,
         "sequences": seqs, "clips": clips}, indent=2))
    return d


def _analyze_set(data, stim, out, *extra):
    return forkserver.run([sys.executable, "-m", "vrc", "analyze", str(data), "--stimuli",
                           str(stim), "--out", str(out), *extra], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_sessions_on_another_stimulus_set_are_refused_or_named(tmp_path):
    """A mixed-set analysis (issue 27: analysed without a word): refused in one line naming
    the participants; with --allow-other-sets analysed and named in the report."""
    from analysis.load import read_stimulus_set
    set_a = _set(tmp_path / "A")
    set_b = _set(tmp_path / "B")
    man = json.loads((set_b / "manifest.json").read_text())
    man["clips"][0]["sha256"] = "f" * 64                   # one clip rendered differently
    (set_b / "manifest.json").write_text(json.dumps(man, indent=2))
    data = tmp_path / "data"
    simulate_sessions(data, 3, read_stimulus_set(set_a), seed=5, prefix="a")
    simulate_sessions(data, 2, read_stimulus_set(set_b), seed=6, prefix="b")
    simulate_sessions(data, 2, read_stimulus_set(set_a), seed=7, prefix="old")
    for pid, blank in (("old01", False), ("old02", True)):  # older files: no set recorded
        sj = data / pid / "session.json"
        info = json.loads(sj.read_text())
        info.pop("stimuli", None)
        sj.write_text(json.dumps(info))
        if blank:                                           # nor clip hashes
            t = pd.read_csv(data / pid / "trials.csv", dtype=str, keep_default_na=False)
            t["stimulus_sha256"] = ""
            t.to_csv(data / pid / "trials.csv", index=False)
    res = _analyze_set(data, set_a, tmp_path / "report")
    line = _one_line(res)
    assert "participant(s) b01, b02 saw another stimulus set" in line and "--allow-other-sets" in line
    assert "a01" not in line and "old0" not in line
    assert not (tmp_path / "report").exists()
    info = json.loads((data / "a01" / "session.json").read_text())    # as the lab records it
    assert info["stimuli"]["manifest_sha256"] == read_stimulus_set(set_a).manifest_sha256
    res = _analyze_set(data, set_a, tmp_path / "report", "--allow-other-sets")
    assert res.returncode == 0, res.stderr[-3000:]
    results = json.loads((tmp_path / "report" / "results.json").read_text())
    assert sorted(results["participants_other_set"]) == ["b01", "b02"]
    assert "b01" in results["participants_anova"]
    other = [n for n in results["notes"] if "on another stimulus set" in n]
    assert len(other) == 1 and "b01 (" in other[0] and "b02 (" in other[0]
    unknown = [n for n in results["notes"] if "stimulus set not recorded" in n]
    assert len(unknown) == 1 and unknown[0].endswith(": old02")   # old01: by its clips' sha256
    md = (tmp_path / "report" / "report.md").read_text()
    assert "b01" in md and "another stimulus set" in md
    assert "another stimulus set (--allow-other-sets): b01" in res.stdout
    # a rebuild that gives the same set (only `created` differs) is the same set
    man = json.loads((set_a / "manifest.json").read_text())
    man["created"] = "2031-01-01T00:00:00+00:00"
    (set_a / "manifest.json").write_text(json.dumps(man, indent=2))
    td = load_trials(data, read_stimulus_set(set_a), exclude=["b01", "b02"])
    assert td.other_sets == {} and "a01" in td.participants


def test_exclude_skips_a_damaged_file_unread(data, teams, tmp_path):
    """--exclude ID is applied before any file is parsed (issue 27: the excluded participant's
    cut row stopped the analysis)."""
    p = data / "sim03" / "trials.csv"
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])                     # a row cut short
    (data / "sim03" / "session.json").write_text("{damaged")
    line = _one_line(_analyze(data, teams, tmp_path / "r0"))
    assert str(p) in line and "line" in line
    res = forkserver.run([sys.executable, "-m", "vrc", "analyze", str(data), "--teams",
                          str(teams), "--out", str(tmp_path / "report"), "--exclude", "sim03"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    results = json.loads((tmp_path / "report" / "results.json").read_text())
    assert list(results["participants_excluded"]) == ["sim03"]
    assert results["participants_read"] == ["sim01", "sim02"]
    assert str(p) not in json.dumps(results["inputs"])
    with pytest.raises(AnalysisError, match="--exclude sim09: no such participant"):
        load_trials(data, read_teams_csv(teams), exclude=["sim03", "sim09"])


def _fill(disk: Path, leave: int) -> None:
    """Fill the file system of ``disk`` up to ``leave`` bytes free."""
    st = os.statvfs(disk)
    with open(disk / "filler", "wb") as fh:
        fh.write(bytes(max(st.f_bavail * st.f_frsize - leave, 0)))


def test_analyze_on_a_full_disk(data, teams, tmp_path, tmpfs):
    """A full --out (issue 27: a traceback from savefig): one line, exit 2, no half-written
    report; an older report in --out stays as it was; with room again, the report is whole."""
    full = tmp_path / "full"
    tmpfs(full, "512k")                       # the figures fit, the report does not
    try:
        res = _analyze(data, teams, full / "report")
        line = _one_line(res)
        assert f"--out {full / 'report'}: cannot write the report (No space left on device" in line
        assert "nothing was written" in line
        assert list(full.iterdir()) == []
    finally:
        subprocess.run(["umount", "-l", str(full)], capture_output=True)
    old = tmp_path / "old"
    assert _analyze(data, teams, old).returncode == 0
    disk = tmp_path / "disk"
    tmpfs(disk, "4m")
    try:
        shutil.copytree(old, disk / "report")
        before = {p.relative_to(disk): p.read_bytes() for p in disk.rglob("*") if p.is_file()}
        for leave in (40_000, 300_000):       # full in savefig, full in report.html
            _fill(disk, leave)
            line = _one_line(_analyze(data, teams, disk / "report"))
            assert "No space left on device" in line and "the report there is unchanged" in line
            (disk / "filler").unlink()
            after = {p.relative_to(disk): p.read_bytes() for p in disk.rglob("*") if p.is_file()}
            assert after == before            # no staging folder left, no file changed
        res = _analyze(data, teams, disk / "report")
        assert res.returncode == 0, res.stderr[-3000:]
        results = json.loads((disk / "report" / "results.json").read_text())
        assert results["participants_read"] == ["sim01", "sim02", "sim03"]
        assert (disk / "report" / "report.html").read_text().rstrip().endswith("</html>")
        assert [p.name for p in (disk / "report").iterdir() if p.name.startswith(".")] == []
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
