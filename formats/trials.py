"""trials.csv: one row per trial, its columns and their kinds, defined once (docs/trials.md).

The lab session (``experiment.store``) and ``vrc simulate`` write :data:`TRIAL_COLUMNS` in this
order; the online session appends its own columns after them (``experiment.online``). The
analysis needs :data:`REQUIRED_COLUMNS` and keeps every other column. :data:`TEXT_COLUMNS` hold
text (escaped against spreadsheet formulas, formats.cells), the rest statistics.
:func:`read_header` reads a file's header and checks it against these columns, one line per
problem. To add a column: append it to :data:`TRIAL_COLUMNS` (never in the middle: older files
are a prefix and still load), to :data:`TEXT_COLUMNS` if it holds text, and document it in
docs/trials.md.
"""
from __future__ import annotations

import csv
from pathlib import Path

from formats.errors import FormatError

TRIALS_FILE = "trials.csv"
#: The procedures' columns of 2ifc and yesno studies (experiment.procedures fills them).
PROCEDURE_COLUMNS: tuple[str, ...] = ("procedure", "axis", "intensity", "distance", "stair_id",
                                      "test_interval", "response", "estimate")
#: The answer's columns of 2ifc and yesno studies.
ANSWER_COLUMNS: tuple[str, ...] = ("answer", "rt_answer_s", "device_answer", "confidence",
                                   "rt_confidence_s")
#: Columns of trials.csv, in order (docs/trials.md explains each).
TRIAL_COLUMNS: tuple[str, ...] = (
    "participant", "session", "trial", "phase", "phase_trial", "sequence_id", "condition",
    "team_a", "team_b", "rank_a", "rank_b", "choice", "grade_a", "grade_b", "reviews",
    "rt_choice_s", "rt_grade_a_s", "rt_grade_b_s", "device_choice", "device_grade_a",
    "device_grade_b",
    "clip_onset_s", "clip_onset_utc", "clip_duration_s", "frames_expected", "frames_shown",
    "frames_dropped", "flips", "stimulus_file", "stimulus_sha256", "trial_start_utc",
    "trial_end_utc", "run", "simulated", "speed", "interruptions",
    "frames_late", "max_flip_interval_ms", "refresh_hz",
    # 2ifc and yesno studies (issue 23): the procedure's columns, then the answer's
    *PROCEDURE_COLUMNS, *ANSWER_COLUMNS,
)
#: Columns every trials.csv must have for the analysis (more are allowed and kept).
REQUIRED_COLUMNS: tuple[str, ...] = (
    "participant", "session", "trial", "phase", "sequence_id", "condition",
    "team_a", "team_b", "choice", "grade_a", "grade_b", "reviews",
)
#: Columns that hold text (names, labels, devices, files, times), not statistics.
TEXT_COLUMNS: frozenset[str] = frozenset({
    "participant", "session", "phase", "sequence_id", "condition", "team_a", "team_b", "choice",
    "device_choice", "device_grade_a", "device_grade_b", "clip_onset_utc", "stimulus_file",
    "stimulus_sha256", "trial_start_utc", "trial_end_utc",
    "procedure", "axis", "stair_id", "answer", "device_answer",
})
#: Values of ``phase`` (only ``main`` trials enter the analysis) and of ``choice`` (A = team_a,
#: the defending team; B = team_b, the attackers).
PHASES: tuple[str, ...] = ("practice", "main")
CHOICES: tuple[str, ...] = ("A", "B")
def header_problem(header: list[str], columns=TRIAL_COLUMNS) -> str | None:
    """Why ``header`` is not a trials.csv header written by a session (None: it is).

    A session writes ``columns`` in order; an older version wrote a prefix of them (columns are
    only ever appended), a newer one may write more after them."""
    n = min(len(header), len(columns))
    if not header or list(header[:n]) != list(columns[:n]):
        return (f"the header is not the one `vrc session run` writes: expected the columns "
                f"{', '.join(columns)}")
    return None


def read_header(path, columns=TRIAL_COLUMNS) -> list[str]:
    """The header of a trials.csv (or frames.csv with its ``columns``), checked with
    :func:`header_problem`; a one-line :class:`FormatError` naming the file otherwise."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            header = next(csv.reader(fh), [])
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise FormatError(f"{path}: not a readable CSV file ({exc})") from None
    problem = header_problem(header, columns)
    if problem:
        raise FormatError(f"{path}: {problem}")
    return header


def missing_columns(columns, required=REQUIRED_COLUMNS) -> list[str]:
    """The required columns that ``columns`` lacks, in order."""
    have = set(columns)
    return [c for c in required if c not in have]
