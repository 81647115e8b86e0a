"""Settings of the attack detector and selector, with their defaults.

Every number that changes which windows are chosen lives here; :class:`AttackSettings` holds a
copy so that a caller can change one without touching the module. Distances are metres,
durations simulation cycles (0.1 s each).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

#: Length of a sequence in simulation cycles (200 cycles = 20 s = 400 animation frames).
CYCLES = 200

#: Smallest window length the detector accepts (shorter windows are not an "attack").
MIN_CYCLES = 20

# -- field geometry (rcssserver defaults; a log's server_param overrides goal_width) --------
PITCH_HALF_LENGTH = 52.5
PITCH_HALF_WIDTH = 34.0
GOAL_WIDTH = 14.02
PENALTY_AREA_LENGTH = 16.5
PENALTY_AREA_WIDTH = 40.32

#: A ball displacement larger than this in one cycle is a relocation by the referee (free
#: kick, kick-in, goal kick, offside): it is not counted as progress. The server's
#: ball_speed_max is 3 m/cycle.
MAX_BALL_STEP_M = 3.5

#: A kick counts as a shot when it is kicked from at most this far from the goal centre,
#: toward the goal line, on a line that meets the goal line within the posts plus
#: SHOT_POST_MARGIN_M, and fast enough to reach the line (ball decay 0.94 per cycle).
SHOT_MAX_DIST_M = 32.0
SHOT_POST_MARGIN_M = 2.0
BALL_DECAY = 0.94

# -- the score of a window for one attacking side (see docs/selection.md) --------------------
#: Points for a goal by the attacker in the window's last cycle.
W_GOAL = 100.0
#: Points per metre of ball progress toward the defender's goal (largest forward advance).
W_PROGRESS = 1.0
#: Points taken per metre the ball went back toward the attacker's goal after that advance,
#: until the window's end (an attempt should come late in the clip, not fizzle out early).
W_RETREAT = 0.25
#: Points per metre of the ball's mean position over the window, measured from the half-way
#: line toward the defender's goal (negative in the attacker's own half): sustained pressure.
W_TERRITORY = 0.5
#: Points per metre past the half-way line, toward the defender's goal, of the point where the
#: largest advance ended (0 when it ended in the attacker's own half), so that attacks that
#: get close to the goal rank above midfield play.
W_DEPTH = 1.0
#: Points per entry of the ball into the defender's penalty area (at most MAX_ENTRIES count).
W_PENALTY_ENTRY = 8.0
MAX_ENTRIES = 3
#: Points per shot by the attacker (at most MAX_SHOTS count).
W_SHOT = 10.0
MAX_SHOTS = 3
#: Points for possession: share of the window's kicks made by the attacker (0..1) and share of
#: play-on cycles in which an attacker is the player nearest to the ball (0..1).
W_KICK_SHARE = 15.0
W_NEAREST_SHARE = 15.0
#: Points taken per cycle that is not play-on (free kicks, kick-ins, offside, ...).
W_STOPPAGE = 0.3

#: A window is a candidate for a side only if the ball progress toward the defender's goal is at
#: least this and larger than the ball progress toward the attacker's own goal.
MIN_PROGRESS_M = 10.0


@dataclass(frozen=True)
class AttackSettings:
    """All settings of :func:`stimuli.attacks.score_windows` and the selector (the window
    length is their ``cycles`` argument)."""

    max_ball_step_m: float = MAX_BALL_STEP_M
    shot_max_dist_m: float = SHOT_MAX_DIST_M
    shot_post_margin_m: float = SHOT_POST_MARGIN_M
    ball_decay: float = BALL_DECAY
    w_goal: float = W_GOAL
    w_progress: float = W_PROGRESS
    w_retreat: float = W_RETREAT
    w_territory: float = W_TERRITORY
    w_depth: float = W_DEPTH
    w_penalty_entry: float = W_PENALTY_ENTRY
    max_entries: int = MAX_ENTRIES
    w_shot: float = W_SHOT
    max_shots: int = MAX_SHOTS
    w_kick_share: float = W_KICK_SHARE
    w_nearest_share: float = W_NEAREST_SHARE
    w_stoppage: float = W_STOPPAGE
    min_progress_m: float = MIN_PROGRESS_M

    def as_dict(self) -> dict:
        return asdict(self)
