"""The online session: the lab's procedure as a jsPsych site, its data server, its benchmark.

Modules: :mod:`~experiment.online.site` (`vrc online build`), :mod:`~.records` (posts -> the
lab's trials.csv), :mod:`~.server` (`vrc online serve`), :mod:`~.jatos` (JATOS results ->
the same files), :mod:`~.browser` (headless Chromium), :mod:`~.bench` (`vrc online bench`).
The page itself is in ``web/`` (plain JS). Importing this package needs no PsychoPy.
"""
from __future__ import annotations

import importlib

# loaded on first use: `from experiment.online import defaults` (the command line's options)
# must not load the server and NumPy
_LAZY = {"COLUMNS": "records", "FRAMES_COLUMNS": "records", "DataSink": "records",
         "PostError": "records", "make_server": "server", "serve": "server",
         "build_site": "site"}

__all__ = ["COLUMNS", "FRAMES_COLUMNS", "DataSink", "PostError", "make_server", "serve", "build_site"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
