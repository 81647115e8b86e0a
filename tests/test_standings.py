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
