"""The selector: one attack window for every ordered (attacker, defender) pair of teams.

Given the games of a competition, every window of every game is scored
(:func:`stimuli.attacks.windows.score_windows`). For each ordered pair the candidates are the
windows of the games where the two met, with the attacker attacking; they are ranked by

1. the same players on the field throughout (windows in which a player leaves or joins the
   field, a disconnect in a public log, come last; ``roster_changes`` in selection.csv counts
   the changes of the chosen window, and a warning says so),
2. ending in a goal by the attacker (goal windows first),
3. score (higher first),
4. log file name, then start cycle (earlier first), so ties are broken the same way each time.

Pairs are then served one at a time: first the pairs that have a goal window (two goal windows
never overlap: a window holds no goal before its last cycle), then the others, the most
constrained first (fewest candidates, then the lowest best score, then the team names). Each
takes its best candidate that does not overlap a window already taken in the same game. The
result only depends on the logs and the settings: the same input gives the same selection.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from stimuli.attacks import defaults
from stimuli.attacks.defaults import AttackSettings
from stimuli.attacks.windows import check_cycles, score_windows
from stimuli.errors import StimuliError
from stimuli.game import Game

#: Columns of :attr:`Selection.table`, in order (docs/selection.md explains each).
SELECTION_COLUMNS = [
    "sequence_id", "log", "start_cycle", "end_cycle", "attacker", "defender", "attacker_side",
    "ends_in_goal", "goal_cycle", "ball_progress_m", "score", "attacker_rank", "defender_rank",
    "counter_progress_m", "depth_m", "retreat_m", "territory_m", "penalty_entries", "shots",
    "kicks_attacker", "kicks_defender", "kick_share", "nearest_share", "stoppage_cycles",
    "roster_changes",
]


@dataclass
class Selection:
    """The chosen sequences, the team standings they were ranked with, and the warnings.

    Attributes
    ----------
    table
        One row per sequence, columns :data:`SELECTION_COLUMNS`, ordered by attacker rank,
        then defender rank (``sequence_id`` s01, s02, ... in that order).
    standings
        :func:`stimuli.standings.standings` of the same games.
    warnings
        One readable line per ordered pair without a usable window (and similar problems).
    cycles
        The window length in simulation cycles.
    settings
        The :class:`AttackSettings` used.
    """

    table: pd.DataFrame
    standings: pd.DataFrame
    warnings: list = field(default_factory=list)
    cycles: int = defaults.CYCLES
    settings: AttackSettings = field(default_factory=AttackSettings)

    def to_dict(self) -> dict:
        """Plain JSON-ready dict: settings, standings, sequences, warnings."""
        return {
            "cycles": self.cycles,
            "settings": self.settings.as_dict(),
            "standings": _records(self.standings),
            "sequences": _records(self.table),
            "warnings": list(self.warnings),
        }

    def write_csv(self, path) -> Path:
        path = Path(path)
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        self.table.to_csv(path, index=False)
        return path


def _records(df: pd.DataFrame) -> list[dict]:
    out = []
    for row in df.to_dict(orient="records"):
        out.append({k: (v.item() if isinstance(v, np.generic) else v) for k, v in row.items()})
    return out


def _as_games(games) -> list[Game]:
    from stimuli.rcg import read_game  # late: the reader is only needed for paths

    out = []
    for g in games:
        out.append(g if isinstance(g, Game) else read_game(g))
    if not out:
        raise StimuliError("no games given: expected at least one game log")
    return out


def _named(game: Game) -> bool:
    names = tuple(game.team_names or ())
    return len(names) == 2 and all(names) and names[0] != names[1]


def _overlaps(a_start: int, a_end: int, taken: list[tuple[int, int]]) -> bool:
    return any(a_start < e and s < a_end for s, e in taken)


def select_sequences(games, cycles: int = defaults.CYCLES,
                     settings: AttackSettings | None = None, per_pair: int = 1) -> Selection:
    """Pick the best attack window for every ordered pair of teams in ``games``.

    Parameters
    ----------
    games
        :class:`stimuli.game.Game` objects or paths of game logs (read with
        :func:`stimuli.rcg.read_game`).
    cycles
        Window length in simulation cycles (200 = 20 s).
    settings
        Weights and thresholds (:class:`AttackSettings` defaults when None).
    per_pair
        Sequences per ordered pair (a study's ``[sequences] per_pair``): picked in rounds, the
        first round exactly as with 1, so that no pair's later windows take another's first.

    Returns
    -------
    Selection
        ``n (n - 1)`` rows for ``n`` teams when every pair has a usable window; a missing pair
        gives a warning instead of a row.
    """
    from stimuli.standings import standings as _standings

    s = settings or AttackSettings()
    n = check_cycles(cycles)
    games = _as_games(games)
    _check_unique_logs(games)
    table = _standings(games)
    rank = dict(zip(table["team"], table["rank"]))
    teams = sorted(rank, key=lambda t: (rank[t], t))
    warnings: list[str] = []
    windows = _ranked_windows(_candidates(games, n, s, warnings))
    pairs = [(a, d) for a in teams for d in teams if a != d]
    todo = _serving_order(pairs, windows)
    warnings += _missing_pair_warnings(games, pairs, windows, n, s)
    chosen = _pick(todo, windows, int(per_pair), warnings)
    out = _selection_table(chosen, rank)
    return Selection(table=out, standings=table, warnings=warnings, cycles=n, settings=s)


def _check_unique_logs(games: list[Game]) -> None:
    """Refuse two games with the same log file name (sequences are identified by it).

    Parameters
    ----------
    games
        The games.

    Raises
    ------
    StimuliError
        Naming the file names given more than once.
    """
    logs = [Path(str(g.path)).name for g in games]
    dup = sorted({x for x in logs if logs.count(x) > 1})
    if dup:
        raise StimuliError(f"the same log file name is given twice: {', '.join(dup)}; "
                           "expected each game once (sequences are identified by the file name)")


def _candidates(games: list[Game], n: int, s: AttackSettings, warnings: list) -> pd.DataFrame:
    """The candidate windows of every game with two named teams.

    Parameters
    ----------
    games
        The games.
    n
        Window length in cycles.
    s
        The settings.
    warnings
        Gets one line per game skipped (unnamed teams) or too short.

    Returns
    -------
    pandas.DataFrame
        The rows of :func:`score_windows` marked ``candidate``, all games together.
    """
    from stimuli.standings import unranked_reason

    scored = []
    for g in games:
        if not _named(g):
            warnings.append(f"{Path(str(g.path)).name}: {unranked_reason(g)}; skipped")
            continue
        w = score_windows(g, n, s)
        if not len(w):
            warnings.append(f"{Path(str(g.path)).name}: shorter than {n} cycles; no window")
            continue
        scored.append(w[w["candidate"]])
    return (pd.concat(scored, ignore_index=True) if scored
            else pd.DataFrame(columns=["attacker", "defender"]))


def _ranked_windows(cands: pd.DataFrame) -> dict:
    """Every ordered pair's candidates, best first (the module docstring's order 1-4).

    Parameters
    ----------
    cands
        From :func:`_candidates`.

    Returns
    -------
    dict
        ``{(attacker, defender): DataFrame}`` sorted steady roster first, then goal windows,
        then score (higher first), then log name and start cycle.
    """
    ranked = {}
    for (a, d), grp in cands.groupby(["attacker", "defender"], sort=True):
        grp = grp.assign(_steady=grp["roster_changes"] == 0)
        ranked[(a, d)] = grp.sort_values(
            ["_steady", "ends_in_goal", "score", "log", "start_cycle"],
            ascending=[False, False, False, True, True], kind="mergesort").drop(columns="_steady")
    return ranked


def _serving_order(pairs: list, windows: dict) -> list:
    """The pairs with candidates, in the order they are served.

    Parameters
    ----------
    pairs
        All ordered pairs, by attacker then defender rank.
    windows
        From :func:`_ranked_windows`.

    Returns
    -------
    list
        Pairs with a goal window first, then the most constrained (fewest candidates, lowest
        best score), then by the team names.
    """
    def constraint(pair):
        grp = windows[pair]
        has_goal = bool(grp["ends_in_goal"].iloc[0])
        return (not has_goal, len(grp), float(grp["score"].iloc[0]), pair)

    return sorted((p for p in pairs if p in windows), key=constraint)


def _missing_pair_warnings(games: list[Game], pairs: list, windows: dict, n: int,
                           s: AttackSettings) -> list[str]:
    """One line for every ordered pair without a candidate, saying why.

    Parameters
    ----------
    games
        The games (which teams met).
    pairs
        All ordered pairs.
    windows
        From :func:`_ranked_windows`.
    n, s
        Window length and settings (named in the message).

    Returns
    -------
    list of str
        The warnings, in the order of ``pairs``.
    """
    met = {(a, d) for g in games if _named(g)
           for a, d in (tuple(g.team_names), tuple(g.team_names)[::-1])}
    out = []
    for a, d in pairs:
        if (a, d) in windows:
            continue
        if (a, d) not in met:
            out.append(f"{a} -> {d}: the two teams never met in these games; no sequence")
        else:
            out.append(f"{a} -> {d}: no window of {n} cycles of continuous play in which "
                       f"{a} moves the ball >= {s.min_progress_m:g} m toward {d}'s goal; "
                       "no sequence")
    return out


def _pick(todo: list, windows: dict, want: int, warnings: list) -> list[dict]:
    """Serve the pairs in rounds: each takes its best window that overlaps none taken.

    Parameters
    ----------
    todo
        The pairs in serving order (:func:`_serving_order`).
    windows
        From :func:`_ranked_windows`.
    want
        Windows per pair (rounds).
    warnings
        Gets a line for every pair left without a (further) window, and for every chosen
        window in which players leave or join the field.

    Returns
    -------
    list of dict
        The chosen rows, in the order chosen.
    """
    taken: dict[str, list[tuple[int, int]]] = {}
    chosen = []
    got = {pair: 0 for pair in todo}
    for rnd in range(want):
        for pair in todo:
            if got[pair] < rnd:         # this pair ran out of windows in an earlier round
                continue
            pick = next((row for row in windows[pair].itertuples(index=False)
                         if not _overlaps(row.start_cycle, row.end_cycle, taken.get(row.log, []))),
                        None)
            if pick is None:
                if rnd == 0:
                    warnings.append(f"{pair[0]} -> {pair[1]}: every usable window overlaps a "
                                    "sequence already chosen for another pair; no sequence")
                else:
                    warnings.append(f"{pair[0]} -> {pair[1]}: only {rnd} of {want} sequences "
                                    "(no further window that overlaps none already chosen)")
                continue
            if pick.roster_changes:
                warnings.append(f"{pair[0]} -> {pair[1]}: no free usable window keeps the same "
                                f"players on the field; in {pick.log} cycles {pick.start_cycle}.."
                                f"{pick.end_cycle} players leave or join it {pick.roster_changes} "
                                "time(s) (column roster_changes; absent players are not drawn)")
            taken.setdefault(pick.log, []).append((pick.start_cycle, pick.end_cycle))
            chosen.append(pick._asdict())
            got[pair] += 1
    return chosen


def _selection_table(chosen: list[dict], rank: dict) -> pd.DataFrame:
    """The chosen rows as :attr:`Selection.table`: ranks, sequence ids, column types.

    Parameters
    ----------
    chosen
        From :func:`_pick`.
    rank
        Team name -> standings rank.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SELECTION_COLUMNS`, ordered by attacker rank, then defender rank.
    """
    out = pd.DataFrame(chosen)
    if not len(out):
        return pd.DataFrame({c: pd.Series(dtype=object) for c in SELECTION_COLUMNS})
    out["attacker_rank"] = out["attacker"].map(rank).astype(int)
    out["defender_rank"] = out["defender"].map(rank).astype(int)
    out = out.sort_values(["attacker_rank", "defender_rank", "attacker", "defender"],
                          kind="mergesort").reset_index(drop=True)
    width = max(2, len(str(len(out))))
    out["sequence_id"] = [f"s{i + 1:0{width}d}" for i in range(len(out))]
    out["ends_in_goal"] = out["ends_in_goal"].astype(bool)
    for col in ("start_cycle", "end_cycle", "goal_cycle", "penalty_entries", "shots",
                "kicks_attacker", "kicks_defender", "stoppage_cycles", "roster_changes"):
        out[col] = out[col].astype(int)
    return out[SELECTION_COLUMNS]
