"""The online session: the lab's procedure as a jsPsych site, its data server, its benchmark.

Modules: :mod:`~experiment.online.site` (`vrc online build`), :mod:`~.records` (posts -> the
lab's trials.csv), :mod:`~.server` (`vrc online serve`), :mod:`~.jatos` (JATOS results ->
the same files), :mod:`~.browser` (headless Chromium), :mod:`~.bench` (`vrc online bench`).
The page itself is in ``web/`` (plain JS). Importing this package needs no PsychoPy.
"""
from __future__ import annotations

from experiment.online.records import COLUMNS, FRAMES_COLUMNS, DataSink, PostError
from experiment.online.server import make_server, serve
from experiment.online.site import build_site

__all__ = ["COLUMNS", "FRAMES_COLUMNS", "DataSink", "PostError", "make_server", "serve", "build_site"]
