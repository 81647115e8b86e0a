"""The vrc command line: every command explains itself; logs info/table on the bundled logs."""
import json
import subprocess
import sys

from vrc.cli import build_parser


def _vrc(*args):
    return subprocess.run([sys.executable, "-m", "vrc", *args], capture_output=True, text=True)


def test_every_command_has_help():
    parser = build_parser()
    top = next(a for a in parser._actions if a.dest == "command")
    assert {"logs"} <= set(top.choices)
    for name, sub in top.choices.items():
        assert sub.format_help().strip()
        groups = [a for a in sub._actions if getattr(a, "dest", "") == "subcommand"]
        for g in groups:
            for cname, csub in g.choices.items():
                text = csub.format_help()
                assert "usage:" in text and len(text) > 80, (name, cname)
    r = _vrc("--help")
    assert r.returncode == 0 and "logs" in r.stdout


def test_the_command_line_loads_no_library_before_the_command_runs():
    """Building the parser (every command's options) loads no NumPy, pandas, SciPy, PsychoPy,
    moderngl or PyAV: each `vrc` process, `vrc logs info` of a whole game included (issue 25:
    under 1.5 s), pays only for what its own command needs."""
    code = ("import sys; from vrc.cli import build_parser; build_parser(); "
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    loaded = set(r.stdout.split())
    assert not loaded & {"numpy", "pandas", "scipy", "psychopy", "pyglet", "moderngl", "av",
                         "matplotlib", "statsmodels"}, loaded


def test_logs_info_json_keys(data_logs):
    r = _vrc("logs", "info", "--json", *map(str, sorted(data_logs.glob("*.rcg.gz"))[:2]))
    assert r.returncode == 0, r.stderr
    objs = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(objs) == 2
    for o in objs:
        for key in ("version", "teams", "score", "last_cycle", "frames", "goals", "kicks"):
            assert key in o
        assert len(o["goals"]) == sum(o["score"])
        assert set(o["kicks"]) == {"l", "r"}
    assert objs[0]["teams"] == ["Chaser", "Zoner"] and objs[0]["score"] == [6, 32]


def test_logs_table_csv(data_logs, tmp_path):
    r = _vrc("logs", "table", "--csv", *map(str, sorted(data_logs.glob("*.rcg.gz"))))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("rank,team,games,wins,draws,losses,goals_for,goals_against")
    assert [l.split(",")[1] for l in lines[1:]] == ["HELIOS_base", "Passer", "Zoner", "Chaser"]


def test_logs_table_of_a_one_team_log_is_a_user_error(shared_logs, data_logs):
    """Issue 27: exit 2 (a user error) with one line saying why, not exit 1."""
    one_team = next((shared_logs / "hitsz-robocup2d").glob("*-vs-null.rcg.gz"))
    r = _vrc("logs", "table", str(one_team))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"vrc: error: {one_team}: the log names only one team (HELIOS_base;")
    assert "nothing to rank" in r.stderr and r.stdout == ""
    # with a good log beside it the one-team log is left out with a note, as before
    good = sorted(data_logs.glob("*.rcg.gz"))[0]
    r = _vrc("logs", "table", "--csv", str(one_team), str(good))
    assert r.returncode == 0 and f"note: {one_team}: the log names only one team" in r.stderr


def test_bad_file_is_one_clean_line(tmp_path):
    p = tmp_path / "x.rcg"
    p.write_bytes(b"\x00garbage")
    r = _vrc("logs", "info", str(p))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "x.rcg:1:" in r.stderr
