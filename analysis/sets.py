"""Which stimulus set each session saw, compared with the set the analysis is given (--stimuli).

A session records its set in ``session.json["stimuli"]`` (lab sessions, online sessions and
``vrc simulate --stimuli`` alike): ``manifest_sha256`` (the manifest file's sha256) and, since
issue 15, ``content_sha256`` (the manifest without its ``created`` time, so that a rebuild that
gives the same set is the same set). The comparison follows the lab's resume rule
(``experiment.session._same_set``), which analysis does not import:

1. the same ``manifest_sha256``: the same set;
2. else a recorded ``content_sha256`` decides;
3. else (an older session.json) the recorded ``created`` is put back into the manifest's bytes
   and the file hash compared again;
4. no set recorded at all (older files): the rows' ``stimulus_sha256`` against the manifest's
   clips, where the rows have them; else the set is unknown and the report says so.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

SAME, OTHER, UNKNOWN = "same", "other", "unknown"


@dataclass
class SetCheck:
    """One session's set: ``verdict`` (same / other / unknown) and how that was found."""

    verdict: str
    how: str


def _read_json(path: Path) -> dict | None:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def recorded_set(trials_path: Path) -> tuple[dict | None, str]:
    """``session.json["stimuli"]`` beside a trials.csv (None when there is none), and the
    participant ID session.json names (else the folder's name)."""
    info = _read_json(Path(trials_path).parent / "session.json") or {}
    rec = info.get("stimuli")
    pid = info.get("participant")
    pid = pid if isinstance(pid, str) and pid else Path(trials_path).parent.name
    if not isinstance(rec, dict) or not isinstance(rec.get("manifest_sha256"), str):
        return None, pid
    return rec, pid


def compare_recorded(rec: dict, manifest_path: Path, manifest_sha256: str,
                     content_sha256: str) -> SetCheck:
    """Steps 1-3 of the module docstring for one recorded ``stimuli`` entry."""
    if rec["manifest_sha256"] == manifest_sha256:
        return SetCheck(SAME, "manifest sha256")
    if isinstance(rec.get("content_sha256"), str) and rec["content_sha256"]:
        same = rec["content_sha256"] == content_sha256
        return SetCheck(SAME if same else OTHER,
                        "content sha256" if same else
                        f"session.json stimuli.manifest_sha256 {rec['manifest_sha256'][:12]}, "
                        f"content_sha256 {rec['content_sha256'][:12]}")
    try:
        raw = Path(manifest_path).read_bytes()
        new = json.loads(raw.decode("utf-8")).get("created")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        new = None
    old = rec.get("created")
    if isinstance(old, str) and isinstance(new, str):
        swapped = raw.replace(json.dumps(new).encode(), json.dumps(old).encode(), 1)
        if hashlib.sha256(swapped).hexdigest() == rec["manifest_sha256"]:
            return SetCheck(SAME, "manifest sha256 with the recorded created time")
    return SetCheck(OTHER, f"session.json stimuli.manifest_sha256 {rec['manifest_sha256'][:12]}")


def compare_clips(df: pd.DataFrame, manifest: dict) -> SetCheck:
    """Step 4: the rows' ``stimulus_file``/``stimulus_sha256`` against the manifest's clips."""
    if not {"stimulus_file", "stimulus_sha256"} <= set(df.columns):
        return SetCheck(UNKNOWN, "no set recorded, no clip hashes in trials.csv")
    sha = df["stimulus_sha256"].astype(str).str.strip()
    if (sha == "").any():
        return SetCheck(UNKNOWN, "no set recorded, no clip hashes in trials.csv")
    clips = {c.get("file"): c.get("sha256") for c in manifest.get("clips") or []
             if isinstance(c, dict)}
    files = df["stimulus_file"].astype(str).str.strip()
    bad = [f for f, h in zip(files, sha) if clips.get(f) != h]
    if bad:
        return SetCheck(OTHER, f"trials.csv clip {bad[0]} has another sha256 than the manifest's")
    return SetCheck(SAME, "the clips' sha256 in trials.csv")
