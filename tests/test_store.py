"""experiment.store: durable appends, no overwriting, crash repair, BIDS output."""
from __future__ import annotations

import csv
import json

import pytest

from experiment.errors import SessionError
from experiment.store import TRIAL_COLUMNS, SessionStore, bids_sidecar, write_json_atomic


def _row(trial, **kw):
    row = {c: "" for c in TRIAL_COLUMNS}
    row.update(participant="P01", session="1", trial=trial, phase="main", choice="A",
               grade_a=7, grade_b=5, reviews=0, team_a="Sopra1, the best", team_b='Kris"let')
    row.update(kw)
    return row


def test_create_refuses_existing(tmp_path):
    st = SessionStore(tmp_path / "P01")
    st.create()
    st.append_trial(_row(1))
    before = st.trials_path.read_bytes()
    with pytest.raises(SessionError, match="already has data"):
        SessionStore(tmp_path / "P01").create()
    assert st.trials_path.read_bytes() == before


def test_append_and_read_back(tmp_path):
    st = SessionStore(tmp_path / "P01")
    st.create()
    for t in (1, 2, 3):
        st.append_trial(_row(t))
    rows = st.read_trials()
    assert [r["trial"] for r in rows] == ["1", "2", "3"]
    assert rows[0]["team_a"] == "Sopra1, the best" and rows[0]["team_b"] == 'Kris"let'
    assert st.completed_trials() == {1, 2, 3}
    with pytest.raises(ValueError):
        st.append_trial({"trial": 4})


def test_resume_of_a_session_started_by_an_older_version(tmp_path):
    """Files whose header is an older version's (a prefix of today's columns) stay one table:
    rows read back with the newer columns empty, new rows carry the file's columns only."""
    from experiment.store import FRAME_COLUMNS
    folder = tmp_path / "P01"
    folder.mkdir()
    old_t, old_f = TRIAL_COLUMNS[:36], FRAME_COLUMNS[:9]      # before frames_late / late
    st = SessionStore(folder)
    st.trials_path.write_text(",".join(old_t) + "\n" + ",".join(
        str(_row(1)[c]) if c not in ("team_a", "team_b") else "x" for c in old_t) + "\n")
    st.frames_path.write_text(",".join(old_f) + "\n")
    assert st.read_trials()[0]["frames_late"] == "" and st.completed_trials() == {1}
    st.append_trial(_row(2, frames_late=3))
    st.append_frames([{c: 0 for c in FRAME_COLUMNS}])
    with open(st.trials_path, newline="") as fh:
        table = list(csv.reader(fh))
    assert {len(r) for r in table} == {len(old_t)} and table[2][2] == "2"
    assert {len(line.split(",")) for line in st.frames_path.read_text().splitlines()} == {9}
    assert [r["trial"] for r in st.read_trials()] == ["1", "2"]
    st.trials_path.write_text("participant,trial,colour\n")
    with pytest.raises(SessionError, match="line 1: unexpected header"):
        st.read_trials()


def test_repair_cuts_partial_row(tmp_path):
    st = SessionStore(tmp_path / "P01")
    st.create()
    st.append_trial(_row(1))
    with open(st.trials_path, "ab") as fh:      # what a kill in the middle of a write leaves
        fh.write(b"P01,1,2,main,3,s0")
    assert st.completed_trials() == {1}
    note = st.repair()
    assert "trials.csv" in note
    assert st.trials_path.read_bytes().endswith(b"\n")
    assert (tmp_path / "P01" / "trials.csv.partial").read_bytes() == b"P01,1,2,main,3,s0\n"
    st.append_trial(_row(2))
    assert st.completed_trials() == {1, 2}
    assert st.repair() is None


def test_json_atomic_and_bids(tmp_path):
    st = SessionStore(tmp_path / "P01")
    st.create()
    st.append_trial(_row(1, rt_choice_s="1.5"))
    write_json_atomic(st.session_path, {"a": 1})
    write_json_atomic(st.session_path, {"a": 2})
    assert json.loads(st.session_path.read_text()) == {"a": 2}
    assert not list((tmp_path / "P01").glob("*.tmp"))
    tsv = st.write_bids("P01", "1")
    assert tsv.name == "sub-P01_task-skill_beh.tsv"
    rows = list(csv.DictReader(open(tsv), delimiter="\t"))
    assert rows[0]["grade_a"] == "7" and rows[0]["clip_onset_s"] == "n/a"
    side = json.loads(tsv.with_suffix(".json").read_text())
    assert side == bids_sidecar("1") and all(c in side for c in TRIAL_COLUMNS)


def test_docs_explain_every_column():
    from pathlib import Path

    from experiment.store import FRAME_COLUMNS
    doc = (Path(__file__).resolve().parents[1] / "docs" / "trials.md").read_text()
    missing = [c for c in TRIAL_COLUMNS + FRAME_COLUMNS if f"| `{c}` |" not in doc]
    assert not missing, f"docs/trials.md lacks {missing}"


def test_text_cells_are_escaped_against_formula_injection(tmp_path):
    """OWASP's CSV injection rule (issue 27): a text cell beginning with = + - @ gets a leading
    quote in trials.csv and the BIDS copy; statistics (a negative number) stay numbers; the
    store reads the values back exactly, and an older, unescaped file still loads."""
    st = SessionStore(tmp_path / "P01")
    st.create()
    st.append_trial(_row(1, session="=HYPERLINK(\"http://x\")", team_a="+Sopra1", team_b="-Kris",
                         device_choice="@SUM(A1)", stimulus_file="'quoted", rt_choice_s="-0.5000",
                         clip_onset_s="-1.25"))
    with open(st.trials_path, newline="") as fh:
        raw = list(csv.DictReader(fh))[0]
    assert raw["session"] == "'=HYPERLINK(\"http://x\")" and raw["team_a"] == "'+Sopra1"
    assert raw["team_b"] == "'-Kris" and raw["device_choice"] == "'@SUM(A1)"
    assert raw["stimulus_file"] == "''quoted"
    assert raw["rt_choice_s"] == "-0.5000" and raw["clip_onset_s"] == "-1.25"   # numbers
    back = st.read_trials()[0]
    assert back["session"] == "=HYPERLINK(\"http://x\")" and back["team_b"] == "-Kris"
    assert back["device_choice"] == "@SUM(A1)" and back["stimulus_file"] == "'quoted"
    assert back["rt_choice_s"] == "-0.5000"
    tsv = st.write_bids("P01", "1").read_text().splitlines()
    cells = dict(zip(tsv[0].split("\t"), tsv[1].split("\t")))
    assert cells["session"].startswith("'=") and cells["team_b"] == "'-Kris"
    assert cells["clip_onset_s"] == "-1.25"
    old = SessionStore(tmp_path / "OLD")
    old.folder.mkdir()
    header = ",".join(TRIAL_COLUMNS[:20])
    old.trials_path.write_text(header + "\n" + ",".join(
        ["P01", "-s", "1", "main"] + [""] * 16) + "\n")
    assert old.read_trials()[0]["session"] == "-s"


def test_check_rows_refuses_what_a_resume_cannot_trust(tmp_path):
    """Each trial once, of the session's order, with its sequence and condition, in order."""
    order = [{"trial": t, "phase": "main", "sequence_id": f"s0{t}", "condition": "none"}
             for t in (1, 2, 3)]
    st = SessionStore(tmp_path / "P01")
    st.create()
    st.append_trial(_row(1, sequence_id="s01", condition="none"))
    st.append_trial(_row(2, sequence_id="s02", condition="none"))
    st.check_rows(order)
    cases = [(_row(2, sequence_id="s02", condition="none"), "line 4: trial 2 is there twice"),
             (_row(9, sequence_id="s09", condition="none"), "line 4: trial 9 is not in this"),
             (_row(3, sequence_id="s01", condition="none"), "line 4: trial 3 has sequence_id 's01'"),
             (_row(3, sequence_id="s03", condition="kick"), "line 4: trial 3 has condition"),
             (_row(3, sequence_id="s03", condition="none", phase="practice"), "has phase")]
    good = st.trials_path.read_bytes()
    for row, msg in cases:
        st.trials_path.write_bytes(good)
        st.append_trial(row)
        with pytest.raises(SessionError, match=msg) as exc:
            st.check_rows(order)
        assert "remove the rows" in str(exc.value) and "--resume" in str(exc.value)
    lines = good.splitlines(keepends=True)
    st.trials_path.write_bytes(lines[0] + lines[2] + lines[1])
    with pytest.raises(SessionError, match="line 3: trial 1 comes after trial 2"):
        st.check_rows(order)
    st.trials_path.write_bytes(lines[0] + lines[2])
    with pytest.raises(SessionError, match="trial 1 has no row"):
        st.check_rows(order)
