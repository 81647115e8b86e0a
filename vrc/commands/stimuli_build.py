"""``vrc stimuli build``: logs -> a complete stimulus set (48 clips, manifest, contact sheet)."""
from __future__ import annotations

NAME = "build"
GROUP = "stimuli"
HELP = "select, animate, render and encode a whole stimulus set (12 sequences x 4 conditions)"
DESCRIPTION = """\
Selects one attack sequence per ordered pair of teams from the logs, animates each in the four
conditions (none, run, kick, both), renders every clip offscreen (OpenGL/EGL, no display
needed) and encodes it as H.264 MP4 (yuv420p, +faststart, 20 frames/s, 2 frames per cycle).
Writes OUT/videos/<sequence_id>_<condition>.mp4, OUT/manifest.json (docs/manifest.md),
OUT/teams.csv, OUT/selection.csv and OUT/contact_sheet.png. The defending team is always team A
(colour A), the attacking team B.

Run it again on the same OUT to resume: finished clips whose hashes and settings still match
are kept, only the rest is rendered. The manifest is written last; an interrupted or failed
build leaves none.

examples:
  vrc stimuli build data/logs/*.rcg.gz --out stimuli-set
  vrc stimuli build data/logs/*.rcg.gz --out small --resolution 640x360 --cycles 100
  vrc stimuli build LOGS... --out set --executor dask://scheduler:8786"""


def add_arguments(parser) -> None:
    from stimuli.render import defaults as D

    parser.add_argument("logs", nargs="+", metavar="LOG", help="game logs (.rcg, .rcg.gz)")
    parser.add_argument("--out", required=True, metavar="DIR", help="the stimulus set's folder")
    parser.add_argument("--resolution", default="%dx%d" % D.RESOLUTION, metavar="WxH",
                        help="frame size (default %(default)s)")
    parser.add_argument("--cycles", type=int, default=200,
                        help="sequence length in simulation cycles (default 200 = 20 s)")
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help="clips made at once by local processes (default: one per core "
                             "up to 4 cores, then one per 2 cores; 1 renders in this process, "
                             "the encoder beside it; use 1 on a busy machine)")
    parser.add_argument("--camera", default=D.CAMERA,
                        help="corner (default), broadcast, free:X,Y,Z,TX,TY,TZ[,FOV], "
                             "player:ID or top")
    parser.add_argument("--antialias", default=D.ANTIALIAS, choices=["msaa4", "msaa2", "none"],
                        help="edge antialiasing (default %(default)s)")
    parser.add_argument("--preset", default=D.VIDEO_PRESET,
                        help="libx264 preset (default %(default)s)")
    parser.add_argument("--crf", type=int, default=D.VIDEO_CRF,
                        help="libx264 quality, lower is better (default %(default)s)")
    parser.add_argument("--sound", action="store_true",
                        help="also write a synthesised kick-sound WAV per clip")
    parser.add_argument("--mux-sound", action="store_true",
                        help="also write a copy of each video with the kick sound "
                             "(videos/<id>_<condition>_sound.mp4; implies --sound)")
    parser.add_argument("--executor", metavar="dask://HOST:PORT",
                        help="send the clip jobs to a Dask distributed scheduler")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from stimuli.build import build_stimulus_set

    m = build_stimulus_set(args.logs, args.out, cycles=args.cycles, resolution=args.resolution,
                           jobs=args.jobs, camera=args.camera, progress=not args.no_progress,
                           executor=args.executor, antialias=args.antialias,
                           preset=args.preset, crf=args.crf, sound=args.sound,
                           mux_sound=args.mux_sound)
    print(f"{len(m['clips'])} clips of {len(m['sequences'])} sequences in {args.out} "
          f"({m['settings']['width']}x{m['settings']['height']}, "
          f"{m['settings']['frames']} frames each); manifest: {args.out}/manifest.json")
    return 0
