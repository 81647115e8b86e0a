"""One module per subcommand.

Each module defines ``NAME`` (the subcommand), optionally ``GROUP`` (e.g. ``"stimuli"`` for
``vrc stimuli NAME``), ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
The dispatcher in :mod:`vrc.cli` finds them by themselves, so adding a command never touches
another command's file.
"""
from __future__ import annotations

import argparse


def size_arg(text: str) -> tuple[int, int]:
    """argparse ``type`` of a window size 'WIDTHxHEIGHT' -> (width, height)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 1280x720, got {text!r}")
