"""The study: which clips a stimulus set holds and how the session shows them, checked in one place.

A study file is TOML (read with :mod:`tomllib`), documented key by key in docs/study.md::

    [study]        name, description
    [sequences]    cycles, per_pair
    [render]       camera, fps, view_span, resolution, antialias, preset, crf, sound, mux_sound
    [[conditions]] name, run, kick, label, detail, and (overriding [render]) camera, fps, view_span
    [session]      practice, break_every, grade_min, grade_max, anchor_low, anchor_high
    [analysis]     equivalence_bound (the TOST bounds of `vrc analyze`: grade points or "D dz")
    [task]         kind (rating | 2ifc | yesno), reference, blank_ms, question, confidence
    [procedure]    kind (constant | staircase | quest_plus), axis, levels, ... (tasks.py)

:func:`load_study` reads and checks a file (every problem is one line naming the file, the key
and what was expected); :func:`paper_study` is the paper's study (four conditions none, run,
kick, both; 200 cycles; 20 frames/s corner camera; grades 0..12); :func:`study_toml` writes a
study back as commented TOML (``vrc study init``). The whole study goes into the set's
manifest (``settings.study``, see :meth:`Study.to_dict`) and a copy of the file into the set
(``study.toml``), so the session and the analysis take the design from the set.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from stimuli.animation.conditions import CONDITIONS
from stimuli.errors import StimuliError
from stimuli.render.defaults import ANTIALIAS_MODES

#: Their features: (running animation, kicking animation).
PAPER_FEATURES = {"none": (False, False), "run": (True, False), "kick": (False, True),
                  "both": (True, True)}
ANTIALIAS = ANTIALIAS_MODES
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow", "placebo")
#: Clip frame rates the build renders (whole frames per second): the player needs a refresh
#: rate of at least twice the clip rate, and the animation is sampled at 20 Hz.
FPS_RANGE = (1, 60)
#: Cameras whose zoom follows the ball and so have a view span (metres shown across).
SPAN_CAMERAS = ("corner", "broadcast")
VIEW_SPAN_RANGE = (5.0, 120.0)
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_]{1,32}$")
STUDY_NAME_PATTERN = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
MIN_CYCLES = 20
MAX_PER_PAIR = 20
#: The most grade steps a slider shows legibly.
MAX_GRADE_STEPS = 100
STUDY_FILE = "study.toml"


@dataclass(frozen=True)
class Condition:
    """One condition: animation features and, where set, its own camera, fps and view span."""

    name: str
    run: bool
    kick: bool
    label: str | None = None
    camera: str | None = None       # None: the study's [render] camera
    fps: int | None = None          # None: the study's [render] fps
    view_span: float | None = None  # None: the study's [render] view_span
    detail: float = 1.0             # graded animation detail: 0 neutral pose .. 1 full


@dataclass(frozen=True)
class Study:
    """A study (see the module docstring; defaults = the paper's)."""

    conditions: tuple[Condition, ...]
    name: str = "virtual-robocup"
    description: str = ""
    cycles: int = 200
    per_pair: int = 1
    camera: str = "corner"
    fps: int = 20
    view_span: float | None = None   # None: the camera's default (render/defaults.py)
    resolution: tuple[int, int] = (1280, 720)
    antialias: str = "msaa4"
    preset: str = "ultrafast"
    crf: int = 18
    sound: bool = False
    mux_sound: bool = False
    practice: int = 10
    break_every: int = 16
    grade_min: int = 0
    grade_max: int = 12
    anchor_low: str | None = None    # None: the session language's text
    anchor_high: str | None = None
    equivalence_bound: float | str | None = None   # [analysis]: grade points, or "D dz"; None: default
    task: dict | None = None        # [task] resolved (stimset/tasks.py); None: the rating task
    procedure: dict | None = None   # [procedure] resolved; None: every clip once
    source: str | None = field(default=None, compare=False)   # the file it was read from

    # -- per condition -------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [c.name for c in self.conditions]

    def condition(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise StimuliError(f"study {self.name}: no condition {name!r}; it has "
                           f"{', '.join(self.names)}")

    def camera_of(self, c: Condition) -> str:
        return c.camera if c.camera is not None else self.camera

    def fps_of(self, c: Condition) -> int:
        return int(c.fps if c.fps is not None else self.fps)

    def view_span_of(self, c: Condition) -> float | None:
        """The view span of a condition (None: the camera's default or a camera without one)."""
        from stimuli.render.camera import parse as parse_camera
        if parse_camera(self.camera_of(c))[0] not in SPAN_CAMERAS:
            return None
        v = c.view_span if c.view_span is not None else self.view_span
        return None if v is None else float(v)

    def frames_of(self, c: Condition) -> int:
        """Frames of a clip of this condition (the motion sampled at k / fps)."""
        return clip_frames(self.cycles, self.fps_of(c))

    # -- the manifest's settings.study ---------------------------------------------------
    def to_dict(self) -> dict:
        """The whole study as plain JSON values, with every condition's camera, fps and view
        span resolved (what ``settings.study`` of the manifest and ``session.json["study"]``
        hold). A condition's table holds its name and features only (``name, run, kick,
        camera, fps, view_span``: the analysis takes every other key as a feature); the
        labels are in ``labels``."""
        from stimuli.render import defaults as RD
        from stimuli.render.camera import parse as parse_camera

        conds = []
        for c in self.conditions:
            cam = self.camera_of(c)
            kind = parse_camera(cam)[0]
            span = self.view_span_of(c)
            if span is None and kind in SPAN_CAMERAS:
                span = float(RD.CAMERA_SETTINGS[kind]["view_span"])
            # exactly the features (the analysis crosses every key but the name)
            conds.append({"name": c.name, "run": bool(c.run), "kick": bool(c.kick),
                          "camera": cam, "fps": self.fps_of(c), "view_span": span})
            if any(x.detail != 1.0 for x in self.conditions):
                conds[-1]["detail"] = float(c.detail)   # (a feature only where it varies)
        return {
            "name": self.name, "description": self.description,
            "sequences": {"cycles": int(self.cycles), "per_pair": int(self.per_pair)},
            "render": {"camera": self.camera, "fps": int(self.fps), "view_span": self.view_span,
                       "resolution": "%dx%d" % tuple(self.resolution),
                       "antialias": self.antialias, "preset": self.preset,
                       "crf": int(self.crf), "sound": bool(self.sound),
                       "mux_sound": bool(self.mux_sound)},
            "conditions": conds,
            "labels": {c.name: c.label or default_label(c) for c in self.conditions},
            "session": {"practice": int(self.practice), "break_every": int(self.break_every),
                        "grade_min": int(self.grade_min), "grade_max": int(self.grade_max),
                        "anchor_low": self.anchor_low, "anchor_high": self.anchor_high},
            # only when set: a study without [analysis] keeps the dict it always had
            **({"analysis": {"equivalence_bound": self.equivalence_bound}}
               if self.equivalence_bound is not None else {}),
            # only when set, like [analysis]: the paper's studies keep their dict
            **({"task": dict(self.task)} if self.task is not None else {}),
            **({"procedure": dict(self.procedure)} if self.procedure is not None else {}),
        }


def clip_frames(cycles: int, fps: int) -> int:
    """Frames of a clip of ``cycles`` simulation cycles (0.1 s each) at ``fps`` frames/s."""
    return int(cycles) * int(fps) // 10


def default_label(c: Condition) -> str:
    """'running + kicking' etc. from the features (table and figure labels)."""
    parts = [w for w, on in (("running", c.run), ("kicking", c.kick)) if on]
    text = " + ".join(parts) if parts else "no animation"
    return text + (f" (detail {c.detail:g})" if c.detail != 1.0 and parts else "")


def paper_study() -> Study:
    """The paper's study: none, run, kick, both; 200 cycles; 20 fps corner camera; 0..12."""
    labels = {"none": "no animation", "run": "running only", "kick": "kicking only",
              "both": "running + kicking"}
    return Study(conditions=tuple(Condition(n, *PAPER_FEATURES[n], label=labels[n])
                                  for n in CONDITIONS))


def animation_of(c: Condition) -> str:
    """The animation engine's condition for a study condition's features."""
    for name, flags in PAPER_FEATURES.items():
        if flags == (bool(c.run), bool(c.kick)):
            return name
    raise AssertionError("unreachable")     # pragma: no cover - four combinations of two bools


def parse_resolution(text) -> tuple[int, int]:
    """'1280x720' -> (1280, 720); both even and at least 16."""
    if isinstance(text, (tuple, list)):
        w, h = (int(v) for v in text)
    else:
        try:
            w, h = (int(v) for v in str(text).lower().split("x"))
        except ValueError:
            raise StimuliError(f"resolution {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if w < 16 or h < 16 or w > 8192 or h > 8192 or w % 2 or h % 2:
        raise StimuliError(f"resolution {w}x{h}: width and height must be even and between "
                           "16 and 8192 pixels (expected e.g. 1280x720)")
    return w, h


# ---------------------------------------------------------------------------------------
# Checking: one place for every setting of a build
# ---------------------------------------------------------------------------------------
def check_study(study: Study, where: str = "", min_conditions: int = 1) -> Study:
    """Check every setting; raise :class:`StimuliError` (one line: ``where``, the key, what
    was expected). Returns the study with its resolution normalised.

    ``where`` prefixes the key names (``"study.toml: "``); without it the messages name the
    setting as the library and the command line do (``resolution``, ``crf``, ...).
    """
    from stimuli.render.camera import parse as parse_camera

    def key(section, name):
        return f"{where}[{section}] {name}" if where else name

    def fail(section, name, value, expected):
        raise StimuliError(f"{key(section, name)} = {_show(value)}: expected {expected}")

    try:
        res = parse_resolution(study.resolution)
    except StimuliError as exc:
        raise StimuliError(f"{where}[render] {exc}" if where else str(exc)) from None
    if study.antialias not in ANTIALIAS:
        if not where:
            raise StimuliError(f"antialias {study.antialias!r}: expected msaa4, msaa2 or none")
        fail("render", "antialias", study.antialias, "msaa4, msaa2 or none")
    if study.preset not in X264_PRESETS:
        if not where:
            raise StimuliError(f"preset {study.preset!r}: expected one of {', '.join(X264_PRESETS)}")
        fail("render", "preset", study.preset, "one of " + ", ".join(X264_PRESETS))
    if not _is_int(study.crf) or not 0 <= study.crf <= 51:
        if not where:
            raise StimuliError(f"crf {study.crf}: expected 0 (lossless) ... 51")
        fail("render", "crf", study.crf, "a whole number 0 (lossless) ... 51")
    if not _is_int(study.cycles) or study.cycles < MIN_CYCLES:
        fail("sequences", "cycles", study.cycles, f"a whole number >= {MIN_CYCLES} (200 = 20 s)")
    if not _is_int(study.per_pair) or not 1 <= study.per_pair <= MAX_PER_PAIR:
        fail("sequences", "per_pair", study.per_pair, f"a whole number 1 ... {MAX_PER_PAIR}")
    if not isinstance(study.name, str) or not STUDY_NAME_PATTERN.match(study.name):
        fail("study", "name", study.name, "1-64 letters, digits, '_', '-' or '.'")
    _check_camera(study.camera, key("render", "camera"))
    _check_fps(study.fps, key("render", "fps"))
    _check_span(study.view_span, key("render", "view_span"))
    if len(study.conditions) < max(1, min_conditions):
        raise StimuliError(f"{where}[[conditions]]: {len(study.conditions)} condition(s), "
                           f"expected at least {max(1, min_conditions)}")
    seen: dict[str, int] = {}
    features: dict[tuple, str] = {}
    for i, c in enumerate(study.conditions):
        at = f"{where}[[conditions]] #{i + 1}" + (f" ({c.name})" if isinstance(c.name, str) else "")
        if not isinstance(c.name, str) or not NAME_PATTERN.match(c.name):
            raise StimuliError(f"{at} name = {_show(c.name)}: expected 1-32 letters, digits or "
                               "'_' (it becomes trials.csv's condition)")
        if c.name in seen:
            raise StimuliError(f"{at} name = {c.name!r}: duplicate condition name (also "
                               f"condition #{seen[c.name] + 1}); expected each name once")
        seen[c.name] = i
        for flag in ("run", "kick"):
            if not isinstance(getattr(c, flag), bool):
                raise StimuliError(f"{at} {flag} = {_show(getattr(c, flag))}: expected true or false")
        if c.label is not None and not isinstance(c.label, str):
            raise StimuliError(f"{at} label = {_show(c.label)}: expected a text")
        if c.camera is not None:
            _check_camera(c.camera, f"{at} camera")
        if c.fps is not None:
            _check_fps(c.fps, f"{at} fps")
        if c.view_span is not None:
            _check_span(c.view_span, f"{at} view_span")
            kind = parse_camera(study.camera_of(c))[0]
            if kind not in SPAN_CAMERAS:
                raise StimuliError(f"{at} view_span = {_show(c.view_span)}: the {kind} camera has "
                                   f"no view span; expected a {' or '.join(SPAN_CAMERAS)} camera")
        if (not isinstance(c.detail, (int, float)) or isinstance(c.detail, bool)
                or not 0.0 <= c.detail <= 1.0):
            raise StimuliError(f"{at} detail = {_show(c.detail)}: expected a number from 0.0 "
                               "(the neutral pose) to 1.0 (the full animation)")
        feat = (c.run, c.kick, study.camera_of(c), study.fps_of(c), study.view_span_of(c),
                float(c.detail))
        if feat in features:
            raise StimuliError(f"{at}: the same clips as condition {features[feat]!r} (run, "
                               "kick, camera, fps, view_span and detail all equal); expected "
                               "conditions that differ")
        features[feat] = c.name
    for name in ("practice", "break_every"):
        v = getattr(study, name)
        if not _is_int(v) or v < 0:
            fail("session", name, v, "a whole number >= 0")
    for name in ("grade_min", "grade_max"):
        v = getattr(study, name)
        if not _is_int(v):
            fail("session", name, v, "a whole number")
    if study.grade_min >= study.grade_max:
        raise StimuliError(f"{key('session', 'grade_min')} = {study.grade_min}, grade_max = "
                           f"{study.grade_max}: expected grade_min < grade_max")
    if study.grade_max - study.grade_min > MAX_GRADE_STEPS:
        raise StimuliError(f"{key('session', 'grade_max')} = {study.grade_max}: expected at most "
                           f"{MAX_GRADE_STEPS} steps above grade_min = {study.grade_min}")
    for name in ("anchor_low", "anchor_high", "description"):
        v = getattr(study, name)
        if v is not None and not isinstance(v, str):
            fail("study" if name == "description" else "session", name, v, "a text")
    return replace(study, resolution=res)


def _check_camera(spec, where: str) -> None:
    from stimuli.render.camera import parse as parse_camera
    if not isinstance(spec, str):
        raise StimuliError(f"{where} = {_show(spec)}: expected a camera name, e.g. \"corner\"")
    try:
        parse_camera(spec)
    except StimuliError as exc:
        msg = str(exc)
        if "expected" not in msg:
            msg += "; expected corner, broadcast, top, free:X,Y,Z,TX,TY,TZ[,FOV] or player:ID"
        raise StimuliError(f"{where}: {msg}" if where != "camera" else msg) from None


def _check_fps(v, where: str) -> None:
    lo, hi = FPS_RANGE
    if not _is_int(v) or not lo <= v <= hi:
        raise StimuliError(f"{where} = {_show(v)}: expected a whole number of frames per second "
                           f"{lo} ... {hi} (the paper: 7; the animation: 20)")


def _check_span(v, where: str) -> None:
    lo, hi = VIEW_SPAN_RANGE
    if v is None:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise StimuliError(f"{where} = {_show(v)}: expected metres across at the ball's "
                           f"distance, {lo:g} ... {hi:g}")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, str) else str(v)


# ---------------------------------------------------------------------------------------
# Reading a study file
# ---------------------------------------------------------------------------------------
_SECTIONS = {
    "study": ("name", "description"),
    "sequences": ("cycles", "per_pair"),
    "render": ("camera", "fps", "view_span", "resolution", "antialias", "preset", "crf", "sound",
               "mux_sound"),
    "session": ("practice", "break_every", "grade_min", "grade_max", "anchor_low", "anchor_high"),
    "analysis": ("equivalence_bound",),
}
_CONDITION_KEYS = ("name", "run", "kick", "label", "camera", "fps", "view_span", "detail")
_TYPES = {"name": str, "description": str, "cycles": int, "per_pair": int, "camera": str,
          "fps": int, "view_span": float, "resolution": str, "antialias": str, "preset": str,
          "crf": int, "sound": bool, "mux_sound": bool, "practice": int, "break_every": int,
          "grade_min": int, "grade_max": int, "anchor_low": str, "anchor_high": str,
          "run": bool, "kick": bool, "label": str, "detail": float}
_TYPE_WORDS = {str: "a text in quotes", int: "a whole number", float: "a number",
               bool: "true or false"}


def parse_equivalence_bound(value, where: str = ""):
    """``[analysis] equivalence_bound``: a positive number (grade points) or a text "D dz" (D > 0,
    the bound as a standardised paired difference); returns the number or the text "D dz"."""
    text = value.strip().lower() if isinstance(value, str) else None
    num = value if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    if text is not None and text.endswith("dz"):
        try:
            num = float(text[:-2])
        except ValueError:
            num = None
    if num is None or not math.isfinite(num) or num <= 0:
        raise StimuliError(f"{where} equivalence_bound = {_show(value)}: expected a positive number "
                           f'(grade points) or a text like "0.5 dz"')
    return f"{num:g} dz" if text is not None else float(num)


def _typed(value, name: str, where: str):
    if name == "equivalence_bound":
        return parse_equivalence_bound(value, where)
    t = _TYPES[name]
    ok = (isinstance(value, bool) if t is bool else
          isinstance(value, (int, float)) and not isinstance(value, bool) if t is float else
          isinstance(value, t) and not isinstance(value, bool))
    if not ok:
        raise StimuliError(f"{where} {name} = {_show(value)}: expected {_TYPE_WORDS[t]}")
    return float(value) if t is float else value


def study_from_dict(data: dict, where: str = "") -> Study:
    """A study from the parsed TOML tables (unknown or mistyped keys are refused)."""
    kw: dict = {}
    known = set(_SECTIONS) | {"conditions", "task", "procedure"}
    for top in data:
        if top not in known:
            raise StimuliError(f"{where}unknown table or key {top!r}; expected [study], "
                               "[sequences], [render], [[conditions]], [session], [analysis], "
                               "[task], [procedure]")
    from stimuli.stimset.tasks import parse_task_procedure
    kw["task"], kw["procedure"] = parse_task_procedure(data, where)
    for section, keys in _SECTIONS.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise StimuliError(f"{where}{section} = {_show(table)}: expected a table [{section}]")
        for k, v in table.items():
            if k not in keys:
                raise StimuliError(f"{where}[{section}] unknown key {k!r}; expected one of "
                                   f"{', '.join(keys)}")
            kw[k] = _typed(v, k, f"{where}[{section}]")
    if "resolution" in kw:
        try:
            kw["resolution"] = parse_resolution(kw["resolution"])
        except StimuliError as exc:
            raise StimuliError(f"{where}[render] {exc}") from None
    conds = data.get("conditions")
    if conds is None:
        raise StimuliError(f"{where}no [[conditions]]: expected at least 2 condition tables "
                           "(1 with a [procedure])")
    if not isinstance(conds, list) or not all(isinstance(c, dict) for c in conds):
        raise StimuliError(f"{where}conditions: expected [[conditions]] tables")
    out = []
    for i, c in enumerate(conds):
        at = f"{where}[[conditions]] #{i + 1}"
        for k in c:
            if k not in _CONDITION_KEYS:
                raise StimuliError(f"{at} unknown key {k!r}; expected one of "
                                   f"{', '.join(_CONDITION_KEYS)}")
        for k in ("name", "run", "kick"):
            if k not in c:
                raise StimuliError(f"{at}: no {k!r}; expected name, run and kick in every "
                                   "condition")
        vals = {k: _typed(v, k, at) for k, v in c.items()}
        out.append(Condition(**vals))
    return Study(conditions=tuple(out), **kw)


def load_study(path) -> Study:
    """Read and check a study file (TOML); one-line :class:`StimuliError` for any problem."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise StimuliError(f"{path}: cannot read the study file ({exc.strerror or exc})") from None
    return loads_study(raw, str(path))


def loads_study(raw: bytes | str, source: str = "study.toml") -> Study:
    """:func:`load_study` of a file's contents (``source`` names it in messages)."""
    text = raw.decode("utf-8", errors="strict") if isinstance(raw, bytes) else raw
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StimuliError(f"{source}: not valid TOML ({exc}); expected a study file as in "
                           "docs/study.md") from None
    where = f"{source}: "
    study = study_from_dict(data, where)
    # with a [procedure] one condition is enough: the procedure varies the clips
    study = check_study(study, where, min_conditions=1 if study.procedure else 2)
    return replace(study, source=str(source))


def study_of_manifest(manifest: dict) -> Study | None:
    """The study recorded in a manifest's ``settings.study`` (None for older sets)."""
    d = (manifest.get("settings") or {}).get("study")
    if not isinstance(d, dict):
        return None
    render = dict(d.get("render", {}))
    labels = d.get("labels") or {}
    conds = tuple(Condition(name=c["name"], run=bool(c["run"]), kick=bool(c["kick"]),
                            label=labels.get(c["name"]), camera=c.get("camera"),
                            fps=c.get("fps"), view_span=c.get("view_span"),
                            detail=float(c.get("detail", 1.0)))
                  for c in d.get("conditions", []))
    s = d.get("sequences", {})
    sess = d.get("session", {})
    return Study(conditions=conds, name=d.get("name", "virtual-robocup"),
                 description=d.get("description", ""), cycles=s.get("cycles", 200),
                 per_pair=s.get("per_pair", 1), camera=render.get("camera", "corner"),
                 fps=render.get("fps", 20), view_span=render.get("view_span"),
                 resolution=parse_resolution(render.get("resolution", "1280x720")),
                 antialias=render.get("antialias", "msaa4"),
                 preset=render.get("preset", "ultrafast"), crf=render.get("crf", 18),
                 sound=render.get("sound", False), mux_sound=render.get("mux_sound", False),
                 equivalence_bound=(d.get("analysis") or {}).get("equivalence_bound"),
                 task=d.get("task"), procedure=d.get("procedure"),
                 **{k: sess[k] for k in _SECTIONS["session"] if k in sess})


# ---------------------------------------------------------------------------------------
# Writing a study file
# ---------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (tuple, list)) and len(v) == 2 and all(isinstance(x, int) for x in v):
        return '"%dx%d"' % tuple(v)
    s = str(v).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{s}"'


def study_toml(study: Study, comments: bool = True) -> str:
    """The study as TOML text that :func:`load_study` reads back to the same study."""
    c = (lambda text: f"  # {text}") if comments else (lambda text: "")
    L = []
    if comments:
        L += ["# A study of the Virtual RoboCup platform (docs/study.md explains every key).",
              "# Build it:  vrc stimuli build --study study.toml LOG... --out DIR", ""]
    L += ["[study]", f"name = {_toml_value(study.name)}" + c("letters, digits, '_', '-', '.'")]
    if study.description:
        L.append(f"description = {_toml_value(study.description)}")
    L += ["", "[sequences]",
          f"cycles = {study.cycles}" + c("length of each sequence in simulation cycles (200 = 20 s)"),
          f"per_pair = {study.per_pair}" + c("sequences per ordered (attacker, defender) pair"),
          "", "[render]" + (c("defaults of every condition") if comments else ""),
          f"camera = {_toml_value(study.camera)}" + c("corner | broadcast | top | free:X,Y,Z,TX,TY,TZ[,FOV] | player:ID"),
          f"fps = {study.fps}" + c("clip frames per second (the motion sampled at k/fps; the paper showed 7)")]
    if study.view_span is not None:
        L.append(f"view_span = {study.view_span!r}" + c("metres across at the ball's distance (corner, broadcast)"))
    elif comments:
        L.append("# view_span = 45.0  # metres shown across at the ball's distance (corner 45, broadcast 50)")
    L += [f"resolution = {_toml_value(study.resolution)}" + c("WIDTHxHEIGHT, both even"),
          f"antialias = {_toml_value(study.antialias)}" + c("msaa4 | msaa2 | none"),
          f"preset = {_toml_value(study.preset)}" + c("libx264 preset"),
          f"crf = {study.crf}" + c("libx264 quality 0..51, lower is better"),
          f"sound = {_toml_value(study.sound)}" + c("also write a kick-sound WAV per clip"),
          f"mux_sound = {_toml_value(study.mux_sound)}" + c("and a copy of each video with it")]
    for i, cond in enumerate(study.conditions):
        L += [""]
        if comments and i == 0:
            L.append("# one table per condition, in presentation-table order")
        L += ["[[conditions]]",
              f"name = {_toml_value(cond.name)}" + (c("becomes trials.csv's condition") if i == 0 else ""),
              f"run = {_toml_value(cond.run)}" + (c("running animation") if i == 0 else ""),
              f"kick = {_toml_value(cond.kick)}" + (c("kicking animation") if i == 0 else "")]
        if cond.label:
            L.append(f"label = {_toml_value(cond.label)}" + (c("for tables and figures") if i == 0 else ""))
        for k in ("camera", "fps", "view_span"):
            v = getattr(cond, k)
            if v is not None:
                L.append(f"{k} = {_toml_value(v)}")
        if cond.detail != 1.0:
            L.append(f"detail = {cond.detail!r}" + c("graded animation detail (0 .. 1)"))
    L += ["", "[session]",
          f"practice = {study.practice}" + c("practice trials before the main trials"),
          f"break_every = {study.break_every}" + c("a break after every N main trials (0: none)"),
          f"grade_min = {study.grade_min}" + c("the grade scale's lowest grade"),
          f"grade_max = {study.grade_max}" + c("and its highest")]
    for k in ("anchor_low", "anchor_high"):
        v = getattr(study, k)
        if v is not None:
            L.append(f"{k} = {_toml_value(v)}")
        elif comments:
            L.append(f"# {k} = \"...\"  # the scale's {'low' if k.endswith('low') else 'high'} "
                     "end's label (default: the session language's text)")
    if study.equivalence_bound is not None:
        L += ["", "[analysis]", f"equivalence_bound = {_toml_value(study.equivalence_bound)}"
              + c('TOST bounds: grade points, or "D dz"')]
    from stimuli.stimset.tasks import table_toml
    for name in ("task", "procedure"):
        if getattr(study, name) is not None:
            L += [""] + table_toml(name, getattr(study, name))
    return "\n".join(L) + "\n"
