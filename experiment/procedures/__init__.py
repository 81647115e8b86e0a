"""Procedures of 2ifc and yesno studies: which clip each main trial shows (docs/study.md).

One handler per procedure, as in PsychoPy's data module: :class:`ConstantStimuli` (every level x
repeats x sequences x conditions, shuffled), :class:`Staircase` (``data.StairHandler``, several
interleaved by ``data.MultiStairHandler``) and :class:`QuestPlus` (``data.QuestPlusHandler``).
With a ``[procedure]`` each condition gets its own handler, interleaved. The session calls::

    check_levels(study, set_levels)                 # refuse a set without the levels
    proc = make_procedure(study, sequences, seed, participant)   # or rebuild(..., rows)
    while (pick := proc.next_trial()) is not None:
        ...show pick.sequence_id at pick.level (2ifc: with the reference, test clip in
           pick.test_interval), get the answer...
        proc.add_response(correct)                  # 2ifc: 1 = correct; yesno: 1 = "reduced"
        row.update(proc.row_fields(pick, correct))  # the COLUMNS of docs/trials.md
"""
from __future__ import annotations

from experiment.errors import SessionError
from experiment.procedures.base import COLUMNS, Pick, Procedure, procedure_rng
from experiment.procedures.constant import ConstantStimuli
from experiment.procedures.observer import Weibull, WeibullObserver, parse_observer
from experiment.procedures.spec import procedure_of, question, task_of

__all__ = ["COLUMNS", "Pick", "Procedure", "ConstantStimuli", "Weibull", "WeibullObserver",
           "parse_observer", "procedure_of", "task_of", "question", "make_procedure",
           "rebuild", "check_levels", "required_levels", "practice_picks",
           "default_observer"]


def _handler(kind: str):
    if kind == "constant":
        return ConstantStimuli
    if kind == "staircase":
        from experiment.procedures.staircase import Staircase
        return Staircase
    from experiment.procedures.quest_plus import QuestPlus
    return QuestPlus


def make_procedure(study: dict, sequences: list[str], experiment_seed: int,
                   participant: str) -> Procedure | None:
    """The study's procedure for one participant (None: a study without ``[procedure]``)."""
    proc = procedure_of(study)
    if proc is None:
        return None
    return _handler(proc["kind"])(study, task_of(study), proc, list(sequences),
                                  procedure_rng(experiment_seed, participant))


def _same(row: dict, pick: Pick) -> str | None:
    """What differs between a written row and the trial the procedure picks ('' if nothing)."""
    try:
        level = float(row["intensity"])
    except (KeyError, TypeError, ValueError):
        return f"intensity = {row.get('intensity')!r}"
    want = {"condition": pick.condition, "sequence_id": pick.sequence_id,
            "stair_id": pick.stair_id, "test_interval": "" if pick.test_interval is None
            else str(pick.test_interval)}
    for k, v in want.items():
        if str(row.get(k, "")) != v:
            return f"{k} = {row.get(k)!r} where the procedure picks {v!r}"
    if abs(level - pick.level) > 1e-9:
        return f"intensity = {level:g} where the procedure picks {pick.level:g}"
    return None


def rebuild(study: dict, sequences: list[str], experiment_seed: int, participant: str,
            rows) -> Procedure | None:
    """The procedure after the trial rows already written (trials.csv rows as dicts, in trial
    order; rows without a ``procedure`` cell, e.g. practice, are skipped): it replays their
    answers, so its next trial is the one an uninterrupted session would show. A row the
    procedure would not have picked (another study, seed or participant) is refused."""
    proc = make_procedure(study, sequences, experiment_seed, participant)
    if proc is None:
        return None
    for row in rows:
        if not row.get("procedure"):
            continue
        pick = proc.next_trial()
        where = f"trials.csv trial {row.get('trial', '?')}"
        if pick is None:
            raise SessionError(f"{where}: the procedure had finished before this row; expected "
                               "the rows of this study, seed and participant")
        diff = _same(row, pick)
        if diff:
            raise SessionError(f"{where}: {diff}; expected the rows of this study, experiment "
                               "seed and participant")
        try:
            response = int(row.get("response"))
        except (TypeError, ValueError):
            raise SessionError(f"{where}: response = {row.get('response')!r}; expected 1 or 0") \
                from None
        proc.add_response(response)
    return proc


def practice_picks(study: dict, groups: list[str], sequences: list[str], participant_seed: int,
                   n: int) -> list[dict]:
    """The practice trials of a 2ifc or yesno study as the lab's session draws them (each at
    the easiest level, the farthest from the reference; condition, sequence and the 2ifc
    interval from ``default_rng([participant seed, 1])``): ``[{condition, sequence_id, level,
    test_interval}]``. For the online twin (its server checks the page's practice against it;
    tests/test_online_procedures.py checks it against the session's own)."""
    import numpy as np
    task, proc = task_of(study), procedure_of(study)
    rng = np.random.default_rng([int(participant_seed), 1])
    ref = float(task["reference"])
    level = max(proc["levels"], key=lambda x: abs(ref - float(x)))
    out = []
    for _ in range(int(n)):
        g = groups[int(rng.integers(len(groups)))]
        seq = sequences[int(rng.integers(len(sequences)))]
        interval = (1 if rng.random() < 0.5 else 2) if task["kind"] == "2ifc" else None
        out.append({"condition": g, "sequence_id": seq, "level": float(level),
                    "test_interval": interval})
    return out


def default_observer(task: dict, proc: dict) -> str:
    """The simulated observer when none is given (``--observer``, ``?observer=``): a threshold
    halfway along the levels' distances from the reference, slope 3, lapse 0.02."""
    far = max(abs(float(task["reference"]) - float(x)) for x in proc["levels"])
    return f"weibull:threshold={far / 2:g},slope=3,lapse=0.02"


def required_levels(study: dict) -> list:
    """Every level the procedure can ask for (with a 2ifc study's reference)."""
    proc = procedure_of(study)
    if proc is None:
        return []
    task = task_of(study)
    out = list(proc["levels"])
    if task["kind"] == "2ifc" and not any(abs(task["reference"] - x) < 1e-9 for x in out):
        out.append(task["reference"])
    return out


def check_levels(study: dict, available_levels, where: str = "the stimulus set") -> None:
    """Refuse (one line) a study whose procedure could ask for a level that ``available_levels``
    (the set's levels on the axis: a list, or {condition: list}) does not hold."""
    proc = procedure_of(study)
    if proc is None:
        return
    need = required_levels(study)
    per = available_levels if isinstance(available_levels, dict) else \
        {c["name"]: available_levels for c in study["conditions"]}
    for c in (c["name"] for c in study["conditions"]):
        have = [float(x) for x in per.get(c, [])]
        missing = [x for x in need if not any(abs(float(x) - h) < 1e-9 for h in have)]
        if missing:
            more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
            raise SessionError(
                f"{where}: condition {c} has no clips at {proc['axis']} = {missing[0]:g}{more}, "
                f"which the [procedure] can ask for; it holds "
                f"{', '.join(f'{h:g}' for h in sorted(have)) or 'none'}; expected a set built "
                "from this study (vrc stimuli build --study)")
