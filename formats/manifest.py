"""manifest.json of a stimulus set: its keys, its JSON Schema, one reader and one validator.

The build writes it (``stimuli.stimset.manifest``), ``vrc stimuli verify`` and the session read
it (docs/manifest.md). :func:`read_manifest` reads the file (a one-line :class:`FormatError`
when it is missing, not JSON, or not a stimulus-set manifest of this version);
:func:`manifest_problems` checks its structure against ``schemas/manifest.schema.json`` with
jsonschema, one line per sequence or clip entry. The checks that need a part's own knowledge
(the video's frames, the files' hashes, the study's conditions) stay in that part and run
after these. Every object of the schema accepts more keys: a newer manifest still loads.
To add a key: the build writes it, the schema says its type where a reader relies on it, and
docs/manifest.md says what it means.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from formats.errors import FormatError
from formats.schemas import validator

FORMAT = "vrc-stimulus-set"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
#: Keys of a ``sequences`` entry (the build writes them all; readers need the first five).
SEQUENCE_KEYS = ("sequence_id", "log", "start_cycle", "end_cycle", "attacker", "defender",
                 "attacker_side", "attacker_rank", "defender_rank", "ends_in_goal", "goal_cycle",
                 "ball_progress_m")
REQUIRED_SEQUENCE_KEYS = ("sequence_id", "attacker", "defender", "attacker_rank",
                          "defender_rank")
#: Keys every entry of ``clips`` has (others: ``view_span``, ``sound``, ``detail``, ``level``
#: where they apply).
CLIP_KEYS = ("file", "sequence_id", "condition", "frames", "fps", "width", "height",
             "duration_s", "sha256", "frames_sha256", "frames_format", "kicks", "camera")
REQUIRED_CLIP_KEYS = ("file", "sequence_id", "condition", "frames", "fps", "width", "height",
                      "sha256")
#: Keys of a ``teams`` entry.
TEAM_KEYS = ("team", "rank", "games", "wins", "draws", "losses", "goals_for", "goals_against",
             "points")
SCHEMA_FILE = Path(__file__).with_name("schemas") / "manifest.schema.json"



def read_manifest(path, *, missing: str = "expected a stimulus set from `vrc stimuli build`"
                  ) -> tuple[dict, bytes]:
    """The manifest at ``path`` (a file, or the set's folder) and its bytes.

    Raises :class:`FormatError` (one line naming the file) when it is missing or unreadable,
    not JSON, not an object, or not a ``vrc-stimulus-set`` of :data:`FORMAT_VERSION`.
    """
    path = Path(path)
    if path.is_dir():
        path = path / MANIFEST
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FormatError(f"{path}: missing ({missing})") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        m = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    except ValueError as exc:       # not UTF-8
        raise FormatError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(m, dict):
        raise FormatError(f"{path}: a JSON {type(m).__name__}, expected an object")
    if m.get("format") != FORMAT:
        raise FormatError(f"{path}: 'format' is {m.get('format')!r}, expected {FORMAT!r}")
    if m.get("format_version") != FORMAT_VERSION:
        raise FormatError(f"{path}: format_version {m.get('format_version')!r}, expected "
                          f"{FORMAT_VERSION}")
    return m, raw


@dataclass
class Checked:
    """What :func:`manifest_problems` found: one line each, and the entries they are about."""

    problems: list[str] = field(default_factory=list)
    bad_sequences: set[int] = field(default_factory=set)
    bad_clips: set[int] = field(default_factory=set)


def _place(m: dict, path: list, where: str) -> str:
    """'manifest.json: clips[2] (videos/s01_run.mp4)' for an error at path ['clips', 2, ...]."""
    if len(path) >= 2 and path[0] in ("clips", "sequences") and isinstance(path[1], int):
        entry = m[path[0]][path[1]]
        name = f" ({entry.get('file')})" if path[0] == "clips" and isinstance(entry, dict) \
            and "file" in entry else ""
        return f"{where}: {path[0]}[{path[1]}]{name}"
    return f"{where}: " + ".".join(str(p) for p in path[:-1] or path) if path else where


def _line(m: dict, err, where: str) -> str:
    path = list(err.absolute_path)
    place = _place(m, path, where)
    if err.validator == "required":
        missing = [k for k in err.validator_value if k not in err.instance]
        return f"{place} lacks {', '.join(missing)}"
    expected = err.schema.get("expected") or err.message
    if len(path) >= 3:
        return f"{place}: {path[-1]!r} is {err.instance!r}, expected {expected}"
    key = ".".join(str(p) for p in path) or "the manifest"
    return f"{where}: {key} is {err.instance!r}, expected {expected}"


_TOP_ORDER = {"format": 0, "format_version": 1, "settings": 2, "sequences": 3, "clips": 4}


def _file_order(err) -> list:
    """Errors sorted as the file reads: the top-level keys in order, entries by index."""
    path = list(err.absolute_path)
    head = [_TOP_ORDER.get(path[0], 9)] if path else [-1]
    return head + [(0, p, "") if isinstance(p, int) else (1, 0, str(p)) for p in path[1:]]


def manifest_problems(m: dict, where: str = MANIFEST) -> Checked:
    """The structural problems of a manifest, one line per sequence or clip entry (the first
    problem of each), in the order of the file."""
    out = Checked()
    seen: set[tuple] = set()
    for err in sorted(validator("manifest.schema.json").iter_errors(m), key=_file_order):
        path = list(err.absolute_path)
        entry = tuple(path[:2]) if len(path) >= 2 and path[0] in ("clips", "sequences") \
            else tuple(path)
        if entry in seen:
            continue
        seen.add(entry)
        out.problems.append(_line(m, err, where))
        if len(path) >= 2 and path[0] == "clips":
            out.bad_clips.add(path[1])
        elif len(path) >= 2 and path[0] == "sequences":
            out.bad_sequences.add(path[1])
    return out


def validate_manifest(m: dict, where: str = MANIFEST) -> dict:
    """``m`` if its structure is sound, else a one-line :class:`FormatError` (its first problem)."""
    checked = manifest_problems(m, where)
    if checked.problems:
        more = len(checked.problems) - 1
        raise FormatError(checked.problems[0] + (f" (and {more} more)" if more else ""))
    return m


def manifest_content_sha256(manifest: dict) -> str:
    """sha256 of a manifest's content without its ``created`` time, as session.json records it
    (``stimuli.content_sha256``): a rebuild that gives the same set has the same value."""
    body = {k: v for k, v in manifest.items() if k != "created"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, ensure_ascii=False,
                                     default=str).encode("utf-8")).hexdigest()
