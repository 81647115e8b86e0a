"""Read and verify a stimulus set (``DIR/manifest.json`` of `vrc stimuli build`).

The session refuses to start on a set whose files do not match their manifest: every clip's
sha256 is recomputed before anything is shown, so a participant never sees a damaged or swapped
clip. The manifest format is the one of ``stimuli.stimset`` (format "vrc-stimulus-set", version 1).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from experiment import defaults
from experiment.errors import SessionError
from experiment.study import condition_names, study_of
from formats.errors import FormatError
from formats.files import sha256_file
from formats.manifest import (FORMAT, FORMAT_VERSION, manifest_content_sha256,  # noqa: F401
                             manifest_problems, read_manifest)
from formats.manifest import REQUIRED_CLIP_KEYS as _CLIP_KEYS
from formats.manifest import REQUIRED_SEQUENCE_KEYS as _SEQ_KEYS


@dataclass(frozen=True)
class Clip:
    """One video of the set: a sequence shown under one animation condition."""

    sequence_id: str
    condition: str
    path: Path          # absolute
    file: str           # as in the manifest, relative to the set's folder
    frames: int
    fps: float
    width: int
    height: int
    sha256: str
    team_a: str         # the defending team (always called A on screen)
    team_b: str         # the attacking team
    rank_a: int
    rank_b: int
    detail: float = 1.0  # the manifest's clip `detail` (graded animation; 1 = full, older sets)
    set_level: float | None = None   # the clip's `level` on the set's [procedure] axis, if any
    level_axis: str | None = None    # that axis ("detail" or "fps")

    @property
    def key(self) -> tuple[str, str]:
        return (self.sequence_id, self.condition)

    def level(self, axis: str) -> float:
        """The clip's level on a procedure's axis: the manifest's ``level`` where the set was
        built at the levels of that axis, else its ``detail`` or ``fps``."""
        if self.set_level is not None and axis == self.level_axis:
            return float(self.set_level)
        return float(self.detail) if axis == "detail" else float(self.fps)


@dataclass
class StimulusSet:
    """A verified stimulus set."""

    folder: Path
    manifest: dict
    manifest_sha256: str
    clips: list[Clip] = field(default_factory=list)

    @property
    def n_teams(self) -> int:
        return len(self.manifest.get("teams", [])) or len(
            {c.team_a for c in self.clips} | {c.team_b for c in self.clips})

    @property
    def colours(self) -> dict[str, str]:
        """Shirt colours of team A (defenders) and B (attackers) as '#rrggbb'."""
        col = self.manifest.get("settings", {}).get("colours", {})
        return {"A": str(col.get("A", "#1f5fd0")), "B": str(col.get("B", "#d02a1f"))}

    @property
    def study(self) -> dict:
        """The set's study (``settings.study``; the paper's for an older set)."""
        return study_of(self.manifest, str(self.folder / "manifest.json"))

    def clip(self, sequence_id: str, condition: str) -> Clip:
        for c in self.clips:
            if c.key == (sequence_id, condition):
                return c
        raise SessionError(f"{self.folder / 'manifest.json'}: no clip for sequence "
                           f"{sequence_id!r}, condition {condition!r}")


def _problems_and_set(folder: Path, check_hashes: bool) -> tuple[list[str], StimulusSet | None]:
    """Every problem of the set at ``folder`` (one line each) and the set of its good clips."""
    folder = Path(folder)
    mpath = folder / "manifest.json"
    if not folder.is_dir():
        return [f"{folder}: not a folder (expected a stimulus set from `vrc stimuli build`)"], None
    try:
        man, raw = read_manifest(mpath)
    except FormatError as exc:
        return [str(exc)], None
    checked = manifest_problems(man, str(mpath))
    problems = list(checked.problems)
    seqs = {s["sequence_id"]: s for i, s in enumerate(_listed(man, "sequences"))
            if i not in checked.bad_sequences}
    if not seqs:
        problems.append(f"{mpath}: no sequences")
    # the conditions come from the set's study (settings.study; an older set: the paper's)
    levelled, axis = False, None   # a set of a [procedure] study may hold one clip per level
    try:
        set_study = study_of(man, str(mpath))
        cond_names = condition_names(set_study)
        levelled = set_study.get("procedure") is not None
        axis = (set_study.get("procedure") or {}).get("axis")
    except SessionError as exc:
        problems.append(str(exc))
        cond_names = list(defaults.CONDITIONS)
    clips: list[Clip] = []
    seen: set[tuple] = set()
    for i, c in enumerate(_listed(man, "clips")):
        if i in checked.bad_clips:
            continue
        clip = _clip(folder, f"{mpath}: clips[{i}] ({c['file']})", c, seqs, cond_names,
                     axis if levelled else None, seen, check_hashes, problems)
        if clip is not None:
            clips.append(clip)
    if not man.get("clips"):
        problems.append(f"{mpath}: no clips")
    sset = StimulusSet(folder=folder.resolve(), manifest=man,
                       manifest_sha256=hashlib.sha256(raw).hexdigest(), clips=clips)
    return problems, sset


def _listed(man: dict, key: str) -> list:
    """``man[key]`` where it is a list (the schema reported it otherwise)."""
    v = man.get(key)
    return v if isinstance(v, list) else []


def _clip(folder: Path, where: str, c: dict, seqs: dict, cond_names: list, axis: str | None,
          seen: set, check_hashes: bool, problems: list[str]) -> Clip | None:
    """One structurally sound clip entry as a :class:`Clip`, or None (its problem appended):
    its condition in the study, its sequence in the set, once (once per level where ``axis``,
    the set's [procedure] axis, is given), its level its own, inside the folder, unchanged."""
    levelled = axis is not None
    if c["condition"] not in cond_names:
        problems.append(f"{where}: condition {c['condition']!r}, expected one of "
                        f"{', '.join(cond_names)} (the set's study)")
        return None
    seq = seqs.get(c["sequence_id"])
    if seq is None:
        problems.append(f"{where}: sequence_id {c['sequence_id']!r} is not in 'sequences'")
        return None
    # a set built at several levels of detail or fps holds one clip per level
    lkey = (c["sequence_id"], c["condition"]) + (
        (str(c.get("detail", 1.0)), str(c.get("fps"))) if levelled else ())
    if lkey in seen:
        problems.append(f"{where}: a second clip for {c['sequence_id']}/{c['condition']}")
        return None
    seen.add(lkey)
    bad = _bad_level(c, axis)
    if bad:
        problems.append(f"{where}: {bad}")
        return None
    path = (folder / str(c["file"])).resolve()
    if not path.is_relative_to(folder.resolve()):
        problems.append(f"{where}: the path leads outside the set's folder; expected a path "
                        f"inside it (e.g. videos/<sequence>_<condition>.mp4)")
        return None
    if not path.is_file():
        problems.append(f"{where}: file missing ({path})")
        return None
    if check_hashes:
        digest = sha256_file(path)
        if digest != c["sha256"]:
            problems.append(f"{where}: sha256 {digest[:12]}... does not match the manifest's "
                            f"{str(c['sha256'])[:12]}... (file changed or damaged)")
            return None
    return Clip(sequence_id=c["sequence_id"], condition=c["condition"], path=path,
                file=c["file"], frames=int(c["frames"]), fps=float(c["fps"]),
                width=int(c["width"]), height=int(c["height"]), sha256=c["sha256"],
                team_a=str(seq["defender"]), team_b=str(seq["attacker"]),
                rank_a=int(seq["defender_rank"]), rank_b=int(seq["attacker_rank"]),
                detail=float(c.get("detail", 1.0)), set_level=c.get("level") if levelled else None,
                level_axis=axis)


def _bad_level(c: dict, axis: str | None) -> str | None:
    """What is wrong with a clip's ``level`` (the build's, on the set's [procedure] axis: it
    must be the clip's detail or fps there), or None."""
    if "level" not in c or axis is None:
        return None
    lv, own = c["level"], c.get("detail", 1.0) if axis == "detail" else c.get("fps")
    if isinstance(lv, bool) or not isinstance(lv, (int, float)) or lv != lv:
        return f"'level' is {lv!r}, expected a number (the clip's {axis})"
    if isinstance(own, (int, float)) and abs(float(lv) - float(own)) > 1e-9:
        return f"'level' is {lv!r} but its {axis} is {own!r}; expected the same"
    return None


class ClipChanged(SessionError):
    """A clip's bytes no longer match the manifest (found when a trial loads it)."""


def read_clip(clip: Clip) -> bytes:
    """The clip's bytes, read once and checked against the manifest's sha256.

    The player decodes these very bytes, so what is shown is what was hashed (a file replaced
    or cut between the start-up check and the trial is caught here).

    Raises
    ------
    ClipChanged
        The file is gone, unreadable, or its sha256 differs from the manifest's.
    """
    try:
        data = clip.path.read_bytes()
    except OSError as exc:
        raise ClipChanged(f"{clip.path}: cannot be read ({exc.strerror}); the clip changed "
                          f"after the session started") from None
    digest = hashlib.sha256(data).hexdigest()
    if digest != clip.sha256:
        raise ClipChanged(f"{clip.path}: sha256 {digest[:12]}... does not match the manifest's "
                          f"{clip.sha256[:12]}... (the clip was changed or damaged after the "
                          f"session started)")
    return data



def verify_stimulus_set(folder: Path | str, *, check_hashes: bool = True) -> list[str]:
    """Problems of a stimulus set, one line each (empty list = fine)."""
    return _problems_and_set(Path(folder), check_hashes)[0]


def load_stimulus_set(folder: Path | str, *, check_hashes: bool = True) -> StimulusSet:
    """Read and verify a stimulus set; raise SessionError listing every problem."""
    problems, sset = _problems_and_set(Path(folder), check_hashes)
    if problems:
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise SessionError("the stimulus set is not usable: " + "; ".join(problems[:5]) + more)
    assert sset is not None
    return sset


# ---------------------------------------------------------------------------------------
# The levels of a 2ifc or yesno study (docs/session.md, "How a set holds the levels")
# ---------------------------------------------------------------------------------------
#: The features of a condition other than the two axes: conditions that agree on all of them
#: are the levels of one procedure condition.
_FEATURES = ("run", "kick", "camera", "view_span")


def level_groups(study: dict, axis: str) -> dict[str, list[str]]:
    """{procedure condition: [the study's conditions that are its levels]}.

    A set holds a condition's levels either as several clips of that condition (one per level,
    the clip records' ``detail`` or ``fps``), or as several ``[[conditions]]`` that differ only
    on the axis (the same run, kick, camera, view span and other axis): those form one
    procedure condition, named after the first of them (docs/session.md).
    """
    other = "fps" if axis == "detail" else "detail"
    groups: dict[tuple, list[str]] = {}
    for c in study["conditions"]:
        key = tuple(str(c.get(k)) for k in _FEATURES) + (str(c.get(other, 1.0 if other ==
                                                                   "detail" else None)),)
        groups.setdefault(key, []).append(c["name"])
    return {names[0]: names for names in groups.values()}


class LevelClips:
    """The clips of a set by (procedure condition, sequence, level on the axis)."""

    def __init__(self, sset: StimulusSet, study: dict, axis: str):
        self.axis = axis
        self.groups = level_groups(study, axis)
        member = {n: g for g, names in self.groups.items() for n in names}
        self.sequences = [q.get("sequence_id") for q in sset.manifest.get("sequences", [])]
        self._by: dict[tuple[str, str], dict[float, Clip]] = {}
        for c in sset.clips:
            g = member.get(c.condition)
            if g is not None:
                self._by.setdefault((g, c.sequence_id), {}).setdefault(
                    round(c.level(axis), 9), c)
        self.folder = sset.folder

    def levels(self) -> dict[str, list[float]]:
        """{procedure condition: the levels held for every sequence}."""
        out = {}
        for g in self.groups:
            have = None
            for q in self.sequences:
                lv = set(self._by.get((g, q), {}))
                have = lv if have is None else have & lv
            out[g] = sorted(have or ())
        return out

    def clip(self, condition: str, sequence_id: str, level: float) -> Clip:
        try:
            return self._by[(condition, sequence_id)][round(float(level), 9)]
        except KeyError:
            raise SessionError(f"{self.folder / 'manifest.json'}: no clip of sequence "
                               f"{sequence_id} in condition {condition} at {self.axis} = "
                               f"{float(level):g}") from None

    def procedure_study(self, study: dict) -> dict:
        """``study`` with its conditions replaced by the procedure conditions (for
        ``experiment.procedures``: one handler per procedure condition)."""
        by_name = {c["name"]: c for c in study["conditions"]}
        return {**study, "conditions": [dict(by_name[g]) for g in self.groups]}
