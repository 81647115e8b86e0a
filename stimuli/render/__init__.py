"""Offscreen 3D rendering of animated players (moderngl on EGL): scene, cameras, renderer.

>>> from stimuli.render.renderer import Renderer                   # doctest: +SKIP
>>> from stimuli.render.still import still                         # doctest: +SKIP
>>> img = still("data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz", cycle=1000)   # doctest: +SKIP

The names below load on first use: ``from stimuli.render import defaults`` (the command
line's options) must not load the renderer and SciPy.
"""
from __future__ import annotations

import importlib

_LAZY = {"Renderer": "renderer", "clip_geometry": "renderer", "rgb": "renderer",
         "CameraPath": "camera", "camera_path": "camera"}

__all__ = ["Renderer", "CameraPath", "camera_path", "clip_geometry", "rgb", "still"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
