"""One writer per folder across processes: an exclusive ``flock`` with its holder named.

The kernel drops an ``flock`` when the process ends in any way, so a crash or SIGKILL never
leaves a stale lock. The holder writes its host, PID and start time into the lock file; a
refused process quotes them in its one-line error.
"""
from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from datetime import datetime, timezone
from pathlib import Path

from formats.errors import FormatError

NOT_RECORDED = "host, PID and start time not recorded yet"


def flock_wait(fd: int, wait_s: float = 0.0) -> bool:
    """Take an exclusive ``flock`` on ``fd``, trying again for up to ``wait_s`` seconds
    (1 ms, doubling to 50 ms between tries); False if another process still holds it."""
    deadline = time.monotonic() + wait_s
    delay = 0.001
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(delay)
            delay = min(delay * 2, 0.05)


def holder_text(fd: int) -> str:
    """The holder a lock file records, as ``host H, PID P, started T``."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
        return f"host {info['host']}, PID {info['pid']}, started {info['start_utc']}"
    except (OSError, ValueError, KeyError, TypeError):
        return NOT_RECORDED


class FolderLock:
    """An exclusive advisory lock on the file ``path``, held by this process.

    Parameters
    ----------
    path : path-like
        The lock file (made if missing; it is never removed except by ``release(tidy=True)``).
    refusal : callable, optional
        ``refusal(holder) -> str``: the one-line message when another process holds the lock;
        ``holder`` is ``"host H, PID P, started T"``.
    error : type, optional
        The exception raised (with that message): the caller's package error.
    make_folders : bool
        Make the lock file's missing folders; ``release(tidy=True)`` removes them again when
        empty (a failed run leaves nothing behind).
    """

    def __init__(self, path, refusal=None, *, error: type[Exception] = FormatError,
                 make_folders: bool = False):
        self.path = Path(path)
        self.refusal = refusal or (lambda holder: f"{self.path.parent}: in use by another "
                                                  f"process ({holder}); nothing was changed")
        self.error = error
        self.make_folders = make_folders
        self.fd: int | None = None
        self.made: list[Path] = []

    def _make_folders(self) -> None:
        p = self.path.parent.absolute()
        while not p.exists() and p != p.parent:
            self.made.append(p)
            p = p.parent
        try:
            for d in reversed(self.made):
                d.mkdir()
        except OSError as exc:
            self.release(tidy=True)
            raise self.error(f"{self.path.parent}: cannot create the folder "
                             f"({exc.strerror or exc})") from exc

    def acquire(self, wait_s: float = 0.0) -> None:
        """Take the lock, waiting up to ``wait_s`` seconds; ``error`` naming the holder if
        another process keeps it."""
        if self.make_folders:
            self._make_folders()
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            if not flock_wait(fd, wait_s):
                holder = holder_text(fd)
                os.close(fd)
                self.release(tidy=True)
                raise self.error(self.refusal(holder)) from None
            # a holder that tidied up unlinked the file we opened: lock the new one
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        owner = {"host": socket.gethostname(), "pid": os.getpid(),
                 "start_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(owner) + "\n").encode(), 0)
            os.fsync(fd)
        except OSError:            # a full disk: the lock holds all the same
            pass
        self.fd = fd

    def locked(self) -> bool:
        """Does this process hold the lock?"""
        return self.fd is not None

    def release(self, tidy: bool = False) -> None:
        """Drop the lock; with ``tidy``, remove the lock file and the (empty) folders made."""
        if tidy and self.made:
            try:
                self.path.unlink()
            except OSError:
                pass
        if self.fd is not None:
            os.close(self.fd)      # closing the only descriptor drops the flock
            self.fd = None
        if tidy:
            for d in self.made:
                try:
                    d.rmdir()
                except OSError:
                    pass
        self.made = []

    def __enter__(self):
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()
