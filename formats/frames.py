"""frames.csv: one row per flip of the screen, its columns defined once (docs/trials.md).

The lab session writes :data:`FRAME_COLUMNS` in this order; the online session appends
``presented_frames`` and ``callback_time_s`` (experiment.online). To add a column: append it
here and document it in docs/trials.md ("frames.csv").
"""
from __future__ import annotations

FRAMES_FILE = "frames.csv"
FRAME_COLUMNS: tuple[str, ...] = (
    "participant", "trial", "run", "viewing", "flip", "flip_time_s", "pts_s", "video_frame",
    "new_frame", "scheduled_frame", "late",
)
#: The online session's columns after the lab's.
ONLINE_FRAME_COLUMNS: tuple[str, ...] = ("presented_frames", "callback_time_s")
