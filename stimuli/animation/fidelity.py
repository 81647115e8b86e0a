"""Measured fidelity of a motion: the figures of issue 4, each with its limit.

:func:`measure` returns a dict of figures; :func:`check` the list of limits that fail. The
root-vs-log figure needs the game (``game=``); everything else comes from the motion alone.

Definitions:
- *kick window*: frames from 8 before a kick's contact to 8 after it (the root shift's ramp);
  "outside kicks" means outside the windows of the listed kicks and, when the game is given,
  of every logged kick (the root shift is the same in all conditions; a merged hyper-kick lasts
  as long as its logged kicks); without the game, the window's first and last 16 frames and
  24 frames after each listed contact count as kick frames too (approximate);
- *on the ground*: a foot whose lowest box corner is below 1 cm (``ON_GROUND_M``); its sliding
  per frame is the smaller horizontal displacement of heel and toe (a rolling foot keeps one
  of them fixed), counted when it is on the ground in both frames and the root does not glide
  (faster than 11 m/s within 2 frames: server moves; :func:`glide_frames`); its median, 95th
  and 99th percentile are limited;
- *steps*: touchdowns (a foot lifted above 4 cm comes down below 1 cm); steps/s is the most
  touchdowns of one player in any 1 s window;
- *absent* players (state 0 in the log: disconnected, not drawn) count in no figure while
  absent (``Motion.present``);
- *detail* (graded detail, ``Motion.detail`` where the engine set it, else 1): the figures
  hold at every level; level 0 is the neutral pose of ``none`` and is checked as ``none``;
- *joint jump*: the largest change of a joint's position relative to the pelvis between two
  consecutive frames, teleports (server moves) excluded.
"""
from __future__ import annotations

import numpy as np

from stimuli.animation import defaults as D
from stimuli.motion import Motion

LIMITS = {
    "root_error_cm_max": 0.0,          # at cycle frames outside kicks (float32 storage: < 1e-3)
    "toe_ball_cm_max": 3.0,
    "slide_cm_median": 2.0,
    "slide_cm_p95": 3.0,
    "slide_cm_p99": 8.0,
    "slide_cm_p95_window_max": 3.0,    # the worst 20 s window of a longer motion
    "slide_cm_p99_window_max": 8.0,
    "steps_per_s_max": 5.0,
    "joint_jump_m_max": 0.6,
    "below_ground_cm_max": 1.0,
}
KICK_WINDOW = 8
STEP_LIFT_M = 0.04                     # a step lifts the foot at least this high
TOL_CM = 1e-3                          # float32 coordinates on a 105 m field: 4 micrometres


def _foot_geometry(m: Motion):
    """Lowest corner height (F, P, 2) and heel/toe positions (F, P, 2, 3) of both feet
    (the fourth item, kept for callers, is None).

    The foot box runs from heel to toe, its width axis horizontal across the foot (as
    :func:`stimuli.animation.body.segment_frames` lays it), so its lowest corner is the
    centre's height less half the length times the long axis' vertical part and half the
    depth times its horizontal part (closed form: no box corners needed)."""
    names = list(m.joint_names)
    heel = np.stack([m.joints[:, :, names.index(f"{s}_heel")] for s in "lr"], 2).astype(np.float64)
    toe = np.stack([m.joints[:, :, names.index(f"{s}_toe")] for s in "lr"], 2).astype(np.float64)
    d = toe - heel
    length = np.sqrt((d * d).sum(-1))
    uz = d[..., 2] / np.maximum(length, 1e-9)
    horiz = np.sqrt(np.maximum(1.0 - uz * uz, 0.0))
    b = int(np.flatnonzero(m.segment_names == "l_foot")[0])
    half_depth = 0.5 * float(m.segment_size[b, 1])
    low = 0.5 * (heel[..., 2] + toe[..., 2]) - 0.5 * length * np.abs(uz) - half_depth * horiz
    return low, heel, toe, None


def glide_frames(m: Motion) -> np.ndarray:
    """(F, P) True where the engine lets the feet glide: the root moves faster than 11 m/s
    (``GLIDE_M_PER_FRAME``: server moves, a kick's shift on top of a sprint) into or out of
    the frame, and 2 frames on either side (as :func:`stimuli.animation.animate` does)."""
    f, p = m.root.shape[:2]
    fast = np.zeros((f, p), bool)
    if f > 1:
        fast[1:] = np.hypot(*np.diff(m.root, axis=0).transpose(2, 0, 1)) > D.GLIDE_M_PER_FRAME
    out = fast.copy()
    for d in (1, 2):
        out[d:] |= fast[:-d]
        out[:-d] |= fast[d:]
    return out


def kick_mask(m: Motion, kick_frames=None, kick_players=None, width=KICK_WINDOW) -> np.ndarray:
    """(F, P) True within ``width`` frames of a kick contact (default: the motion's kicks)."""
    f, p = m.root.shape[:2]
    mask = np.zeros((f, p), bool)
    fr = m.kicks[:, 0] if kick_frames is None else np.asarray(kick_frames)
    pl = m.kicks[:, 1] if kick_players is None else np.asarray(kick_players)
    for d in range(-width, width + 1):
        k = fr + d
        ok = (k >= 0) & (k < f)
        mask[k[ok], pl[ok]] = True
    return mask


def _log_kick_frames(m: Motion, game):
    """Contact frames and player indices of the log's kicks in the motion's window."""
    from stimuli.game import slot_name
    if game is None or game.kicks.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    ids = {pid: i for i, pid in enumerate(m.players.tolist())}
    start = m.cycle[0]
    fr, pl = [], []
    for k in game.kicks:
        pid = slot_name(int(k["slot"]))
        if pid in ids:
            frame = int(round(2 * (int(k["time"]) - start) - 1))
            if -4 * KICK_WINDOW <= frame < m.n_frames + 4 * KICK_WINDOW:  # edges count too
                fr.append(frame)
                pl.append(ids[pid])
    return np.array(fr, int), np.array(pl, int)


def measure(m: Motion, game=None) -> dict:
    """All figures of the motion (and of its match with the log when ``game`` is given).

    Parameters
    ----------
    m
        The motion.
    game
        The game it was animated from, or None (then the root is not compared with the log
        and the kick windows are estimated).

    Returns
    -------
    dict
        The figures, in the order :func:`format_figures` and the reports show them
        (docs/animation.md); absent players are left out of every figure.
    """
    out: dict = {"condition": m.condition, "detail": float(getattr(m, "detail", 1.0)),
                 "frames": m.n_frames, "players": m.n_players, "kicks": int(m.kicks.shape[0])}
    names = list(m.joint_names)
    # absent players (disconnected: not drawn) are left out of every figure
    here = np.asarray(m.present, bool)
    pair_here = here[1:] & here[:-1]
    out["absent_player_frames"] = int((~here).sum())
    if game is not None:
        out.update(_root_figures(m, game, here))
    out.update(_contact_figures(m, names))
    out.update(_feet_figures(m, here, pair_here))
    # -- joint jumps relative to the pelvis
    pel = m.joints[:, :, names.index("pelvis")][:, :, None, :].astype(np.float64)
    rel = m.joints.astype(np.float64) - pel
    jump = np.linalg.norm(np.diff(rel, axis=0), axis=-1).max(axis=-1)        # (F-1, P)
    moved = np.hypot(*np.diff(m.root, axis=0).transpose(2, 0, 1))
    jump = np.where((moved > D.TELEPORT_M / 2) | ~pair_here, 0.0, jump)
    out["joint_jump_m_max"] = float(jump.max()) if jump.size else 0.0
    out.update(_pose_figures(m, game))
    return out


def _root_figures(m: Motion, game, here: np.ndarray) -> dict:
    """The root against the log at the cycle frames outside kicks, and the kicks' shift.

    Parameters
    ----------
    m
        The motion.
    game
        Its game.
    here
        (F, P) the players present.

    Returns
    -------
    dict
        ``root_error_cm_max``, ``root_cycle_frames_checked``, ``root_cycle_frames_in_kicks``
        and, with kicks, ``kick_shift_m_max`` (the shift the kicks needed at the contacts).
    """
    from stimuli.game import N_SLOTS, slot_name
    out = {}
    cf = game.cycle_frames()
    times = game.time[cf]
    slot_of = {slot_name(s): s for s in range(N_SLOTS)}
    slots = np.array([slot_of[p] for p in m.players.tolist()])
    even = np.flatnonzero(np.isclose(m.cycle % 1.0, 0.0))
    cyc = m.cycle[even].astype(np.int64)
    idx = cf[np.clip(np.searchsorted(times, cyc, side="right") - 1, 0, times.size - 1)]
    log = game.pos[idx][:, slots].astype(np.float64)
    kf, kp = _log_kick_frames(m, game)
    mask = kick_mask(m) | kick_mask(m, kf, kp)
    err = np.hypot(*(m.root[even] - log).transpose(2, 0, 1)) * 100.0
    sel = ~mask[even] & here[even]
    out["root_error_cm_max"] = float(err[sel].max()) if sel.any() else 0.0
    out["root_cycle_frames_checked"] = int(sel.sum())
    out["root_cycle_frames_in_kicks"] = int((~sel).sum())
    if m.kicks.shape[0]:
        kcyc = m.cycle[m.kicks[:, 0]]
        lo = np.floor(kcyc).astype(np.int64)
        i0 = cf[np.clip(np.searchsorted(times, lo, side="right") - 1, 0, times.size - 1)]
        i1 = cf[np.clip(np.searchsorted(times, lo + 1, side="right") - 1, 0, times.size - 1)]
        s = slots[m.kicks[:, 1]]
        mid = 0.5 * (game.pos[i0, s] + game.pos[i1, s])
        sh = np.hypot(*(m.root[m.kicks[:, 0], m.kicks[:, 1]] - mid).T)
        out["kick_shift_m_max"] = float(sh.max())
    return out


def _contact_figures(m: Motion, names: list) -> dict:
    """The kicking toe's distance to the ball's surface at the contacts.

    Returns
    -------
    dict
        ``toe_ball_cm_max``, ``toe_ball_cm_median``, ``kicks_over_3cm`` (0 without kicks).
    """
    if not m.kicks.shape[0]:
        return {"toe_ball_cm_max": 0.0, "toe_ball_cm_median": 0.0, "kicks_over_3cm": 0}
    toe_idx = np.where(m.kicks[:, 2] == 0, names.index("l_toe"), names.index("r_toe"))
    toe = m.joints[m.kicks[:, 0], m.kicks[:, 1], toe_idx].astype(np.float64)
    d = np.abs(np.linalg.norm(toe - m.ball[m.kicks[:, 0]], axis=1) - m.ball_radius) * 100
    return {"toe_ball_cm_max": float(d.max()), "toe_ball_cm_median": float(np.median(d)),
            "kicks_over_3cm": int((d > 3.0).sum())}


def _feet_figures(m: Motion, here: np.ndarray, pair_here: np.ndarray) -> dict:
    """The feet: below the ground, sliding while on it, steps per second.

    Parameters
    ----------
    m
        The motion.
    here, pair_here
        (F, P) the players present, (F-1, P) present in a frame and the one before.

    Returns
    -------
    dict
        ``below_ground_cm_max``, the slide figures of :func:`_slide_figures`,
        ``slide_frames_checked``, ``slide_frames_gliding`` and ``steps_per_s_max``.
    """
    low, heel, toe, _ = _foot_geometry(m)
    out = {"below_ground_cm_max":
           float(max(0.0, -low[here].min()) * 100.0) if here.any() else 0.0}
    ground = low < D.ON_GROUND_M
    # touchdowns with hysteresis: on the ground below 1 cm, in the air again above 4 cm
    state = ground.copy()
    air = low > STEP_LIFT_M
    for k in range(1, state.shape[0]):
        state[k] = np.where(ground[k], True, np.where(air[k], False, state[k - 1]))
    both = ground[1:] & ground[:-1]
    glide = glide_frames(m)
    both &= (~(glide[1:] | glide[:-1]) & pair_here)[..., None]
    dh = np.linalg.norm(np.diff(heel[..., :2], axis=0), axis=-1)
    dt_ = np.linalg.norm(np.diff(toe[..., :2], axis=0), axis=-1)
    slide_all = np.minimum(dh, dt_) * 100.0
    out.update(_slide_figures(slide_all, both))
    out["slide_frames_gliding"] = int(((ground[1:] & ground[:-1]) & ~both).sum())
    touch = state[1:] & ~state[:-1] & pair_here[..., None]    # (F-1, P, 2)
    out["steps_per_s_max"] = _steps_per_s_max(touch.sum(axis=2).astype(np.int64))
    return out


def _slide_figures(slide_all: np.ndarray, both: np.ndarray) -> dict:
    """How far the feet slide while on the ground.

    Parameters
    ----------
    slide_all
        (F-1, P, 2) the lesser of heel and toe travel into each frame, cm.
    both
        (F-1, P, 2) the foot is on the ground in the frame and the one before (and neither
        glides).

    Returns
    -------
    dict
        ``slide_cm_median``, ``_p90``, ``_p95``, ``_p99``; for a motion longer than 20 s the
        worst 20 s window's (windows every 10 s) ``slide_cm_p95_window_max`` and
        ``slide_cm_p99_window_max``; ``slide_frames_checked``.
    """
    slide = slide_all[both]
    out = {"slide_cm_median": float(np.median(slide)) if slide.size else 0.0}
    for q in (90, 95, 99):
        out[f"slide_cm_p{q}"] = float(np.percentile(slide, q)) if slide.size else 0.0
    win, hop = 20 * D.FPS, 10 * D.FPS
    if both.shape[0] > win:
        p95, p99 = [], []
        for a in range(0, both.shape[0] - win + hop, hop):
            v = slide_all[a:a + win][both[a:a + win]]
            if v.size:
                p95.append(np.percentile(v, 95))
                p99.append(np.percentile(v, 99))
        out["slide_cm_p95_window_max"] = float(max(p95, default=0.0))
        out["slide_cm_p99_window_max"] = float(max(p99, default=0.0))
    out["slide_frames_checked"] = int(slide.size)
    return out


def _steps_per_s_max(per_player: np.ndarray) -> float:
    """The most touchdowns of one player in any second (the mean rate of a shorter motion).

    Parameters
    ----------
    per_player
        (F-1, P) touchdowns per frame and player.
    """
    win = D.FPS
    if per_player.shape[0] >= win:
        c = np.cumsum(np.vstack([np.zeros((1, per_player.shape[1]), np.int64), per_player]), 0)
        steps = (c[win:] - c[:-win]).max()
    else:
        steps = per_player.sum(axis=0).max() * D.FPS / max(per_player.shape[0], 1)
    return float(steps)


def _pose_figures(m: Motion, game) -> dict:
    """How far the pose, relative to root and heading, changes (the conditions' invariants).

    Parameters
    ----------
    m
        The motion.
    game
        Its game (the kick windows exactly), or None: then the kicks just outside the window
        and the length of merged hyper-kicks are unknown, so the window's edges and 3 windows
        after each contact are spared.

    Returns
    -------
    dict
        ``exact_kick_windows``, ``pose_change_m_max`` and ``pose_change_outside_kicks_m_max``
        (against each player's first frame outside kicks).
    """
    h = np.radians(m.heading)[..., None]
    dx = m.joints[..., 0] - m.root[..., None, 0]
    dy = m.joints[..., 1] - m.root[..., None, 1]
    local = np.stack([dx * np.cos(h) + dy * np.sin(h), -dx * np.sin(h) + dy * np.cos(h),
                      m.joints[..., 2]], -1)
    in_kick = kick_mask(m, width=KICK_WINDOW)
    if game is not None:
        in_kick |= kick_mask(m, *_log_kick_frames(m, game), width=KICK_WINDOW)
    else:
        edge = 2 * KICK_WINDOW
        in_kick[:edge] = True
        in_kick[-edge:] = True
        for d in range(KICK_WINDOW, 3 * KICK_WINDOW + 1):
            k = m.kicks[:, 0] + d
            ok = k < m.n_frames
            in_kick[k[ok], m.kicks[ok, 1]] = True
    ref_frame = np.where((~in_kick).any(axis=0), (~in_kick).argmax(axis=0), 0)
    ref = local[ref_frame, np.arange(local.shape[1])]
    dev = np.linalg.norm(local - ref[None], axis=-1).max(axis=-1)            # (F, P)
    return {"exact_kick_windows": game is not None,
            "pose_change_m_max": float(dev.max()),
            "pose_change_outside_kicks_m_max":
            float(dev[~in_kick].max()) if (~in_kick).any() else 0.0}


def check(fig: dict) -> list[str]:
    """Limits the figures break (empty list: all hold), as readable lines."""
    bad = []
    for key, limit in LIMITS.items():
        if key not in fig:
            continue
        tol = TOL_CM if key == "root_error_cm_max" else 1e-9
        if fig[key] > limit + tol:
            bad.append(f"{key} = {fig[key]:.4g} > {limit}")
    cond = fig.get("condition")
    if fig.get("detail", 1.0) == 0.0 and cond in ("run", "kick", "both"):
        cond = "none"                   # graded detail 0: the neutral pose of 'none'
    if cond in ("none", "kick"):
        bad = [b for b in bad if not b.startswith("slide_cm_")]   # the neutral pose glides
    if cond == "none" and fig["pose_change_m_max"] > 1e-4:
        bad.append(f"none: pose changes by {fig['pose_change_m_max']:.4g} m relative to root/heading")
    if cond in ("none", "run") and fig["kicks"]:
        bad.append(f"{cond}: {fig['kicks']} kick contacts listed")
    if cond == "kick" and fig["pose_change_outside_kicks_m_max"] > 1e-4:
        bad.append(f"kick: pose changes by {fig['pose_change_outside_kicks_m_max']:.4g} m outside kicks")
    return bad


def format_figures(fig: dict) -> str:
    """The figures as aligned 'name  value  (limit)' lines."""
    lines = []
    for k, v in fig.items():
        lim = LIMITS.get(k)
        val = f"{v:.4g}" if isinstance(v, float) else str(v)
        lines.append(f"{k:34s} {val:>10s}" + (f"   (limit {lim})" if lim is not None else ""))
    return "\n".join(lines)
