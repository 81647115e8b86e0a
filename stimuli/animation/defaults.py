"""Documented settings of the animation engine (one place; every number that shapes a motion).

Units: metres, seconds, degrees unless a name says otherwise. The frame rate and the kick timing
are the paper's (sections 2-4); the walking/standing gait, the stride-by-speed scaling and the
limits are ours ("beyond the paper").
"""
from __future__ import annotations

# -- timeline ----------------------------------------------------------------------------------
FPS = 20                      # animation frames per second: one intermediate frame per cycle
FRAME_DT = 1.0 / FPS          # seconds between animation frames
CYCLE_DT = 0.1                # seconds per simulation cycle (rcssserver)
LOOKAHEAD_CYCLES = 2          # running, walking and orientation look 2 cycles ahead (and back);
                              # a kick starts 3.5 cycles before it is logged (root shift ramp):
                              # the animation lags the log by 0.35 s, 0.4 s with a frame drawn
PREROLL_CYCLES = 10           # cycles animated before the first shown frame (gait phase, kicks)
POSTROLL_CYCLES = 4           # cycles animated after the last shown frame (kicks, smoothing)
GLIDE_M_PER_FRAME = 0.55      # faster than 11 m/s (server moves, kick shifts): feet are not held
TELEPORT_M = 2.5              # a jump longer than this within one cycle is a server 'move'

# -- orientation -------------------------------------------------------------------------------
# Weights of the circular mean of the body direction over the frames k-4 .. k+4 (cycles c-2 .. c+2).
HEADING_WEIGHTS = (1, 2, 3, 4, 5, 4, 3, 2, 1)
MAX_TURN_DEG_PER_FRAME = 25.0  # the drawn body turns at most 500 deg/s (a quick human half turn)
MAX_KICK_TURN_DEG_PER_FRAME = 30.0  # ... and with a kick's turn added (catches up with the body)

# -- locomotion --------------------------------------------------------------------------------
RUN_TABLE_LENGTH = 4.10       # the paper's 30 running keyframes move the player 4.10 m
N_KEYFRAMES = 30              # keyframes per table (a right step, then a left step)
WALK_TABLE_LENGTH = 1.30      # our walking table: two steps over 1.30 m
MAX_STEPS_PER_S = 5.0         # human stepping limit (the fidelity check)
CADENCE_CAP_STEPS_PER_S = 4.2 # the posture index never advances faster (a margin below 5)
STAND_SPEED = (0.25, 0.9)     # m/s: standing below the first, no standing weight above the second
RUN_SPEED = (2.2, 3.4)        # m/s: walking below the first, running above the second
TURN_STEP_M = 0.15            # turning on the spot by 1 rad counts like moving this far (steps)
BLEND_HALF_WINDOW = 4         # frames: stand/walk/run weights are averaged over +-4 frames (+-2 cycles)
MAX_FOOT_STEP_M = 0.52        # a foot (its middle) moves at most this far relative to the pelvis per frame
MAX_FOOT_STEP_KICK_M = 0.45   # ... during kicks (the foot turns and pitches more)
MAX_JOINT_STEP_M = 0.57       # ... and so that its heel and toe (turning about it) move at most this far
MAX_FOOT_TURN_DEG_PER_FRAME = 45.0  # a foot turns at most this much per frame
MAX_CROUCH_M = 0.06           # the knees bend (pelvis lowered) by at most this much to reach a planted foot
SWING_CLEARANCE_M = 0.06      # a swing foot's lowest corner clears the ground by this much ...
SWING_CLEARANCE_TRAVEL_M = 0.2  # ... when the step is at least this long (less for shorter ones)
EARLY_LIFT_M = 0.03           # a foot lifted early (out of reach) rises at most this much (a low step)
SIDEWAYS_STRIDE = 0.5         # stride factor for pure sideways motion (shorter, quicker steps)


def walk_stride(speed):
    """Two-step length (m) of the walking gait at ``speed`` m/s (0.7 m .. 1.30 m)."""
    import numpy as np
    return np.clip(0.55 + 0.5 * speed, 0.7, WALK_TABLE_LENGTH)


def run_stride(speed):
    """Two-step length (m) of the running gait: 4.10 m (the paper's table) from about 9.6 m/s."""
    import numpy as np
    return np.clip(1.6 + 0.26 * speed, 2.0, RUN_TABLE_LENGTH)


# -- kicks -------------------------------------------------------------------------------------
KICK_PREP_FRAMES = 2          # the paper: 2 preparation frames, 1 contact, 1 follow-through
KICK_FOLLOW_FRAMES = 1
KICK_RAMP_IN = (0.35, 0.7)    # weights of the 2 frames before the preparation (smooth transition)
KICK_RAMP_OUT = (0.7, 0.35)   # weights of the 2 frames after the follow-through
KICK_ALIGN_FRAMES = 8         # the gait adjusts its phase over the kick window and this many
                              # frames before it, so that the supporting foot steps off last
SHIFT_RAMP = (0.1, 0.3, 0.55, 0.8)  # root-shift weights of the 4 frames before the kick
MAX_SHIFT_M = 0.5             # the player is moved at most this far to make a kick possible
MAX_LUNGE_M = 0.45            # the pelvis may lean towards the ball by at most this much more
KICK_MAX_REACH_M = 2.0        # a ball further than this from the kicker at contact: kick not drawn
KICK_SLACK_M = 0.15           # the kicker needs to be within this of his ideal spot (leg reach)
KICK_BALL_AHEAD = 0.25       # ideal ball position in front of the kicker (pelvis) at contact (m) ...
KICK_BALL_SIDE = 0.13         # ... and to the side of the kicking leg (m)
SUPPORT_SIDE = 0.21           # the supporting foot is planted this far beside the ball
SUPPORT_BACK = 0.06           # ... and this far behind its centre
KICK_STEP_LIFT_M = 0.025      # the supporting foot steps this high (ankle) onto and off its spot
KICK_BODY_TURN_DEG = 30.0     # the body turns towards the kick direction by at most this much
KICK_FOOT_TURN_DEG = 45.0     # the kicking foot points at most this far away from the body
KICK_SIDE_BIAS = 0.05         # ball this far or less left of the kick line: the right foot kicks

# -- ground ------------------------------------------------------------------------------------
ON_GROUND_M = 0.01            # a foot whose lowest point is below this height is on the ground
