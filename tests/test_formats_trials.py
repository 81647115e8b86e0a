"""formats.trials and formats.frames: the columns of trials.csv and frames.csv defined once,
and the header check every reader shares."""
from __future__ import annotations

import pytest

from analysis import defaults as AD
from analysis import load as AL
from experiment import defaults as ED
from experiment import store
from experiment.procedures import COLUMNS as PROCEDURE_COLUMNS
from formats import frames as FF
from formats import trials as FT
from formats.errors import FormatError


def test_the_parts_use_the_one_column_list():
    assert AD.SESSION_TRIAL_COLUMNS == store.TRIAL_COLUMNS == FT.TRIAL_COLUMNS
    assert set(AD.REQUIRED_COLUMNS) <= set(FT.TRIAL_COLUMNS)
    assert AD.TRIALS_FILE == ED.TRIALS_FILE == FT.TRIALS_FILE
    assert store.FRAME_COLUMNS == FF.FRAME_COLUMNS and ED.FRAMES_FILE == FF.FRAMES_FILE
    assert PROCEDURE_COLUMNS == AL.TASK_COLUMNS == FT.PROCEDURE_COLUMNS
    assert set(FT.PROCEDURE_COLUMNS) | set(FT.ANSWER_COLUMNS) <= set(FT.TRIAL_COLUMNS)
    assert FT.TEXT_COLUMNS <= set(FT.TRIAL_COLUMNS) and store.TEXT_COLUMNS == FT.TEXT_COLUMNS
    assert len(set(FT.TRIAL_COLUMNS)) == len(FT.TRIAL_COLUMNS)


def test_older_and_newer_headers(tmp_path):
    cols = list(FT.TRIAL_COLUMNS)
    assert FT.header_problem(cols) is None
    assert FT.header_problem(cols[:39]) is None               # an older version: a prefix
    assert FT.header_problem(cols + ["a_newer_column"]) is None
    assert "expected the columns participant, session" in FT.header_problem(["x"] + cols)
    assert FT.missing_columns(["participant", "trial"])[:2] == ["session", "phase"]
    p = tmp_path / "trials.csv"
    p.write_text(",".join(cols[:39]) + "\n")
    assert FT.read_header(p) == cols[:39]
    p.write_text("when,what\n")
    with pytest.raises(FormatError, match=r"trials.csv: the header is not the one `vrc session"):
        FT.read_header(p)
