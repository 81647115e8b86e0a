"""study.toml: which clips a stimulus set holds and how the session shows them, defined once.

A study file is TOML (read with :mod:`tomllib`, written with tomlkit), documented key by key
in docs/study.md::

    [study]        name, description
    [sequences]    cycles, per_pair
    [render]       camera, fps, view_span, resolution, antialias, preset, crf, sound, mux_sound
    [[conditions]] name, run, kick, label, detail, and (overriding [render]) camera, fps, view_span
    [session]      practice, break_every, grade_min, grade_max, anchor_low, anchor_high
    [analysis]     equivalence_bound (the TOST bounds of `vrc analyze`: grade points or "D dz")
    [task]         kind (rating | 2ifc | yesno), reference, blank_ms, question, confidence
    [procedure]    kind (constant | staircase | quest_plus), axis, levels, ... (formats.tasks)

:func:`load_study` reads and checks a file (every problem is a one-line :class:`FormatError`
naming the file, the key and what was expected); :func:`paper_study` is the paper's study;
:func:`study_toml` writes a study back as commented TOML (``vrc study init``, the set's copy).
The whole study goes into the set's manifest (``settings.study``, :meth:`Study.to_dict`), and
:meth:`Study.from_manifest` reads it back. The session and the analysis read the same
``settings.study`` as a plain dict; :func:`paper_study_dict` is what an older set without one
means. To add a key: a field of :class:`Study`, its name in :data:`SECTIONS` and
:data:`TYPES`, a check in :mod:`formats.study_checks`, a line in :meth:`Study.to_dict` and
:mod:`formats.study_toml`, and docs/study.md.
"""
from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from formats.conditions import PAPER_CONDITIONS, PAPER_FEATURES, PAPER_LABELS, paper_name_of
from formats.conditions import default_label as _label
from formats.errors import FormatError

STUDY_FILE = "study.toml"
ANTIALIAS = ("msaa4", "msaa2", "none")
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow", "placebo")
#: Clip frame rates the build renders (whole frames per second): the player needs a refresh
#: rate of at least twice the clip rate, and the animation is sampled at 20 Hz.
FPS_RANGE = (1, 60)
#: Camera kinds (the renderer parses their arguments: stimuli.render.camera).
CAMERA_KINDS = ("corner", "broadcast", "free", "player", "top")
#: Cameras whose zoom follows the ball and so have a view span (metres shown across), and the
#: renderer's default span of each (stimuli.render.defaults.CAMERA_SETTINGS).
SPAN_CAMERAS = ("corner", "broadcast")
DEFAULT_VIEW_SPAN = {"corner": 45.0, "broadcast": 50.0}
VIEW_SPAN_RANGE = (5.0, 120.0)
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_]{1,32}$")
STUDY_NAME_PATTERN = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
MIN_CYCLES = 20
MAX_PER_PAIR = 20
#: The most grade steps a slider shows legibly.
MAX_GRADE_STEPS = 100
#: The paper's session (section 5): practice trials, a break every N, the 0..12 grade scale.
PAPER_SESSION = {"practice": 10, "break_every": 16, "grade_min": 0, "grade_max": 12,
                 "anchor_low": None, "anchor_high": None}

#: The keys of each table of a study file.
SECTIONS = {
    "study": ("name", "description"),
    "sequences": ("cycles", "per_pair"),
    "render": ("camera", "fps", "view_span", "resolution", "antialias", "preset", "crf", "sound",
               "mux_sound"),
    "session": ("practice", "break_every", "grade_min", "grade_max", "anchor_low", "anchor_high"),
    "analysis": ("equivalence_bound",),
}
CONDITION_KEYS = ("name", "run", "kick", "label", "camera", "fps", "view_span", "detail")
TYPES = {"name": str, "description": str, "cycles": int, "per_pair": int, "camera": str,
         "fps": int, "view_span": float, "resolution": str, "antialias": str, "preset": str,
         "crf": int, "sound": bool, "mux_sound": bool, "practice": int, "break_every": int,
         "grade_min": int, "grade_max": int, "anchor_low": str, "anchor_high": str,
         "run": bool, "kick": bool, "label": str, "detail": float}


def camera_kind(spec) -> str:
    """'player:l3' -> 'player' (the renderer checks the argument)."""
    return str(spec).partition(":")[0].strip().lower()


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
    view_span: float | None = None   # None: the camera's default (DEFAULT_VIEW_SPAN)
    resolution: tuple[int, int] = (1280, 720)
    antialias: str = "msaa4"
    preset: str = "ultrafast"
    crf: int = 18
    sound: bool = False
    mux_sound: bool = False
    practice: int = PAPER_SESSION["practice"]
    break_every: int = PAPER_SESSION["break_every"]
    grade_min: int = PAPER_SESSION["grade_min"]
    grade_max: int = PAPER_SESSION["grade_max"]
    anchor_low: str | None = None    # None: the session language's text
    anchor_high: str | None = None
    equivalence_bound: float | str | None = None   # [analysis]: grade points, or "D dz"; None: default
    task: dict | None = None        # [task] resolved (formats.tasks); None: the rating task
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
        raise FormatError(f"study {self.name}: no condition {name!r}; it has "
                          f"{', '.join(self.names)}")

    def camera_of(self, c: Condition) -> str:
        return c.camera if c.camera is not None else self.camera

    def fps_of(self, c: Condition) -> int:
        return int(c.fps if c.fps is not None else self.fps)

    def view_span_of(self, c: Condition) -> float | None:
        """The view span of a condition (None: the camera's default or a camera without one)."""
        if camera_kind(self.camera_of(c)) not in SPAN_CAMERAS:
            return None
        v = c.view_span if c.view_span is not None else self.view_span
        return None if v is None else float(v)

    def frames_of(self, c: Condition) -> int:
        """Frames of a clip of this condition (the motion sampled at k / fps)."""
        return clip_frames(self.cycles, self.fps_of(c))

    # -- the manifest's settings.study ---------------------------------------------------
    def condition_dict(self, c: Condition) -> dict:
        """A condition's table in ``settings.study``: its name and features only (``name, run,
        kick, camera, fps, view_span`` and, where the study varies it, ``detail``)."""
        cam = self.camera_of(c)
        span = self.view_span_of(c)
        if span is None and camera_kind(cam) in SPAN_CAMERAS:
            span = DEFAULT_VIEW_SPAN[camera_kind(cam)]
        out = {"name": c.name, "run": bool(c.run), "kick": bool(c.kick), "camera": cam,
               "fps": self.fps_of(c), "view_span": span}
        if any(x.detail != 1.0 for x in self.conditions):
            out["detail"] = float(c.detail)   # (a feature only where it varies)
        return out

    def to_dict(self) -> dict:
        """The whole study as plain JSON values, with every condition's camera, fps and view
        span resolved (what ``settings.study`` of the manifest and ``session.json["study"]``
        hold; the analysis takes every key of a condition but the name as a feature)."""
        return {
            "name": self.name, "description": self.description,
            "sequences": {"cycles": int(self.cycles), "per_pair": int(self.per_pair)},
            "render": {"camera": self.camera, "fps": int(self.fps), "view_span": self.view_span,
                       "resolution": "%dx%d" % tuple(self.resolution),
                       "antialias": self.antialias, "preset": self.preset,
                       "crf": int(self.crf), "sound": bool(self.sound),
                       "mux_sound": bool(self.mux_sound)},
            "conditions": [self.condition_dict(c) for c in self.conditions],
            "labels": {c.name: c.label or default_label(c) for c in self.conditions},
            "session": {k: (getattr(self, k) if k.startswith("anchor") else int(getattr(self, k)))
                        for k in SECTIONS["session"]},
            # only when set: a study without [analysis], [task], [procedure] keeps its dict
            **({"analysis": {"equivalence_bound": self.equivalence_bound}}
               if self.equivalence_bound is not None else {}),
            **({"task": dict(self.task)} if self.task is not None else {}),
            **({"procedure": dict(self.procedure)} if self.procedure is not None else {}),
        }

    @classmethod
    def from_manifest(cls, manifest: dict) -> Study | None:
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
        s, sess = d.get("sequences", {}), d.get("session", {})
        render_kw = {k: render[k] for k in SECTIONS["render"] if k in render}
        render_kw["resolution"] = parse_resolution(render.get("resolution", "1280x720"))
        render_kw.setdefault("view_span", None)
        return cls(conditions=conds, name=d.get("name", "virtual-robocup"),
                   description=d.get("description", ""), cycles=s.get("cycles", 200),
                   per_pair=s.get("per_pair", 1), **render_kw,
                   equivalence_bound=(d.get("analysis") or {}).get("equivalence_bound"),
                   task=d.get("task"), procedure=d.get("procedure"),
                   **{k: sess[k] for k in SECTIONS["session"] if k in sess})


def clip_frames(cycles: int, fps: int) -> int:
    """Frames of a clip of ``cycles`` simulation cycles (0.1 s each) at ``fps`` frames/s."""
    return int(cycles) * int(fps) // 10


def default_label(c: Condition) -> str:
    """'running + kicking' etc. from the features (table and figure labels)."""
    return _label(c.run, c.kick, c.detail)


def paper_study() -> Study:
    """The paper's study: none, run, kick, both; 200 cycles; 20 fps corner camera; 0..12."""
    return Study(conditions=tuple(Condition(n, *PAPER_FEATURES[n], label=PAPER_LABELS[n])
                                  for n in PAPER_CONDITIONS))


def paper_study_dict(conditions=None) -> dict:
    """The paper's study as a ``settings.study`` dict: what a set built before study files
    (format_version 1 without ``settings.study``) means. ``conditions``: the names such a set
    gave in ``settings.conditions`` (features None for a name the paper does not have)."""
    names = list(conditions) if conditions else list(PAPER_CONDITIONS)
    conds = [{"name": n, "run": PAPER_FEATURES.get(n, (None, None))[0],
              "kick": PAPER_FEATURES.get(n, (None, None))[1], "camera": "corner", "fps": 20,
              "view_span": None} for n in names]
    return {"name": "virtual-robocup", "description": "the paper's study (an older set without "
            "settings.study)", "conditions": conds, "session": dict(PAPER_SESSION),
            "source": "paper (default)"}


def animation_of(c: Condition) -> str:
    """The animation engine's condition (none, run, kick, both) for a condition's features."""
    return paper_name_of(bool(c.run), bool(c.kick))


def parse_resolution(text) -> tuple[int, int]:
    """'1280x720' -> (1280, 720); both even and at least 16."""
    if isinstance(text, (tuple, list)):
        w, h = (int(v) for v in text)
    else:
        try:
            w, h = (int(v) for v in str(text).lower().split("x"))
        except ValueError:
            raise FormatError(f"resolution {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if w < 16 or h < 16 or w > 8192 or h > 8192 or w % 2 or h % 2:
        raise FormatError(f"resolution {w}x{h}: width and height must be even and between "
                          "16 and 8192 pixels (expected e.g. 1280x720)")
    return w, h


def show(v) -> str:
    """A value as the message shows it (TOML spelling for booleans, quotes around texts)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, str) else str(v)


# ---------------------------------------------------------------------------------------
# Reading a study file
# ---------------------------------------------------------------------------------------
_TYPE_WORDS = {str: "a text in quotes", int: "a whole number", float: "a number",
               bool: "true or false"}


def equivalence_bound_value(value, where: str = "") -> tuple[float, bool]:
    """``[analysis] equivalence_bound`` read: (the number, whether it is in dz), from a positive
    number (grade points) or a text "D dz" (D > 0, a standardised paired difference)."""
    text = value.strip().lower() if isinstance(value, str) else None
    num = value if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    if text is not None and text.endswith("dz"):
        try:
            num = float(text[:-2])
        except ValueError:
            num = None
    if num is None or not math.isfinite(num) or num <= 0:
        raise FormatError(f"{where} equivalence_bound = {show(value)}: expected a positive number "
                          f'(grade points) or a text like "0.5 dz"')
    return float(num), text is not None


def parse_equivalence_bound(value, where: str = ""):
    """``[analysis] equivalence_bound``: a positive number (grade points) or a text "D dz" (D > 0,
    the bound as a standardised paired difference); returns the number or the text "D dz"."""
    num, dz = equivalence_bound_value(value, where)
    return f"{num:g} dz" if dz else num


def _typed(value, name: str, where: str):
    if name == "equivalence_bound":
        return parse_equivalence_bound(value, where)
    t = TYPES[name]
    ok = (isinstance(value, bool) if t is bool else
          isinstance(value, (int, float)) and not isinstance(value, bool) if t is float else
          isinstance(value, t) and not isinstance(value, bool))
    if not ok:
        raise FormatError(f"{where} {name} = {show(value)}: expected {_TYPE_WORDS[t]}")
    return float(value) if t is float else value


def _sections(data: dict, where: str) -> dict:
    """The keyword arguments of :class:`Study` from the plain tables of a study file."""
    kw: dict = {}
    for section, keys in SECTIONS.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise FormatError(f"{where}{section} = {show(table)}: expected a table [{section}]")
        for k, v in table.items():
            if k not in keys:
                raise FormatError(f"{where}[{section}] unknown key {k!r}; expected one of "
                                  f"{', '.join(keys)}")
            kw[k] = _typed(v, k, f"{where}[{section}]")
    if "resolution" in kw:
        try:
            kw["resolution"] = parse_resolution(kw["resolution"])
        except FormatError as exc:
            raise FormatError(f"{where}[render] {exc}") from None
    return kw


def _conditions(data: dict, where: str) -> tuple[Condition, ...]:
    conds = data.get("conditions")
    if conds is None:
        raise FormatError(f"{where}no [[conditions]]: expected at least 2 condition tables "
                          "(1 with a [procedure])")
    if not isinstance(conds, list) or not all(isinstance(c, dict) for c in conds):
        raise FormatError(f"{where}conditions: expected [[conditions]] tables")
    out = []
    for i, c in enumerate(conds):
        at = f"{where}[[conditions]] #{i + 1}"
        for k in c:
            if k not in CONDITION_KEYS:
                raise FormatError(f"{at} unknown key {k!r}; expected one of "
                                  f"{', '.join(CONDITION_KEYS)}")
        for k in ("name", "run", "kick"):
            if k not in c:
                raise FormatError(f"{at}: no {k!r}; expected name, run and kick in every "
                                  "condition")
        out.append(Condition(**{k: _typed(v, k, at) for k, v in c.items()}))
    return tuple(out)


def study_from_dict(data: dict, where: str = "") -> Study:
    """A study from the parsed TOML tables (unknown or mistyped keys are refused)."""
    known = set(SECTIONS) | {"conditions", "task", "procedure"}
    for top in data:
        if top not in known:
            raise FormatError(f"{where}unknown table or key {top!r}; expected [study], "
                              "[sequences], [render], [[conditions]], [session], [analysis], "
                              "[task], [procedure]")
    from formats.tasks import parse_task_procedure
    task, procedure = parse_task_procedure(data, where)
    kw = _sections(data, where)
    return Study(conditions=_conditions(data, where), task=task, procedure=procedure, **kw)


def load_study(path, check_camera=None) -> Study:
    """Read and check a study file (TOML); one-line :class:`FormatError` for any problem.
    ``check_camera``: the renderer's check of a camera's argument (see :func:`check_study`)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the study file ({exc.strerror or exc})") from None
    return loads_study(raw, str(path), check_camera)


def loads_study(raw: bytes | str, source: str = "study.toml", check_camera=None) -> Study:
    """:func:`load_study` of a file's contents (``source`` names it in messages)."""
    text = raw.decode("utf-8", errors="strict") if isinstance(raw, bytes) else raw
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(f"{source}: not valid TOML ({exc}); expected a study file as in "
                          "docs/study.md") from None
    where = f"{source}: "
    study = study_from_dict(data, where)
    # with a [procedure] one condition is enough: the procedure varies the clips
    study = check_study(study, where, min_conditions=1 if study.procedure else 2,
                        check_camera=check_camera)
    return replace(study, source=str(source))


# the checks and the writer live beside this module (imported last: they use Study)
from formats.study_checks import check_study  # noqa: E402
from formats.study_writer import study_toml  # noqa: E402
