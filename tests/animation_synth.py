"""Synthetic games for the animation tests: players moving along known paths (no kicks)."""
from __future__ import annotations

import numpy as np

from stimuli.game import Game, empty_frames, stoppage_index


def synthetic_game(paths, bodies, n=None, kicks=None) -> Game:
    """A game whose slot k follows ``paths[k]`` ((C, 2) metres per cycle, cycles 1..C) facing
    ``bodies[k]`` ((C,) degrees). Other slots are absent. The ball lies still at (0, 30)."""
    c = len(next(iter(paths.values())))
    d = empty_frames(c)
    d["time"] = np.arange(1, c + 1, dtype=np.int32)
    d["playmode"][:] = 3                                      # play_on
    d["ball"][:] = (0.0, 30.0, 0.0, 0.0)
    for slot, path in paths.items():
        d["state"][:, slot] = 1
        d["pos"][:, slot] = np.asarray(path, np.float32)
        d["body"][:, slot] = np.asarray(bodies[slot], np.float32)
        d["neck"][:, slot] = 0.0
        d["stamina"][:, slot] = (8000, 1, 1, 130000)
    d["stoppage"] = stoppage_index(d["time"])
    g = Game(path="synthetic.rcg", version="ULG6", team_names=("A", "B"),
             server_param={"ball_size": 0.085, "stamina_max": 8000}, **d)
    if kicks is not None:
        g.kicks = kicks
    return g


def line(speed_m_per_cycle, direction_deg, cycles, start=(0.0, 0.0)):
    """(C, 2) positions moving at a constant speed in one direction."""
    a = np.radians(direction_deg)
    t = np.arange(cycles)[:, None]
    return np.asarray(start) + t * speed_m_per_cycle * np.array([np.cos(a), np.sin(a)])
