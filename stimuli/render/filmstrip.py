"""Motion sheets ("filmstrips"): consecutive frames of one player, tiled, for judging the gait.

A close camera follows the player from his left, across the way he goes over the strip (the
direction is fixed for the whole strip, so the pitch's markings are a steady reference), N consecutive frames are rendered as in the
clips and tiled row by row; under each tile: the frame number, the cycle it shows, and each
foot's state: ``down`` (its lowest corner within 1 cm of the ground, with the distance it
slid since the previous frame when that one was down too), ``air`` or ``absent``.
"""
from __future__ import annotations

import numpy as np

from stimuli.errors import StimuliError
from stimuli.render import defaults as D

TILE = (320, 360)            # width, height of one tile (pixels)
COLUMNS = 8
DISTANCE_M = 5.5             # camera from the player (horizontal)
HEIGHT_M = 1.3               # camera height
FOV_DEG = 34.0


def follow_camera(motion, player: int):
    """A :class:`stimuli.render.camera.CameraPath` that follows ``player`` from his left,
    across the way he goes over the strip, aimed at his smoothed pelvis."""
    from stimuli.render.camera import CameraPath
    from stimuli.render.scene import to_world

    names = [str(n) for n in motion.joint_names]
    pel = to_world(np.asarray(motion.joints[:, player, names.index("pelvis")], np.float64))
    f = pel.shape[0]
    # a short moving average: the camera glides with the player, not with each step
    k = min(5, f)
    pad = np.concatenate([np.repeat(pel[:1], k // 2, 0), pel, np.repeat(pel[-1:], k - 1 - k // 2, 0)])
    centre = np.stack([pad[i:i + f] for i in range(k)]).mean(0)
    # the camera looks across his way over the strip (his mean facing when he hardly moves)
    way = centre[-1, :2] - centre[0, :2]
    if np.hypot(*way) < 0.5:
        h = np.radians(np.asarray(motion.heading[:, player], np.float64))
        mean = np.arctan2(np.sin(h).mean(), np.cos(h).mean())
        way = np.array([np.cos(mean), -np.sin(mean)])          # log angle -> world direction
    way = way / np.hypot(*way)
    side = np.array([-way[1], way[0], 0.0])                    # his left in the world
    target = centre.copy()
    target[:, 2] = 0.75
    eye = target + DISTANCE_M * side
    eye[:, 2] = HEIGHT_M
    return CameraPath(f"follow:{motion.players[player]}", eye, target, np.full(f, FOV_DEG),
                      params={"kind": "follow", "player": str(motion.players[player]),
                              "distance_m": DISTANCE_M, "height_m": HEIGHT_M, "fov": FOV_DEG})


def foot_states(motion, player: int) -> list[str]:
    """One caption line per frame: each foot ``down`` (slide cm) / ``air`` / ``absent``."""
    from stimuli.animation import defaults as AD
    from stimuli.animation.fidelity import _foot_geometry

    low, heel, toe, _ = _foot_geometry(motion)
    low, heel, toe = low[:, player], heel[:, player], toe[:, player]
    here = np.asarray(motion.present, bool)[:, player]
    down = low < AD.ON_GROUND_M
    lines = []
    for k in range(low.shape[0]):
        parts = []
        for i, name in enumerate("LR"):
            if not here[k]:
                parts.append(f"{name} absent")
            elif down[k, i]:
                if k and down[k - 1, i] and here[k - 1]:
                    slid = min(np.hypot(*(heel[k, i, :2] - heel[k - 1, i, :2])),
                               np.hypot(*(toe[k, i, :2] - toe[k - 1, i, :2]))) * 100
                    parts.append(f"{name} down {slid:.1f}cm")
                else:
                    parts.append(f"{name} down")
            else:
                parts.append(f"{name} air")
        lines.append("  ".join(parts))
    return lines


def filmstrip(log, start_cycle: float, player: str, frames: int = 24, condition: str = "both",
              columns: int = COLUMNS, tile=TILE, antialias: str = D.ANTIALIAS,
              detail: float = 1.0):
    """The sheet as an (H, W, 3) uint8 array: ``frames`` consecutive frames from the one
    showing ``start_cycle`` (fractional cycles allowed: .5 is the midway frame), at graded
    animation ``detail`` (default 1: full)."""
    from stimuli.animation import animate
    from stimuli.game import Game
    from stimuli.rcg import read_game
    from stimuli.render.renderer import Renderer, rgb

    if frames < 1 or frames > 400:
        raise StimuliError(f"--frames {frames}: expected 1 to 400")
    game = log if isinstance(log, Game) else read_game(log)
    cyc = game.time[game.cycle_frames()] if game.n_frames else np.zeros(0)
    if not len(cyc):
        raise StimuliError(f"{game.path}: the log has no show frames")
    first = int(np.floor(start_cycle))
    lead = 12                                   # cycles animated before: the gait under way
    a0 = max(int(cyc.min()), first - lead)
    n = int(np.ceil(start_cycle + frames / 2.0)) - a0 + 1
    if not int(cyc.min()) <= first <= int(cyc.max()):
        raise StimuliError(f"{game.path}: --start {start_cycle} is outside the log's cycles "
                           f"{int(cyc.min())}..{int(cyc.max())}")
    motion = animate(game, a0, max(n, 1), condition=condition, detail=detail)
    ids = [str(p) for p in motion.players]
    if player not in ids:
        raise StimuliError(f"{game.path}: no player {player!r} on the field in cycles "
                           f"{a0}..{a0 + n - 1} (players: {', '.join(ids)})")
    p = ids.index(player)
    k0 = int(round(2 * (start_cycle - a0)))
    ks = [k for k in range(k0, k0 + frames) if k < motion.n_frames]
    w, h = tile
    r = Renderer(w, h, antialias=antialias, goal_width=game.goal_width)
    path = follow_camera(motion, p)
    defender = "r" if player.startswith("l") else "l"
    shots = [rgb(fr, w, h).copy() for fr in r.frames(motion, path, defender, frames=ks)]
    states = foot_states(motion, p)
    return _tile(shots, [f"frame {k - k0}  cycle {motion.cycle[k]:.1f}" for k in ks],
                 [states[k] for k in ks],
                 f"{game.path.split('/')[-1]}  player {player}  condition {condition}  "
                 + (f"detail {detail:g}  " if detail != 1.0 else "")
                 + f"from cycle {start_cycle:g}", columns)


def _tile(images, top_lines, bottom_lines, title, columns):
    """Tiles with two caption lines each, and a title, drawn with Pillow."""
    from PIL import Image, ImageDraw, ImageFont

    h, w = images[0].shape[:2]
    cap = 34
    cols = min(columns, len(images))
    rows = -(-len(images) // cols)
    sheet = Image.new("RGB", (cols * w, 28 + rows * (h + cap)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=13)
    except TypeError:                            # Pillow < 10.1
        font = ImageFont.load_default()
    draw.text((6, 6), title, fill=(235, 235, 235), font=font)
    for i, img in enumerate(images):
        x, y = (i % cols) * w, 28 + (i // cols) * (h + cap)
        sheet.paste(Image.fromarray(img), (x, y))
        draw.text((x + 4, y + h + 2), top_lines[i], fill=(235, 235, 235), font=font)
        colour = (255, 140, 120) if "cm" in bottom_lines[i] and _slid(bottom_lines[i]) else (170, 220, 170)
        draw.text((x + 4, y + h + 17), bottom_lines[i], fill=colour, font=font)
    return np.asarray(sheet)


def _slid(line: str, limit_cm: float = 3.0) -> bool:
    """Whether a caption reports a planted foot that slid more than ``limit_cm``."""
    vals = [float(t[:-2]) for t in line.split() if t.endswith("cm")]
    return any(v > limit_cm for v in vals)
