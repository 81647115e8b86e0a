"""The standings of a set of games (the paper's Table 1): the teams' objective skill.

Three points a win, one a draw. Ranks: points, then goal difference, then goals scored, then
the team name (so the order is always defined and reproducible).
"""
from __future__ import annotations

import pandas as pd

from stimuli.game import Game

COLUMNS = ["rank", "team", "games", "wins", "draws", "losses", "goals_for", "goals_against",
           "goal_diff", "points"]


def game_result(game: Game) -> tuple[str | None, str | None, int, int]:
    left, right = game.team_names
    gl, gr = game.final_score
    return left, right, gl, gr


def standings(games, *, win_points: int = 3, draw_points: int = 1) -> pd.DataFrame:
    """Table of every team that played in ``games``.

    Parameters
    ----------
    games : iterable of Game
        Games whose two teams both connected (a side named ``null`` or missing is left out,
        it has no opponent to be ranked against).

    Returns
    -------
    pandas.DataFrame
        One row per team with the columns of :data:`COLUMNS`, best first (rank 1).

    Examples
    --------
    >>> from stimuli.rcg import read_game                                 # doctest: +SKIP
    >>> standings([read_game(p) for p in paths])[["rank", "team", "points"]]  # doctest: +SKIP
    """
    rows: dict[str, dict] = {}

    def row(team):
        return rows.setdefault(team, {"team": team, "games": 0, "wins": 0, "draws": 0, "losses": 0,
                                      "goals_for": 0, "goals_against": 0})

    for g in games:
        left, right, gl, gr = game_result(g)
        if left is None or right is None:
            continue
        for team, gf, ga in ((left, gl, gr), (right, gr, gl)):
            r = row(team)
            r["games"] += 1
            r["goals_for"] += gf
            r["goals_against"] += ga
            r["wins" if gf > ga else "losses" if gf < ga else "draws"] += 1
    table = pd.DataFrame(list(rows.values()), columns=COLUMNS[1:-2])
    if table.empty:
        return pd.DataFrame(columns=COLUMNS)
    table["goal_diff"] = table["goals_for"] - table["goals_against"]
    table["points"] = win_points * table["wins"] + draw_points * table["draws"]
    table = table.sort_values(["points", "goal_diff", "goals_for", "team"],
                              ascending=[False, False, False, True], kind="mergesort")
    table.insert(0, "rank", range(1, len(table) + 1))
    return table.reset_index(drop=True)[COLUMNS]
