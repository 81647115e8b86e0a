"""Who answers: a person (keyboard and mouse of the real window) or a simulated participant.

The simulated participant answers through the same window and widgets as a person: before every
flip :meth:`SimulatedParticipant.poll` looks at the screen being shown and, when its simulated
response time has passed, injects key presses, pointer moves and clicks (:mod:`experiment.inject`).

Its answers (the model of ``experiment.defaults``)::

    grade(team) = SIM_GRADE_MEAN + observer offset + SIM_SKILL_SLOPE * (skill - mean skill)
                  + SIM_CONDITION_EFFECT[condition] + N(0, SIM_TRIAL_SD), rounded, clipped 0..12
                  (a study's other grade scale: mapped linearly onto it; a study's conditions
                  get the effect of the paper's condition with the same animation features)
    skill = n_teams + 1 - rank,  choice = the team with the higher grade (a tie: either, at random)

In a 2ifc or yesno study (``observer``: a psychometric function of the distance from the
reference, experiment.procedures.Weibull) it answers "correct" (2ifc: the reference clip) or
"reduced" (yesno) with the function's probability, drawn from (simulate seed, trial number):
:meth:`SimulatedParticipant.task_answer`.

The observer offset comes from the simulate seed; each trial's noise, reviews, devices and response
times from (simulate seed, trial number), so a resumed session gets the same answers.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from experiment import defaults


class HumanResponder:
    """A real participant: events come from the devices; nothing to do per frame."""

    simulated = False

    def poll(self, display) -> None:
        pass


@dataclass
class SimulatedModel:
    """Parameters of the simulated participant's answers (defaults: experiment.defaults)."""

    grade_mean: float = defaults.SIM_GRADE_MEAN
    observer_sd: float = defaults.SIM_OBSERVER_SD
    skill_slope: float = defaults.SIM_SKILL_SLOPE
    condition_effect: dict = field(default_factory=lambda: dict(defaults.SIM_CONDITION_EFFECT))
    trial_sd: float = defaults.SIM_TRIAL_SD
    review_p: float = defaults.SIM_REVIEW_P
    max_reviews: int = defaults.SIM_MAX_REVIEWS
    mouse_p: float = defaults.SIM_MOUSE_P
    rt_median_s: float = defaults.SIM_RT_MEDIAN_S
    rt_log_sd: float = defaults.SIM_RT_LOG_SD
    #: The study's grade scale: the model's 0..12 grade is mapped linearly onto it.
    grade_min: int = defaults.GRADE_MIN
    grade_max: int = defaults.GRADE_MAX


@dataclass(frozen=True)
class TrialAnswers:
    grade_a: int
    grade_b: int
    choice: str
    reviews: int
    choice_device: str
    grade_devices: tuple[str, str]


class SimulatedParticipant:
    """Answers every screen by injecting real events into the window.

    Parameters
    ----------
    seed : simulate seed
    n_teams : number of teams of the stimulus set (centres the skill)
    speed : response times are divided by this
    model : SimulatedModel
    abort_at : trial number during whose clip Esc is pressed and the quit confirmed (tests)
    cancel_at : trial number on whose choice screen Esc is pressed and the quit declined (tests)
    """

    simulated = True

    def __init__(self, seed: int, n_teams: int, speed: float = 1.0,
                 model: SimulatedModel | None = None, abort_at: int | None = None,
                 cancel_at: int | None = None, observer=None):
        self.seed = int(seed)
        self.observer = observer            # a Weibull (2ifc, yesno studies) or None
        self.n_teams = int(n_teams)
        self.speed = float(speed)
        self.model = model or SimulatedModel()
        self.abort_at = abort_at
        self.cancel_at = cancel_at
        self._cancelled = False
        self.offset = float(np.random.default_rng([self.seed, 0]).normal(0, self.model.observer_sd))
        self._screen_id = None
        self._queue: deque = deque()
        self._due = 0.0
        self._idle_since = None
        self._rng = np.random.default_rng([self.seed, 1])
        self._aborted = False

    # --- the model -----------------------------------------------------------------------------
    def answers(self, trial) -> TrialAnswers:
        """This participant's answers to one trial (deterministic in seed and trial number)."""
        m = self.model
        rng = np.random.default_rng([self.seed, 2, int(trial.trial)])
        centre = (self.n_teams + 1) / 2

        def grade(rank):
            skill = self.n_teams + 1 - rank
            g = (m.grade_mean + self.offset + m.skill_slope * (skill - centre)
                 + m.condition_effect.get(trial.condition, 0.0) + rng.normal(0, m.trial_sd))
            span = defaults.GRADE_MAX - defaults.GRADE_MIN
            g = m.grade_min + (g - defaults.GRADE_MIN) * (m.grade_max - m.grade_min) / span
            return int(np.clip(np.round(g), m.grade_min, m.grade_max))

        ga, gb = grade(trial.rank_a), grade(trial.rank_b)
        choice = "A" if ga > gb else "B" if gb > ga else ("A" if rng.random() < 0.5 else "B")
        reviews = 0
        while reviews < m.max_reviews and rng.random() < m.review_p:
            reviews += 1
        dev = lambda: "mouse" if rng.random() < m.mouse_p else "keys"  # noqa: E731
        return TrialAnswers(ga, gb, choice, reviews, dev(), (dev(), dev()))

    def task_answer(self, trial, task: str, distance: float, test_interval,
                    points: int = 0) -> tuple[str, str, int | None]:
        """(answer as on screen, device, confidence) for a 2ifc or yesno trial: deterministic in
        (simulate seed, trial number), so a resumed session gets the same answers."""
        rng = np.random.default_rng([self.seed, 3, int(trial.trial)])
        yes = bool(rng.random() < self.observer.p(distance))
        if task == "2ifc":      # yes = correct: the reference clip, the one that is not the test
            answer = str(3 - int(test_interval)) if yes else str(int(test_interval))
        else:
            answer = "reduced" if yes else "complete"
        device = "mouse" if rng.random() < self.model.mouse_p else "keys"
        confidence = int(rng.integers(1, points + 1)) if points else None
        return answer, device, confidence

    def _rt(self) -> float:
        m = self.model
        return float(m.rt_median_s * np.exp(self._rng.normal(0, m.rt_log_sd))) / self.speed

    # --- acting on the window ------------------------------------------------------------------
    def next_action_at(self) -> float | None:
        """When the next planned key or mouse action is due (core.getTime clock); None when
        none is planned (a clip, a screen waiting to be answered again)."""
        return self._due if self._queue else None

    def poll(self, display) -> None:
        from experiment import inject
        from psychopy import core

        now = core.getTime()
        scr = display.screen
        if scr.id != self._screen_id:
            self._screen_id = scr.id
            self._queue = deque(self._plan(display))
            # Esc during a clip comes at once (clips are short at high --speed)
            self._due = now + (0.0 if scr.kind == "clip" else self._rt())
            self._idle_since = None
        if not self._queue:
            # The screen ignored our answer (e.g. pressed before it accepted keys): answer again.
            if self._idle_since is None:
                self._idle_since = now
            elif now - self._idle_since > 1.0 / self.speed + 0.25:
                self._queue = deque(self._plan(display))
                self._idle_since = None
            return
        if now < self._due:
            return
        # one action per frame, so that widgets see a press and its release in different frames
        action, arg, pause = self._queue.popleft()
        win = display.win
        if action == "key":
            inject.key(win, arg)
        elif action == "text":
            inject.text(win, arg)
        elif action == "move":
            inject.move(win, arg)
        elif action == "press":
            inject.press(win)
        elif action == "release":
            inject.release(win)
        self._due = now + pause

    def _plan(self, display) -> list[tuple[str, object, float]]:
        """The actions for the current screen: (action, argument, pause after it in s)."""
        scr = display.screen
        kind, info = scr.kind, scr.info
        short = 0.05 / self.speed
        trial = info.get("trial")
        if kind in ("instructions", "break", "practice_done", "resume", "debrief_intro", "end"):
            return [("key", "space", short)]
        if kind == "confirm_quit":
            return [("key", "y" if self._aborted else "n", short)]
        if kind == "clip":
            if (self.abort_at is not None and trial is not None and trial.trial == self.abort_at
                    and info.get("viewing") == 0 and not self._aborted):
                self._aborted = True
                return [("key", "escape", short)]
            return []
        plan = {"review": self._plan_review, "choice": self._plan_choice,
                "grade_a": self._plan_grade, "grade_b": self._plan_grade,
                "answer": self._plan_task_answer, "confidence": self._plan_task_answer,
                "debrief_1": self._plan_debrief, "debrief_2": self._plan_debrief}.get(kind)
        return [] if plan is None else plan(kind, info, trial, short)

    @staticmethod
    def _click(pos, short: float) -> list[tuple[str, object, float]]:
        return [("move", pos, short), ("press", None, short), ("release", None, short)]

    def _plan_review(self, kind, info, trial, short):
        """See the clip again (as often as the answers say) or go on: a key or a button."""
        a = self.answers(trial)
        again = info["reviews"] < a.reviews
        if a.choice_device == "keys":
            return [("key", "r" if again else "space", short)]
        return self._click(info["buttons"]["again" if again else "continue"], short)

    def _plan_choice(self, kind, info, trial, short):
        """The better team, by key or by its box; Esc once at ``cancel_at``."""
        if (self.cancel_at is not None and trial is not None and trial.trial == self.cancel_at
                and not self._cancelled):
            self._cancelled = True
            return [("key", "escape", short)]
        a = self.answers(trial)
        if a.choice_device == "keys":
            return [("key", a.choice.lower(), short)]
        return self._click(info["boxes"][a.choice], short)

    def _plan_grade(self, kind, info, trial, short):
        """A team's grade: a click on the slider's tick and OK, or the arrow keys and Return."""
        a = self.answers(trial)
        team = info["team"]
        value = a.grade_a if team == "A" else a.grade_b
        device = a.grade_devices[0 if team == "A" else 1]
        if device == "mouse":
            slider = info["slider"]
            # window position ('height' units) of that tick
            pos = np.asarray(slider._ratingToPos(value), float).reshape(-1)[:2]
            pos = (float(pos[0]), float(pos[1]))
            return self._click(pos, short) + self._click(info["ok"], short)   # confirm with OK
        mid = (self.model.grade_min + self.model.grade_max) // 2
        acts = [("key", "right", short)]          # the first arrow puts the marker mid-scale
        step = "right" if value > mid else "left"
        acts += [("key", step, short)] * abs(value - mid)
        return acts + [("key", "return", short)]

    def _plan_task_answer(self, kind, info, trial, short):
        """A 2ifc or yesno answer, or its confidence: a key or a button."""
        answer, device, conf = self.task_answer(trial, info.get("task", "2ifc"),
                                                info.get("distance", 0.0),
                                                info.get("test_interval"),
                                                info.get("points", 0))
        value = answer if kind == "answer" else str(conf)
        if device == "keys":      # a digit is pyglet's _1 ... _9 (PsychoPy reads '1' ...)
            k = info["keys"][value]
            return [("key", f"_{k}" if k.isdigit() else k, short)]
        return self._click(info["buttons"][value], short)

    def _plan_debrief(self, kind, info, trial, short):
        """A debrief answer typed in chunks of 8 characters, then Return."""
        answer = defaults.SIM_DEBRIEF[0 if kind == "debrief_1" else 1]
        chunks = [answer[i:i + 8] for i in range(0, len(answer), 8)]
        return [("text", c, short) for c in chunks] + [("key", "return", short)]
