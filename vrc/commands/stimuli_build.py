"""``vrc stimuli build``: logs (+ a study) -> a complete stimulus set (clips, manifest, contact sheet)."""
from __future__ import annotations

NAME = "build"
GROUP = "stimuli"
HELP = "select, animate, render and encode a whole stimulus set (sequences x conditions)"
DESCRIPTION = """\
Selects one attack sequence per ordered pair of teams from the logs (per_pair of the study),
animates each in every condition of the study (default: the paper's four, none, run, kick,
both), renders every clip offscreen (OpenGL/EGL, no display needed) and encodes it as H.264 MP4
(yuv420p, +faststart, 20 frames/s = 2 frames per cycle unless the study or --fps says
otherwise: then frame k shows the 20 Hz motion at time k/fps).
Writes OUT/videos/<sequence_id>_<condition>.mp4, OUT/manifest.json (docs/manifest.md),
OUT/study.toml (the study that was built, docs/study.md), OUT/teams.csv, OUT/selection.csv and
OUT/contact_sheet.png. The defending team is always team A (colour A), the attacking team B.
Options given here replace the study's settings (--camera and --fps its [render] defaults; a
condition with its own camera or fps keeps it).

Run it again on the same OUT to resume: finished clips whose hashes and settings still match
are kept, only the rest is rendered. A rebuild replaces the set whole or not at all: the old
manifest and its clips stay untouched (sessions can run on them) until the new manifest
replaces the old one, last; an interrupted or failed build leaves the old set as it was (a new
folder gets no manifest). One build per OUT at a time (a second is refused); a participant's
data folder is refused as OUT.

examples:
  vrc stimuli build data/logs/*.rcg.gz --out stimuli-set
  vrc stimuli build data/logs/*.rcg.gz --out paper7 --fps 7          # the paper's 7 frames/s
  vrc stimuli build --study studies/top_vs_corner.toml data/logs/*.rcg.gz --out tvc
  vrc stimuli build data/logs/*.rcg.gz --out small --resolution 640x360 --cycles 100
  vrc stimuli build LOGS... --out set --executor dask://scheduler:8786"""


def add_arguments(parser) -> None:
    from stimuli.render import defaults as D
    from formats.study import ANTIALIAS, FPS_RANGE

    parser.add_argument("logs", nargs="+", metavar="LOG", help="game logs (.rcg, .rcg.gz)")
    parser.add_argument("--out", required=True, metavar="DIR", help="the stimulus set's folder")
    parser.add_argument("--study", metavar="FILE",
                        help="study file (TOML, docs/study.md; `vrc study init` writes one); "
                             "default: the paper's study")
    parser.add_argument("--resolution", default=None, metavar="WxH",
                        help="frame size (default: the study's, %dx%d)" % D.RESOLUTION)
    parser.add_argument("--cycles", type=int, default=None,
                        help="sequence length in simulation cycles (default: the study's, 200 = 20 s)")
    parser.add_argument("--fps", type=int, default=None, metavar="F",
                        help="clip frames per second, %d-%d (default: the study's, %d; the paper "
                             "showed 7)" % (*FPS_RANGE, D.FPS))
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help="clips made at once by local processes (default: one per core "
                             "up to 4 cores, then one per 2 cores; 1 renders in this process, "
                             "the encoder beside it; use 1 on a busy machine)")
    parser.add_argument("--camera", default=None,
                        help="corner (default), broadcast, free:X,Y,Z,TX,TY,TZ[,FOV], "
                             "player:ID or top")
    parser.add_argument("--antialias", default=None, choices=list(ANTIALIAS),
                        help=f"edge antialiasing (default: the study's, {D.ANTIALIAS})")
    parser.add_argument("--preset", default=None,
                        help=f"libx264 preset (default: the study's, {D.VIDEO_PRESET})")
    parser.add_argument("--crf", type=int, default=None,
                        help=f"libx264 quality, lower is better (default: the study's, {D.VIDEO_CRF})")
    parser.add_argument("--sound", action="store_true", default=None,
                        help="also write a synthesised kick-sound WAV per clip")
    parser.add_argument("--mux-sound", action="store_true", default=None,
                        help="also write a copy of each video with the kick sound "
                             "(videos/<id>_<condition>_sound.mp4; implies --sound)")
    parser.add_argument("--executor", metavar="dask://HOST:PORT",
                        help="send the clip jobs to a Dask distributed scheduler")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from stimuli.stimset import build_stimulus_set

    m = build_stimulus_set(args.logs, args.out, study=args.study, cycles=args.cycles,
                           resolution=args.resolution, fps=args.fps, jobs=args.jobs,
                           camera=args.camera, progress=not args.no_progress,
                           executor=args.executor, antialias=args.antialias,
                           preset=args.preset, crf=args.crf, sound=args.sound,
                           mux_sound=args.mux_sound)
    s = m["settings"]
    conds = ", ".join(s["conditions"])
    levels = sorted({c["level"] for c in m["clips"] if "level" in c})
    at = (f" at {len(levels)} levels of {s['study']['procedure']['axis']} "
          f"({', '.join(f'{x:g}' for x in levels)})" if levels else "")
    print(f"{len(m['clips'])} clips of {len(m['sequences'])} sequences x {len(s['conditions'])} "
          f"conditions ({conds}){at} in {args.out} ({s['width']}x{s['height']}, {s['fps']} frames/s, "
          f"{s['frames']} frames each); manifest: {args.out}/manifest.json")
    return 0
