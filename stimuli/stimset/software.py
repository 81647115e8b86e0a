"""What made a set's frames and files: package versions and a fingerprint of the clip code.

Both go into the manifest and into every clip's resume key, so a clip made by other software
or other code is rendered again rather than kept.
"""
from __future__ import annotations

import platform
from pathlib import Path

from formats.files import sha256_chunks

STIMULI_ROOT = Path(__file__).resolve().parents[1]
# every module that shapes a clip: reader, events, animation, motion, renderer, video, the build
FINGERPRINT_GLOBS = ("*.py", "rcg/*.py", "animation/*.py", "render/*.py", "stimset/*.py")


def software_versions() -> dict:
    """Versions of what makes the frames and files (for the manifest and the resume key)."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("virtual-robocup", "numpy", "scipy", "moderngl", "imageio-ffmpeg", "av", "pillow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    try:
        from stimuli.video import ffmpeg_version
        out["ffmpeg"] = ffmpeg_version()
    except Exception:
        out["ffmpeg"] = None
    out["stimuli_code_sha256"] = code_fingerprint()
    return out


def code_fingerprint() -> str:
    """SHA-256 over the source of every module that shapes a clip: a clip made by other code
    is not resumed."""
    root = STIMULI_ROOT
    files = sorted(p for pat in FINGERPRINT_GLOBS for p in root.glob(pat))
    return sha256_chunks(part for f in files
                         for part in (str(f.relative_to(root)).encode(), f.read_bytes()))
