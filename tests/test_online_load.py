"""`vrc online bench --load`: 50 simulated participants, the server SIGKILLed mid-run and
started again; every acknowledged trial is on disk exactly once and every session completes
through the clients' retries. (Figures are printed by the benchmark, never asserted here.)"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from experiment.online.load import run_load
from stimset_fixture import make_synthetic_set

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]


def test_fifty_participants_and_a_sigkill_lose_and_double_nothing(tmp_path):
    sset = make_synthetic_set(tmp_path / "set", frames=40, resolution=(32, 18), n_sequences=2)
    out = run_load(sset, 50, pace=0.6, duration=40, kill_at=2.5, workdir=tmp_path / "run", practice=2,
                   log=lambda m: None)
    assert out["server_kills"] == 1 and out["retries"] > 0          # the kill was felt
    assert out["lost"] == 0 and out["duplicated"] == 0 and out["refused_n"] == 0, out
    assert out["sessions_complete"] == 50, out
    data = tmp_path / "run" / "data"
    acknowledged = 0
    for k in range(50):
        folder = data / f"LOAD{k:04d}"
        with open(folder / "trials.csv", newline="") as fh:
            trials = [int(r["trial"]) for r in csv.DictReader(fh)]
        info = json.loads((folder / "session.json").read_text())
        assert trials == list(range(1, info["n_trials"] + 1)), folder      # each once, in order
        assert info["status"] == "complete" and info["trials_done"] == len(trials)
        with open(folder / "frames.csv", newline="") as fh:
            frames = [int(r["trial"]) for r in csv.DictReader(fh)]
        assert frames == sorted(frames) and len(frames) == 40 * len(trials)   # no doubled frames
        acknowledged += len(trials)
    assert out["acknowledged"] == acknowledged == out["rows_on_disk"]


def test_the_playback_bench_keeps_its_options():
    out = subprocess.run([sys.executable, "-m", "vrc", "online", "bench", "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for opt in ("--stimuli", "--window", "--clips", "--load", "--pace", "--duration", "--kill-at"):
        assert opt in out.stdout
