"""Output files and folders of the commands: checked before long work, written with one error.

Shared by ``vrc stimuli build`` and ``vrc analyze`` (a folder that cannot take the output is
refused before the work starts, and the check leaves no folder behind) and by the commands that
write a PNG; the build's lock on its folder (:class:`FolderLock`) and its refusal of participant
data (:func:`participant_data_error`).
"""
from __future__ import annotations

from pathlib import Path

from formats.locks import FolderLock as _FolderLock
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


class FolderLock(_FolderLock):
    """The build's lock on its folder (:class:`formats.locks.FolderLock`): the lock file
    ``name`` inside ``folder``, its missing folders made (and removed by ``release(tidy=True)``),
    a refused run told in one line (StimuliError) who holds it."""

    def __init__(self, folder: Path, name: str, what: str):
        self.folder = Path(folder)
        self.what = what
        super().__init__(self.folder / name, self._refusal, error=StimuliError, make_folders=True)

    def _refusal(self, holder: str) -> str:
        return (f"{self.folder}: in use by another run of {self.what} ({holder}); nothing was "
                f"changed. Wait until it ends (or end it), then run the command again")
