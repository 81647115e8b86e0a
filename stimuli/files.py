"""Output files and folders of the commands: checked before long work, written with one error.

Shared by ``vrc stimuli build`` and ``vrc analyze`` (a folder that cannot take the output is
refused before the work starts, and the check leaves no folder behind) and by the commands that
write a PNG; the build's lock on its folder (:class:`FolderLock`) and its refusal of participant
data (:func:`participant_data_error`).
"""
from __future__ import annotations

import fcntl
import json
import os
import socket
from datetime import datetime, timezone
from pathlib import Path

from stimuli.errors import StimuliError


def writable_error(folder: Path) -> OSError | None:
    """Why ``folder`` cannot be written (None if it can), found by making it and a probe file;
    the folders this made are removed again."""
    folder = Path(folder)
    made = []
    p = folder.absolute()
    while not p.exists() and p != p.parent:
        made.append(p)
        p = p.parent
    try:
        for d in reversed(made):
            d.mkdir()
        probe = folder / ".vrc-write-test"
        probe.write_bytes(b"")
        probe.unlink()
        return None
    except OSError as exc:
        return exc
    finally:
        for d in made:
            try:
                d.rmdir()
            except OSError:
                pass


def save_png(img, out: Path) -> None:
    """Write an (H, W, 3) uint8 image as PNG at ``out`` (its folder made if needed)."""
    from PIL import Image
    out = Path(out)
    try:
        if out.parent and not out.parent.exists():
            out.parent.mkdir(parents=True)
        Image.fromarray(img).save(out, format="PNG")
    except (OSError, ValueError) as exc:
        raise StimuliError(f"{out}: cannot write the image ({exc})") from exc


#: Files that mark a participant's data folder (the lab's `vrc session run` and `vrc online
#: serve` write them): a stimulus set is never built into or beside them.
PARTICIPANT_FILES = ("session.json", "trials.csv", "frames.csv", "session.lock")


def participant_data_error(folder: Path) -> str | None:
    """Why ``folder`` is (part of) participant data, or None: it, a folder above it or one of
    its sub-folders holds a participant's session files."""
    folder = Path(folder).absolute()

    def marked(d: Path) -> str | None:
        return next((n for n in PARTICIPANT_FILES if (d / n).is_file()), None)

    for d in (folder, *folder.parents):
        name = marked(d)
        if name:
            where = "is" if d == folder else f"is inside {d}, which is"
            return f"{where} a participant's data folder (it holds {name})"
    try:
        subs = [d for d in folder.iterdir() if d.is_dir()] if folder.is_dir() else []
    except OSError:
        subs = []
    for d in sorted(subs):
        name = marked(d)
        if name:
            return f"holds participant data ({d.name}/{name})"
    return None


class FolderLock:
    """An exclusive advisory lock (``flock``) on a file in a folder, held by this process.

    The kernel drops it when the process ends in any way (a crash or SIGKILL leaves no stale
    lock). The holder writes its host, PID and start time into the file; a refused run quotes
    them. Folders that :meth:`acquire` had to make are removed again by ``release(tidy=True)``
    when empty (a failed build leaves nothing behind).
    """

    def __init__(self, folder: Path, name: str, what: str):
        self.folder = Path(folder)
        self.path = self.folder / name
        self.what = what
        self.fd: int | None = None
        self.made: list[Path] = []

    def acquire(self) -> None:
        p = self.path.parent.absolute()
        while not p.exists() and p != p.parent:
            self.made.append(p)
            p = p.parent
        try:
            for d in reversed(self.made):
                d.mkdir()
        except OSError as exc:
            self.release(tidy=True)
            raise StimuliError(f"{self.path.parent}: cannot create the folder "
                               f"({exc.strerror or exc})") from exc
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._holder(fd)
                os.close(fd)
                self.release(tidy=True)
                raise StimuliError(f"{self.folder}: in use by another run of "
                                   f"{self.what} ({holder}); nothing was changed. Wait until "
                                   f"it ends (or end it), then run the command again") from None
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
        except OSError:            # a full disk: the lock holds all the same
            pass
        self.fd = fd

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            info = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
            return f"host {info['host']}, PID {info['pid']}, started {info['start_utc']}"
        except (OSError, ValueError, KeyError, TypeError):
            return "host, PID and start time not recorded yet"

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
