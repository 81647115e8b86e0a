"""The game model's derived properties: the goal width every part of the pipeline uses."""
from __future__ import annotations

import dataclasses

import numpy as np

from stimuli.attacks.windows import _goal_geometry
from stimuli.game import DEFAULT_GOAL_WIDTH
from stimuli.rcg import read_game


def test_goal_width_comes_from_the_logs_server_parameters(data_logs, shared_logs):
    g = read_game(data_logs / "g01_Chaser_6-vs-Zoner_32.rcg.gz")
    assert g.goal_width == float(g.server_param["goal_width"]) == 14.02
    wide = dataclasses.replace(g, server_param={**g.server_param, "goal_width": 20.0})
    assert wide.goal_width == 20.0 and _goal_geometry(wide)[1] == 20.0
    for bad in (None, "x", -3.0, float("nan")):
        sp = {k: v for k, v in g.server_param.items() if k != "goal_width"}
        if bad is not None:
            sp["goal_width"] = bad
        assert dataclasses.replace(g, server_param=sp).goal_width == DEFAULT_GOAL_WIDTH
    # a binary (v3) log carries its own server parameters too
    b = read_game(shared_logs / "rcssserver-binary" / sorted(
        p.name for p in (shared_logs / "rcssserver-binary").glob("*.rcg*"))[0])
    assert np.isclose(b.goal_width, 14.02, atol=1e-3)


def test_a_wider_goal_counts_more_shots(data_logs):
    """The selection scores shots with the game's goal width."""
    from stimuli.attacks import score_windows

    g = read_game(data_logs / "g02_Passer_0-vs-HELIOS_base_49.rcg.gz")
    wide = dataclasses.replace(g, server_param={**g.server_param, "goal_width": 40.0})
    n, m = score_windows(g, 200)["shots"].sum(), score_windows(wide, 200)["shots"].sum()
    assert m > n
