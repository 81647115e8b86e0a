"""Documented settings of the PsychoPy session: procedure, screen, data files, simulated participant.

Every value here is a plain constant; `vrc session run` options override some of them and every
setting that changes a trial is written into the participant's ``session.json``.
"""
from __future__ import annotations

from formats import frames as _frames
from formats import trials as _trials
from formats.conditions import PAPER_CONDITIONS, PAPER_FEATURES
from formats.study import PAPER_SESSION

# --- procedure (the paper, section 5) ----------------------------------------------------------
#: The four animation levels in the paper's order (1 none, 2 running only, 3 kicking only, 4 both).
#: These are the paper's study; a stimulus set built from a study file brings its own
#: (``settings.study``, read by experiment.study), and the session follows the set.
CONDITIONS: tuple[str, ...] = PAPER_CONDITIONS
#: The paper's conditions as (running animation, kicking animation).
CONDITION_FEATURES: dict[str, tuple[bool, bool]] = PAPER_FEATURES
#: Practice trials drawn at random from the pool before the main trials ("about 10").
PRACTICE_TRIALS: int = PAPER_SESSION["practice"]
#: A break screen after every N main trials (0 = no breaks).
BREAK_EVERY: int = PAPER_SESSION["break_every"]
#: Experiment seed; the trial order of a participant comes from this and the participant ID.
EXPERIMENT_SEED: int = 20261212
#: Seconds of the ready screen shown before each clip.
READY_S: float = 1.0
#: Grade scale: 0 = pitifully poor skill ... 12 = exceedingly adept.
GRADE_MIN: int = PAPER_SESSION["grade_min"]
GRADE_MAX: int = PAPER_SESSION["grade_max"]
#: Most reviews ("watch again") a participant may ask for per trial (None = no limit).
MAX_REVIEWS: int | None = None
#: Language of the texts on screen (a folder under experiment/texts/).
LANG: str = "en"
LANGS: tuple[str, ...] = ("en", "de")
#: Session label written into every row (BIDS ``ses``); one session per participant in the paper.
SESSION_LABEL: str = "1"
#: BIDS task label.
TASK: str = "skill"

# --- data -------------------------------------------------------------------------------------
#: Where participant folders go (relative to the current directory unless absolute).
DATA_DIR: str = "data/sessions"
TRIALS_FILE: str = _trials.TRIALS_FILE
SESSION_FILE: str = "session.json"
FRAMES_FILE: str = _frames.FRAMES_FILE
DEBRIEF_FILE: str = "debrief.json"
#: PsychoPy's own ExperimentHandler output goes into this sub-folder at the end of a run.
PSYCHOPY_DIR: str = "psychopy"
#: Participant IDs: letters and digits only (BIDS ``sub-<label>``), at most 32 characters.
PARTICIPANT_PATTERN: str = r"^[A-Za-z0-9]{1,32}$"

# --- screen -----------------------------------------------------------------------------------
#: Full screen by default (the paper's presentation); --windowed for tests and demos.
FULLSCREEN: bool = True
#: Window size in pixels when windowed.
WINDOW_SIZE: tuple[int, int] = (1280, 720)
#: Screen index for the window (0 = primary).
SCREEN: int = 0
#: Font for every text; 'Noto Sans' is bundled with PsychoPy, so it renders the same everywhere.
FONT: str = "Noto Sans"
#: Background and text colours (PsychoPy rgb, -1..1).
BACKGROUND: tuple[float, float, float] = (-0.6, -0.6, -0.6)
TEXT_COLOUR: tuple[float, float, float] = (0.9, 0.9, 0.9)
#: Text height in 'height' units (fraction of the window height).
TEXT_HEIGHT: float = 0.035
#: Upper limit of the flip rate: without vsync (Xvfb, some drivers) flips would run as fast as
#: the CPU allows and starve the video decoder; a flip sooner than 1/MAX_FLIP_HZ after the last
#: one waits for the rest. Far above real refresh rates, so vsync'ed displays are not affected.
MAX_FLIP_HZ: float | None = 250.0
#: A simulated participant's screens (not the clip) flip when its next key or click is due,
#: not at MAX_FLIP_HZ in between (nothing on them changes), but at least this often: the
#: frames of waiting cost most of a simulated session's CPU under Xvfb.
SIM_IDLE_FLIP_S: float = 0.1
#: A flip log of at least this share of a clip's frames counts as a clean presentation (the
#: tests assert it under Xvfb; on real hardware the frame log shows every drop).
MIN_FRAME_SHARE: float = 0.90

# --- clip presentation (experiment.player; docs/trials.md "Presentation") ----------------------
#: Nominal refresh rate (--refresh-hz) used where no vsync paces the flips (Xvfb, some remote
#: desktops): the player then paces its flips to this rate itself.
REFRESH_HZ: float = 60.0
#: A measured rate outside this range (or none: unstable) means no vsync paces the flips.
VSYNC_RANGE_HZ: tuple[float, float] = (20.0, 240.0)
#: What a frame that is not decoded at its flip does to the rest of the clip: "hold" (default:
#: the previous frame stays one more flip, every frame keeps its full number of flips, the clip
#: ends later by the late flips) or "catch-up" (the frames after it are shortened, one flip at
#: least, until the nominal schedule is reached again). No policy ever skips a frame.
LATE_POLICY: str = "hold"
LATE_POLICIES: tuple[str, ...] = ("hold", "catch-up")
#: Decoded frames held ahead of the screen (RGBA, so about 3.5 MiB each at 1280x720: 59 MiB).
PLAYER_QUEUE_FRAMES: int = 16

# --- simulated participant (--simulate) -------------------------------------------------------
# grade(team) = SIM_GRADE_MEAN + observer offset + SIM_SKILL_SLOPE * centred skill(team)
#               + SIM_CONDITION_EFFECT[condition] + noise, rounded, clipped to 0..12,
# skill = n_teams + 1 - rank (the same model as analysis.defaults, so the analysis finds it).
SIM_GRADE_MEAN: float = 6.0
SIM_OBSERVER_SD: float = 1.0
SIM_SKILL_SLOPE: float = 1.2
SIM_CONDITION_EFFECT: dict[str, float] = {"none": -0.3, "run": 0.18, "kick": -0.18, "both": 0.3}
SIM_TRIAL_SD: float = 1.5
#: Probability of asking to watch a clip again (at most SIM_MAX_REVIEWS times).
SIM_REVIEW_P: float = 0.15
SIM_MAX_REVIEWS: int = 2
#: Probability of grading by mouse on the slider (else by arrow keys).
SIM_MOUSE_P: float = 0.6
#: Median and log-SD of simulated response times in seconds (divided by --speed).
SIM_RT_MEDIAN_S: float = 1.2
SIM_RT_LOG_SD: float = 0.35
SIM_SEED: int = 1
#: Answers typed into the debrief questions.
SIM_DEBRIEF: tuple[str, str] = ("The better team kept the ball and passed forward.",
                                "I did not notice any change.")
