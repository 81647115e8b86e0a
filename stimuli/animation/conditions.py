"""The experiment's four animation conditions (paper, section 5).

``none``: no running or kicking animation, a fixed neutral pose that glides and turns;
``run``: running (walking, standing) only; ``kick``: kicking only, the neutral pose otherwise;
``both``: full animation. Root positions (kick shifts included) and the ball are the same in
all four; the body direction too, except while a kick animation turns the body towards the kick.
"""
from __future__ import annotations

from formats.conditions import PAPER_CONDITIONS as CONDITIONS
from formats.conditions import PAPER_FEATURES as _FLAGS
from formats.options import check_option
from stimuli.errors import StimuliError


def condition_flags(condition: str) -> tuple[bool, bool]:
    """(running animation on, kicking animation on) for a condition name."""
    return _FLAGS[check_option(condition, CONDITIONS, "unknown animation condition", sep=";",
                               error=StimuliError)]
