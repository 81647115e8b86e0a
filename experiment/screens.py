"""What the participant sees: text screens, the clip player, the choice and the grade widgets.

Everything runs in one loop of screen flips (:meth:`Display.frame`). Each flip the current
responder is asked to act (a person needs nothing; the simulated participant injects its key and
mouse events into the window), then the window's keys are read. Esc on any screen asks for
confirmation; "yes" raises :class:`Abort`, which the session turns into a clean save-and-quit.

Import this module only where a window is wanted: it imports PsychoPy (with pyglet's shadow
window switched off, so that importing needs no display).
"""
from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import pyglet

pyglet.options["shadow_window"] = False  # before psychopy.visual: no GL context at import time
# No glGetError after every GL call (pyglet's default; PsychoPy switches it off in its modules,
# but only after pyglet.gl is loaded, too late): a fifth of a simulated session's CPU time.
pyglet.options["debug_gl"] = False

from psychopy import core, event, visual  # noqa: E402

from experiment import defaults  # noqa: E402
from experiment.errors import SessionError  # noqa: E402

TEXTS_DIR = Path(__file__).resolve().parent / "texts"
YES_KEYS = ("y", "j")
#: ui.json keys of the 2ifc and yesno tasks (docs/session.md)
TASK_TEXT_KEYS = ("instructions_2ifc", "instructions_yesno", "interval_first", "interval_second",
                  "answer_hint_2ifc", "answer_complete", "answer_reduced", "answer_hint_yesno",
                  "confidence", "confidence_hint", "confidence_low", "confidence_high")
NO_KEYS = ("n",)

_BASIC_COLOURS = {"red": (208, 42, 31), "blue": (31, 95, 208), "yellow": (230, 210, 40),
                  "green": (40, 160, 60), "orange": (240, 140, 20), "purple": (130, 50, 170),
                  "pink": (240, 130, 180), "cyan": (80, 200, 230), "white": (240, 240, 240),
                  "black": (20, 20, 20), "grey": (128, 128, 128), "brown": (120, 70, 30)}


def grade_ticks(lo: int, hi: int, most: int = 13) -> list[int]:
    """Labelled ticks of the grade slider: every grade up to ``most`` of them, else evenly
    spaced whole grades including both ends (the slider still takes every whole grade).

    >>> grade_ticks(0, 12)[-3:], grade_ticks(1, 100)[:3], grade_ticks(1, 100)[-1]
    ([10, 11, 12], [1, 10, 19], 100)
    """
    n = hi - lo + 1
    if n <= most:
        return list(range(lo, hi + 1))
    step = -(-(n - 1) // (most - 1))
    ticks = list(range(lo, hi, step))
    return ticks + [hi] if ticks[-1] != hi else ticks


def grade_slider(win, ticks: list[int], label_height: float):
    """The grade slider and its tick labels, drawn apart: (slider, [TextStim per tick]).

    PsychoPy's Slider draws its labels as TextBox2 objects, about 2.5 ms each a frame in
    software OpenGL (30-50 ms for 13 labels, every flip of the grade screens); TextStims in the
    places PsychoPy lays the labels out look the same and cost 0.2 ms each. The places come
    from the Slider's own layout (``_getLabelParams``, what a labelled Slider runs before it
    makes its TextBox2 labels), not from a labelled Slider: making those 13 TextBox2 labels
    took 0.7 CPU s at every session's start (their glyphs).
    """
    kw = dict(ticks=ticks, granularity=1, size=(1.2, 0.04), pos=(0, -0.05), units="height",
              style="rating", font=defaults.FONT, labelHeight=label_height,
              color=defaults.TEXT_COLOUR, markerColor="Orange")
    slider = visual.Slider(win, labels=None, **kw)
    slider.labels = [str(v) for v in ticks]
    slider._getLabelParams()
    layout, slider.labels = slider.labelParams, None
    labels = [visual.TextStim(win, str(v), font=defaults.FONT, height=label_height,
                              pos=(pos[0], pos[1] - pad[1]), anchorVert="top", units="height",
                              color=defaults.TEXT_COLOUR, autoLog=False)
              for v, pos, pad in zip(ticks, layout["pos"], layout["padding"])]
    return slider, labels


class Abort(Exception):
    """The participant or experimenter pressed Esc and confirmed: save and quit."""


def load_texts(lang: str, folder: Path | None = None) -> dict:
    """The on-screen texts of one language: ui.json plus instructions.txt (editable files)."""
    base = Path(folder) if folder else TEXTS_DIR
    d = base / lang
    ui, ins = d / "ui.json", d / "instructions.txt"
    for p in (ui, ins):
        if not p.is_file():
            raise SessionError(f"{p}: missing (texts for language {lang!r}; have "
                               f"{', '.join(sorted(x.name for x in base.iterdir() if x.is_dir()))})")
    try:
        texts = json.loads(ui.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise SessionError(f"{ui}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    texts["instructions"] = ins.read_text(encoding="utf-8").strip()
    # texts of the 2ifc and yesno tasks: a --texts folder made before them gets the built-in ones
    builtin = TEXTS_DIR / (lang if (TEXTS_DIR / lang).is_dir() else "en") / "ui.json"
    if base != TEXTS_DIR and builtin.is_file():
        for k, v in json.loads(builtin.read_text(encoding="utf-8")).items():
            if k in TASK_TEXT_KEYS:
                texts.setdefault(k, v)
    return texts


def colour_name(hex_colour: str, texts: dict) -> str:
    """The nearest basic colour name of '#rrggbb', in the texts' language."""
    h = hex_colour.lstrip("#")
    rgb = tuple(int(h[i:i + 2], 16) for i in (0, 2, 4))
    best = min(_BASIC_COLOURS, key=lambda n: sum((a - b) ** 2 for a, b in zip(rgb, _BASIC_COLOURS[n])))
    return texts.get("colours", {}).get(best, best)


@dataclass
class Screen:
    """What is on screen now, for the responder: ``kind`` plus details (trial, widgets)."""

    kind: str
    id: int
    onset: float | None = None          # flip time of the first frame
    info: dict = field(default_factory=dict)


class Button:
    """A clickable box with a label (for the mouse; every button also has a key)."""

    def __init__(self, win, label: str, pos, size, fill, text_height: float):
        self.rect = visual.Rect(win, width=size[0], height=size[1], pos=pos, units="height",
                                fillColor=fill, lineColor=defaults.TEXT_COLOUR, lineWidth=3)
        self.label = visual.TextStim(win, label, font=defaults.FONT, height=text_height, pos=pos,
                                     units="height", color=(1, 1, 1), wrapWidth=size[0] * 0.95)

    @property
    def pos(self) -> tuple[float, float]:
        return float(self.rect.pos[0]), float(self.rect.pos[1])

    def draw(self) -> None:
        self.rect.draw()
        self.label.draw()


class Lines:
    """A text stimulus that keeps one PsychoPy TextStim per text it has shown.

    A TextStim lays its text out again (pyglet) at every change, about 3.6 ms under Xvfb, in
    the first frame of a screen; the screens change among a few texts, so each is laid out once
    (the last :data:`KEEP` kept). ``text`` and ``pos`` as on a TextStim; the other arguments are
    the TextStim's, the same for every text.
    """

    KEEP = 32

    def __init__(self, win, **kw):
        self._win, self._kw = win, kw
        self._stims: dict[str, visual.TextStim] = {}
        self._pos = tuple(kw.pop("pos", (0.0, 0.0)))
        self.text = ""

    @property
    def text(self) -> str:
        return self._current

    @text.setter
    def text(self, value) -> None:
        self._current = str(value)
        stim = self._stims.pop(self._current, None)
        if stim is not None:
            self._stims[self._current] = stim   # the most recently shown last

    @property
    def pos(self) -> tuple[float, float]:
        return self._pos

    @pos.setter
    def pos(self, value) -> None:
        self._pos = (float(value[0]), float(value[1]))

    def draw(self) -> None:
        stim = self._stims.get(self._current)
        if stim is None:
            stim = visual.TextStim(self._win, self._current, pos=self._pos, **self._kw)
            if len(self._stims) >= self.KEEP:
                self._stims.pop(next(iter(self._stims)))
            self._stims[self._current] = stim
        if tuple(stim.pos) != self._pos:
            stim.pos = self._pos
        stim.draw()


class Clicks:
    """Turns the mouse state, frame by frame, into button clicks.

    A click is a press on a button and the release on the same button (as with any GUI
    button); a mouse button still held from the screen before is ignored until released.
    """

    def __init__(self, mouse, buttons: dict):
        self.mouse, self.buttons = mouse, buttons
        self.held = bool(mouse.getPressed()[0])
        self.armed = None

    def update(self):
        """The name of the button clicked in this frame, else None."""
        down = bool(self.mouse.getPressed()[0])
        inside = next((n for n, b in self.buttons.items() if b.rect.contains(self.mouse)), None)
        if self.held:
            self.held = down
        elif down and self.armed is None:
            self.armed = inside
        elif not down and self.armed is not None:
            armed, self.armed = self.armed, None
            if inside == armed:
                return armed
        return None


class Display:
    """The window plus the screens of the procedure.

    Parameters
    ----------
    win : psychopy.visual.Window (units 'height')
    texts : dict from :func:`load_texts`
    responder : object with ``poll(display)`` called before every flip
    colours : {"A": "#rrggbb", "B": "#rrggbb"}
    speed : playback and waiting speed factor (1 = real time)
    refresh : experiment.player.Refresh, optional
        How flips are paced (measured by the session); default: measured here.
    late_policy : "hold" or "catch-up" (see experiment.player)
    """

    def __init__(self, win, texts: dict, responder, colours: dict, speed: float = 1.0,
                 refresh=None, late_policy: str = defaults.LATE_POLICY,
                 grades: tuple[int, int] = (defaults.GRADE_MIN, defaults.GRADE_MAX),
                 anchors: tuple[str, str] | None = None):
        self.win = win
        self.texts = texts
        self.responder = responder
        self.colours = colours
        self.speed = float(speed)
        # Flip times (win.flip) and key times (getKeys(timeStamped=True)) are both on
        # core.getTime(); t0 is the run's start on that clock.
        self.t0 = core.getTime()
        self.keys: list[tuple[str, float]] = []
        self.interruptions = 0             # Esc pressed and the quit declined (per trial)
        self.screen = Screen("start", 0)
        self._ids = itertools.count(1)
        self.mouse = event.Mouse(win=win, visible=False)
        # the clip: a frame-locked player (experiment.player), a new one for every viewing
        from experiment.player import measure_refresh
        self.refresh = refresh if refresh is not None else measure_refresh(win)
        self.late_policy = late_policy
        self.player = None
        self.last_player = None                # the last viewing's player (its timings)
        self._clip = None                      # (source, fps, frames, name) of the loaded clip
        self._min_flip_s = 1.0 / defaults.MAX_FLIP_HZ if defaults.MAX_FLIP_HZ else 0.0
        self._last_flip = 0.0
        h = defaults.TEXT_HEIGHT
        self._text = Lines(win, font=defaults.FONT, height=h, wrapWidth=1.3,
                           color=defaults.TEXT_COLOUR, units="height")
        self._hint = Lines(win, font=defaults.FONT, height=h * 0.8, pos=(0, -0.42),
                           color=defaults.TEXT_COLOUR, units="height", wrapWidth=1.5)
        self.grade_min, self.grade_max = (int(v) for v in grades)
        ticks = grade_ticks(self.grade_min, self.grade_max)
        self.slider, self._tick_labels = grade_slider(win, ticks, h * 0.8)
        anchor = dict(font=defaults.FONT, height=h * 0.8, color=defaults.TEXT_COLOUR,
                      units="height")
        lo, hi = anchors if anchors is not None else (texts["anchor_low"], texts["anchor_high"])
        self._anchor_lo = visual.TextStim(win, lo, pos=(-0.6, -0.16), **anchor)
        self._anchor_hi = visual.TextStim(win, hi, pos=(0.6, -0.16), **anchor)
        self._boxes = {t: Button(win, texts[f"team_{t.lower()}"] + "\n" + self.role(t), (x, -0.05),
                                 (0.42, 0.26), colours[t], h)
                       for t, x in (("A", -0.3), ("B", 0.3))}
        grey = (-0.2, -0.2, -0.2)
        self._review_buttons = {"again": Button(win, texts["again_button"], (-0.25, -0.12),
                                                (0.4, 0.1), grey, h * 0.9),
                                "continue": Button(win, texts["continue_button"], (0.25, -0.12),
                                                   (0.4, 0.1), grey, h * 0.9)}
        self._option_buttons: dict[tuple, dict[str, Button]] = {}
        self._ok = Button(win, texts["ok_button"], (0, -0.28), (0.3, 0.09), grey, h * 0.9)
        self._progress = Lines(win, font=defaults.FONT, height=h * 0.8,
                               pos=(0, -0.1), color=defaults.TEXT_COLOUR, units="height")
        self._swatches = {t: visual.Rect(win, width=0.05, height=0.05, units="height",
                                         fillColor=colours[t], lineColor=(1, 1, 1))
                          for t in ("A", "B")}

    # --- the loop ------------------------------------------------------------------------------
    def role(self, team: str) -> str:
        return self.texts[f"team_{team.lower()}_role"].format(
            colour=colour_name(self.colours[team], self.texts))

    def begin(self, kind: str, **info) -> Screen:
        self.screen = Screen(kind, next(self._ids), None, info)
        event.clearEvents()
        return self.screen

    def frame(self, *stims, escape: bool = True, not_before: float | None = None,
              clear: bool = True) -> float:
        """Draw, let the responder act, flip; read keys into ``self.keys``; handle Esc.

        ``not_before`` (core.getTime clock): flip no sooner (the clip player's pacing).
        ``clear=False``: the next frame covers every pixel (a clip filling the window), so
        the back buffer is not cleared after the flip.
        """
        for s in stims:
            s.draw()
        self.responder.poll(self)
        due = max(self._last_flip + self._min_flip_s, not_before or 0.0)
        if not_before is None and self.screen.onset is not None:
            due = max(due, self._idle_until())
        wait = due - core.getTime()
        if wait > 0:
            time.sleep(wait)
        t = self._last_flip = self.win.flip(clearBuffer=clear)
        if self.screen.onset is None:
            self.screen.onset = t
        self.keys = event.getKeys(timeStamped=True)
        if escape and any(k == "escape" for k, _ in self.keys):
            self.keys = [(k, kt) for k, kt in self.keys if k != "escape"]
            self.confirm_quit()
        return t

    def _idle_until(self) -> float:
        """A simulated participant's screen, once on: the next flip when its next action is
        due (at most :data:`defaults.SIM_IDLE_FLIP_S` away). Its answers and their times are
        the same; the flips in between showed the same picture. 0.0: no wait (a person, a
        clip, nothing planned)."""
        next_at = getattr(self.responder, "next_action_at", None)
        due = next_at() if next_at is not None and self.screen.kind != "clip" else None
        # (woken a little before: the action comes with the poll of the frame after this flip)
        return 0.0 if due is None else min(due - 2 * self._min_flip_s,
                                           self._last_flip + defaults.SIM_IDLE_FLIP_S)

    def wait_s(self, seconds: float) -> float:
        """Scaled waiting time (``--speed`` shortens fixed waits in tests)."""
        return seconds / self.speed

    def confirm_quit(self) -> None:
        """Esc pressed: ask; raise Abort on yes, else return to the interrupted screen."""
        saved = self.screen
        editable = self.win.currentEditable     # the debrief's text box must not get the Y/N
        self.win.currentEditable = None
        saved_text = self._text.text
        self.begin("confirm_quit", interrupted=saved.kind)
        self._text.text = self.texts["confirm_quit"]
        while True:
            self.frame(self._text, escape=False)
            names = [k for k, _ in self.keys]
            if any(k in YES_KEYS for k in names):
                raise Abort()
            if any(k in NO_KEYS for k in names):
                break
        # back to the interrupted screen (its times, e.g. an RT, include the pause)
        self.interruptions += 1
        self._text.text = saved_text
        self.screen = saved
        event.clearEvents()
        self.win.currentEditable = editable

    # --- screens -------------------------------------------------------------------------------
    def text_screen(self, kind: str, text: str, keys=("space",), min_s: float = 0.5,
                    **info) -> str:
        """Show text until one of ``keys`` (accepted after ``min_s`` scaled seconds)."""
        self.begin(kind, **info)
        self._text.text = text
        self._hint.text = ""
        stims = [self._text]
        while True:
            t = self.frame(*stims)
            if t - self.screen.onset < self.wait_s(min_s):
                continue
            for k, _ in self.keys:
                if k in keys:
                    return k

    def ready(self, trial, total: int | None = None) -> None:
        """'Get ready' and where the participant is ('Clip 12 of 48') for READY_S seconds."""
        self.begin("ready", trial=trial)
        self._text.text = self.texts["ready"]
        stims = [self._text]
        if trial is not None and total:
            self._progress.text = self.texts[f"progress_{trial.phase}"].format(
                n=trial.phase_trial, total=total)
            stims.append(self._progress)
        while True:
            t = self.frame(*stims)
            if t - self.screen.onset >= self.wait_s(defaults.READY_S):
                return

    def load_clip(self, source, fps: float | None = None, frames: int | None = None,
                  name: str | None = None) -> None:
        """Load a clip (bytes or path) and decode its first frame (before the ready screen ends,
        so the clip's onset is on time). ``fps``/``frames``: the manifest's (default: stream's)."""
        self.unload_clip()
        if name is None:
            name = str(source) if isinstance(source, (str, Path)) else "clip"
        self._clip = (source, fps, frames, name)
        self.player = self._new_player()

    def _new_player(self):
        from experiment.player import ClipPlayer
        source, fps, frames, name = self._clip
        p = ClipPlayer(self.win, source, self.refresh, fps=fps, frames=frames, speed=self.speed,
                       policy=self.late_policy, name=name)
        try:
            p.prepare()
        except BaseException:
            try:
                p.close()
            except Exception:          # never hide why prepare failed (or the interrupt)
                pass
            raise
        return p

    def unload_clip(self) -> None:
        if self.player is not None:
            self.player.close()
            self.player = None
        self._clip = None

    def play_clip(self, trial, viewing: int):
        """Play the loaded clip once from frame 0, frame-locked; return the flip log
        (a list of experiment.player.Flip: flip time, pts, frame, scheduled frame, late)."""
        if self.player is None:                 # a review: a fresh player from the same bytes
            self.player = self._new_player()
        self.begin("clip", trial=trial, viewing=viewing)
        try:
            # a clip filling the window covers every pixel: no clear after its flips (0.3 ms
            # a 1280x720 flip in software OpenGL), one after the clip for the next screen
            return self.player.play(lambda stim, nb: self.frame(stim, not_before=nb,
                                                                clear=not stim.covers))
        finally:
            self.win.clearBuffer()
            self.last_player = self.player       # its decode/upload timings, for the caller
            self.player.close()
            self.player = None

    def ask_review(self, trial, reviews: int) -> bool:
        allowed = defaults.MAX_REVIEWS is None or reviews < defaults.MAX_REVIEWS
        buttons = dict(self._review_buttons)
        if not allowed:
            buttons.pop("again")
        self.begin("review", trial=trial, reviews=reviews,
                   buttons={n: b.pos for n, b in buttons.items()})
        self._text.text = self.texts["review"]
        self._text.pos = (0, 0.1)
        self._hint.text = self.texts["review_hint"]
        clicks = Clicks(self.mouse, buttons)
        self.win.mouseVisible = True
        try:
            while True:
                self.frame(self._text, self._hint, *buttons.values())
                for k, _ in self.keys:
                    if k == "r" and allowed:
                        return True
                    if k in ("space", "return"):
                        return False
                hit = clicks.update()
                if hit is not None:
                    return hit == "again"
        finally:
            self._text.pos = (0, 0)
            self.win.mouseVisible = False

    def ask_choice(self, trial) -> tuple[str, float, str]:
        """Forced choice A/B by key or click: (choice, rt s, device)."""
        self.begin("choice", trial=trial, boxes={t: b.pos for t, b in self._boxes.items()})
        self._text.text = self.texts["choice"]
        self._text.pos = (0, 0.25)
        self._hint.text = self.texts["choice_hint"]
        self.win.mouseVisible = True
        return self._wait_choice(Clicks(self.mouse, self._boxes), self._boxes,
                                 {"a": "A", "b": "B"})

    def _wait_choice(self, clicks, buttons: dict, keymap: dict) -> tuple[str, float, str]:
        """Draw the question and ``buttons`` each frame until a key of ``keymap`` or a click on a
        button: (choice, seconds from the screen's onset, "keys" or "mouse")."""
        try:
            while True:
                t = self.frame(self._text, self._hint, *buttons.values())
                for k, kt in self.keys:
                    if k in keymap:
                        return keymap[k], kt - self.screen.onset, "keys"
                hit = clicks.update()
                if hit is not None:
                    return hit, t - self.screen.onset, "mouse"
        finally:
            self._text.pos = (0, 0)
            self.win.mouseVisible = False

    def ask_grade(self, trial, team: str) -> tuple[int, float, str]:
        """Grade (the study's scale, 0..12 in the paper) for one team by slider (mouse) or arrow
        keys; Return confirms."""
        s = self.slider
        s.reset()
        self.begin(f"grade_{team.lower()}", trial=trial, team=team, slider=s, ok=self._ok.pos)
        self._text.text = self.texts["grade"].format(team=self.texts[f"team_{team.lower()}"],
                                                     role=self.role(team))
        self._text.pos = (0, 0.2)
        self._hint.text = self.texts["grade_hint"]
        sw = self._swatches[team]
        sw.pos = (0, 0.3)
        self.win.mouseVisible = True
        value, device, last_rating = None, None, None
        mid = (self.grade_min + self.grade_max) // 2
        clicks = Clicks(self.mouse, {"ok": self._ok})
        try:
            while True:
                stims = [self._text, self._hint, sw, s, *self._tick_labels, self._anchor_lo,
                         self._anchor_hi]
                t = self.frame(*(stims + ([self._ok] if value is not None else [])))
                hit = clicks.update()
                if value is None:
                    clicks.armed = None          # OK appears (and counts) once there is a grade
                elif hit == "ok":
                    return value, t - self.screen.onset, device
                r = s.getRating()
                if r is not None and r != last_rating:
                    value, device, last_rating = int(round(r)), "mouse", r
                for k, kt in self.keys:
                    if k in ("left", "right"):
                        step = -1 if k == "left" else 1
                        value = mid if value is None else min(max(value + step, self.grade_min),
                                                              self.grade_max)
                        device = "keys"
                        s.markerPos = value
                    elif k == "return" and value is not None:
                        return value, kt - self.screen.onset, device
        finally:
            self._text.pos = (0, 0)
            self.win.mouseVisible = False

    # --- 2ifc and yesno (docs/session.md) ----------------------------------------------------
    def blank(self, ms: float, trial=None, during=None) -> None:
        """The empty screen between the two clips of a 2ifc trial (``ms``, scaled by --speed);
        ``during()`` runs after its first flip (the next clip is loaded while the screen is
        blank), so the blank is ``ms`` long unless loading takes longer."""
        self.begin("blank", trial=trial)
        while True:
            t = self.frame()
            if during is not None:
                during()
                during = None
                t = core.getTime()
            if t - self.screen.onset >= self.wait_s(ms / 1000.0):
                return

    def _choose(self, kind: str, trial, question: str, hint: str, options: list[tuple],
                **info) -> tuple[str, float, str]:
        """Buttons in a row, each with its keys: (the option's value, rt s, device)."""
        n = len(options)
        width = min(0.4, 1.5 / n - 0.04)
        grey = (-0.2, -0.2, -0.2)
        # the same options: the same buttons, their labels laid out once (see Lines)
        made = tuple((value, label) for value, label, _keys in options)
        buttons = self._option_buttons.get(made)
        if buttons is None:
            buttons = self._option_buttons[made] = {
                value: Button(self.win, label, (((k - (n - 1) / 2) * (width + 0.04)), -0.08),
                              (width, 0.14 if n <= 3 else 0.1), grey, defaults.TEXT_HEIGHT)
                for k, (value, label, _keys) in enumerate(options)}
        keymap = {key: value for value, _label, keys in options for key in keys}
        self.begin(kind, trial=trial, buttons={v: b.pos for v, b in buttons.items()},
                   keys={v: keys[0] for v, _l, keys in options}, **info)
        self._text.text = question
        self._text.pos = (0, 0.22)
        self._hint.text = hint
        self.win.mouseVisible = True
        clicks = Clicks(self.mouse, buttons)
        return self._wait_choice(clicks, buttons, keymap)

    def ask_answer(self, trial, task: str, question: str, **info) -> tuple[str, float, str]:
        """The 2ifc answer ("1" or "2": keys 1/2 or left/right, or a click) or the yesno one
        ("complete" or "reduced": keys C/R or left/right, or a click): (answer, rt s, device)."""
        tx = self.texts
        if task == "2ifc":
            options = [("1", tx["interval_first"], ("1", "left", "num_1")),
                       ("2", tx["interval_second"], ("2", "right", "num_2"))]
            hint = tx["answer_hint_2ifc"]
        else:
            options = [("complete", tx["answer_complete"], ("c", "left")),
                       ("reduced", tx["answer_reduced"], ("r", "right"))]
            hint = tx["answer_hint_yesno"]
        return self._choose("answer", trial, question, hint, options, task=task, **info)

    def ask_confidence(self, trial, points: int, **info) -> tuple[int, float, str]:
        """A confidence rating 1 (guessing) ... ``points`` (sure): keys 1..N or a click."""
        tx = self.texts
        labels = {1: tx["confidence_low"], points: tx["confidence_high"]}
        options = [(str(k), f"{k}\n{labels.get(k, '')}".strip(), (str(k % 10), f"num_{k % 10}"))
                   for k in range(1, points + 1)]
        hint = tx["confidence_hint"].format(n=points)
        value, rt, device = self._choose("confidence", trial, tx["confidence"], hint, options,
                                         points=points, **info)
        return int(value), rt, device

    def ask_text(self, kind: str, question: str) -> tuple[str, float]:
        """Free text answer in an editable box; Return finishes. (text, rt s)."""
        box = visual.TextBox2(self.win, "", font=defaults.FONT, letterHeight=defaults.TEXT_HEIGHT,
                              size=(1.2, 0.3), pos=(0, -0.08), units="height", editable=True,
                              color=(1, 1, 1), fillColor=(-0.8, -0.8, -0.8),
                              borderColor=defaults.TEXT_COLOUR)
        self.begin(kind, box=box)
        self._text.text = question
        self._text.pos = (0, 0.25)
        self._hint.text = self.texts["debrief_hint"]
        self.win.currentEditable = box
        try:
            while True:
                self.frame(self._text, self._hint, box)
                for k, kt in self.keys:
                    if k == "return":
                        return box.text.replace("\n", " ").strip(), kt - self.screen.onset
        finally:
            self._text.pos = (0, 0)
            self.win.currentEditable = None
