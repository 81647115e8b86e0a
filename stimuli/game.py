"""The in-memory game model: one recorded rcssserver game as numpy arrays.

Every log format (text ULG4/5/6, JSON, binary v2/v3) is read into the same :class:`Game`.
Frames are the log's show records in file order (F of them); player slots are fixed
(S = 22): slot ``k < 11`` is the left player with uniform number ``k + 1``, slot ``k >= 11``
the right player with number ``k - 10``. Absent players have state 0 in every frame.

Coordinates are the log's: metres, origin at the field centre, the left team attacks +x,
angles in degrees (the server's convention: y grows "down" on the monitor, so an angle of +90
points to +y).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

N_SLOTS = 22
SLOT_SIDE = np.array(["l"] * 11 + ["r"] * 11)
SLOT_UNUM = np.array(list(range(1, 12)) * 2, dtype=np.int16)

# rcssserver's PlayMode enum in order (types.h); binary logs store the index.
PLAYMODES = [
    "", "before_kick_off", "time_over", "play_on", "kick_off_l", "kick_off_r", "kick_in_l",
    "kick_in_r", "free_kick_l", "free_kick_r", "corner_kick_l", "corner_kick_r", "goal_kick_l",
    "goal_kick_r", "goal_l", "goal_r", "drop_ball", "offside_l", "offside_r", "penalty_kick_l",
    "penalty_kick_r", "first_half_over", "pause", "human_judge", "foul_charge_l",
    "foul_charge_r", "foul_push_l", "foul_push_r", "foul_multiple_attack_l",
    "foul_multiple_attack_r", "foul_ballout_l", "foul_ballout_r", "back_pass_l", "back_pass_r",
    "free_kick_fault_l", "free_kick_fault_r", "catch_fault_l", "catch_fault_r",
    "indirect_free_kick_l", "indirect_free_kick_r", "penalty_setup_l", "penalty_setup_r",
    "penalty_ready_l", "penalty_ready_r", "penalty_taken_l", "penalty_taken_r",
    "penalty_miss_l", "penalty_miss_r", "penalty_score_l", "penalty_score_r",
    "illegal_defense_l", "illegal_defense_r", "penalty_onfield_l", "penalty_onfield_r",
    "penalty_foul_l", "penalty_foul_r", "goalie_catch_ball_l", "goalie_catch_ball_r",
    "time_up_without_a_team", "time_up", "time_extended",
]
PLAYMODE_INDEX = {name: i for i, name in enumerate(PLAYMODES)}

# The (c ...) command counters, in the log's order (12 in ULG6/JSON, 11 before).
COUNTER_NAMES = ["kick", "dash", "turn", "catch", "move", "turn_neck", "change_view", "say",
                 "tackle", "pointto", "attentionto", "change_focus"]
KICK, DASH, TURN, CATCH, MOVE, TURN_NECK, CHANGE_VIEW, SAY, TACKLE = range(9)

# Player state bits (rcssserver types.h).
STATE_BITS = {
    "stand": 0x1, "kick": 0x2, "kick_fault": 0x4, "goalie": 0x8, "catch": 0x10,
    "catch_fault": 0x20, "ball_to_player": 0x40, "player_to_ball": 0x80, "discard": 0x100,
    "lost": 0x200, "ball_collide": 0x400, "player_collide": 0x800, "tackle": 0x1000,
    "tackle_fault": 0x2000, "back_pass": 0x4000, "free_kick_fault": 0x8000,
    "post_collide": 0x10000, "foul_charged": 0x20000, "yellow_card": 0x40000,
    "red_card": 0x80000,
}

DEFAULT_GOAL_WIDTH = 14.02   # rcssserver's server_param goal_width (m)

STAMINA_FIELDS = ["stamina", "effort", "recovery", "capacity"]

KICK_DTYPE = np.dtype([("frame", "i4"), ("time", "i4"), ("slot", "i2"), ("side", "U1"),
                       ("ball_x", "f4"), ("ball_y", "f4"),
                       ("vx_before", "f4"), ("vy_before", "f4"),
                       ("vx_after", "f4"), ("vy_after", "f4")])
TACKLE_DTYPE = np.dtype([("frame", "i4"), ("time", "i4"), ("slot", "i2"), ("side", "U1")])
GOAL_DTYPE = np.dtype([("frame", "i4"), ("time", "i4"), ("side", "U1"), ("scorer", "i2")])
KICKOFF_DTYPE = np.dtype([("frame", "i4"), ("time", "i4"), ("side", "U1")])


def slot_of(side: str, unum: int) -> int:
    """Slot index of a player: ``slot_of('l', 1) == 0``, ``slot_of('r', 11) == 21``."""
    return (0 if side == "l" else 11) + int(unum) - 1


def slot_name(slot: int) -> str:
    """Player id as used across the platform, e.g. ``'l1'`` or ``'r3'``."""
    return f"{SLOT_SIDE[slot]}{SLOT_UNUM[slot]}"


@dataclass
class Game:
    """One game log as arrays. ``F`` = show frames in file order, ``S`` = 22 player slots.

    Per frame: ``time`` (cycle), ``stoppage`` (0, 1, 2, ... for frames that share one time
    during a stoppage), ``playmode`` (index into :data:`PLAYMODES`), ``score`` (F, 2).
    Ball: ``ball`` (F, 4) = x, y, vx, vy (velocity NaN where the format has none).
    Per frame and slot: ``ptype``, ``state`` (bit field, 0 = absent), ``pos`` (F, S, 2),
    ``vel`` (F, S, 2), ``body`` and ``neck`` (degrees; neck relative to body),
    ``view_quality`` (1 high, 0 low, -1 unknown), ``view_width`` (degrees),
    ``stamina`` (F, S, 4: stamina, effort, recovery, capacity; NaN where absent),
    ``counters`` (F, S, 12: see :data:`COUNTER_NAMES`; -1 where the format has none),
    ``point`` (F, S, 2; NaN when not pointing), ``focus_target`` (slot of the attentionto
    target or -1), ``focus_point`` (F, S, 2: the ULG6 ``(fp dist dir)``; NaN where absent).

    Events (derived by :mod:`stimuli.events`): ``kicks``, ``tackles``, ``goals``,
    ``kickoffs`` (structured arrays), ``half_time_frame`` (first frame of the second half,
    or -1).
    """

    path: str
    version: str
    team_names: tuple
    time: np.ndarray
    stoppage: np.ndarray
    playmode: np.ndarray
    score: np.ndarray
    ball: np.ndarray
    ptype: np.ndarray
    state: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    body: np.ndarray
    neck: np.ndarray
    view_quality: np.ndarray
    view_width: np.ndarray
    stamina: np.ndarray
    counters: np.ndarray
    point: np.ndarray
    focus_target: np.ndarray
    focus_point: np.ndarray
    server_param: dict = field(default_factory=dict)
    player_param: dict = field(default_factory=dict)
    player_types: list = field(default_factory=list)
    playmode_changes: list = field(default_factory=list)   # [(time, mode name)] as logged
    messages: list = field(default_factory=list)           # [(time, board, text)]
    final_score_logged: tuple | None = None                # from the last team record
    result: str | None = None                              # the (result ...) message, if any
    skipped_lines: int = 0                                 # damaged lines skipped (--lenient)
    kicks: np.ndarray = field(default_factory=lambda: np.zeros(0, KICK_DTYPE))
    tackles: np.ndarray = field(default_factory=lambda: np.zeros(0, TACKLE_DTYPE))
    goals: np.ndarray = field(default_factory=lambda: np.zeros(0, GOAL_DTYPE))
    kickoffs: np.ndarray = field(default_factory=lambda: np.zeros(0, KICKOFF_DTYPE))
    half_time_frame: int = -1

    # -- convenience -------------------------------------------------------------------
    @property
    def goal_width(self) -> float:
        """Metres between the goal posts: the log's server parameter ``goal_width`` (rcssserver
        can be started with another), else rcssserver's default 14.02 m. The selection, the
        clips, the stills, the 2D plots and the live viewer all draw and score with it."""
        try:
            w = float((self.server_param or {}).get("goal_width", DEFAULT_GOAL_WIDTH))
        except (TypeError, ValueError):
            return DEFAULT_GOAL_WIDTH
        return w if np.isfinite(w) and w > 0 else DEFAULT_GOAL_WIDTH

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    @property
    def last_cycle(self) -> int:
        return int(self.time[-1]) if self.n_frames else 0

    @property
    def final_score(self) -> tuple[int, int]:
        if self.final_score_logged is not None:
            return tuple(int(v) for v in self.final_score_logged)
        if self.n_frames:
            return int(self.score[-1, 0]), int(self.score[-1, 1])
        return 0, 0

    @property
    def active(self) -> np.ndarray:
        """(S,) bool: slots that were ever active (state != 0) in any frame."""
        if not self.n_frames:
            return np.zeros(N_SLOTS, bool)
        return (self.state != 0).any(axis=0)

    def active_per_side(self) -> dict[str, int]:
        a = self.active
        return {"l": int(a[:11].sum()), "r": int(a[11:].sum())}

    def team_name(self, side: str) -> str | None:
        return self.team_names[0 if side == "l" else 1]

    def playmode_name(self, frame: int) -> str:
        return PLAYMODES[int(self.playmode[frame])]

    def cycle_frames(self) -> np.ndarray:
        """Index of the last frame of every distinct time, in order: one frame per cycle.

        During a stoppage several frames share a time; the last is the state the game
        resumes from, so it stands for that cycle.
        """
        if not self.n_frames:
            return np.zeros(0, np.int64)
        last = np.ones(self.n_frames, bool)
        last[:-1] = self.time[1:] != self.time[:-1]
        return np.flatnonzero(last)

    def kick_counts(self) -> dict[str, int]:
        k = self.kicks
        return {"l": int((k["side"] == "l").sum()), "r": int((k["side"] == "r").sum())}

    def array_fields(self) -> list[str]:
        return ["time", "stoppage", "playmode", "score", "ball", "ptype", "state", "pos", "vel",
                "body", "neck", "view_quality", "view_width", "stamina", "counters", "point",
                "focus_target", "focus_point", "kicks", "tackles", "goals", "kickoffs"]


def empty_frames(n: int) -> dict[str, np.ndarray]:
    """Arrays for ``n`` frames with the 'absent' defaults; parsers fill what their format has."""
    S = N_SLOTS
    nan = np.float32(np.nan)
    return {
        "time": np.zeros(n, np.int32),
        "playmode": np.zeros(n, np.int16),
        "score": np.zeros((n, 2), np.int16),
        "ball": np.full((n, 4), nan, np.float32),
        "ptype": np.zeros((n, S), np.int16),
        "state": np.zeros((n, S), np.uint32),
        "pos": np.full((n, S, 2), nan, np.float32),
        "vel": np.full((n, S, 2), nan, np.float32),
        "body": np.full((n, S), nan, np.float32),
        "neck": np.full((n, S), nan, np.float32),
        "view_quality": np.full((n, S), -1, np.int8),
        "view_width": np.full((n, S), nan, np.float32),
        "stamina": np.full((n, S, 4), nan, np.float32),
        "counters": np.full((n, S, 12), -1, np.int32),
        "point": np.full((n, S, 2), nan, np.float32),
        "focus_target": np.full((n, S), -1, np.int16),
        "focus_point": np.full((n, S, 2), nan, np.float32),
    }


def stoppage_index(time: np.ndarray) -> np.ndarray:
    """0 for the first frame of each time, 1 for the second frame with the same time, ..."""
    n = time.shape[0]
    if n == 0:
        return np.zeros(0, np.int32)
    new = np.ones(n, bool)
    new[1:] = time[1:] != time[:-1]
    starts = np.flatnonzero(new)
    run_start = np.repeat(starts, np.diff(np.append(starts, n)))
    return (np.arange(n) - run_start).astype(np.int32)
