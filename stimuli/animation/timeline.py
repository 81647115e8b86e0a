"""The 20 Hz timeline: one intermediate frame between every two simulation cycles.

At a frame that coincides with a simulation cycle a player stands exactly at the log's 2D
position; in between, positions are interpolated linearly. The engine animates an extended
window (``PREROLL_CYCLES`` before the first shown frame, ``POSTROLL_CYCLES`` after the last one)
so that smoothing can look 2 cycles ahead (0.2 s delay, well under the paper's 0.5 s) and kicks
near the window's edges have their preparation and follow-through.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stimuli.animation import defaults as D
from stimuli.errors import StimuliError
from stimuli.game import Game, slot_name


@dataclass
class Timeline:
    """Cycle-sampled log data of one window and its frame grid.

    ``cycles`` (C,) the simulation cycles c0 .. c0+C-1 (c0 = start - preroll); extended frame
    ``k`` shows cycle ``c0 + k / 2`` (Fe = 2C - 1 frames); the shown frames are
    ``first .. first + 2 * n_cycles - 1``. Per cycle: ``log_frame`` (C,) the game frame used
    (the last show of that time), ``pos`` (C, P, 2), ``body``/``neck`` (C, P) deg,
    ``ball`` (C, 4), ``stamina`` (C, P) in [0, 1], ``present`` (C, P) bool: on the field
    (state != 0; an absent cycle holds the nearest present position). ``slots`` (P,) the
    active players' slots.
    """

    start: int
    n_cycles: int
    cycles: np.ndarray
    log_frame: np.ndarray
    slots: np.ndarray
    pos: np.ndarray
    body: np.ndarray
    neck: np.ndarray
    ball: np.ndarray
    stamina: np.ndarray
    preroll: int
    present: np.ndarray = None

    @property
    def first(self) -> int:
        return 2 * self.preroll

    @property
    def n_ext(self) -> int:
        return 2 * self.cycles.size - 1

    @property
    def players(self) -> np.ndarray:
        return np.array([slot_name(s) for s in self.slots])

    def frame_of_cycle(self, cycle) -> np.ndarray:
        """Extended frame index of simulation cycle ``cycle`` (may be fractional)."""
        return 2 * (np.asarray(cycle) - self.cycles[0])


def present_frames(present: np.ndarray) -> np.ndarray:
    """(2C-1, P) frames from (C, P) presence: a midway frame only where both cycles are."""
    out = np.empty((2 * present.shape[0] - 1,) + present.shape[1:], bool)
    out[0::2] = present
    out[1::2] = present[:-1] & present[1:]
    return out


def lerp_frames(cyc: np.ndarray) -> np.ndarray:
    """(2C-1, ...) frames from (C, ...) cycle values: exact at cycles, midpoints in between."""
    out = np.empty((2 * cyc.shape[0] - 1,) + cyc.shape[1:], dtype=np.float64)
    out[0::2] = cyc
    out[1::2] = 0.5 * (cyc[:-1] + cyc[1:])
    return out


def build_timeline(game: Game, start_cycle: int, cycles: int, *, preroll=D.PREROLL_CYCLES,
                   postroll=D.POSTROLL_CYCLES) -> Timeline:
    """Sample the log at every cycle of the extended window around ``start_cycle``.

    Cycles the log does not have (before its first or after its last show) repeat the nearest
    one; a time missing inside the log takes the latest earlier show.
    """
    if game.n_frames == 0:
        raise StimuliError(f"{game.path}: the log has no show frames to animate")
    cf = game.cycle_frames()
    times = game.time[cf].astype(np.int64)
    start_cycle, cycles = int(start_cycle), int(cycles)
    if cycles < 1:
        raise StimuliError(f"{game.path}: --cycles must be at least 1, got {cycles}")
    if start_cycle < times[0] or start_cycle > times[-1]:
        raise StimuliError(f"{game.path}: start cycle {start_cycle} is outside the log's cycles "
                           f"{times[0]}..{times[-1]}")
    want = np.arange(start_cycle - preroll, start_cycle + cycles + postroll + 1)
    i = np.clip(np.searchsorted(times, want, side="right") - 1, 0, times.size - 1)
    lf = cf[i]
    shown = lf[preroll:preroll + cycles + 1]
    slots = np.flatnonzero((game.state[shown] != 0).any(axis=0))
    if slots.size == 0:
        raise StimuliError(f"{game.path}: no active player in cycles {start_cycle}.."
                           f"{start_cycle + cycles - 1}")
    pos = game.pos[lf][:, slots].astype(np.float64)
    # an absent player (state 0) in part of the window: hold his nearest present position
    present = game.state[lf][:, slots] != 0
    if not present.all():
        idx = np.where(present, np.arange(lf.size)[:, None], -1)
        idx = np.maximum.accumulate(idx, axis=0)
        first_present = present.argmax(axis=0)
        idx = np.where(idx < 0, first_present[None, :], idx)
        pos = np.take_along_axis(pos, idx[..., None], axis=0)
    body = np.nan_to_num(game.body[lf][:, slots].astype(np.float64))
    neck = np.nan_to_num(game.neck[lf][:, slots].astype(np.float64))
    ball = game.ball[lf].astype(np.float64)
    smax = float(game.server_param.get("stamina_max", 8000.0) or 8000.0)
    stamina = game.stamina[lf][:, slots, 0].astype(np.float64) / smax
    stamina = np.clip(np.nan_to_num(stamina, nan=1.0), 0.0, 1.0)
    return Timeline(start_cycle, cycles, want, lf, slots, pos, body, neck, ball, stamina, preroll,
                    present)
