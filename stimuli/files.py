"""Output files and folders of the commands: checked before long work, written with one error.

Shared by ``vrc stimuli build`` and ``vrc analyze`` (a folder that cannot take the output is
refused before the work starts, and the check leaves no folder behind) and by the commands that
write a PNG.
"""
from __future__ import annotations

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
