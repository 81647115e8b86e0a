"""How many frames of each clip reach the screen on this machine (run it on the lab computer).

    python bench/session_playback.py STIMULUS_DIR [--clips 6] [--fullscreen] [--size 1280x720]

Plays clips of a stimulus set at their native rate in a PsychoPy window exactly as the session
does (experiment.screens.Display) and prints, per clip, the distinct frames shown, the flips and
the measured duration. No participant data is written.
"""
from __future__ import annotations

import argparse
import gc
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stimuli", type=Path)
    ap.add_argument("--clips", type=int, default=6)
    ap.add_argument("--fullscreen", action="store_true")
    ap.add_argument("--size", default="1280x720")
    a = ap.parse_args()
    from experiment.stimset import load_stimulus_set
    sset = load_stimulus_set(a.stimuli)
    import pyglet
    pyglet.options["shadow_window"] = False
    from psychopy import logging, visual
    logging.console.setLevel(logging.ERROR)
    from experiment.responders import HumanResponder
    from experiment.screens import Display, load_texts
    w, h = (int(v) for v in a.size.split("x"))
    win = visual.Window((w, h), fullscr=a.fullscreen, units="height", checkTiming=False)
    rate = win.getActualFrameRate(nIdentical=10, nMaxFrames=60, nWarmUpFrames=10, threshold=1)
    print(f"window {[int(v) for v in win.size]} fullscreen={a.fullscreen} measured frame rate {rate}")
    disp = Display(win, load_texts("en"), HumanResponder(), sset.colours)
    shares = []
    for clip in sset.clips[: a.clips]:
        disp.load_clip(clip.path)
        log = disp.play_clip(None, 0)
        disp.unload_clip()
        shown = len({round(p * clip.fps) for _, p in log})
        shares.append(shown / clip.frames)
        print(f"{clip.file}: {shown}/{clip.frames} frames shown ({100 * shares[-1]:.1f} %), "
              f"{len(log)} flips, {log[-1][0] - log[0][0]:.3f} s (nominal {clip.frames / clip.fps:.3f} s)")
    print(f"mean {100 * sum(shares) / len(shares):.1f} % of frames shown, worst "
          f"{100 * min(shares):.1f} %")
    disp = None
    gc.collect()
    win.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
