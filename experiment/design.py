"""The trial order of a participant, reproducible from the experiment seed and the participant ID.

The participant seed is ``sha256("<experiment seed>:<participant>")`` (first 8 bytes, big endian);
from it one ``numpy.random.default_rng`` draws, in this order, the practice trials (a random sample
of the pool without replacement) and a random permutation of all main trials (every clip of the
set once: sequences x the study's conditions, 12 x 4 = 48 in the paper). Both seeds go into
session.json.
"""
from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass

import numpy as np

from experiment.errors import SessionError
from experiment.stimset import StimulusSet
from experiment.study import condition_names, session_setting


def participant_seed(experiment_seed: int, participant: str) -> int:
    """Seed of one participant's trial order (a 64-bit integer)."""
    digest = hashlib.sha256(f"{int(experiment_seed)}:{participant}".encode()).digest()
    return int.from_bytes(digest[:8], "big")


@dataclass(frozen=True)
class Trial:
    """One planned trial. ``trial`` numbers all trials of the session 1..N (practice first)."""

    trial: int
    phase: str          # "practice" | "main"
    phase_trial: int    # 1.. within the phase
    sequence_id: str
    condition: str
    file: str           # clip file relative to the stimulus set
    sha256: str
    frames: int
    team_a: str
    team_b: str
    rank_a: int
    rank_b: int

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Trial":
        return cls(**{k: d[k] for k in cls.__dataclass_fields__})


def apply_study(cfg, study: dict):
    """``cfg`` (a SessionConfig) with the study's practice and break_every where the command
    line gave none (None); a value given on the command line wins."""
    from dataclasses import replace
    practice = cfg.practice if cfg.practice is not None else int(session_setting(study, "practice"))
    every = (cfg.break_every if cfg.break_every is not None
             else int(session_setting(study, "break_every")))
    if practice < 0:
        raise SessionError(f"--practice must be 0 or more, got {practice}")
    if every < 0:
        raise SessionError(f"--break-every must be 0 (no breaks) or more, got {every}")
    return replace(cfg, practice=practice, break_every=every)


def make_trials(sset: StimulusSet, participant: str, experiment_seed: int,
                practice: int) -> tuple[list[Trial], int]:
    """The full trial list (practice then main) and the participant seed it came from.

    The main trials are every clip of the set once: sequences x the study's conditions.
    """
    if practice < 0:
        raise SessionError(f"--practice must be 0 or more, got {practice}")
    names = condition_names(sset.study)
    seqs = [q.get("sequence_id") for q in sset.manifest.get("sequences", [])]
    have = {c.key for c in sset.clips}
    missing = [f"{q}/{n}" for q in seqs for n in names if (q, n) not in have]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise SessionError(f"{sset.folder / 'manifest.json'}: no clip for "
                           f"{', '.join(missing[:3])}{more}; expected one clip per sequence in "
                           f"each of the study's conditions ({', '.join(names)})")
    pool = sorted(sset.clips, key=lambda c: (c.sequence_id, c.condition))
    if practice > len(pool):
        raise SessionError(f"--practice {practice}: the stimulus set has only {len(pool)} clips")
    seed = participant_seed(experiment_seed, participant)
    rng = np.random.default_rng(seed)
    prac = [pool[i] for i in rng.choice(len(pool), size=practice, replace=False)] if practice else []
    main = [pool[i] for i in rng.permutation(len(pool))]
    trials: list[Trial] = []
    for phase, clips in (("practice", prac), ("main", main)):
        for k, c in enumerate(clips, start=1):
            trials.append(Trial(trial=len(trials) + 1, phase=phase, phase_trial=k,
                                sequence_id=c.sequence_id, condition=c.condition, file=c.file,
                                sha256=c.sha256, frames=c.frames, team_a=c.team_a, team_b=c.team_b,
                                rank_a=c.rank_a, rank_b=c.rank_b))
    return trials, seed
