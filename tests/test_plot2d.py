"""The top-down 2D plot of a window, drawn from a real game and read back as a PNG."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from stimuli.attacks import select_sequences
from stimuli.errors import StimuliError
from stimuli.plot2d import ATTACK_COLOUR, DEFEND_COLOUR, plot_selection, plot_window
from stimuli.rcg import read_game


@pytest.fixture(scope="module")
def game(data_logs):
    return read_game(Path(data_logs) / "g01_Chaser_6-vs-Zoner_32.rcg.gz")


def _rgb(hex_colour):
    h = hex_colour.lstrip("#")
    return np.array([int(h[i:i + 2], 16) for i in (0, 2, 4)])


def _count(img, hex_colour, tol=12):
    return int((np.abs(img[:, :, :3].astype(int) - _rgb(hex_colour)).max(axis=2) <= tol).sum())


def _centroid_x(img, hex_colour, tol=12):
    ys, xs = np.nonzero((np.abs(img[:, :, :3].astype(int) - _rgb(hex_colour)).max(axis=2) <= tol))
    return xs.mean()


def test_plot_window_png(game, tmp_path):
    gc = int(game.goals["time"][game.goals["side"] == "r"][1])   # a Zoner goal
    start = gc - 99
    p = tmp_path / "w.png"
    fig = plot_window(game, start, 100, attacker_side="r", path=p)
    assert fig is not None and p.is_file()
    img = np.asarray(Image.open(p).convert("RGB"))
    assert img.shape == (700, 1000, 3)
    # both teams drawn, the attacker in red, the defender in blue, and a dark ball path
    red, blue = _count(img, ATTACK_COLOUR), _count(img, DEFEND_COLOUR)
    assert red > 200 and blue > 200
    assert (img.max(axis=2) < 60).sum() > 200
    # the goal star (yellow) is drawn near the left goal (Zoner attacks toward -x)
    ys, xs = np.nonzero((img[:, :, 0] > 230) & (img[:, :, 1] > 190) & (img[:, :, 2] < 60))
    assert xs.size > 50 and xs.mean() < img.shape[1] * 0.2


def test_plot_colours_follow_the_attacker(game, tmp_path):
    """Chaser (left) kicks off at cycle 1 with its players in the left half: red pixels sit
    left when Chaser is the attacker and right when Zoner is."""
    a = np.asarray(Image.open(_save(game, "l", tmp_path / "l.png")).convert("RGB"))
    b = np.asarray(Image.open(_save(game, "r", tmp_path / "r.png")).convert("RGB"))
    assert _centroid_x(a, ATTACK_COLOUR) < _centroid_x(a, DEFEND_COLOUR)
    assert _centroid_x(b, ATTACK_COLOUR) > _centroid_x(b, DEFEND_COLOUR)


def _save(game, side, path):
    plot_window(game, 1, 30, attacker_side=side, path=path)
    return path


def test_plot_errors(game):
    with pytest.raises(StimuliError, match="cycle 3000"):
        plot_window(game, 2950, 100)
    with pytest.raises(StimuliError, match="attacker_side"):
        plot_window(game, 1, 50, attacker_side="x")


def test_plot_selection_one_png_per_sequence(game, tmp_path):
    sel = select_sequences([game], cycles=200)
    paths = plot_selection(sel, [game], tmp_path / "plots")
    assert [p.name for p in paths] == [f"{s}.png" for s in sel.table["sequence_id"]]
    assert all(Image.open(p).size == (1000, 700) for p in paths)


def test_the_goals_are_drawn_as_wide_as_the_log_says(game):
    """The goal rectangles take the game's goal width (server parameter goal_width)."""
    import dataclasses

    from matplotlib.patches import Rectangle

    def goal_heights(g):
        fig = plot_window(g, 1000, 50)
        return sorted({round(p.get_height(), 3) for p in fig.axes[0].patches
                       if isinstance(p, Rectangle) and p.get_facecolor()[:3] != (1, 1, 1)
                       and abs(p.get_width() - 1.5) < 1e-9})

    assert goal_heights(game) == [14.02]
    wide = dataclasses.replace(game, server_param={**game.server_param, "goal_width": 20.0})
    assert goal_heights(wide) == [20.0]
