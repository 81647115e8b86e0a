"""Offscreen 3D rendering of animated players (moderngl on EGL): scene, cameras, renderer.

>>> from stimuli.render import Renderer, still                     # doctest: +SKIP
>>> img = still("data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz", cycle=1000)   # doctest: +SKIP
"""
from stimuli.render.camera import CameraPath, camera_path
from stimuli.render.renderer import Renderer, clip_geometry, rgb
from stimuli.render.still import still

__all__ = ["Renderer", "CameraPath", "camera_path", "clip_geometry", "rgb", "still"]
