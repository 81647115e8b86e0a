"""`vrc online serve`: serve an online site and receive its data on this machine."""
from __future__ import annotations

from pathlib import Path

from experiment.online import defaults

GROUP = "online"
NAME = "serve"
HELP = "serve a site made by `vrc online build` and write the participants' data"
DESCRIPTION = """\
Serves SITE over HTTP and receives every trial the moment the participant finishes it, writing
DATA/<participant>/trials.csv (the lab session's columns plus the browser's: source, user_agent,
screen, refresh_estimate_hz, ...), frames.csv, session.json and debrief.json. Nothing is ever
overwritten; malformed or oversized posts and bad participant IDs get a 4xx with the reason.
Binds to 127.0.0.1 unless --host says otherwise (put a TLS reverse proxy in front of it to
reach participants on the internet: docs/online.md has a Caddy set-up). Every participant's
session can only be written by the browser that started it (a secret it keeps); `vrc online
release` hands a session to another browser. Ctrl+C or SIGTERM stops it after the posts in
flight are written; confirmed trials are already on disk. One server per --data folder.

examples:
  vrc online serve site --data data/online
  vrc online serve site --data data/online --host 0.0.0.0 --port 8080
  vrc online serve site --data data/online --workers 2
"""


def add_arguments(p) -> None:
    p.add_argument("site", type=Path, metavar="SITE", help="folder made by `vrc online build`")
    p.add_argument("--data", required=True, type=Path, metavar="DIR",
                   help="data directory (one sub-folder per participant)")
    p.add_argument("--port", type=int, default=defaults.PORT, help=f"port (default {defaults.PORT})")
    p.add_argument("--host", default=defaults.HOST,
                   help=f"address to listen on (default {defaults.HOST}: this machine only)")
    p.add_argument("--verbose", action="store_true", help="log every HTTP request")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="server processes on the one port (default 1); safe: every post holds "
                        "its participant folder's lock and reads the folder again under it")


def run(args) -> int:
    from experiment.online.server import serve

    from experiment.errors import SessionError
    if args.workers < 1:
        raise SessionError(f"--workers {args.workers}: expected 1 or more")
    serve(args.site, args.data, host=args.host, port=args.port, verbose=args.verbose,
          workers=args.workers, log=lambda m: print(m, flush=True))
    return 0
