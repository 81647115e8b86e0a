"""experiment.stimset: reading and verifying a stimulus set (real MP4 files, real hashes)."""
from __future__ import annotations

import json

import pytest

from experiment.errors import SessionError
from experiment.stimset import load_stimulus_set, sha256_file, verify_stimulus_set
from stimset_fixture import make_synthetic_set


@pytest.fixture(scope="module")
def synthetic_set(tmp_path_factory):
    return make_synthetic_set(tmp_path_factory.mktemp("set") / "stim", n_sequences=2, frames=10)


def _copy(src, dst):
    import shutil
    shutil.copytree(src, dst)
    return dst


def test_good_set_loads(synthetic_set):
    sset = load_stimulus_set(synthetic_set)
    assert len(sset.clips) == 8
    man = json.loads((synthetic_set / "manifest.json").read_text())
    seq = {s["sequence_id"]: s for s in man["sequences"]}
    for c in sset.clips:
        assert c.path.is_file() and sha256_file(c.path) == c.sha256
        # team A is the defending team, team B the attackers (the agreed naming)
        assert c.team_a == seq[c.sequence_id]["defender"]
        assert c.team_b == seq[c.sequence_id]["attacker"]
        assert c.rank_a == seq[c.sequence_id]["defender_rank"]
    assert sset.n_teams == 4
    assert verify_stimulus_set(synthetic_set) == []


def test_damaged_clip_is_named(synthetic_set, tmp_path):
    d = _copy(synthetic_set, tmp_path / "s")
    clip = d / "videos" / "s02_kick.mp4"
    with open(clip, "ab") as fh:
        fh.write(b"\0")
    problems = verify_stimulus_set(d)
    assert len(problems) == 1 and "s02_kick.mp4" in problems[0] and "sha256" in problems[0]
    with pytest.raises(SessionError, match="s02_kick.mp4"):
        load_stimulus_set(d)


def test_missing_clip_and_bad_manifest(synthetic_set, tmp_path):
    d = _copy(synthetic_set, tmp_path / "s")
    (d / "videos" / "s01_none.mp4").unlink()
    assert any("s01_none.mp4" in p and "missing" in p for p in verify_stimulus_set(d))
    (d / "manifest.json").write_text('{"format": "vrc-stimulus-set",\n "format_version": 1,,}')
    (problem,) = verify_stimulus_set(d)
    assert "line 2" in problem and "manifest.json" in problem
    (d / "manifest.json").write_text('{"format": "something-else"}')
    assert "expected 'vrc-stimulus-set'" in verify_stimulus_set(d)[0]
    assert "missing" in verify_stimulus_set(tmp_path / "nowhere")[0]
