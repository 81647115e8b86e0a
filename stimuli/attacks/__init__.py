"""Attack sequences: score every window of a game and select one per ordered pair of teams.

>>> from stimuli.attacks import select_sequences
>>> sel = select_sequences(["data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz"])  # doctest: +SKIP
>>> sel.table[["sequence_id", "attacker", "defender", "ends_in_goal"]]      # doctest: +SKIP
"""
from stimuli.attacks.defaults import AttackSettings
from stimuli.attacks.selection import SELECTION_COLUMNS, Selection, select_sequences
from stimuli.attacks.windows import WINDOW_COLUMNS, score_windows

__all__ = ["AttackSettings", "Selection", "select_sequences", "score_windows",
           "SELECTION_COLUMNS", "WINDOW_COLUMNS"]
