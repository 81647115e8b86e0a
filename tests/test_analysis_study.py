"""analysis.study: the analysis takes the design from the data (session.json, the manifest),
and data from before study files still load as the paper's design."""
from __future__ import annotations

import json

import pytest

from analysis.errors import AnalysisError
from analysis.load import load_trials, read_teams_csv
from analysis.simulate import simulate_sessions
from analysis.study import grade_range, paper_study, study_for_file, study_of_manifest_file

STUDY = {"name": "t", "conditions": [{"name": "still", "run": False, "kick": False},
                                     {"name": "moving", "run": True, "kick": True},
                                     {"name": "top", "run": True, "kick": True, "camera": "top"}],
         "session": {"grade_min": 1, "grade_max": 7}}


@pytest.fixture()
def ranks(tmp_path):
    p = tmp_path / "teams.csv"
    p.write_text("team,rank\nA1,1\nB2,2\nC3,3\nD4,4\n")
    return read_teams_csv(p)


def test_old_data_mean_the_papers_design(tmp_path, ranks):
    simulate_sessions(tmp_path / "d", 2, ranks, seed=3)
    info = json.loads((tmp_path / "d" / "sim01" / "session.json").read_text())
    assert "study" not in info                       # as written before study files
    st, src = study_for_file(tmp_path / "d" / "sim01" / "trials.csv")
    assert st == paper_study() and "paper" in src
    data = load_trials(tmp_path / "d", ranks)
    assert list(data.trials["condition"].cat.categories) == ["none", "run", "kick", "both"]


def test_the_sessions_study_gives_conditions_and_grade_scale(tmp_path, ranks):
    simulate_sessions(tmp_path / "d", 3, ranks, seed=4, study=STUDY)
    path = tmp_path / "d" / "sim02" / "trials.csv"
    st, src = study_for_file(path)
    assert src.endswith("session.json") and [c["name"] for c in st["conditions"]] == \
        ["still", "moving", "top"]
    assert grade_range(st) == (1.0, 7.0)
    data = load_trials(tmp_path / "d", ranks)
    t = data.trials
    assert list(t["condition"].cat.categories) == ["still", "moving", "top"]
    assert len(t) == 3 * 12 * 3 and t["grade_a"].between(1, 7).all()
    # a grade outside the study's scale, or a condition it does not have, stops the load
    text = path.read_text().splitlines()
    head = text[0].split(",")
    row = text[-1].split(",")
    row[head.index("grade_a")] = "9"
    path.write_text("\n".join(text[:-1] + [",".join(row)]) + "\n")
    with pytest.raises(AnalysisError, match=r"grade_a = '9'; expected a (whole )?number from 1 to 7"):
        load_trials(tmp_path / "d", ranks)
    row[head.index("grade_a")] = "3"
    row[head.index("condition")] = "none"
    path.write_text("\n".join(text[:-1] + [",".join(row)]) + "\n")
    with pytest.raises(AnalysisError, match="unknown condition 'none'; expected one of still, "
                                            "moving, top"):
        load_trials(tmp_path / "d", ranks)


def test_the_manifest_gives_the_study_when_the_session_has_none(tmp_path):
    man = tmp_path / "manifest.json"
    man.write_text(json.dumps({"settings": {"study": STUDY}}))
    assert study_of_manifest_file(man)[0] == STUDY
    man.write_text(json.dumps({"settings": {"conditions": ["none", "both"]}}))
    st, src = study_of_manifest_file(man)
    assert [c["name"] for c in st["conditions"]] == ["none", "both"] and "conditions" in src
    (tmp_path / "P1").mkdir()
    assert study_for_file(tmp_path / "P1" / "trials.csv", man)[0] == st
    bad = dict(STUDY, conditions=STUDY["conditions"] + [{"name": "top"}])
    (tmp_path / "P1" / "session.json").write_text(json.dumps({"study": bad}))
    with pytest.raises(AnalysisError, match=r"session.json: the study names a condition twice"):
        study_for_file(tmp_path / "P1" / "trials.csv", man)
