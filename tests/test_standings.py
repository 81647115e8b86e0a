"""Standings of the bundled round robin against the table in ../shared/logs/rcssserver-5v5/README.md."""
import re

from stimuli.rcg import read_games
from stimuli.standings import standings


def test_round_robin_table_matches_readme(data_logs, shared_logs):
    table = standings(read_games(sorted(data_logs.glob("g0[1-6]_*.rcg.gz"))))
    assert list(table["team"]) == ["HELIOS_base", "Passer", "Zoner", "Chaser"]
    assert list(table["rank"]) == [1, 2, 3, 4]
    readme = (shared_logs / "rcssserver-5v5" / "README.md").read_text()
    for team, points, gf, ga in re.findall(r"^\| (\w+) \| (\d+) \| (\d+) \| (\d+) \|$", readme, re.M):
        row = table.set_index("team").loc[team]
        assert (row.points, row.goals_for, row.goals_against) == (int(points), int(gf), int(ga))
        assert row.games == 3 and row.wins + row.draws + row.losses == 3


def test_null_team_and_empty(shared_logs):
    g = read_games([next((shared_logs / "hitsz-robocup2d").glob("*.rcg.gz"))])
    assert standings(g).empty  # a game against nobody ranks nobody
    assert standings([]).empty


def test_the_same_game_twice_counts_once_and_is_named(data_logs, tmp_path):
    import gzip
    import shutil
    import subprocess
    import sys
    logs = sorted(data_logs.glob("g0[1-6]_*.rcg.gz"))
    copy = tmp_path / "renamed_copy.rcg.gz"
    shutil.copyfile(logs[0], copy)
    plain = tmp_path / "unpacked.rcg"
    plain.write_bytes(gzip.decompress(logs[0].read_bytes()))
    once = standings(read_games(logs))
    twice = standings(read_games(logs + [copy, plain]))
    assert twice.drop(columns=[]).equals(once)
    assert twice.attrs["duplicates"] == [(str(copy), str(logs[0])), (str(plain), str(logs[0]))]
    res = subprocess.run([sys.executable, "-m", "vrc", "logs", "table", *map(str, logs),
                          str(copy)], capture_output=True, text=True)
    assert res.returncode == 0
    assert f"note: {copy}: the same game as {logs[0]}; counted once" in res.stderr
    assert "Chaser      3" in res.stdout             # 3 games, not 4


def test_a_log_naming_one_team_says_so(shared_logs):
    import subprocess
    import sys
    from stimuli.standings import unranked_reason
    log = next((shared_logs / "hitsz-robocup2d").glob("*-vs-null.rcg.gz"))
    assert unranked_reason(read_games([log])[0]).startswith(
        "the log names only one team (HELIOS_base;")
    res = subprocess.run([sys.executable, "-m", "vrc", "logs", "table", str(log)],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "names only one team (HELIOS_base" in res.stderr   # a user error
    assert "names no teams" not in res.stderr
