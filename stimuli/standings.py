"""The standings of a set of games (the paper's Table 1): the teams' objective skill.

Three points a win, one a draw. Ranks: points, then goal difference, then goals scored, then
the team name (so the order is always defined and reproducible). Each distinct game counts once:
the same game given twice (a copy under another name, a .rcg beside its .rcg.gz, another log
format of it) is recognised by its content or by its teams, score, goal cycles and length, and
named in ``table.attrs["duplicates"]``.
"""
from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd

from stimuli.game import Game

COLUMNS = ["rank", "team", "games", "wins", "draws", "losses", "goals_for", "goals_against",
           "goal_diff", "points"]


def game_result(game: Game) -> tuple[str | None, str | None, int, int]:
    left, right = game.team_names
    gl, gr = game.final_score
    return left, right, gl, gr


def unranked_reason(game: Game) -> str | None:
    """Why a game cannot be ranked ("the log names only one team (X)", ...), or None."""
    names = [n for n in tuple(game.team_names or ()) if n and n != "null"]
    if len(names) == 2 and names[0] != names[1]:
        return None
    if not names:
        return "the log names no teams"
    if len(names) == 1:
        return (f"the log names only one team ({names[0]}; the other side is empty), so the "
                f"game has no opponent to rank against")
    return f"the log names the same team {names[0]!r} on both sides"


def game_digest(game: Game) -> str:
    """sha256 of what was played (cycles, ball and player positions), whatever the file."""
    h = hashlib.sha256()
    for arr in (game.time, game.ball, game.pos):
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def game_identity(game: Game) -> tuple:
    """The teams, final score, goal cycles and last cycle: equal for two logs of one game."""
    goals = tuple((int(g["time"]), str(g["side"])) for g in game.goals)
    return (tuple(game.team_names), tuple(game.final_score), goals, game.last_cycle)


def distinct_games(games) -> tuple[list[Game], list[tuple[str, str]]]:
    """The games with every repeat of a game left out, and ``(repeat, first)`` file pairs."""
    first_by: dict = {}
    keep, dups = [], []
    for g in games:
        keys = (("content", game_digest(g)), ("result", game_identity(g)))
        seen = next((first_by[k] for k in keys if k in first_by), None)
        if seen is not None:
            dups.append((str(g.path), str(seen.path)))
            continue
        for k in keys:
            first_by[k] = g
        keep.append(g)
    return keep, dups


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
        One row per team with the columns of :data:`COLUMNS`, best first (rank 1);
        ``attrs["duplicates"]`` lists ``(file, same game as file)`` for games counted once.

    Examples
    --------
    >>> from stimuli.rcg import read_game                                 # doctest: +SKIP
    >>> standings([read_game(p) for p in paths])[["rank", "team", "points"]]  # doctest: +SKIP
    """
    rows: dict[str, dict] = {}

    def row(team):
        return rows.setdefault(team, {"team": team, "games": 0, "wins": 0, "draws": 0, "losses": 0,
                                      "goals_for": 0, "goals_against": 0})

    games, dups = distinct_games(games)
    for g in games:
        left, right, gl, gr = game_result(g)
        if unranked_reason(g) is not None:
            continue
        for team, gf, ga in ((left, gl, gr), (right, gr, gl)):
            r = row(team)
            r["games"] += 1
            r["goals_for"] += gf
            r["goals_against"] += ga
            r["wins" if gf > ga else "losses" if gf < ga else "draws"] += 1
    table = pd.DataFrame(list(rows.values()), columns=COLUMNS[1:-2])
    if table.empty:
        empty = pd.DataFrame(columns=COLUMNS)
        empty.attrs["duplicates"] = dups
        return empty
    table["goal_diff"] = table["goals_for"] - table["goals_against"]
    table["points"] = win_points * table["wins"] + draw_points * table["draws"]
    table = table.sort_values(["points", "goal_diff", "goals_for", "team"],
                              ascending=[False, False, False, True], kind="mergesort")
    table.insert(0, "rank", range(1, len(table) + 1))
    table = table.reset_index(drop=True)[COLUMNS]
    table.attrs["duplicates"] = dups
    return table
