"""`vrc online serve`: the site as static files plus its data endpoint (Starlette on uvicorn).

``GET /...`` serves the files of SITE (correct types, HTTP Range: 206 for the clips, no
directory listings); ``POST /api/session``, ``/api/trial``, ``/api/debrief``, ``/api/finish``
take one JSON object each and answer ``{"ok": true, ...}`` once it is on disk
(:class:`experiment.online.records.DataSink`), or ``{"ok": false, "error": "...", "reason":
...}``: 400 malformed, 403 no or another session's secret (``X-VRC-Secret``) or a post from
another origin, 404 unknown endpoint, 408 a body too slow, 409 a conflict, 411 no length, 413
too large, 415 not JSON, 507 a full disk (nothing stored; the page sends it again).
``GET /api/state?participant=ID`` lists the complete trials, which the page uses to resume.

Limits (:mod:`experiment.online.defaults`): request headers within HEADER_TIMEOUT_S, a body
within BODY_TIMEOUT_S, idle keep-alive KEEP_ALIVE_S, MAX_CONNECTIONS; the data writes run in
threads, so a slow client never holds up another's post. SIGTERM (or Ctrl+C) stops taking
connections, finishes the posts in flight (at most GRACEFUL_S) and exits 0. Every response
carries :data:`~experiment.online.defaults.SECURITY_HEADERS`. Bound to 127.0.0.1 unless told
otherwise. One server per --data folder (:class:`ServeLock`).
"""
from __future__ import annotations

import asyncio
import mimetypes
import os
import socket
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import orjson
import uvicorn
from starlette.applications import Starlette
from starlette.requests import ClientDisconnect, Request
from starlette.responses import JSONResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles
from uvicorn.protocols.http.h11_impl import H11Protocol

try:
    from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol
except ImportError:                       # httptools is a dependency; h11 is the fallback
    HttpToolsProtocol = None

from experiment.errors import SessionError
from experiment.online import defaults
from experiment.online.records import DataSink, PostError
from formats.locks import FolderLock
from formats.signals import SignalGuard

for _ext, _type in ((".js", "text/javascript"), (".mp4", "video/mp4"), (".json", "application/json"),
                    (".css", "text/css"), (".html", "text/html")):
    mimetypes.add_type(_type, _ext)


class _HeaderTimeout:
    """Closes a connection whose request headers have not all arrived within HEADER_TIMEOUT_S
    of connecting, or within KEEP_ALIVE_S + HEADER_TIMEOUT_S of the last answer (uvicorn
    itself times out only keep-alive connections that send nothing at all)."""

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._header_timer = self.loop.call_later(defaults.HEADER_TIMEOUT_S, self._header_timeout,
                                                  None)

    def _header_timeout(self, answered) -> None:
        if self.cycle is answered and not self.transport.is_closing():   # no new request since
            self.transport.close()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._header_timer.cancel()
        self._header_timer = self.loop.call_later(defaults.KEEP_ALIVE_S + defaults.HEADER_TIMEOUT_S,
                                                  self._header_timeout, self.cycle)

    def connection_lost(self, exc) -> None:
        self._header_timer.cancel()
        super().connection_lost(exc)


if HttpToolsProtocol is not None:
    class HeaderTimeoutProtocol(_HeaderTimeout, HttpToolsProtocol):
        """uvicorn's HTTP/1.1 protocol on httptools (the C parser) with the header timeout."""


class HeaderTimeoutH11Protocol(_HeaderTimeout, H11Protocol):
    """The same on h11 (pure Python), where httptools is missing."""


if HttpToolsProtocol is None:
    HeaderTimeoutProtocol = HeaderTimeoutH11Protocol


class SecurityHeaders:
    """ASGI middleware: the security headers on every response of the app (and, verbose, an
    access log line per request: ``client "METHOD path" status``)."""

    def __init__(self, app, log=None):
        self.app, self.log = app, log
        self.extra = [(k.lower().encode(), v.encode()) for k, v in defaults.SECURITY_HEADERS]

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                have = {k for k, _ in message.get("headers", [])}
                message["headers"] = list(message.get("headers", [])) + [
                    (k, v) for k, v in self.extra if k not in have]
                if self.log:
                    client = scope.get("client") or ("-", 0)
                    self.log(f'{client[0]}:{client[1]} "{scope["method"]} {scope["path"]} '
                             f'HTTP/{scope.get("http_version", "1.1")}" {message["status"]}')
            await send(message)
        await self.app(scope, receive, send_with_headers)


def _refuse(status: int, error: str, reason: str | None = None) -> JSONResponse:
    body = {"ok": False, "error": error}
    if reason:
        body["reason"] = reason
    return JSONResponse(body, status_code=status)


def _other_origin(request: Request) -> str | None:
    """Why a post comes from another site, or None (browsers send Origin and Sec-Fetch-Site)."""
    site = request.headers.get("sec-fetch-site")
    if site is not None and site not in ("same-origin", "none"):
        return f"a post from another site (Sec-Fetch-Site: {site})"
    origin = request.headers.get("origin")
    if origin is None:
        return None                   # not a browser (curl, the bench): the secret decides
    host = request.headers.get("x-forwarded-host") or request.headers.get("host", "")
    if urlsplit(origin).netloc.lower() != host.split(",")[0].strip().lower():
        return f"a post from another origin ({origin[:80]}, this server is {host[:80]})"
    return None


async def _read_body(request: Request, limit: int) -> bytes | None:
    """The body within BODY_TIMEOUT_S and ``limit`` bytes; None when too slow."""
    async def read() -> bytes:
        chunks, n = [], 0
        async for chunk in request.stream():
            n += len(chunk)
            if n > limit:
                raise ValueError
            chunks.append(chunk)
        return b"".join(chunks)
    try:
        return await asyncio.wait_for(read(), defaults.BODY_TIMEOUT_S)
    except asyncio.TimeoutError:
        return None


class _Writers:
    """The data posts' threads: at most WRITE_THREADS at once (the rest wait their turn), so
    that a burst of posts does not become a crowd of threads fighting for the GIL."""

    def __init__(self):
        self.limiter = None

    async def run(self, fn, *args):
        import anyio
        if self.limiter is None:                  # made inside the event loop
            self.limiter = anyio.CapacityLimiter(defaults.WRITE_THREADS)
        return await anyio.to_thread.run_sync(fn, *args, limiter=self.limiter)


def create_app(site: Path | str, data_dir: Path | str, *, log=print, verbose: bool = False,
               sink: DataSink | None = None) -> Starlette:
    """The ASGI app: the site's files and the data endpoint into ``data_dir``."""
    site = Path(site)
    sink = sink or DataSink(site, data_dir, log=log)
    writes = _Writers()

    async def post(request: Request):
        t0 = time.perf_counter()
        response = await _post(request)
        # how long the server took, from the request's headers to the answer (Server-Timing)
        response.headers["Server-Timing"] = f"app;dur={1000 * (time.perf_counter() - t0):.1f}"
        return response

    async def _post(request: Request):
        kind = request.path_params["kind"]
        why = _other_origin(request)
        if why:
            return _refuse(403, f"{why}; refused", "origin")
        length = request.headers.get("content-length")
        if length is None:
            return _refuse(411, "Content-Length is required")
        try:
            n = int(length)
        except ValueError:
            n = -1
        if n < 0 or n > defaults.MAX_POST_BYTES:
            return _refuse(413 if n > 0 else 400, f"body of {length} bytes; at most "
                           f"{defaults.MAX_POST_BYTES} bytes are accepted")
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            return _refuse(415, f"Content-Type {ctype or 'missing'}: expected application/json")
        try:
            raw = await _read_body(request, n)
        except (ValueError, ClientDisconnect):
            return _refuse(400, "the body is longer than its Content-Length or was cut off")
        if raw is None:
            return _refuse(408, f"the body did not arrive within {defaults.BODY_TIMEOUT_S:g} s")
        try:
            body = orjson.loads(raw)
        except orjson.JSONDecodeError as exc:
            return _refuse(400, f"not valid JSON ({exc})")
        secret = request.headers.get(defaults.SECRET_HEADER)
        try:
            return JSONResponse(await writes.run(sink.handle, kind, body, secret))
        except PostError as exc:
            log(f"refused {kind} post: {exc.message}")
            return _refuse(exc.status, exc.message, exc.reason)
        except Exception as exc:          # a bug: the page keeps the data and retries
            import traceback
            log(f"error on a {kind} post ({type(exc).__name__}: {exc}); the page keeps the data "
                f"and sends it again\n{traceback.format_exc()}")
            return _refuse(500, f"server error ({type(exc).__name__})")

    async def state(request: Request):
        pid = request.query_params.get("participant", "")
        try:
            return JSONResponse(await writes.run(
                sink.state, pid, request.headers.get(defaults.SECRET_HEADER)))
        except PostError as exc:
            return _refuse(exc.status, exc.message, exc.reason)

    async def unknown(request: Request):
        return _refuse(404, f"unknown endpoint {request.url.path}")

    routes = [Route("/api/state", state, methods=["GET"]),
              Route("/api/{kind}", post, methods=["POST"]),
              Route("/api/{rest:path}", unknown, methods=["GET", "POST", "PUT", "DELETE", "HEAD"]),
              Mount("/", StaticFiles(directory=str(site), html=True))]
    app = Starlette(routes=routes)
    app.state.sink = sink
    return SecurityHeaders(app, log if verbose else None)


def worker_app():
    """The app of one `vrc online serve --workers N` worker (settings from the environment;
    the parent holds the --data folder's :class:`ServeLock`)."""
    return create_app(os.environ["VRC_ONLINE_SITE"], os.environ["VRC_ONLINE_DATA"],
                      log=lambda m: print(m, flush=True),
                      verbose=os.environ.get("VRC_ONLINE_VERBOSE") == "1")


def uvicorn_settings() -> dict:
    """The limits of every server (a worker's too)."""
    try:
        import uvloop  # noqa: F401 - a dependency; asyncio's loop where it is missing
        loop = "uvloop"
    except ImportError:
        loop = "asyncio"
    return dict(http=HeaderTimeoutProtocol, loop=loop, lifespan="off", log_level="warning",
                access_log=False, timeout_keep_alive=int(defaults.KEEP_ALIVE_S),
                limit_concurrency=defaults.MAX_CONNECTIONS, backlog=defaults.BACKLOG,
                timeout_graceful_shutdown=int(defaults.GRACEFUL_S),
                h11_max_incomplete_event_size=64 * 1024, server_header=False,
                date_header=True)


class ServeLock(FolderLock):
    """An exclusive ``flock`` on ``DATA/online-serve.lock`` for the server's lifetime: a second
    `vrc online serve` on the same folder is refused in one line naming the first."""

    def __init__(self, data_dir: Path):
        super().__init__(Path(data_dir) / defaults.SERVE_LOCK_FILE, self._refusal,
                         error=SessionError, make_folders=True)

    def _refusal(self, holder: str) -> str:
        return (f"{self.path.parent}: served by another `vrc online serve` ({holder}); one "
                f"server per --data folder (use --workers N for more processes)")


def _listen(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise SessionError(f"cannot listen on {host}:{port} ({exc.strerror}); choose another "
                           f"--port") from None
    sock.listen(defaults.BACKLOG)
    sock.set_inheritable(True)
    return sock


class OnlineServer:
    """One server process: uvicorn on a socket bound at once (``port=0``: a free port)."""

    def __init__(self, site: Path, data_dir: Path, host: str, port: int, log=print,
                 verbose: bool = False):
        self.lock = ServeLock(data_dir)
        self.lock.acquire()
        try:
            self.sink = DataSink(site, data_dir, log=log)
            self.sock = _listen(host, port)
        except BaseException:
            self.lock.release()
            raise
        self.log = log
        self.server_address = self.sock.getsockname()[:2]
        app = create_app(site, data_dir, log=log, verbose=verbose, sink=self.sink)
        self.uv = uvicorn.Server(uvicorn.Config(app, **uvicorn_settings()))
        self._done = threading.Event()

    def serve_forever(self) -> None:
        try:
            self.uv.run(sockets=[self.sock])
        finally:
            self._done.set()

    def shutdown(self) -> None:
        """Stop (from another thread): the posts in flight are finished first."""
        self.uv.should_exit = True
        self._done.wait(defaults.GRACEFUL_S + 5)

    def server_close(self) -> None:
        self.sock.close()
        self.lock.release()

    @property
    def url(self) -> str:
        host, port = self.server_address
        return f"http://{host}:{port}/"


def make_server(site: Path | str, data_dir: Path | str, *, host: str = defaults.HOST,
                port: int = defaults.PORT, log=print, verbose: bool = False) -> OnlineServer:
    site = Path(site)
    if not (site / "index.html").is_file():
        raise SessionError(f"{site}: no index.html; SITE must be a folder made by "
                           f"`vrc online build`")
    return OnlineServer(site, Path(data_dir), host, port, log=log, verbose=verbose)


def serve(site: Path | str, data_dir: Path | str, *, host: str = defaults.HOST,
          port: int = defaults.PORT, log=print, verbose: bool = False, workers: int = 1) -> None:
    """Serve until SIGTERM or Ctrl+C; the posts in flight are written first."""
    if workers > 1:
        return _serve_workers(Path(site), Path(data_dir), host, port, log, verbose, workers)
    srv = make_server(site, data_dir, host=host, port=port, log=log, verbose=verbose)
    log(f"serving {site} at {srv.url} ; data -> {Path(data_dir).resolve()}")
    log(f"participants open {srv.url}?participant=ID  (Prolific: ?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}})")
    absorb = SignalGuard(("SIGTERM",))     # uvicorn re-raises SIGTERM at the end: absorbed here
    absorb.install()
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        absorb.restore()
        srv.server_close()
        log("server stopped")


def _serve_workers(site: Path, data_dir: Path, host: str, port: int, log, verbose: bool,
                   workers: int) -> None:
    """uvicorn's process manager with ``workers`` processes on one socket. The data layer is
    safe for it: every post holds the participant folder's flock and reads the folder again
    under it (records.participant_lock)."""
    if not (site / "index.html").is_file():
        raise SessionError(f"{site}: no index.html; SITE must be a folder made by "
                           f"`vrc online build`")
    lock = ServeLock(data_dir)
    lock.acquire()
    try:
        DataSink(site, data_dir, log=lambda m: None)      # refuse a bad site here, once
        sock = _listen(host, port)
        os.environ.update(VRC_ONLINE_SITE=str(site.resolve()), VRC_ONLINE_DATA=str(data_dir.resolve()),
                          VRC_ONLINE_VERBOSE="1" if verbose else "0")
        url = f"http://{host}:{sock.getsockname()[1]}/"
        log(f"serving {site} at {url} with {workers} workers ; data -> {data_dir.resolve()}")
        config = uvicorn.Config("experiment.online.server:worker_app", factory=True,
                                workers=workers, **uvicorn_settings())
        from uvicorn.supervisors import Multiprocess
        absorb = SignalGuard(("SIGTERM",))     # as in serve(): uvicorn re-raises it at the end
        absorb.install()
        try:
            Multiprocess(config, sockets=[sock]).run()
        finally:
            absorb.restore()
            sock.close()
    finally:
        lock.release()
    log("server stopped")
