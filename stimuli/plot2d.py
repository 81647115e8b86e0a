"""A top-down 2D plot of one window of a game: the pitch, the ball's path and the players.

Meant for checking by eye that a selected window is an attack: the ball path is drawn from
light to dark (start to end), the attacking team in red, the defending team in blue, each
player's track as a thin line with a hollow circle where it starts and a filled, numbered
circle where it ends; kicks are small crosses in the kicker's colour, a goal a yellow star.
The attacker's direction of play is the arrow under the pitch. Uses matplotlib's Agg canvas
directly (no pyplot, no display needed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Arc, Circle, Rectangle

from stimuli.attacks import defaults
from stimuli.attacks.windows import window_frames
from stimuli.errors import StimuliError
from stimuli.game import SLOT_UNUM, Game

ATTACK_COLOUR = "#d62728"
DEFEND_COLOUR = "#1f5fbf"
PITCH_COLOUR = "#e9f2e4"
LINE_COLOUR = "#8a9a84"


def draw_pitch(ax, goal_width: float = defaults.GOAL_WIDTH) -> None:
    """Field lines of the rcssserver pitch (105 x 68 m) in log coordinates on ``ax``."""
    L, Wd = defaults.PITCH_HALF_LENGTH, defaults.PITCH_HALF_WIDTH
    pa_l, pa_w = defaults.PENALTY_AREA_LENGTH, defaults.PENALTY_AREA_WIDTH / 2
    ga_l, ga_w = 5.5, 9.16
    kw = dict(fill=False, lw=1.0, ec=LINE_COLOUR, zorder=1)
    ax.add_patch(Rectangle((-L - 4, -Wd - 4), 2 * L + 8, 2 * Wd + 11, fc=PITCH_COLOUR, ec="none",
                           zorder=0))
    ax.add_patch(Rectangle((-L, -Wd), 2 * L, 2 * Wd, **kw))
    ax.plot([0, 0], [-Wd, Wd], color=LINE_COLOUR, lw=1.0, zorder=1)
    ax.add_patch(Circle((0, 0), 9.15, **kw))
    for sx in (-1, 1):
        ax.add_patch(Rectangle((sx * L - (pa_l if sx > 0 else 0), -pa_w), pa_l, 2 * pa_w, **kw))
        ax.add_patch(Rectangle((sx * L - (ga_l if sx > 0 else 0), -ga_w), ga_l, 2 * ga_w, **kw))
        ax.add_patch(Arc((sx * (L - 11), 0), 18.3, 18.3, theta1=127 if sx > 0 else -53,
                         theta2=233 if sx > 0 else 53, lw=1.0, ec=LINE_COLOUR, zorder=1))
        ax.add_patch(Rectangle((sx * L if sx > 0 else -L - 1.5, -goal_width / 2), 1.5,
                               goal_width, fc="#555555", ec="none", zorder=1))
    ax.set_xlim(-L - 4, L + 4)
    ax.set_ylim(Wd + 7, -Wd - 4)      # the log's y axis points down, as on the monitor
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_window(game: Game, start_cycle: int, cycles: int = defaults.CYCLES, *,
                attacker_side: str = "l", title: str | None = None, path=None,
                size=(10.0, 7.0), dpi: int = 100) -> Figure:
    """Plot cycles ``start_cycle .. start_cycle + cycles - 1`` of ``game`` from above.

    Parameters
    ----------
    game
        The game.
    start_cycle, cycles
        The window (simulation cycles).
    attacker_side
        'l' or 'r': which team is drawn as the attacker (red).
    title
        Figure title; a default names the log, the cycles and the teams.
    path
        When given, the figure is saved there as PNG (folders are created).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if attacker_side not in ("l", "r"):
        raise StimuliError(f"attacker_side: expected 'l' or 'r', got {attacker_side!r}")
    frames = window_frames(game, start_cycle, cycles)
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.02, 0.06, 0.96, 0.86])
    draw_pitch(ax, game.goal_width)
    colours = {attacker_side: ATTACK_COLOUR, ("r" if attacker_side == "l" else "l"): DEFEND_COLOUR}
    _draw_players(ax, game, frames, colours)
    _draw_ball(ax, game.ball[frames, :2].astype(float))
    t0, t1 = int(start_cycle), int(start_cycle) + int(cycles)
    goals = _draw_events(ax, game, t0, t1, colours)
    sign = 1 if attacker_side == "l" else -1
    ax.annotate("", xy=(sign * 20, 36.6), xytext=(-sign * 20, 36.6),
                arrowprops=dict(arrowstyle="->", color=ATTACK_COLOUR, lw=2))
    names = game.team_names or ("l", "r")
    att = names[0 if attacker_side == "l" else 1]
    dfd = names[1 if attacker_side == "l" else 0]
    ax.text(0, 39.4, f"{att} attacks", color=ATTACK_COLOUR, ha="center", va="center", fontsize=9)
    if title is None:
        title = (f"{Path(str(game.path)).name}  cycles {t0}-{t1 - 1}  "
                 f"{att} (red) -> {dfd} (blue)" + ("  GOAL" if goals else ""))
    fig.suptitle(title, fontsize=10)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format="png")
    return fig


def _draw_players(ax, game: Game, frames: np.ndarray, colours: dict) -> None:
    """Each present player's path, with a ring where it starts and his number where it ends.

    Parameters
    ----------
    ax
        The axes.
    game
        The game.
    frames
        The window's frames (:func:`stimuli.attacks.windows.window_frames`).
    colours
        Side -> colour.
    """
    pos = game.pos[frames].astype(float)
    present = game.state[frames] != 0
    for slot in np.flatnonzero(present.any(axis=0)):
        side = "l" if slot < 11 else "r"
        c = colours[side]
        p = np.where(present[:, slot, None], pos[:, slot], np.nan)
        ax.plot(p[:, 0], p[:, 1], color=c, lw=0.7, alpha=0.45, zorder=2)
        ok = np.flatnonzero(np.isfinite(p[:, 0]))
        if ok.size:
            a, b = p[ok[0]], p[ok[-1]]
            ax.add_patch(Circle(a, 0.9, fill=False, ec=c, lw=1.0, zorder=3))
            ax.add_patch(Circle(b, 1.1, fc=c, ec="white", lw=0.8, zorder=4))
            ax.text(b[0], b[1], str(SLOT_UNUM[slot]), color="white", fontsize=7, ha="center",
                    va="center", zorder=5, fontweight="bold")


def _draw_ball(ax, ball: np.ndarray) -> None:
    """The ball's path, darker as time goes on, not drawn across the referee's relocations.

    Parameters
    ----------
    ax
        The axes.
    ball
        (N, 2) the ball's position per frame of the window.
    """
    seg = np.stack([ball[:-1], ball[1:]], axis=1)
    jump = np.hypot(*(ball[1:] - ball[:-1]).T) > defaults.MAX_BALL_STEP_M
    lc = LineCollection(seg[~jump], cmap="Greys", norm=None, lw=2.2, zorder=6)
    lc.set_array(np.linspace(0.35, 1.0, len(seg))[~jump])
    lc.set_clim(0, 1)
    ax.add_collection(lc)
    ax.plot(*ball[0], "o", ms=6, mfc="white", mec="black", zorder=7)
    ax.plot(*ball[-1], "o", ms=7, mfc="black", mec="white", zorder=7)


def _draw_events(ax, game: Game, t0: int, t1: int, colours: dict) -> int:
    """The kicks (crosses in the kicker's colour) and goals (stars) of cycles ``t0 .. t1 - 1``.

    Returns
    -------
    int
        The number of goals drawn.
    """
    k = game.kicks[(game.kicks["time"] >= t0) & (game.kicks["time"] < t1)]
    for side in ("l", "r"):
        ks = k[k["side"] == side]
        ax.plot(ks["ball_x"], ks["ball_y"], "x", color=colours[side], ms=5, mew=1.4, zorder=8)
    g = game.goals[(game.goals["time"] >= t0) & (game.goals["time"] < t1)]
    for goal in g:
        bx, by = game.ball[goal["frame"], :2]
        ax.plot(bx, by, "*", ms=18, color="#ffd400", mec="black", zorder=9)
    return len(g)


def plot_selection(selection, games, out_dir) -> list[Path]:
    """One PNG per selected sequence, ``out_dir/<sequence_id>.png``; returns the paths.

    ``games`` are the :class:`Game` objects the selection was made from (matched by file name).
    """
    by_log = {Path(str(g.path)).name: g for g in games}
    out = []
    for row in selection.table.itertuples(index=False):
        if row.log not in by_log:
            raise StimuliError(f"{row.log}: the game of sequence {row.sequence_id} is not among "
                               "the games given to plot")
        game = by_log[row.log]
        title = (f"{row.sequence_id}: {row.attacker} (red) -> {row.defender} (blue)   "
                 f"{row.log}  cycles {row.start_cycle}-{row.end_cycle - 1}\n"
                 f"progress {row.ball_progress_m:.1f} m, score {row.score:.1f}"
                 + (f", GOAL at {row.goal_cycle}" if row.ends_in_goal else ", no goal"))
        p = Path(out_dir) / f"{row.sequence_id}.png"
        plot_window(game, row.start_cycle, row.end_cycle - row.start_cycle,
                    attacker_side=row.attacker_side, title=title, path=p)
        out.append(p)
    return out
