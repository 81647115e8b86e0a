"""``vrc view``: the live 3D viewer (a log in real time, or a running rcssserver game)."""
from __future__ import annotations

import json
import os
import signal
import sys

from stimuli.errors import StimuliError

NAME = "view"
HELP = "watch a game log or a running rcssserver game in 3D, in real time"
DESCRIPTION = """Watch a game in 3D in real time (20 Hz animation), as the paper's system did.

  vrc view LOG [--start CYCLE] [--speed 1.0]     play a game log
  vrc view --server HOST[:PORT]                  connect to rcssserver's monitor port (6000)
  vrc view --serve-log LOG [--port 6000]         play a log over UDP as a monitor server
                                                 (for demos: then vrc view --server localhost)
  vrc view --serve-log LOG --lifecycle           ... like a real server's life: wait for a
                                                 monitor, no players, before kick-off, play,
                                                 time over, quit (--restart-after S: again)

Live: the overlay and the terminal (once per change) say connecting / waiting for players /
live / server silent for N s / game over (final score) / reconnected. No server within
--connect-timeout seconds (default 10): one line and exit status 2 (--wait: keep waiting).
--pace realtime (default) shows a synchronous-mode server's game at 10 cycles per second,
buffered ahead (the overlay says how far behind the server); --pace server follows the server.
Exit status: 0 after q, escape or closing the window; 128 + the signal's number after
SIGINT, SIGTERM or SIGHUP (and 129 when the X display is lost).

Keys: space pause, left/right seek -/+5 s, up/down speed, c or 1-4 camera (corner, broadcast,
free orbit with the mouse, player view), tab next player, d animation detail
(none/run/kick/both), s stamina bars, m sound, h help, q or escape quit.
The status line shows the input, animation and render rates and the delay from a show's
arrival to its display. Needs an X display (DISPLAY; e.g. Xvfb for headless checks with
--frames N --screenshot FILE, which prints the measured figures as JSON)."""


def _size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise StimuliError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise StimuliError(f"--size {text!r}: width and height must be 64..8192 pixels")
    return w, h


def _conditions() -> tuple[str, ...]:
    from formats.conditions import PAPER_CONDITIONS as CONDITIONS   # the one list of them
    return CONDITIONS


def _antialias_modes() -> tuple[str, ...]:
    from stimuli.render.defaults import ANTIALIAS_MODES
    return ANTIALIAS_MODES


def add_arguments(p):
    p.add_argument("log", nargs="?", metavar="LOG", help="game log to play (.rcg, .rcg.gz)")
    p.add_argument("--server", metavar="HOST[:PORT]",
                   help="connect to a running rcssserver as a monitor (port 6000 by default)")
    p.add_argument("--serve-log", metavar="LOG",
                   help="serve LOG over UDP in the monitor protocol (no window)")
    p.add_argument("--port", type=int, default=6000, help="port of --serve-log (default 6000)")
    p.add_argument("--loop", action="store_true", help="--serve-log: start again at the end")
    p.add_argument("--start", type=int, metavar="CYCLE", help="begin at this cycle")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1.0)")
    p.add_argument("--pace", default="realtime", choices=("realtime", "server"),
                   help="--server: realtime (default: 10 cycles/s, a faster synchronous "
                        "server is buffered) or server (follow the server's pace)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="--server: give up (exit 2) when no server answers within S seconds "
                        "(default 10)")
    p.add_argument("--wait", action="store_true",
                   help="--server: wait for the server however long it takes")
    p.add_argument("--lifecycle", action="store_true",
                   help="--serve-log: behave like a real server's life cycle (see above)")
    p.add_argument("--end", type=int, metavar="CYCLE",
                   help="--serve-log: stop after this cycle")
    p.add_argument("--restart-after", type=float, metavar="S",
                   help="--serve-log --lifecycle: start again S seconds after quitting")
    p.add_argument("--games", type=int, default=1,
                   help="--serve-log --lifecycle --restart-after: games to play (default 1)")
    p.add_argument("--pre-kickoff", type=float, default=2.0, metavar="S",
                   help="--serve-log --lifecycle: seconds before kick-off (default 2)")
    p.add_argument("--no-players", type=float, default=1.0, metavar="S",
                   help="--serve-log --lifecycle: seconds without players first (default 1)")
    p.add_argument("--no-adaptive", action="store_true",
                   help="keep --antialias even when frames miss the 33 ms budget")
    p.add_argument("--version", type=int, default=5, choices=(4, 5),
                   help="monitor protocol version asked for with --server (default 5)")
    p.add_argument("--camera", default="corner", choices=("corner", "broadcast", "free", "player"),
                   help="initial camera (default corner)")
    p.add_argument("--detail", default="both", choices=_conditions(),
                   help="initial animation detail (default both)")
    p.add_argument("--size", default="1280x720", help="window size WIDTHxHEIGHT (default 1280x720)")
    p.add_argument("--antialias", default="msaa4", choices=_antialias_modes(),
                   help="antialiasing of the 3D scene (default msaa4)")
    p.add_argument("--stamina", action="store_true", help="start with the stamina bars on")
    p.add_argument("--no-sound", action="store_true", help="no kick sound")
    p.add_argument("--lookahead", type=int, default=3,
                   help="live look-ahead in steps of 0.1 s (default 3 = 0.3 s; 1..5)")
    p.add_argument("--frames", type=int, metavar="N",
                   help="headless check: draw N frames with players, then exit and print JSON figures")
    p.add_argument("--seconds", type=float, help="exit after this many seconds")
    p.add_argument("--screenshot", metavar="PNG", help="save the last drawn frame")


def run(args) -> int:
    sources = [x for x in (args.log, args.server, args.serve_log) if x]
    if len(sources) != 1:
        raise StimuliError("give exactly one of LOG, --server HOST[:PORT] or --serve-log LOG")
    if not 1 <= args.lookahead <= 5:
        raise StimuliError(f"--lookahead {args.lookahead}: expected 1..5 steps (0.1-0.5 s)")
    if args.speed <= 0:
        raise StimuliError(f"--speed {args.speed}: must be positive")
    if args.connect_timeout <= 0:
        raise StimuliError(f"--connect-timeout {args.connect_timeout}: must be positive")
    if args.serve_log:
        return _serve(args)
    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise StimuliError("vrc view needs an X display: DISPLAY is not set (on a headless "
                           "machine: Xvfb :95 & DISPLAY=:95 vrc view ...)")
    from stimuli.live.feed import parse_address
    from stimuli.live.viewer import Viewer

    if args.server:
        spec = {"server": parse_address(args.server), "version": args.version,
                "pace": args.pace}
    else:
        spec = {"log": args.log, "start": args.start, "speed": args.speed}
    spec["condition"] = args.detail
    spec["lookahead"] = args.lookahead
    from stimuli.live.viewer import Interrupted, exit_status

    try:
        with Viewer(spec, size=_size(args.size), camera=args.camera, sound=not args.no_sound,
                    antialias=args.antialias, stamina=args.stamina,
                    adaptive=not args.no_adaptive, connect_timeout=args.connect_timeout,
                    wait=args.wait) as v:
            stats = v.run(frames=args.frames, seconds=args.seconds,
                          screenshot=args.screenshot, continuous=args.frames is not None)
    except Interrupted as exc:            # a signal while starting: cleaned up, no figures
        print(f"vrc view: stopped by {signal.Signals(exc.signum).name}", file=sys.stderr)
        return exit_status(exc.signum)
    if v.exit_reason == "no server":
        host, port = spec["server"]
        raise StimuliError(f"no answer from a server at {host}:{port} within "
                           f"{args.connect_timeout:g} s (is rcssserver running there? "
                           "--wait keeps waiting)")
    if args.frames is not None or args.screenshot or args.seconds is not None:
        print(json.dumps(stats, allow_nan=False))
    if v.exit_signal:
        print(f"vrc view: stopped by {signal.Signals(v.exit_signal).name}", file=sys.stderr)
    return exit_status(v.exit_signal)


def _serve(args) -> int:
    """--serve-log: the replay server in this process until the log ends or a signal."""
    from stimuli.live.replay import ReplayServer

    if args.restart_after is not None and not args.lifecycle:
        raise StimuliError("--restart-after needs --lifecycle")
    srv = ReplayServer(args.serve_log, "127.0.0.1", args.port, speed=args.speed,
                       start_cycle=args.start or 0, loop=args.loop, lifecycle=args.lifecycle,
                       end_cycle=args.end, restart_s=args.restart_after, games=args.games,
                       pre_kickoff_s=args.pre_kickoff, no_players_s=args.no_players)
    print(f"vrc view: serving {args.serve_log} on udp://{srv.host}:{srv.port} "
          "(monitor protocol); waiting for a monitor, ctrl-c ends", file=sys.stderr)
    from formats.signals import SignalGuard
    guard = SignalGuard(on_signal=lambda signum: srv.request_stop())   # SIGINT, SIGTERM, SIGHUP
    guard.install()
    try:
        srv.run(max_seconds=args.seconds)
    finally:
        srv.stop()
        guard.restore()
    return 128 + guard.signum if guard.signum else 0
