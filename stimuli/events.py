"""Events derived from the frames of a game: kicks, tackles, goals, kick-offs, half time.

A kick is a *successful* kick: the player's kick counter went up (the server counts only kicks
that reached the ball in a legal play mode); the show line of the increment already holds the
ball velocity after the kick. Logs without counters (binary v2) fall back to the state bit
KICK without KICK_FAULT.
"""
from __future__ import annotations

import numpy as np

from stimuli.game import (GOAL_DTYPE, KICK, KICK_DTYPE, KICKOFF_DTYPE, PLAYMODE_INDEX,
                          SLOT_SIDE, STATE_BITS, TACKLE, TACKLE_DTYPE, Game)

_GOAL_L, _GOAL_R = PLAYMODE_INDEX["goal_l"], PLAYMODE_INDEX["goal_r"]
_KO_L, _KO_R = PLAYMODE_INDEX["kick_off_l"], PLAYMODE_INDEX["kick_off_r"]


def _increments(game: Game, counter: int, bit: int, fault_bit: int):
    """(frame, slot) pairs, one per successful action, from a command counter or state bits."""
    c = game.counters[:, :, counter].astype(np.int64)
    if game.n_frames == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    have = (c >= 0).all(axis=0)  # slots whose counter is logged in every frame
    # the first frame is the baseline: the README tables of the logs count increments between
    # show lines (a kick-off kick before the first show line is not seen as an event)
    prev = np.vstack([c[:1], c[:-1]])
    inc = np.where(have[None, :], np.clip(c - prev, 0, None), 0)
    # counters absent (binary v2, some slots): the state bit without the fault bit
    st = game.state
    by_bit = ((st & bit) != 0) & ((st & fault_bit) == 0) & ~have[None, :]
    inc = inc + by_bit.astype(np.int64)
    frames, slots = np.nonzero(inc)
    reps = inc[frames, slots]
    return np.repeat(frames, reps), np.repeat(slots, reps)


def derive_kicks(game: Game) -> np.ndarray:
    frames, slots = _increments(game, KICK, STATE_BITS["kick"], STATE_BITS["kick_fault"])
    out = np.zeros(frames.size, KICK_DTYPE)
    out["frame"], out["slot"] = frames, slots
    out["time"] = game.time[frames]
    out["side"] = SLOT_SIDE[slots]
    prev = np.maximum(frames - 1, 0)
    out["ball_x"], out["ball_y"] = game.ball[frames, 0], game.ball[frames, 1]
    out["vx_before"], out["vy_before"] = game.ball[prev, 2], game.ball[prev, 3]
    out["vx_after"], out["vy_after"] = game.ball[frames, 2], game.ball[frames, 3]
    first = frames == 0
    out["vx_before"][first], out["vy_before"][first] = 0.0, 0.0  # the kick-off ball lies still
    order = np.lexsort((out["slot"], out["frame"]))
    return out[order]


def derive_tackles(game: Game) -> np.ndarray:
    frames, slots = _increments(game, TACKLE, STATE_BITS["tackle"], STATE_BITS["tackle_fault"])
    # a tackle counter counts every command; keep the ones whose state shows no fault
    ok = (game.state[frames, slots] & STATE_BITS["tackle_fault"]) == 0
    frames, slots = frames[ok], slots[ok]
    out = np.zeros(frames.size, TACKLE_DTYPE)
    out["frame"], out["slot"], out["time"] = frames, slots, game.time[frames]
    out["side"] = SLOT_SIDE[slots]
    return out[np.lexsort((out["slot"], out["frame"]))]


def _mode_starts(game: Game, codes) -> np.ndarray:
    pm = game.playmode
    if pm.size == 0:
        return np.zeros(0, np.int64)
    start = np.ones(pm.size, bool)
    start[1:] = pm[1:] != pm[:-1]
    return np.flatnonzero(start & np.isin(pm, codes))


def derive_goals(game: Game, kicks: np.ndarray) -> np.ndarray:
    """Goals at the first frame of each goal_l/goal_r play mode; the scorer is the last kicker
    before it (-1 when nobody kicked since the previous goal or when it was an own goal)."""
    frames = _mode_starts(game, [_GOAL_L, _GOAL_R])
    if frames.size == 0 and game.n_frames:
        # formats or logs without goal play modes: the score going up
        inc = np.diff(game.score.astype(np.int64), axis=0, prepend=0)
        frames = np.flatnonzero((inc > 0).any(axis=1))
    out = np.zeros(frames.size, GOAL_DTYPE)
    out["frame"], out["time"] = frames, game.time[frames]
    pm = game.playmode[frames]
    side = np.where(pm == _GOAL_L, "l", np.where(pm == _GOAL_R, "r", ""))
    if (side == "").any():  # from the score
        inc = np.diff(game.score.astype(np.int64), axis=0, prepend=0)[frames]
        side = np.where(side == "", np.where(inc[:, 0] > 0, "l", "r"), side)
    out["side"] = side
    out["scorer"] = -1
    prev_goal = -1
    for g in range(frames.size):
        ks = kicks[(kicks["frame"] <= frames[g]) & (kicks["frame"] > prev_goal)]
        if ks.size and ks["side"][-1] == side[g]:
            out["scorer"][g] = ks["slot"][-1]
        prev_goal = frames[g]
    return out


def half_time_frame(game: Game) -> int:
    """First frame of the second half: the log jumps over the half-time cycle (2999 -> 3001)
    with no marker, players back at their kick-off places."""
    if game.n_frames < 2:
        return -1
    half = int(game.server_param.get("half_time", 300)) * 10 if game.server_param else 3000
    half = half or 3000
    t = game.time.astype(np.int64)
    cross = np.flatnonzero((t[:-1] < half) & (t[1:] > half) | (t[:-1] < half) & (t[1:] == half))
    return int(cross[0] + 1) if cross.size else -1


def derive_kickoffs(game: Game, kicks: np.ndarray, half_frame: int) -> np.ndarray:
    frames = list(_mode_starts(game, [_KO_L, _KO_R]))
    sides = ["l" if game.playmode[f] == _KO_L else "r" for f in frames]
    # the start of each half: the kick-off mode is often not logged (nothing is logged before
    # kick-off); the side is the one that kicks first
    for start in ([0] if game.n_frames else []) + ([half_frame] if half_frame > 0 else []):
        if start in frames:
            continue
        first = kicks[kicks["frame"] >= start]
        frames.append(start)
        sides.append(first["side"][0] if first.size else "")
    out = np.zeros(len(frames), KICKOFF_DTYPE)
    if frames:
        fr = np.array(frames)
        out["frame"], out["time"], out["side"] = fr, game.time[fr], sides
    return out[np.argsort(out["frame"], kind="stable")]


def derive_events(game: Game) -> Game:
    """Fill the game's event arrays in place and return it."""
    game.kicks = derive_kicks(game)
    game.tackles = derive_tackles(game)
    game.goals = derive_goals(game, game.kicks)
    game.half_time_frame = half_time_frame(game)
    game.kickoffs = derive_kickoffs(game, game.kicks, game.half_time_frame)
    return game
