"""Verification of a finished stimulus set against its manifest (`vrc stimuli verify`)."""
from __future__ import annotations

import json
from pathlib import Path

from stimuli.digest import sha256_file
from stimuli.errors import StimuliError
from stimuli.render import defaults as D
from stimuli.stimset.manifest import FORMAT, FORMAT_VERSION, MANIFEST, STATE_DIR
from stimuli.stimset.study import CONDITIONS, clip_frames


def _whole(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer() and v > 0


def verify_stimulus_set(out_dir, *, check_hashes: bool = True) -> list[str]:
    """Check a stimulus set; return its problems (an empty list: the set is complete).

    Checks the manifest's format, that every sequence has a clip in every condition, and for
    every clip (and sound file) that the file exists, its SHA-256 matches, and that the video
    is H.264 yuv420p with the recorded frame count (cycles x fps / 10: 2 per cycle at 20
    frames/s), frame rate (the clip's ``fps``, which must be its condition's in
    ``settings.study``), size and duration; and that teams.csv, selection.csv and the contact
    sheet exist. Files in videos/ that the manifest does not list are extra, except a
    rebuild's unfinished ones (``.build/pending.json``) and ``*.part`` files.
    """
    from stimuli.video import probe

    out = Path(out_dir)
    problems: list[str] = []
    mpath = out / MANIFEST
    if not out.is_dir():
        return [f"{out}: no such folder"]
    try:
        m = json.loads(mpath.read_text())
    except OSError:
        return [f"{mpath}: missing (the set is incomplete or was never built)"]
    except ValueError as exc:
        return [f"{mpath}: not valid JSON ({exc})"]
    if not isinstance(m, dict):
        return [f"{mpath}: a JSON {type(m).__name__}, expected an object"]
    if m.get("format") != FORMAT:
        return [f"{mpath}: format is {m.get('format')!r}, expected {FORMAT!r}"]
    if m.get("format_version") != FORMAT_VERSION:
        problems.append(f"{mpath}: format_version {m.get('format_version')!r}, "
                        f"expected {FORMAT_VERSION}")
    settings = m.get("settings", {})
    cycles = settings.get("cycles", 0)
    if not _whole(cycles):
        problems.append(f"{mpath}: settings.cycles is {cycles!r}, expected a whole number > 0")
        cycles = 0
    cycles = int(cycles)
    set_fps = settings.get("fps", D.FPS)
    conds = settings.get("conditions", list(CONDITIONS))
    study = settings.get("study") if isinstance(settings.get("study"), dict) else {}
    cond_fps = {c.get("name"): c.get("fps") for c in study.get("conditions", [])
                if isinstance(c, dict)}
    axis = (study.get("procedure") or {}).get("axis")
    clips = m.get("clips", [])
    have = {(c.get("sequence_id"), c.get("condition")) for c in clips}
    for s in m.get("sequences", []):
        for cond in conds:
            if (s.get("sequence_id"), cond) not in have:
                problems.append(f"sequence {s.get('sequence_id')}: no clip for condition {cond}")
    for name in ("teams.csv", "selection.csv", m.get("contact_sheet", "contact_sheet.png")):
        if not (out / name).is_file():
            problems.append(f"{out / name}: missing")
    seq_ids = {s.get("sequence_id") for s in m.get("sequences", [])}
    root = out.resolve()
    listed = set()
    seen = set()
    for i, c in enumerate(clips):
        rel = c.get("file", "?")
        where = f"{mpath}: clips[{i}] ({rel})"
        bad = _bad_fields(c)
        if bad:
            problems.append(f"{where}: {bad}")
            continue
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
        try:
            info = probe(p)
        except StimuliError as exc:
            problems.append(f"{rel}: {exc}")
            continue
        if info["frames"] != c.get("frames"):
            problems.append(f"{rel}: {info['frames']} frames, the manifest says {c.get('frames')}")
        fps = c.get("fps", set_fps) or set_fps
        if c.get("condition") in cond_fps and fps != cond_fps[c.get("condition")] and not (
                c.get("level") == fps and axis == "fps"):      # a clip at an fps level
            problems.append(f"{rel}: {fps} frames/s in the manifest, but its condition "
                            f"{c.get('condition')} has {cond_fps[c.get('condition')]}")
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
        snd = c.get("sound") or {}
        for key, hkey in (("file", "sha256"), ("video", "video_sha256")):
            if key in snd:
                sp = out / snd[key]
                if not sp.is_file():
                    problems.append(f"{snd[key]}: missing")
                elif check_hashes and sha256_file(sp) != snd.get(hkey):
                    problems.append(f"{snd[key]}: SHA-256 does not match the manifest")
    videos = out / "videos"
    if videos.is_dir():
        listed |= _pending(out)
        for f in sorted(videos.iterdir()):
            if f.resolve() not in listed and not f.name.endswith(".part"):
                problems.append(f"{f.relative_to(out)}: an extra file, not in the manifest "
                                f"(remove it, or rebuild the set)")
    return problems


def _pending(out: Path) -> set[Path]:
    """The files a rebuild in progress (or an interrupted one) is writing, listed by it in
    ``.build/pending.json`` before it wrote any: its unfinished work, not extra files."""
    try:
        files = json.loads((out / STATE_DIR / "pending.json").read_text()).get("files", [])
        return {(out / str(f)).resolve() for f in files if str(f).startswith("videos/")}
    except (OSError, ValueError, AttributeError, TypeError):
        return set()


def _bad_fields(c) -> str | None:
    """What is wrong with the types of a clip entry's fields, or None."""
    if not isinstance(c, dict):
        return f"a JSON {type(c).__name__}, expected an object"
    if not isinstance(c.get("file"), str) or not c["file"]:
        return f"'file' is {c.get('file')!r}, expected a path inside the set"
    for key in ("frames", "width", "height"):
        if not _whole(c.get(key)):
            return f"{key!r} is {c.get(key)!r}, expected a whole number > 0"
    for key in ("fps", "duration_s"):
        v = c.get(key)
        if key in c:
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v == v and v > 0):
                return f"{key!r} is {v!r}, expected a number > 0"
    return None
