"""formats.manifest: one reader and one JSON Schema validator of manifest.json, used by
``vrc stimuli verify`` (stimuli.stimset.verify) and the session's check (experiment.stimset);
and formats.session's schema of session.json."""
from __future__ import annotations

import json
import re

import pytest

from experiment import stimset as ES
from formats import manifest as FM
from formats.errors import FormatError
from formats.session import read_session, session_problems
from stimuli.stimset import manifest as M
from stimset_fixture import make_synthetic_set


def _manifest():
    clip = {"file": "videos/s01_none.mp4", "sequence_id": "s01", "condition": "none",
            "frames": 40, "fps": 20, "width": 64, "height": 36, "duration_s": 2.0,
            "sha256": "0" * 64}
    seq = {"sequence_id": "s01", "attacker": "B", "defender": "A", "attacker_rank": 2,
           "defender_rank": 1}
    return {"format": FM.FORMAT, "format_version": FM.FORMAT_VERSION, "settings": {"cycles": 20},
            "sequences": [seq], "clips": [clip]}


def test_the_parts_read_the_manifests_keys_from_formats():
    assert ES.FORMAT == M.FORMAT == FM.FORMAT and ES.FORMAT_VERSION == M.FORMAT_VERSION
    assert set(ES._CLIP_KEYS) <= set(M.CLIP_KEYS)
    derived = {"defender_side", "team_a", "team_b"}       # added by manifest.sequences()
    assert set(ES._SEQ_KEYS) <= set(M.SEQUENCE_KEYS) | derived
    # analysis.load reads teams (team, rank) and sequences (sequence_id, attacker, defender)
    assert {"team", "rank"} <= set(M.TEAM_KEYS)
    assert {"sequence_id", "attacker", "defender"} <= set(M.SEQUENCE_KEYS)


def test_a_sound_manifest_and_newer_keys_pass():
    m = _manifest()
    assert FM.manifest_problems(m).problems == []
    # formats only gain keys: a newer build's keys (a clip's level, anything) still load
    m["clips"][0].update(level=0.5, detail=0.5, speed={"x": 1})
    m["new_top_level"] = [1, 2]
    m["settings"]["new"] = True
    assert FM.manifest_problems(m).problems == []
    assert FM.validate_manifest(m) is m


@pytest.mark.parametrize("change, line", [
    (lambda m: m["clips"][0].update(frames="forty"),
     "manifest.json: clips[0] (videos/s01_none.mp4): 'frames' is 'forty', expected a whole "
     "number > 0"),
    (lambda m: m["clips"][0].update(fps=0),
     "manifest.json: clips[0] (videos/s01_none.mp4): 'fps' is 0, expected a number > 0"),
    (lambda m: m["clips"][0].update(detail=2),
     "manifest.json: clips[0] (videos/s01_none.mp4): 'detail' is 2, expected a number 0 ... 1"),
    (lambda m: m["clips"][0].update(level="high"),
     "manifest.json: clips[0] (videos/s01_none.mp4): 'level' is 'high', expected a number (the "
     "clip's level on the axis)"),
    (lambda m: m["clips"][0].pop("sha256"),
     "manifest.json: clips[0] (videos/s01_none.mp4) lacks sha256"),
    (lambda m: m["sequences"][0].pop("attacker_rank"),
     "manifest.json: sequences[0] lacks attacker_rank"),
    (lambda m: m["settings"].update(cycles=1.5),
     "manifest.json: settings.cycles is 1.5, expected a whole number > 0"),
    (lambda m: m.update(clips={}), "manifest.json: clips is {}, expected a list of clips"),
])
def test_each_problem_is_one_line(change, line):
    m = _manifest()
    change(m)
    checked = FM.manifest_problems(m)
    assert checked.problems == [line]
    with pytest.raises(FormatError, match="^" + re.escape(line)):
        FM.validate_manifest(m)


def test_the_reader_names_the_file(tmp_path):
    p = tmp_path / "manifest.json"
    with pytest.raises(FormatError, match="manifest.json: missing"):
        FM.read_manifest(p)
    p.write_text('{"format": "vrc-stimulus-set",\n "format_version": 1,,}')
    with pytest.raises(FormatError, match="line 2: not valid JSON"):
        FM.read_manifest(tmp_path)
    p.write_text('{"format": "something-else"}')
    with pytest.raises(FormatError, match="expected 'vrc-stimulus-set'"):
        FM.read_manifest(p)
    p.write_text(json.dumps(_manifest()))
    m, raw = FM.read_manifest(tmp_path)
    assert m == _manifest() and raw == p.read_bytes()


def test_both_validators_report_the_same_structural_line(tmp_path):
    folder = make_synthetic_set(tmp_path / "set", frames=4)
    m = json.loads((folder / "manifest.json").read_text())
    m["clips"][1]["width"] = -3
    (folder / "manifest.json").write_text(json.dumps(m))
    want = f"{folder / 'manifest.json'}: clips[1] ({m['clips'][1]['file']}): 'width' is -3, " \
           "expected a whole number > 0"
    assert want in ES.verify_stimulus_set(folder)
    from stimuli.stimset.verify import verify_stimulus_set
    assert want in verify_stimulus_set(folder, check_hashes=False)


def test_session_json_schema(tmp_path):
    d = {"format": "vrc-session", "format_version": 1, "participant": "P01", "runs": [],
         "trial_order": [], "study": {"conditions": [{"name": "none"}]}, "newer": 1}
    assert session_problems(d) == []
    assert session_problems({"participant": "sim01", "seed": 3, "simulated": True}) == []
    assert session_problems({"participant": "", "runs": {}}) == [
        "session.json: participant is '', expected a participant ID",
        "session.json: runs is {}, expected a list of runs"]
    p = tmp_path / "session.json"
    p.write_text(json.dumps(dict(d, format_version=2)))
    with pytest.raises(FormatError, match=r"session.json: format_version is 2, expected 1"):
        read_session(p)
