"""experiment.displaycheck and `vrc session check-display`: the verdict on hand-made figures, and
a real run (PsychoPy window under Xvfb, real H.264 clips of tests/stimset_fixture.py)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

import forkserver
from experiment.displaycheck import ClipCheck, format_report, verdict, DisplayCheck
from experiment.player import refresh_from_rate
from stimset_fixture import make_synthetic_set

ROOT = Path(__file__).resolve().parents[1]


def _clip(**kw):
    c = dict(file="videos/s01_none.mp4", fps=20.0, frames_expected=40, frames_shown=40, flips=120,
             flips_per_frame={3: 40}, frames_late=0, max_flip_interval_ms=16.9,
             decode_ms_per_frame=2.0, duration_s=2.0, nominal_s=2.0, cpu_share=0.2)
    c.update(kw)
    return ClipCheck(**c)


def test_verdict():
    vsync = refresh_from_rate(60.02)
    ok, why = verdict(vsync, [_clip(), _clip()])
    assert ok and why == []
    ok, why = verdict(refresh_from_rate(None), [_clip()])
    assert not ok and len(why) == 1 and "no vsync" in why[0]
    ok, why = verdict(vsync, [_clip(), _clip(frames_late=3, decode_ms_per_frame=61.0)])
    assert not ok and why[0].startswith("3 late flip(s) in 1 of 2 clip(s)") and "61.0 ms" in why[0]
    ok, why = verdict(vsync, [_clip(max_flip_interval_ms=40.0)])
    assert not ok and "longest flip interval 40.0 ms" in why[0]
    ok, why = verdict(vsync, [_clip(frames_shown=39)])
    assert not ok and "39 of 40 frames shown" in why[0]
    assert not verdict(vsync, [])[0]
    dc = DisplayCheck(vsync, [1920, 1080], True, "GPU", "hold", [_clip()], True, [])
    text = "\n".join(format_report(dc))
    assert "measured 60.02 Hz; schedule at 60 Hz, flips paced by vsync" in text
    assert "flips per frame: 3 (40 frames)" in text and "verdict: READY" in text


@pytest.fixture(scope="module")
def stim(tmp_path_factory):
    return make_synthetic_set(tmp_path_factory.mktemp("dc") / "stim", frames=40, n_sequences=1)


def _check(stim, *extra):
    return forkserver.run([sys.executable, "-m", "vrc", "session", "check-display", "--stimuli",
                           str(stim), "--window-size", "480x270", *extra], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.xvfb
def test_check_display_command(stim, xdisplay):
    r = _check(stim, "--clips", "2")
    out = r.stdout
    assert r.returncode in (0, 1), r.stderr[-3000:]
    for what in ("refresh rate: measured", "flips per frame:", "late flips:",
                 "longest flip interval:", "decode time:", "verdict:"):
        assert what in out, what
    assert out.count("/40 frames") == 2 and "40/40 frames" in out
    if "paced by the player" in out:            # Xvfb: no vsync, so never ready
        assert r.returncode == 1 and "NOT READY" in out and "no vsync" in out
    # a refresh rate below twice the clip rate is refused in one line
    r = _check(stim, "--clips", "1", "--refresh-hz", "30")
    if "vsync" not in r.stdout:
        assert r.returncode == 2 and "at least 40 Hz" in r.stderr and "Traceback" not in r.stderr
