"""`vrc demo --study` on a 2ifc study, end to end and as small as it goes: one game (2
sequences), 2 s clips at 160x90, constant stimuli at detail 0 and 0.5 against the reference
1.0 (8 trials: two distances, enough for a fit), one
simulated observer of a known threshold through the real window (Xvfb), the analysis, and the
printed true threshold beside the recovered one."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOG = sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))[0]

STUDY = """[study]
name = "demo-test"
[sequences]
cycles = 100
[[conditions]]
name = "corner"
run = true
kick = true
[task]
kind = "2ifc"
reference = 1.0
blank_ms = 0
[procedure]
kind = "constant"
axis = "detail"
levels = [0.0, 0.5]
repeats = 2
"""


@pytest.mark.slow
@pytest.mark.xvfb
@pytest.mark.gl
def test_demo_of_a_2ifc_study_runs_end_to_end(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(STUDY)
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "vrc", "demo", "--study", str(study), "--out", str(out),
           "--logs", str(LOG), "--resolution", "160x90", "--cycles", "20", "--observers", "1",
           "--practice", "1", "--speed", "20", "--jobs", "1"]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, (res.stdout[-3000:], res.stderr[-3000:])
    m = json.loads((out / "stimuli" / "manifest.json").read_text())
    assert sorted({c["level"] for c in m["clips"]}) == [0.0, 0.5, 1.0]
    rows = (out / "sessions" / "P01" / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + 1 + 8           # header, practice, 2 levels x 2 sequences x 2
    info = json.loads((out / "sessions" / "P01" / "session.json").read_text())
    assert info["status"] == "complete"
    assert info["runs"][-1]["observer"] == "weibull:threshold=0.35,slope=3,lapse=0.02"
    fit = json.loads((out / "report" / "results.json").read_text())["psychometric"]["P01"]["corner"]
    line = next(x for x in res.stdout.splitlines() if x.strip().startswith("P01 corner:"))
    assert "true 0.350" in line and f"recovered {fit['threshold']:.3f}" in line, line
    assert line.endswith("covered") and "95 % CI" in line
    # a second run reuses everything: nothing rendered, the session kept
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert again.returncode == 0 and "kept:" in again.stdout
    assert line in again.stdout
