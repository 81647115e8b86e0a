"""The offscreen OpenGL context: moderngl on EGL (no display needed).

Works headless on Mesa's llvmpipe (software) and on a GPU's EGL driver. One context per
process; :func:`context` creates it on first use and returns the same one afterwards.
"""
from __future__ import annotations

import os

from stimuli.errors import StimuliError

_CTX = None


def context(threads: int | None = None):
    """The process's standalone moderngl context (OpenGL >= 3.3 core, EGL backend).

    Parameters
    ----------
    threads : int, optional
        Rasteriser threads for llvmpipe (``LP_NUM_THREADS``); read by Mesa once, when the
        first context is made. Default: leave the environment as it is (Mesa then uses
        every core).
    """
    global _CTX
    if _CTX is not None:
        return _CTX
    if threads is not None and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(int(threads))
    try:
        import moderngl
    except ImportError as exc:    # pragma: no cover - moderngl is a dependency
        raise StimuliError(f"rendering needs moderngl: {exc}") from exc
    try:
        _CTX = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as exc:
        raise StimuliError(
            "cannot create an offscreen OpenGL context through EGL "
            f"({exc}); on Debian install libegl1 libegl-mesa0 libgl1-mesa-dri") from exc
    return _CTX


def describe() -> dict:
    """Renderer, version and vendor strings of the context (for the manifest)."""
    ctx = context()
    info = ctx.info
    return {"renderer": info.get("GL_RENDERER", ""), "version": info.get("GL_VERSION", ""),
            "vendor": info.get("GL_VENDOR", "")}
