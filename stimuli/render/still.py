"""Single frames ("stills") of a game at a cycle, for a quick look and for the README."""
from __future__ import annotations

import numpy as np

from stimuli.errors import StimuliError
from stimuli.render import defaults as D

#: Cycles animated before the still's cycle, so that running and kicks are under way.
LEAD_CYCLES = 12


def attacking_side(game, cycle: int) -> str:
    """Side ('l'/'r') of the team that kicked the ball last at or before ``cycle`` ('l' if none)."""
    k = game.kicks
    if len(k):
        before = k[k["time"] <= cycle]
        if len(before):
            return str(before["side"][-1])
    return "l"


def still(log, cycle: int, *, camera: str = D.CAMERA, condition: str = "both",
          resolution=(1280, 720), defender: str | None = None,
          antialias: str = D.ANTIALIAS) -> np.ndarray:
    """Render the frame that shows simulation cycle ``cycle`` of a log: (H, W, 3) uint8.

    Parameters
    ----------
    log : a log path or a :class:`stimuli.game.Game`.
    cycle : the simulation cycle shown.
    camera, condition : as for clips.
    resolution : (width, height).
    defender : side of team A ('l'/'r'); default: the team that did not kick last.
    """
    from stimuli.animation import animate
    from stimuli.game import Game
    from stimuli.rcg import read_game
    from stimuli.render.renderer import Renderer, rgb

    game = log if isinstance(log, Game) else read_game(log)
    cycles = game.time[game.cycle_frames()] if game.n_frames else np.zeros(0)
    if not len(cycles):
        raise StimuliError(f"{game.path}: the log has no show frames")
    first, last = int(cycles.min()), int(cycles.max())
    if not first <= cycle <= last:
        raise StimuliError(f"{game.path}: cycle {cycle} is outside the log "
                           f"(cycles {first} to {last})")
    start = max(first, int(cycle) - LEAD_CYCLES)
    n = max(int(cycle) - start + 2, 2)
    if start + n > last + 1:
        start = max(first, last + 1 - n)
    motion = animate(game, start, n, condition=condition)
    if defender is None:
        defender = "r" if attacking_side(game, int(cycle)) == "l" else "l"
    width, height = resolution
    r = Renderer(width, height, antialias=antialias, goal_width=game.goal_width)
    k = int(np.argmin(np.abs(np.asarray(motion.cycle) - cycle)))
    frame = next(iter(r.frames(motion, camera, defender, frames=[k])))
    return rgb(frame, width, height).copy()
