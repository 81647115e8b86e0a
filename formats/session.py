"""session.json of one participant: its format, keys and JSON Schema (docs/session.md).

The lab session and the online twin write it beside trials.csv (``vrc simulate`` a shorter
one, without ``format``); the analysis reads the study
the data were collected under from its ``study`` (docs/study.md). :func:`session_problems`
checks a parsed file against ``schemas/session.schema.json`` (jsonschema), one line per
problem; :func:`read_session` reads and checks a file. Every object accepts more keys (a newer
file still loads). To add a key: the session writes it, the schema gives its type where a
reader relies on it, docs/session.md says what it means.
"""
from __future__ import annotations

import json
from pathlib import Path

from formats.errors import FormatError
from formats.schemas import validator

SESSION_FILE = "session.json"
SESSION_FORMAT = "vrc-session"
SESSION_VERSION = 1
#: The top-level keys the lab session writes (the online twin writes the ones it has).
SESSION_KEYS: tuple[str, ...] = (
    "format", "format_version", "participant", "session", "task", "status", "created_utc",
    "end_utc", "experiment_seed", "participant_seed", "seed_rule", "settings", "study",
    "stimuli", "n_trials", "n_practice", "n_main", "trial_order", "runs")
SCHEMA_FILE = Path(__file__).with_name("schemas") / "session.schema.json"



def session_problems(d, where: str = SESSION_FILE) -> list[str]:
    """The problems of a parsed session.json, one line each (empty: it is sound)."""
    out: list[str] = []
    for err in sorted(validator("session.schema.json").iter_errors(d), key=lambda e: [str(p) for p in e.absolute_path]):
        path = ".".join(str(p) for p in err.absolute_path)
        if err.validator == "required":
            missing = [k for k in err.validator_value if k not in err.instance]
            line = f"{where}: {path + ' ' if path else ''}lacks {', '.join(missing)}"
        else:
            expected = err.schema.get("expected") or err.message
            line = f"{where}: {path or 'the file'} is {err.instance!r:.80}, expected {expected}"
        if line not in out:
            out.append(line)
    return out


def read_session(path) -> dict:
    """A session.json, read and checked; a one-line :class:`FormatError` naming the file."""
    path = Path(path)
    try:
        d = json.loads(path.read_bytes())
    except OSError as exc:
        raise FormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None
    problems = session_problems(d, str(path))
    if problems:
        raise FormatError(problems[0])
    return d
