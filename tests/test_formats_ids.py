"""formats.ids: participant IDs that can name a folder on every lab computer (lab and online)."""
from formats.ids import case_twin, participant_id_problem, reserved_name_problem


def test_reserved_names_and_case_twins(tmp_path):
    data = tmp_path / "data"
    (data / "PAB").mkdir(parents=True)
    for pid in ("CON", "prn", "Aux", "NUL", "com1", "COM9", "lpt1", "LPT9", "nul.txt", "Con.tsv"):
        assert "Windows reserves" in participant_id_problem(data, pid), pid
        assert reserved_name_problem(pid) == participant_id_problem(data, pid)
    for pid in ("CONX", "COM10", "LPT", "P01", "PAB", "nully"):
        assert participant_id_problem(data, pid) is None, pid
    assert "PAB already exists" in participant_id_problem(data, "pAb")
    assert f"{data / 'PAB'} already exists" in participant_id_problem(data, "pab")
    assert "--participant PAB" in participant_id_problem(data, "pab")


def test_case_twin_reads_the_folder(tmp_path):
    assert case_twin(tmp_path / "missing", "p01") is None
    (tmp_path / "P01").mkdir()
    (tmp_path / "other").mkdir()
    assert case_twin(tmp_path, "p01") == "P01"
    assert case_twin(tmp_path, "P01") is None              # the folder itself is no twin
    assert case_twin(tmp_path, "OTHER") == "other"
