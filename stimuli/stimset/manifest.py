"""manifest.json of a stimulus set (docs/manifest.md): its parts, writing and reading it.

The manifest is written last and atomically; a rebuild that changed nothing keeps the old
``created`` time so the file stays byte for byte the same (sessions record its hash).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from formats.errors import FormatError
from formats.files import json_default, write_atomic
from formats.manifest import (CLIP_KEYS, FORMAT, FORMAT_VERSION, MANIFEST, SEQUENCE_KEYS,
                              TEAM_KEYS)
from formats.manifest import read_manifest as _read_manifest
from stimuli.errors import StimuliError
from stimuli.render import defaults as D

STATE_DIR = ".build"
# the format's name, version and keys are defined once, in formats.manifest (docs/manifest.md)
__all__ = ["FORMAT", "FORMAT_VERSION", "MANIFEST", "SEQUENCE_KEYS", "CLIP_KEYS", "TEAM_KEYS",
           "STATE_DIR"]


def dumps(obj, indent=2) -> bytes:
    """JSON of the set's files with the standard library's encoder (NaN stays NaN, as in the
    sets built before; the resume compares these bytes), numpy values as numbers."""
    return json.dumps(obj, indent=indent, default=json_default).encode()


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` durably (:func:`formats.files.write_atomic`): StimuliError
    naming the file if it cannot be written."""
    try:
        write_atomic(path, data)
    except OSError as exc:
        raise StimuliError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def content_text(m: dict) -> str:
    """The manifest as text without ``created`` (compared as text: NaN never equals NaN)."""
    return json.dumps({k: v for k, v in m.items() if k != "created"}, sort_keys=True,
                      default=json_default)


def same_content(a: dict, b: dict) -> bool:
    """True where two manifests differ at most in their ``created`` time."""
    return content_text(a) == content_text(b)


def keep_creation_time(old_bytes: bytes | None, manifest: dict) -> dict:
    """A resumed build that changed nothing leaves the manifest byte for byte as it was, so a
    session started on this set (it records the manifest's hash) can still be resumed."""
    try:
        old = json.loads(old_bytes) if old_bytes else None
    except ValueError:
        old = None
    if not isinstance(old, dict):
        return manifest
    if same_content(old, manifest):
        return {**manifest, "created": old.get("created", manifest["created"])}
    return manifest


def write_manifest(out: Path, manifest: dict) -> None:
    atomic_write(Path(out) / MANIFEST, dumps(manifest))


def read_manifest(out) -> dict:
    """The manifest of the set in ``out`` (:func:`formats.manifest.read_manifest`; a one-line
    StimuliError naming the file where unreadable)."""
    try:
        return _read_manifest(Path(out) / MANIFEST)[0]
    except FormatError as exc:
        raise StimuliError(str(exc)) from None


def records(df, cols) -> list[dict]:
    """Rows of a table as dicts of plain Python values (only the columns present)."""
    out = []
    for row in df.to_dict(orient="records"):
        out.append({c: (row[c].item() if isinstance(row.get(c), np.generic) else row.get(c))
                    for c in cols if c in row})
    return out


def sequences(table) -> list[dict]:
    """The manifest's ``sequences`` from the selection table."""
    out = records(table, SEQUENCE_KEYS)
    for s in out:
        s["defender_side"] = "l" if s["attacker_side"] == "r" else "r"
        s["team_a"], s["team_b"] = s["defender"], s["attacker"]
        s["ends_in_goal"] = bool(s["ends_in_goal"])
    return out


def settings(study, selection, gl) -> dict:
    """The manifest's ``settings`` for a checked :class:`~stimuli.stimset.study.Study` (the
    OpenGL strings come from the clip records: this process need not open a context).

    ``fps``, ``frames``, ``camera`` describe the study's [render] defaults; a condition with its
    own camera, fps or view span says so in ``study.conditions`` and in its clips' entries.
    """
    from stimuli.render.camera import parse as parse_camera
    camera = study.camera
    kind, arg = parse_camera(camera)
    cam_settings = dict(D.CAMERA_SETTINGS.get(kind, {}))
    if study.view_span is not None and "view_span" in cam_settings:
        cam_settings["view_span"] = float(study.view_span)
    fps = int(study.fps)
    per_cycle = fps / 10
    return {
        "cycles": int(study.cycles), "fps": fps,
        "frames_per_cycle": int(per_cycle) if float(per_cycle).is_integer() else per_cycle,
        "frames": int(study.cycles) * fps // 10, "width": study.resolution[0],
        "height": study.resolution[1],
        "camera": {"spec": camera, "kind": kind, "argument": arg, **cam_settings,
                   "world_frame": "x = log x, y = -log y, z up (right-handed; not mirrored)"},
        "colours": dict(D.TEAM_COLOURS),
        "team_roles": {"A": "defender", "B": "attacker"},
        "conditions": list(study.names),
        "study": study.to_dict(),
        "animation_fps": D.FPS,
        "render": {"antialias": study.antialias, "skin": D.SKIN_COLOUR, "boots": D.BOOT_COLOUR,
                   "shorts_darken": D.SHORTS_DARKEN, "ball_min_radius": D.BALL_MIN_RADIUS,
                   "sun_direction": list(D.SUN_DIRECTION), "ambient": D.AMBIENT,
                   "shadow_strength": D.SHADOW_STRENGTH,
                   "shadow_penumbra": list(D.SHADOW_PENUMBRA), "gl": gl},
        "video": {"codec": "h264", "encoder": D.VIDEO_CODEC, "preset": study.preset,
                  "crf": int(study.crf), "pix_fmt": D.PIXEL_FORMAT, "faststart": True,
                  "audio": False, "colour": "BT.709 limited range (tagged)",
                  "frames_sha256": "SHA-256 over the raw frames given to the encoder, in "
                                   "order, in the clip's frames_format: yuv420p = I420 planes "
                                   "converted on the GPU, rgba = RGBA rows top first"},
        "sound": {"wav": bool(study.sound), "muxed_copy": bool(study.mux_sound),
                  "rate": D.SOUND_RATE, "kick_sound_s": D.KICK_SOUND_S},
        "selection": {"cycles": selection.cycles, "per_pair": int(study.per_pair),
                      **selection.settings.as_dict()},
    }
