"""``vrc session ...``, ``vrc analyze`` and ``vrc simulate`` for the tests, started from a process
that has imported their libraries already (a fork server), not from a bare interpreter.

Why: the suite starts about 50 sessions and 25 analyses, each a real ``python -m vrc`` process.
Every one spent 1.5 s importing PsychoPy (SciPy, pandas, its preferences and monitors) or 3 s
importing statsmodels, pingouin and Matplotlib before doing anything: a sixth of the suite's CPU
on two cores. A server per kind imports those once (per xdist worker) and forks a child per
command; the child is the command, a real process of its own (its own pid, X connection,
window, signals; SIGKILL kills it alone), running ``vrc`` exactly as ``python -m vrc`` does:
``runpy`` with its argv, its cwd, its environment, its stdin/stdout/stderr (passed over a Unix
socket), fresh random seeds, and PsychoPy's clock restarted. A server runs with the environment
of the commands it serves: a command whose environment differs in anything that the imports
before the fork may read (all but the display, ``LP_NUM_THREADS`` and ``VRC_*``) gets a server
of its own. Nothing of pyglet's window or of X is imported before the fork (the child opens its
own display), and none of the project's modules (the command imports them itself, after its
environment is in place).

:func:`run` and :func:`popen` take the arguments of :func:`subprocess.run` and
:class:`subprocess.Popen` that the tests use and give the same results. A command of another kind,
one with ``input``, or any under ``VRC_TEST_FORKSERVER=0`` runs as a plain subprocess instead.
"""
from __future__ import annotations

import array
import atexit
import json
import os
import selectors
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: What each kind imports before forking: the third-party libraries its commands import anyway.
#: No pyglet.window (it opens the X display at import) and nothing of the project.
PRELOAD = {
    "session": ("numpy", "pandas", "av", "tomlkit", "psychopy", "psychopy.logging",
                "psychopy.core", "psychopy.monitors", "psychopy.data", "psychopy.colors",
                "psychopy.tools.fontmanager", "psychopy.tools.linebreak",
                "psychopy.tools.attributetools", "psychopy.tools.arraytools",
                "psychopy.tools.mathtools", "requests", "matplotlib", "freetype", "fontTools.ttLib",
                "yaml", "PIL.Image", "arabic_reshaper", "bidi"),
    "analysis": ("numpy", "pandas", "tomlkit", "scipy.stats", "scipy.special", "pingouin",
                 "statsmodels.api", "statsmodels.formula.api", "statsmodels.stats.anova",
                 "statsmodels.stats.weightstats", "matplotlib.figure",
                 "matplotlib.backends.backend_agg", "markdown_it", "psignifit"),
}
#: Environment variables a command may set differently from the server's: nothing imported
#: before the fork reads them (LP_NUM_THREADS: Mesa's, read when the child makes its context;
#: the tests' in-process renders set it in the worker).
_VOLATILE = ("DISPLAY", "XAUTHORITY", "PYTEST_CURRENT_TEST", "LP_NUM_THREADS")


def kind_of(argv) -> str | None:
    """The server kind for ``[python, -m, vrc, ...]``, or None (a plain subprocess)."""
    argv = [str(a) for a in argv]
    if argv[:3] != [sys.executable, "-m", "vrc"] or len(argv) < 4:
        return None
    if argv[3] == "session" and len(argv) > 4 and argv[4] in ("run", "check-display"):
        return "session"
    if argv[3] in ("analyze", "simulate"):
        return "analysis"
    return None


def _effective(env: dict) -> dict:
    """The environment as the command sees it once ``vrc`` is imported, less what may differ."""
    env = dict(env)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")         # vrc/__init__.py
    return {k: v for k, v in env.items() if k not in _VOLATILE and not k.startswith("VRC_")}


# -- the server -----------------------------------------------------------------------------
def _recv_exact(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise EOFError("the other end went away")
        data += chunk
    return data


def _recv_request(conn: socket.socket) -> tuple[dict, list[int]]:
    fds = array.array("i")
    head, anc, _flags, _addr = conn.recvmsg(4, socket.CMSG_SPACE(3 * fds.itemsize))
    for level, kind, data in anc:
        if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
            fds.frombytes(data[:len(data) - len(data) % fds.itemsize])
    (size,) = struct.unpack("!I", head)
    return json.loads(_recv_exact(conn, size)), list(fds)


def _serve(path: str, kind: str) -> tuple[dict, list[int]]:
    """Import the kind's libraries, then fork a child per request. Returns only in a child,
    with its request; the server itself runs until its parent (the test worker) goes."""
    import ctypes
    import importlib

    ctypes.CDLL(None).prctl(1, signal.SIGTERM)          # PR_SET_PDEATHSIG: end with the worker
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # what vrc/__init__.py sets
    for name in PRELOAD[kind]:
        importlib.import_module(name)
    assert "pyglet.window" not in sys.modules, "pyglet.window opens the display: not before a fork"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(16)
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    children: dict[int, socket.socket] = {}
    sel = selectors.DefaultSelector()
    sel.register(listener, selectors.EVENT_READ)
    while True:
        for _key, _ev in sel.select(timeout=0.02):
            conn, _ = listener.accept()
            try:
                request, fds = _recv_request(conn)
            except (OSError, EOFError, ValueError):
                conn.close()
                continue
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                sel.close()
                listener.close()
                for c in children.values():
                    c.close()
                conn.close()
                return request, fds
            for fd in fds:
                os.close(fd)
            conn.sendall(struct.pack("!i", pid))
            children[pid] = conn
        while children:
            try:
                pid, status, usage = os.wait4(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
            conn = children.pop(pid, None)
            if conn is not None:
                try:
                    conn.sendall(json.dumps({"status": status, "cpu": usage.ru_utime
                                             + usage.ru_stime}).encode() + b"\n")
                except OSError:
                    pass
                conn.close()


def _become(request: dict, fds: list[int]) -> None:
    """In the child: take the command's files, directory, environment and argv."""
    for target, fd in zip((0, 1, 2), fds):
        os.dup2(fd, target)
    for fd in set(fds):
        if fd > 2:
            os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if request.get("new_session"):
        os.setsid()
    sys.path[0] = request["cwd"]                         # as `python -m` puts the cwd first
    sys.argv = ["vrc", *request["args"]]
    # a fresh process draws fresh seeds and starts PsychoPy's clock at its import
    import random
    random.seed()
    if "numpy" in sys.modules:
        sys.modules["numpy"].random.seed()
    clock = sys.modules.get("psychopy.clock")
    if clock is not None:
        clock.monotonicClock._timeAtLastReset = clock.getTime()


# -- the client -----------------------------------------------------------------------------
_SERVERS: dict[tuple, tuple[subprocess.Popen, str]] = {}


def _server(kind: str, env: dict | None = None) -> str:
    """The socket of this process's server of ``kind`` for the environment ``env`` (default:
    this process's), started on first use: a command whose environment differs in more than
    :data:`_VOLATILE` and ``VRC_*`` gets a server started with its environment."""
    env = {k: v for k, v in (os.environ if env is None else env).items() if k not in _VOLATILE}
    key = (kind, tuple(sorted(_effective(env).items())))      # env: the server's (no display)
    if key in _SERVERS and _SERVERS[key][0].poll() is None:
        return _SERVERS[key][1]
    folder = tempfile.mkdtemp(prefix="vrc-forkserver-")
    path = os.path.join(folder, f"{kind}.sock")
    with open(os.path.join(folder, "server.log"), "wb") as log:
        proc = subprocess.Popen([sys.executable, __file__, "--serve", path, kind], cwd=ROOT,
                                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=log)
    line = proc.stdout.readline()
    if line.strip() != b"ready":
        proc.kill()
        raise RuntimeError(f"the {kind} fork server did not start (see {log.name}): "
                           f"{Path(log.name).read_text(errors='replace')[-2000:]}")
    _SERVERS[key] = (proc, path)
    return path


@atexit.register
def _stop_servers() -> None:
    import shutil
    for proc, path in _SERVERS.values():
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        proc.stdout.close()
        shutil.rmtree(os.path.dirname(path), ignore_errors=True)


#: CPU seconds of the commands that finished (the server's children, not this process's).
CHILD_CPU = [0.0]


class ForkedProcess:
    """The part of :class:`subprocess.Popen` the tests use, for a command forked by a server."""

    def __init__(self, args, *, kind: str, stdin=None, stdout=None, stderr=None, text=False,
                 cwd=None, env=None, start_new_session=False):
        self.args = args
        self.returncode = None
        self.stdin = None
        self._text = text
        path = _server(kind, env)
        mine: list[int] = []                 # our ends of the pipes and /dev/null, closed here

        def child_fd(spec, default: int, out_fd=None):
            if spec is None:
                return default, None
            if spec == subprocess.DEVNULL:
                fd = os.open(os.devnull, os.O_RDWR)
                mine.append(fd)
                return fd, None
            if spec == subprocess.PIPE:
                r, w = os.pipe()
                mine.append(w)
                return w, r
            if spec == subprocess.STDOUT:
                return out_fd, None
            return (spec if isinstance(spec, int) else spec.fileno()), None

        fd0, _ = child_fd(stdin, 0)
        fd1, r1 = child_fd(stdout, 1)
        fd2, r2 = child_fd(stderr, 2, fd1)
        self.stdout = self._wrap(r1)
        self.stderr = self._wrap(r2)
        request = {"args": [str(a) for a in args[3:]], "cwd": str(cwd or os.getcwd()),
                   "env": dict(os.environ if env is None else env),
                   "new_session": bool(start_new_session)}
        body = json.dumps(request).encode()
        self._conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._conn.connect(path)
        self._conn.sendmsg([struct.pack("!I", len(body))],
                           [(socket.SOL_SOCKET, socket.SCM_RIGHTS, array.array("i", [fd0, fd1, fd2]))])
        self._conn.sendall(body)
        for fd in mine:
            os.close(fd)
        (self.pid,) = struct.unpack("!i", _recv_exact(self._conn, 4))
        self._buf = b""

    def _wrap(self, fd):
        if fd is None:
            return None
        return open(fd, "r" if self._text else "rb", closefd=True)

    def _finish(self, timeout):
        """Read the exit status (None: still running after ``timeout`` s)."""
        if self.returncode is not None:
            return self.returncode
        self._conn.settimeout(timeout)
        try:
            while not self._buf.endswith(b"\n"):
                chunk = self._conn.recv(4096)
                if not chunk:
                    raise RuntimeError("the fork server went away")
                self._buf += chunk
        except (socket.timeout, BlockingIOError):
            return None
        reply = json.loads(self._buf)
        self.returncode = os.waitstatus_to_exitcode(reply["status"])
        CHILD_CPU[0] += reply["cpu"]
        self._conn.close()
        return self.returncode

    def poll(self):
        return self._finish(0)

    def wait(self, timeout=None):
        if self._finish(timeout) is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig):
        if self.returncode is None:
            os.kill(self.pid, sig)

    def terminate(self):
        self.send_signal(signal.SIGTERM)

    def kill(self):
        self.send_signal(signal.SIGKILL)

    def communicate(self, input=None, timeout=None):
        if input is not None:
            raise NotImplementedError("stdin input: use a plain subprocess")
        deadline = None if timeout is None else time.monotonic() + timeout
        chunks = {f: [] for f in (self.stdout, self.stderr) if f is not None}
        with selectors.DefaultSelector() as sel:
            for f in chunks:
                sel.register(f, selectors.EVENT_READ)
            while sel.get_map():
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    raise subprocess.TimeoutExpired(self.args, timeout)
                for key, _ in sel.select(left):
                    data = os.read(key.fileobj.fileno(), 65536)
                    if data:
                        chunks[key.fileobj].append(data)
                    else:
                        sel.unregister(key.fileobj)
        out = [b"".join(chunks[f]) if f in chunks else None for f in (self.stdout, self.stderr)]
        for f in chunks:
            f.close()
        self.wait(None if deadline is None else max(0.0, deadline - time.monotonic()))
        if self._text:
            out = [None if o is None else o.decode("utf-8", "replace").replace("\r\n", "\n")
                   for o in out]
        return tuple(out)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for f in (self.stdout, self.stderr):
            if f is not None:
                f.close()
        self.wait()


def _use_server(args, kw) -> str | None:
    kind = kind_of(args)
    if kind is None or os.environ.get("VRC_TEST_FORKSERVER", "1") == "0" or "input" in kw:
        return None
    return kind


def popen(args, **kw):
    """:class:`subprocess.Popen` of ``args`` (a :class:`ForkedProcess` where a server serves it)."""
    kind = _use_server(args, kw)
    if kind is None:
        return subprocess.Popen(args, **kw)
    return ForkedProcess(args, kind=kind, **kw)


def run(args, *, capture_output=False, timeout=None, check=False, **kw):
    """:func:`subprocess.run` of ``args``, forked by a server where one serves it."""
    if _use_server(args, kw) is None:
        return subprocess.run(args, capture_output=capture_output, timeout=timeout, check=check,
                              **kw)
    if capture_output:
        kw["stdout"] = kw["stderr"] = subprocess.PIPE
    with popen(args, **kw) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise
    res = subprocess.CompletedProcess(args, proc.returncode, out, err)
    if check:
        res.check_returncode()
    return res


if __name__ == "__main__":
    if sys.argv[1:2] != ["--serve"] or len(sys.argv) != 4:
        raise SystemExit("usage: forkserver.py --serve SOCKET KIND")
    _request, _fds = _serve(sys.argv[2], sys.argv[3])
    _become(_request, _fds)
    del _request, _fds
    import runpy
    runpy.run_module("vrc", run_name="__main__", alter_sys=True)
