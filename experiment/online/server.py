"""`vrc online serve`: the site as static files plus its data endpoint, on this machine.

``GET /...`` serves the files of SITE (no directory listings); ``POST /api/session``,
``/api/trial``, ``/api/debrief``, ``/api/finish`` take one JSON object each and answer
``{"ok": true, ...}`` once it is on disk (:class:`experiment.online.records.DataSink`), or a 4xx
with ``{"ok": false, "error": "..."}``: 400 malformed (not JSON, a bad field, a bad participant
ID), 404 unknown endpoint, 409 a conflict (other answers already stored, another set, a lab
folder), 411 no length, 413 too large. ``GET /api/state?participant=ID`` lists the confirmed
trials, which the page uses to resume. Bound to 127.0.0.1 unless told otherwise.
"""
from __future__ import annotations

import json
import threading
from functools import partial
from http import HTTPStatus
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from experiment.errors import SessionError
from experiment.online import defaults
from experiment.online.records import DataSink, PostError


class Handler(SimpleHTTPRequestHandler):
    """Static files of the site + the data endpoint (``self.server.sink``)."""

    server_version = "vrc-online"
    extensions_map = {**SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript",
                      ".mp4": "video/mp4", ".json": "application/json"}

    def log_message(self, format, *args):         # the sink logs what matters
        if self.server.verbose:
            super().log_message(format, *args)

    def end_headers(self):
        self.send_header("Cache-Control", "no-cache")
        super().end_headers()

    def list_directory(self, path):
        self.send_error(HTTPStatus.NOT_FOUND, "no directory listings")
        return None

    def _json(self, status: int, obj: dict) -> None:
        data = json.dumps(obj).encode("utf-8")
        self.send_response(status)
        self.send_header("Content-Type", "application/json; charset=utf-8")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self):
        url = urlsplit(self.path)
        if url.path == "/api/state":
            pid = (parse_qs(url.query).get("participant") or [""])[0]
            try:
                self._json(200, self.server.sink.state(pid))
            except PostError as exc:
                self._json(exc.status, {"ok": False, "error": exc.message})
            return
        if url.path.startswith("/api/"):
            self._json(404, {"ok": False, "error": f"unknown endpoint {url.path}"})
            return
        super().do_GET()

    def do_POST(self):
        url = urlsplit(self.path)
        if not url.path.startswith("/api/"):
            self._json(404, {"ok": False, "error": f"unknown endpoint {url.path}"})
            return
        kind = url.path[len("/api/"):]
        length = self.headers.get("Content-Length")
        if length is None:
            self._json(411, {"ok": False, "error": "Content-Length is required"})
            return
        try:
            n = int(length)
        except ValueError:
            n = -1
        if n < 0 or n > defaults.MAX_POST_BYTES:
            self.close_connection = True           # the body is not read
            self._json(413 if n > 0 else 400, {
                "ok": False, "error": f"body of {length} bytes; at most "
                                      f"{defaults.MAX_POST_BYTES} bytes are accepted"})
            return
        raw = self.rfile.read(n)
        try:
            body = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            self._json(400, {"ok": False, "error": f"not valid JSON ({exc})"})
            return
        try:
            self._json(200, self.server.sink.handle(kind, body))
        except PostError as exc:
            self.server.log(f"refused {kind} post: {exc.message}")
            self._json(exc.status, {"ok": False, "error": exc.message})
        except Exception as exc:          # a bug or a full disk: the page keeps it and retries
            import traceback
            self.server.log(f"error on a {kind} post ({type(exc).__name__}: {exc}); the page "
                            f"keeps the data and sends it again\n{traceback.format_exc()}")
            self._json(500, {"ok": False, "error": f"server error ({type(exc).__name__})"})


class OnlineServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, site: Path, data_dir: Path, host: str, port: int, log=print,
                 verbose: bool = False):
        self.sink = DataSink(site, data_dir, log=log)
        self.log = log
        self.verbose = verbose
        try:
            super().__init__((host, port), partial(Handler, directory=str(site)))
        except OSError as exc:
            raise SessionError(f"cannot listen on {host}:{port} ({exc.strerror}); choose another "
                               f"--port") from None

    def handle_error(self, request, client_address):
        import sys
        if isinstance(sys.exc_info()[1], (ConnectionResetError, BrokenPipeError)):
            return            # the browser went away mid-transfer (a reload, a closed tab)
        super().handle_error(request, client_address)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"


def make_server(site: Path | str, data_dir: Path | str, *, host: str = defaults.HOST,
                port: int = defaults.PORT, log=print, verbose: bool = False) -> OnlineServer:
    site = Path(site)
    if not (site / "index.html").is_file():
        raise SessionError(f"{site}: no index.html; SITE must be a folder made by "
                           f"`vrc online build`")
    return OnlineServer(site, Path(data_dir), host, port, log=log, verbose=verbose)


def serve(site: Path | str, data_dir: Path | str, *, host: str = defaults.HOST,
          port: int = defaults.PORT, log=print, verbose: bool = False) -> None:
    """Serve until Ctrl+C (or SIGTERM)."""
    import signal
    srv = make_server(site, data_dir, host=host, port=port, log=log, verbose=verbose)
    log(f"serving {site} at {srv.url} ; data -> {Path(data_dir).resolve()}")
    log(f"participants open {srv.url}?participant=ID  (Prolific: ?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}})")

    def stop(signum, frame):
        threading.Thread(target=srv.shutdown, daemon=True).start()
    try:
        signal.signal(signal.SIGTERM, stop)
    except ValueError:
        pass
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
        log("server stopped")
