"""Verification of a finished stimulus set against its manifest (`vrc stimuli verify`)."""
from __future__ import annotations

import json
from pathlib import Path

from formats.errors import FormatError
from formats.files import sha256_file
from formats.manifest import MANIFEST, manifest_problems, read_manifest
from formats.study import clip_frames
from stimuli.errors import StimuliError
from stimuli.render import defaults as D
from stimuli.stimset.manifest import STATE_DIR
from stimuli.stimset.study import CONDITIONS


def _whole(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer() and v > 0


def _object(v, empty):
    """``v`` where it has the type of ``empty`` (the schema reported it otherwise)."""
    return v if isinstance(v, type(empty)) else empty


def verify_stimulus_set(out_dir, *, check_hashes: bool = True) -> list[str]:
    """Check a stimulus set; return its problems (an empty list: the set is complete).

    Checks the manifest's structure (:func:`formats.manifest.manifest_problems`), that every
    sequence has a clip in every condition, and for every clip (and sound file) that the file
    exists, its SHA-256 matches, and that the video is H.264 yuv420p with the recorded frame
    count (cycles x fps / 10: 2 per cycle at 20 frames/s), frame rate (the clip's ``fps``,
    which must be its condition's in ``settings.study``), size and duration; and that
    teams.csv, selection.csv and the contact sheet exist. Files in videos/ that the manifest
    does not list are extra, except a rebuild's unfinished ones (``.build/pending.json``) and
    ``*.part`` files.
    """
    out = Path(out_dir)
    mpath = out / MANIFEST
    if not out.is_dir():
        return [f"{out}: no such folder"]
    try:
        m, _ = read_manifest(mpath, missing="the set is incomplete or was never built")
    except FormatError as exc:
        return [str(exc)]
    checked = manifest_problems(m, str(mpath))
    problems = list(checked.problems)
    settings = _object(m.get("settings"), {})
    cycles = settings.get("cycles", 0)
    if not _whole(cycles):
        if "cycles" not in settings:
            problems.append(f"{mpath}: settings.cycles is {cycles!r}, expected a whole number > 0")
        cycles = 0
    conds = settings.get("conditions", list(CONDITIONS))
    sequences = [q for i, q in enumerate(_object(m.get("sequences"), []))
                 if i not in checked.bad_sequences]
    clips = _object(m.get("clips"), [])
    problems += _coverage(out, m, sequences, conds)
    listed = _check_clips(out, m, clips, checked.bad_clips, {q.get("sequence_id") for q in sequences},
                          conds, int(cycles), check_hashes, problems)
    videos = out / "videos"
    if videos.is_dir():
        listed |= _pending(out)
        for f in sorted(videos.iterdir()):
            if f.resolve() not in listed and not f.name.endswith(".part"):
                problems.append(f"{f.relative_to(out)}: an extra file, not in the manifest "
                                f"(remove it, or rebuild the set)")
    return problems


def _coverage(out: Path, m: dict, sequences: list, conds) -> list[str]:
    """Every sequence in every condition, and the set's other files."""
    problems = []
    have = {(c.get("sequence_id"), c.get("condition")) for c in _object(m.get("clips"), [])
            if isinstance(c, dict)}
    for s in sequences:
        for cond in conds:
            if (s.get("sequence_id"), cond) not in have:
                problems.append(f"sequence {s.get('sequence_id')}: no clip for condition {cond}")
    for name in ("teams.csv", "selection.csv", m.get("contact_sheet", "contact_sheet.png")):
        if not (out / name).is_file():
            problems.append(f"{out / name}: missing")
    return problems


def _check_clips(out: Path, m: dict, clips: list, bad: set, seq_ids: set, conds, cycles: int,
                 check_hashes: bool, problems: list[str]) -> set[Path]:
    """Each structurally sound clip entry: in the set, once, inside the folder, its files
    (appends to ``problems``; returns the files the manifest lists)."""
    mpath = out / MANIFEST
    settings = _object(m.get("settings"), {})
    study = settings.get("study") if isinstance(settings.get("study"), dict) else {}
    cond_fps = {c.get("name"): c.get("fps") for c in study.get("conditions", [])
                if isinstance(c, dict)}
    axis = (study.get("procedure") or {}).get("axis")
    root = out.resolve()
    listed: set[Path] = set()
    seen = set()
    for i, c in enumerate(clips):
        if i in bad:
            continue
        rel = c.get("file", "?")
        where = f"{mpath}: clips[{i}] ({rel})"
        p = out / rel
        if not p.resolve().is_relative_to(root):
            problems.append(f"{where}: the path leads outside the set's folder {out}; expected a "
                            f"path inside it (videos/<sequence>_<condition>.mp4)")
            continue
        key = (c.get("sequence_id"), c.get("condition"))
        if key[0] not in seq_ids or key[1] not in conds:
            problems.append(f"{where}: an extra clip: sequence {key[0]!r}, condition "
                            f"{key[1]!r} is not in the manifest's sequences x conditions")
        elif key + (c.get("level"),) in seen:      # a [procedure] set: a clip per level
            problems.append(f"{where}: a second clip for {key[0]}/{key[1]}")
        seen.add(key + (c.get("level"),))
        listed.add(p.resolve())
        for k in ("file", "video"):
            if (c.get("sound") or {}).get(k):
                listed.add((out / str(c["sound"][k])).resolve())
        if not p.is_file():
            problems.append(f"{rel}: missing")
            continue
        if check_hashes and sha256_file(p) != c.get("sha256"):
            problems.append(f"{rel}: SHA-256 does not match the manifest (changed or damaged)")
        fps = c.get("fps", settings.get("fps", D.FPS)) or settings.get("fps", D.FPS)
        if c.get("condition") in cond_fps and fps != cond_fps[c.get("condition")] and not (
                c.get("level") == fps and axis == "fps"):      # a clip at an fps level
            problems.append(f"{rel}: {fps} frames/s in the manifest, but its condition "
                            f"{c.get('condition')} has {cond_fps[c.get('condition')]}")
        problems += _check_video(p, rel, c, fps, cycles)
        problems += _check_sound(out, c, check_hashes)
    return listed


def _check_video(p: Path, rel: str, c: dict, fps, cycles: int) -> list[str]:
    """The clip's video against its entry: frames, rate, size, duration, codec, no audio."""
    from stimuli.video import probe
    try:
        info = probe(p)
    except StimuliError as exc:
        return [f"{rel}: {exc}"]
    problems = []
    if info["frames"] != c.get("frames"):
        problems.append(f"{rel}: {info['frames']} frames, the manifest says {c.get('frames')}")
    want_frames = clip_frames(cycles, fps) if _whole(fps) else 0
    if want_frames and c.get("frames") != want_frames:
        problems.append(f"{rel}: {c.get('frames')} frames, expected {want_frames} "
                        f"({cycles} cycles of 0.1 s at {fps} frames/s)")
    if abs(info["fps"] - fps) > 1e-3:
        problems.append(f"{rel}: {info['fps']:g} frames/s, expected {fps}")
    if (info["width"], info["height"]) != (c.get("width"), c.get("height")):
        problems.append(f"{rel}: {info['width']}x{info['height']}, the manifest says "
                        f"{c.get('width')}x{c.get('height')}")
    dur = c.get("frames", 0) / fps if fps else 0
    if abs(info["duration_s"] - dur) > 1.5 / fps or abs(c.get("duration_s", -1) - dur) > 1e-3:
        problems.append(f"{rel}: lasts {info['duration_s']:.3f} s, expected {dur:.3f} s")
    if info["codec"] != "h264" or info["pix_fmt"] != "yuv420p":
        problems.append(f"{rel}: {info['codec']} {info['pix_fmt']}, expected h264 yuv420p")
    if info["audio"]:
        problems.append(f"{rel}: has an audio track (stimulus videos must not)")
    return problems


def _check_sound(out: Path, c: dict, check_hashes: bool) -> list[str]:
    problems = []
    snd = c.get("sound") or {}
    for key, hkey in (("file", "sha256"), ("video", "video_sha256")):
        if key in snd:
            sp = out / snd[key]
            if not sp.is_file():
                problems.append(f"{snd[key]}: missing")
            elif check_hashes and sha256_file(sp) != snd.get(hkey):
                problems.append(f"{snd[key]}: SHA-256 does not match the manifest")
    return problems


def _pending(out: Path) -> set[Path]:
    """The files a rebuild in progress (or an interrupted one) is writing, listed by it in
    ``.build/pending.json`` before it wrote any: its unfinished work, not extra files."""
    try:
        files = json.loads((out / STATE_DIR / "pending.json").read_text()).get("files", [])
        return {(out / str(f)).resolve() for f in files if str(f).startswith("videos/")}
    except (OSError, ValueError, AttributeError, TypeError):
        return set()
