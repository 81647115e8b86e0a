"""Make the reference clips of tests/test_render.py::test_frames_match_the_reference_renderer.

Run it with the renderer whose frames are the reference (the one before the shared-layer
renderer, commit 55ad563 of main) first on the path, e.g. from a copy of that commit:

    git archive 55ad563 stimuli vrc | tar -x -C /tmp/ref
    cp stimuli/video.py /tmp/ref/stimuli/video.py   # the encoder as today (input tagged BT.709)
    PYTHONPATH=/tmp/ref python bench/make_render_reference.py tests/fixtures/render_reference \
        "stimuli/ of commit 55ad563"

It writes one short clip per condition of the paper's study (1280x720, 20 frames/s, the corner
camera, the first selected sequence of data/logs/g01_*.rcg.gz) and ``reference.json`` with the
job settings, so that the test renders the very same clips with today's renderer.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CYCLES = 20


def main(out: str, made_with: str | None = None) -> None:
    from stimuli.attacks import select_sequences
    from stimuli.rcg import read_game
    from stimuli.stimset.clip import ClipJob, clip_motion, render_motion_clip

    out_dir = Path(out)
    log = sorted((ROOT / "data" / "logs").glob("g01_*.rcg.gz"))[0]
    row = select_sequences([read_game(log)], cycles=CYCLES).table.iloc[0]
    settings = dict(log=log.name, sequence_id="ref", start_cycle=int(row.start_cycle),
                    cycles=CYCLES, defender_side="l" if row.attacker_side == "r" else "r",
                    width=1280, height=720, camera="corner", antialias="msaa4",
                    preset="superfast", crf=18, sound=False, mux_sound=False, threads=1)
    clips = {}
    for cond in ("none", "run", "kick", "both"):
        job = ClipJob(log_path=str(log), condition=cond, **settings)
        motion, gw = clip_motion(job)
        rec = render_motion_clip(job, motion, gw, out_dir)
        (out_dir / job.file).rename(out_dir / f"{cond}.mp4")
        clips[cond] = {"file": f"{cond}.mp4", "frames": rec["frames"]}
    (out_dir / "videos").rmdir()
    import stimuli
    (out_dir / "reference.json").write_text(json.dumps(
        {"settings": settings, "clips": clips,
         "made_with": made_with or str(Path(stimuli.__file__).parent)},
        indent=1) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:3])
