"""The attack detector: every candidate window of a game, scored for each attacking side.

A *window* is ``cycles`` consecutive simulation cycles of one game, one show frame per cycle
(:meth:`stimuli.game.Game.cycle_frames`: the last frame of every cycle, so the stoppage frames
that share one cycle do not stretch it). Window ``i`` covers the cycles
``start_cycle .. start_cycle + cycles - 1``; ``end_cycle = start_cycle + cycles`` is exclusive.

A window is *valid* when its play is continuous:

- no jump in time inside it (the half-time jump 2999 -> 3001 breaks it; so would any gap);
- no kick-off inside it, except at its first cycle (a kick-off resets every player);
- no goal inside it, except in its last cycle (then the window ends with that goal: the cycle
  after a goal is the kick-off reset, so there is no play after a goal to show).

Each valid window is scored twice, once with the left team attacking (toward +x) and once with
the right team attacking (toward -x). All features are computed for all windows at once with
cumulative sums and sliding-window views, so a 6000-cycle game takes some tens of milliseconds.
The features and the score are explained column by column in ``docs/selection.md``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view

from stimuli.attacks import defaults
from stimuli.attacks.defaults import AttackSettings
from stimuli.errors import StimuliError
from stimuli.game import PLAYMODE_INDEX, Game

_PLAY_ON = PLAYMODE_INDEX["play_on"]
_GOAL_MODES = [PLAYMODE_INDEX["goal_l"], PLAYMODE_INDEX["goal_r"]]
SIDES = ("l", "r")

#: Columns of the table returned by :func:`score_windows`, in order.
WINDOW_COLUMNS = [
    "log", "start_cycle", "end_cycle", "attacker_side", "attacker", "defender", "valid",
    "candidate", "ends_in_goal", "goal_cycle", "ball_progress_m", "counter_progress_m",
    "depth_m", "retreat_m", "territory_m", "penalty_entries", "shots", "kicks_attacker",
    "kicks_defender", "kick_share", "nearest_share", "stoppage_cycles", "score",
    "roster_changes",
]


def check_cycles(cycles) -> int:
    """The window length as an int, or a :class:`StimuliError` naming what is expected."""
    try:
        n = int(cycles)
    except (TypeError, ValueError):
        raise StimuliError(f"cycles: expected a whole number of simulation cycles, got {cycles!r}")
    if n != cycles or n < defaults.MIN_CYCLES:
        raise StimuliError(f"cycles: expected a whole number >= {defaults.MIN_CYCLES} "
                           f"(200 = 20 s), got {cycles!r}")
    return n


def window_frames(game: Game, start_cycle: int, cycles: int = defaults.CYCLES) -> np.ndarray:
    """Frame index for each cycle ``start_cycle .. start_cycle + cycles - 1``, one per cycle.

    Normally the last frame of the cycle (:meth:`Game.cycle_frames`). For a goal cycle it is
    the goal frame instead (the first frame of the goal play mode: the ball in the net, the
    players where they were), because in the later frames of that cycle the server has already
    moved the players to their kick-off places. Raises :class:`StimuliError` when a cycle of
    the window is not in the log (half time, before the first or after the last cycle).
    """
    n = int(cycles)
    cf = game.cycle_frames()
    t = game.time[cf].astype(np.int64)
    want = int(start_cycle) + np.arange(n)
    idx = np.searchsorted(t, want)
    ok = (idx < t.size) & (t[np.minimum(idx, max(t.size - 1, 0))] == want) if t.size else \
        np.zeros(n, bool)
    if not ok.all():
        missing = want[~ok]
        raise StimuliError(f"{Path(str(game.path)).name}: cycle {int(missing[0])} is not in the "
                           f"log ({int(missing.size)} of the cycles {int(want[0])}.."
                           f"{int(want[-1])} are missing); expected a window of continuous play")
    frames = cf[idx].copy()
    goal_t = game.goals["time"].astype(np.int64)
    hit = np.isin(want, goal_t)
    if hit.any():
        first_goal_frame = {int(tm): int(fr) for tm, fr in zip(goal_t[::-1],
                                                               game.goals["frame"][::-1])}
        frames[hit] = [first_goal_frame[int(c)] for c in want[hit]]
    return frames


def _window_sums(per_cycle: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Sum of ``per_cycle[first[k] .. last[k]]`` (inclusive) for every k, via one cumsum."""
    c = np.concatenate([[0], np.cumsum(per_cycle, dtype=np.float64)])
    return c[last + 1] - c[first]


def _goal_geometry(game: Game) -> tuple[float, float]:
    return defaults.PITCH_HALF_LENGTH, game.goal_width


def score_windows(game: Game, cycles: int = defaults.CYCLES,
                  settings: AttackSettings | None = None) -> pd.DataFrame:
    """Score every window of ``cycles`` cycles of ``game`` for both attacking sides.

    Parameters
    ----------
    game
        A game read by :func:`stimuli.rcg.read_game` (events derived).
    cycles
        Window length in simulation cycles (200 = 20 s).
    settings
        Weights and thresholds; :class:`AttackSettings` defaults when None.

    Returns
    -------
    pandas.DataFrame
        Two rows per window start (attacker side ``l`` then ``r`` blocks), columns
        :data:`WINDOW_COLUMNS`. ``candidate`` marks the rows the selector may pick: valid, and
        either the attacker scores in the last cycle or it moves the ball at least
        ``min_progress_m`` toward the defender's goal and further than the defender moves it
        the other way (and the defender does not score at the end).
    """
    s = settings or AttackSettings()
    n = check_cycles(cycles)
    log = Path(str(game.path)).name
    names = tuple(game.team_names) if game.team_names else (None, None)
    cf = game.cycle_frames()
    W = int(cf.size) - n + 1
    if W <= 0:
        return pd.DataFrame({c: pd.Series(dtype=object) for c in WINDOW_COLUMNS})
    t = game.time[cf].astype(np.int64)
    first = np.arange(W)
    last = first + n - 1
    valid, end_goal = _validity(game, t, n, first, last)

    play_on = game.playmode[cf] == _PLAY_ON
    stoppage = (~play_on) & ~np.isin(game.playmode[cf], _GOAL_MODES)
    bxy, relocated, path_x = _ball_path(game, cf, t, s)
    near = _nearest_to_ball(game, cf, bxy, play_on)
    play_on_count = _window_sums(play_on.astype(np.float64), first, last)
    half_len, goal_width = _goal_geometry(game)
    kick_count, shot_count = _kicks_and_shots(game, t, s, half_len, goal_width)

    features = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        features[side] = _advance(sign * path_x, bxy, n, first, last, sign)
        features[side].update(
            entries=_penalty_entries(sign * bxy[:, 0], bxy[:, 1], relocated, half_len, first, last),
            shots=_window_sums(shot_count[side], first, last),
            kicks=_window_sums(kick_count[side], first, last),
            near=_window_sums(near[side].astype(np.float64), first, last),
        )
    common = {"log": log, "names": names, "t": t, "n": n, "first": first, "last": last,
              "valid": valid, "end_goal": end_goal, "play_on_count": play_on_count,
              "stop": _window_sums(stoppage.astype(np.float64), first, last),
              "roster": _roster_changes(game, cf, n, first, last)}
    parts = [_side_table(common, features[side], features[other], side, code, other_code, s)
             for side, other, code, other_code in (("l", "r", 1, 2), ("r", "l", 2, 1))]
    return pd.concat(parts, ignore_index=True)[WINDOW_COLUMNS]


def _validity(game: Game, t: np.ndarray, n: int, first: np.ndarray,
              last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which windows are continuous play, and who scores in each window's last cycle.

    Parameters
    ----------
    game
        The game (goals and kick-offs derived).
    t
        The cycle of every cycle frame, int64.
    n
        Window length in cycles.
    first, last
        Index into ``t`` of every window's first and last cycle.

    Returns
    -------
    valid : numpy.ndarray of bool
        No jump in time, no goal before the last cycle, no kick-off after the first.
    end_goal : numpy.ndarray of int8
        0 when no goal in the last cycle, 1 when the left team scores there, 2 the right.
    """
    C, W = t.size, first.size
    continuous = (t[last] - t[first]) == n - 1
    goal_idx = np.searchsorted(t, game.goals["time"].astype(np.int64))
    goal_ok = (goal_idx < C) & (t[np.minimum(goal_idx, C - 1)] == game.goals["time"])
    goal_side = np.zeros(C, np.int8)           # 0 none, 1 left scored, 2 right scored
    goal_any = np.zeros(C, np.float64)
    for gi, side in zip(goal_idx[goal_ok], game.goals["side"][goal_ok]):
        goal_any[gi] += 1
        goal_side[gi] = 1 if side == "l" else 2
    ko_time = game.kickoffs["time"].astype(np.int64)
    ko_idx = np.searchsorted(t, ko_time)
    ko_idx = ko_idx[(ko_idx < C) & (t[np.minimum(ko_idx, C - 1)] == ko_time)]
    ko_any = np.bincount(ko_idx, minlength=C).astype(np.float64)
    goals_before_end = _window_sums(goal_any, first, last - 1) if n > 1 else np.zeros(W)
    kickoffs_after_start = _window_sums(ko_any, first + 1, last)
    valid = continuous & (goals_before_end == 0) & (kickoffs_after_start == 0)
    return valid, goal_side[last]


def _ball_path(game: Game, cf: np.ndarray, t: np.ndarray,
               s: AttackSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ball's position per cycle and its x travelled in play.

    Parameters
    ----------
    game
        The game.
    cf
        The cycle frames (:meth:`stimuli.game.Game.cycle_frames`).
    t
        Their cycles, int64.
    s
        The settings (``max_ball_step_m``).

    Returns
    -------
    bxy : numpy.ndarray
        (C, 2) ball x, y, float64.
    relocated : numpy.ndarray of bool
        (C,) the ball was moved by the referee (or time jumped) into this cycle.
    path_x : numpy.ndarray
        (C,) cumulative ball x along play only (relocations count as no step).
    """
    bxy = game.ball[cf, :2].astype(np.float64)
    step = np.zeros_like(bxy)
    step[1:] = bxy[1:] - bxy[:-1]
    # the referee's relocations (free kicks, goal kicks, ...) and the time gap are no progress
    moved = np.hypot(step[:, 0], step[:, 1])
    relocated = ~np.isfinite(moved) | (moved > s.max_ball_step_m)
    relocated[1:] |= (t[1:] - t[:-1]) != 1
    step_x = np.where(relocated, 0.0, np.nan_to_num(step[:, 0]))
    return bxy, relocated, np.cumsum(step_x)


def _nearest_to_ball(game: Game, cf: np.ndarray, bxy: np.ndarray,
                     play_on: np.ndarray) -> dict[str, np.ndarray]:
    """Per side, the play-on cycles in which that side's player is the nearest to the ball.

    Parameters
    ----------
    game
        The game.
    cf
        The cycle frames.
    bxy
        (C, 2) ball position per cycle frame.
    play_on
        (C,) bool, play mode play_on.

    Returns
    -------
    dict
        ``{"l": bool (C,), "r": bool (C,)}``; only active players count.
    """
    pos = game.pos[cf].astype(np.float64)
    d2 = ((pos - bxy[:, None, :]) ** 2).sum(axis=2)
    d2 = np.where((game.state[cf] != 0) & np.isfinite(d2), d2, np.inf)
    nearest = np.argmin(d2, axis=1)
    has_player = np.isfinite(d2.min(axis=1))
    return {"l": play_on & has_player & (nearest < 11), "r": play_on & has_player & (nearest >= 11)}


def _kicks_and_shots(game: Game, t: np.ndarray, s: AttackSettings, half_len: float,
                     goal_width: float) -> tuple[dict, dict]:
    """Kicks and shots on goal per cycle and side.

    A shot is a kick toward the opponent's goal from within ``shot_max_dist_m`` whose path
    crosses the goal line between the posts (plus ``shot_post_margin_m``) and which the ball
    reaches at its speed (decay ``ball_decay``).

    Parameters
    ----------
    game
        The game (kicks derived).
    t
        The cycle of every cycle frame, int64.
    s
        The settings.
    half_len, goal_width
        From :func:`_goal_geometry`.

    Returns
    -------
    kick_count, shot_count : dict
        ``{"l": float64 (C,), "r": ...}`` counts per cycle.
    """
    C = t.size
    kicks = game.kicks
    k_idx = np.clip(np.searchsorted(t, kicks["time"].astype(np.int64)), 0, C - 1)
    kick_count, shot_count = {}, {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        mine = kicks["side"] == side
        kick_count[side] = np.bincount(k_idx[mine], minlength=C).astype(np.float64)
        x = sign * kicks["ball_x"].astype(np.float64)
        y = kicks["ball_y"].astype(np.float64)
        vx = sign * kicks["vx_after"].astype(np.float64)
        vy = kicks["vy_after"].astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            to_line = half_len - x
            y_line = y + vy * to_line / vx
            path = np.hypot(to_line, y_line - y)
            reach = np.hypot(vx, vy) / (1.0 - s.ball_decay)
            shot = (mine & (vx > 0) & (np.hypot(to_line, y) <= s.shot_max_dist_m)
                    & (np.abs(y_line) <= goal_width / 2 + s.shot_post_margin_m) & (path <= reach))
        shot_count[side] = np.bincount(k_idx[shot], minlength=C).astype(np.float64)
    return kick_count, shot_count


def _advance(path_x: np.ndarray, bxy: np.ndarray, n: int, first: np.ndarray,
             last: np.ndarray, sign: float) -> dict:
    """The ball's largest advance in every window, seen by one attacking side.

    Parameters
    ----------
    path_x
        (C,) the ball's x along play, toward the defender's goal (sign applied).
    bxy
        (C, 2) ball position per cycle.
    n
        Window length.
    first, last
        Index of every window's first and last cycle.
    sign
        +1 for the left team (attacking +x), -1 for the right.

    Returns
    -------
    dict
        ``progress`` (largest advance since the lowest point, m), ``depth`` (where it ended,
        toward the goal), ``retreat`` (how far back the ball went after it, to the window's
        end) and ``territory`` (the mean ball x toward the goal), each (W,).
    """
    view = sliding_window_view(path_x, n)                 # (W, n), no copy
    gain = view - np.minimum.accumulate(view, axis=1)       # advance since the lowest point
    j = np.argmax(gain, axis=1)
    # how far the ball went back after the largest advance, to the window's end: an attack
    # that fizzles out early in the window makes a poor clip
    after = np.minimum.accumulate(view[:, ::-1], axis=1)[:, ::-1]
    return {"progress": gain[first, j],
            "depth": sign * bxy[first + j, 0],
            "retreat": view[first, j] - after[first, j],
            "territory": _window_sums(sign * np.nan_to_num(bxy[:, 0]), first, last) / n}


def _penalty_entries(x: np.ndarray, y: np.ndarray, relocated: np.ndarray, half_len: float,
                     first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """How often the ball enters the defender's penalty area in play, per window.

    Parameters
    ----------
    x
        (C,) ball x toward the defender's goal (sign applied).
    y
        (C,) ball y.
    relocated
        (C,) the referee moved the ball into this cycle (an entry then does not count).
    half_len
        Half the pitch length.
    first, last
        Index of every window's first and last cycle.

    Returns
    -------
    numpy.ndarray
        (W,) float64 counts (an entry at the window's first cycle is not counted).
    """
    pa_x = half_len - defaults.PENALTY_AREA_LENGTH
    pa_y = defaults.PENALTY_AREA_WIDTH / 2
    in_pa = (x > pa_x) & (np.abs(y) < pa_y)
    entry = np.zeros(x.size, np.float64)
    entry[1:] = (in_pa[1:] & ~in_pa[:-1] & ~relocated[1:])
    return _window_sums(entry, first + 1, last)


def _roster_changes(game: Game, cf: np.ndarray, n: int, first: np.ndarray,
                    last: np.ndarray) -> np.ndarray:
    """Players who leave or join the field (state 0: disconnected) within every window.

    Parameters
    ----------
    game
        The game.
    cf
        The cycle frames.
    n
        Window length.
    first, last
        Index of every window's first and last cycle.

    Returns
    -------
    numpy.ndarray
        (W,) float64 count of changes after each window's first cycle.
    """
    present = game.state[cf] != 0
    change = np.zeros(present.shape[0], np.float64)
    change[1:] = (present[1:] != present[:-1]).sum(axis=1)
    return _window_sums(change, first + 1, last) if n > 1 else np.zeros(first.size)


def _attack_score(r: dict, goal: np.ndarray, kick_share: np.ndarray, nearest_share: np.ndarray,
                  stop: np.ndarray, s: AttackSettings) -> np.ndarray:
    """The weighted score of every window for one attacking side (docs/selection.md).

    Parameters
    ----------
    r
        The attacker's features (``progress``, ``retreat``, ``territory``, ``depth``,
        ``entries``, ``shots``).
    goal
        (W,) bool, the window is valid and ends with the attacker's goal.
    kick_share, nearest_share
        (W,) the attacker's share of the kicks and of the play-on cycles nearest the ball.
    stop
        (W,) stoppage cycles.
    s
        The weights and caps.

    Returns
    -------
    numpy.ndarray
        (W,) float64, unrounded.
    """
    return (s.w_goal * goal
            + s.w_progress * r["progress"]
            - s.w_retreat * r["retreat"]
            + s.w_territory * r["territory"]
            + s.w_depth * np.maximum(r["depth"], 0.0)
            + s.w_penalty_entry * np.minimum(r["entries"], s.max_entries)
            + s.w_shot * np.minimum(r["shots"], s.max_shots)
            + s.w_kick_share * kick_share
            + s.w_nearest_share * nearest_share
            - s.w_stoppage * stop)


def _side_table(c: dict, r: dict, ro: dict, side: str, code: int, other_code: int,
                s: AttackSettings) -> pd.DataFrame:
    """The rows of every window with ``side`` attacking: its shares, its score, its columns.

    Parameters
    ----------
    c
        What both sides share: ``log``, ``names``, ``t``, ``n``, ``first``, ``last``,
        ``valid``, ``end_goal``, ``play_on_count``, ``stop``, ``roster``.
    r, ro
        The attacker's and the defender's features (:func:`_advance`, ``entries``, ...).
    side
        'l' or 'r', the attacker.
    code, other_code
        The ``end_goal`` code of a goal by the attacker and by the defender.
    s
        The settings (weights and thresholds).

    Returns
    -------
    pandas.DataFrame
        One row per window, columns :data:`WINDOW_COLUMNS`.
    """
    t, first, last, valid, stop = c["t"], c["first"], c["last"], c["valid"], c["stop"]
    total_kicks = r["kicks"] + ro["kicks"]
    kick_share = np.where(total_kicks > 0, r["kicks"] / np.maximum(total_kicks, 1), 0.0)
    play_on_count = c["play_on_count"]
    nearest_share = np.where(play_on_count > 0, r["near"] / np.maximum(play_on_count, 1), 0.0)
    goal = valid & (c["end_goal"] == code)
    score = _attack_score(r, goal, kick_share, nearest_share, stop, s)
    attempt = ((r["progress"] >= s.min_progress_m) & (r["progress"] > ro["progress"])
               & (c["end_goal"] != other_code))
    candidate = valid & (goal | attempt)
    names = c["names"]
    return pd.DataFrame({
        "log": c["log"],
        "start_cycle": t[first],
        "end_cycle": t[first] + c["n"],
        "attacker_side": side,
        "attacker": names[0 if side == "l" else 1],
        "defender": names[1 if side == "l" else 0],
        "valid": valid,
        "candidate": candidate,
        "ends_in_goal": goal,
        "goal_cycle": np.where(goal, t[last], -1),
        "ball_progress_m": np.round(r["progress"], 3),
        "counter_progress_m": np.round(ro["progress"], 3),
        "depth_m": np.round(r["depth"], 3),
        "retreat_m": np.round(r["retreat"], 3),
        "territory_m": np.round(r["territory"], 3),
        "penalty_entries": r["entries"].astype(np.int64),
        "shots": r["shots"].astype(np.int64),
        "kicks_attacker": r["kicks"].astype(np.int64),
        "kicks_defender": ro["kicks"].astype(np.int64),
        "kick_share": np.round(kick_share, 4),
        "nearest_share": np.round(nearest_share, 4),
        "stoppage_cycles": stop.astype(np.int64),
        "score": np.round(score, 3),
        "roster_changes": c["roster"].astype(np.int64),
    })
