"""The log reader on input that is not a log (issue 15): bounded reads, one line naming the
file and the place, never a traceback."""
from __future__ import annotations

import gzip
import subprocess
import sys
from pathlib import Path

import pytest

from stimuli.errors import LogError
from stimuli.rcg import read_game

ROOT = Path(__file__).resolve().parents[1]


def _vrc(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "vrc", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_dev_zero_is_refused_after_a_few_bytes():
    # an unbounded read would run until memory is gone; the timeout would fail this test
    res = _vrc("logs", "info", "/dev/zero", timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.startswith("vrc: error: /dev/zero:1: not an rcssserver game log")


def test_a_directory_is_named_as_one(tmp_path):
    for cmd in (("logs", "info"), ("logs", "table")):
        res = _vrc(*cmd, tmp_path)
        assert res.returncode == 2 and f"{tmp_path}: is a directory" in res.stderr
        assert "no such" not in res.stderr


@pytest.fixture(scope="module")
def last_show(data_logs, tmp_path_factory):
    """The first game's text up to (and with) its last show line, which ends the file."""
    lines = gzip.decompress((data_logs / "g01_Chaser_6-vs-Zoner_32.rcg.gz").read_bytes()
                            ).decode().split("\n")
    k = max(i for i, ln in enumerate(lines) if ln.startswith("(show "))
    return lines[:k + 1]


def test_a_complete_but_malformed_last_line_is_not_called_cut(last_show, tmp_path):
    bad = last_show[-1].replace("((b) ", "((b) x", 1)
    path = tmp_path / "malformed.rcg"
    path.write_text("\n".join(last_show[:-1] + [bad]) + "\n")
    with pytest.raises(LogError) as exc:
        read_game(path, cache=False)
    assert exc.value.line == len(last_show) and "cut" not in str(exc.value)
    assert "expected '(show TIME" in str(exc.value)


def test_a_cut_last_line_is_called_cut(last_show, tmp_path):
    path = tmp_path / "cut.rcg"
    path.write_text("\n".join(last_show[:-1] + [last_show[-1][: len(last_show[-1]) // 2]]))
    with pytest.raises(LogError, match="the last line is cut") as exc:
        read_game(path, cache=False)
    assert exc.value.line == len(last_show)
    assert read_game(path, cache=False, lenient=True).skipped_lines == 1
