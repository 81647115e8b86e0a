"""2ifc and yesno studies online: the design the page runs and the server checks (docs/online.md).

The page runs the study's procedure itself (web/procedures.js, a port of experiment.procedures)
and posts each trial with the level it showed. The server keeps its own copy, as it keeps the
lab's trial order for the rating task: :class:`TaskDesign` gives a participant's practice
(:func:`experiment.procedures.practice_picks`, the lab's) and the Python procedure rebuilt
from the rows already stored (:func:`experiment.procedures.rebuild`), so a post whose trial
is not the one the lab's procedure picks is refused, and every row's procedure columns
(``estimate`` included) are Python's.
"""
from __future__ import annotations

from experiment.design import Trial, participant_seed
from experiment.errors import SessionError
from experiment.procedures import (Procedure, check_levels, default_observer, practice_picks,
                                   procedure_of,
                                   question, rebuild, task_of)
from experiment.procedures.base import fmt
from experiment.stimset import LevelClips, StimulusSet

#: The answers a task trial may have (as the lab's screens write them).
ANSWERS = {"2ifc": ("1", "2"), "yesno": ("complete", "reduced")}


def response_of(kind: str, answer: str, test_interval) -> int:
    """The answer as the procedure takes it: 2ifc 1 = the reference chosen (correct), yesno
    1 = "reduced" (experiment/session.py)."""
    if kind == "2ifc":
        return int(answer != str(test_interval))
    return int(answer == "reduced")


class TaskDesign:
    """A 2ifc or yesno study of a stimulus set: its clips by level, practice and procedure.

    Refuses (SessionError, one line) a set that cannot serve the study, as the lab's session
    does: no reference clip for 2ifc, or a level the procedure can ask for missing.
    """

    def __init__(self, sset: StimulusSet, study: dict, experiment_seed: int, practice: int):
        where = str(sset.folder / "manifest.json")
        self.task = task_of(study)
        self.proc = procedure_of(study)
        if self.proc is None:
            raise SessionError(f"{where}: the study's [task] kind = {self.task['kind']!r} has no "
                               "[procedure]; expected a set built from a study with one")
        self.clips = LevelClips(sset, study, self.proc["axis"])
        levels = self.clips.levels()
        if self.task["kind"] == "2ifc":
            ref = float(self.task["reference"])
            for g, have in levels.items():
                if not any(abs(h - ref) < 1e-9 for h in have):
                    raise SessionError(f"{where}: the 2ifc task shows a reference clip at "
                                       f"{self.proc['axis']} = {ref:g}, but condition {g} has "
                                       "none; expected a set with the reference level")
        self.study = self.clips.procedure_study(study)
        check_levels(self.study, levels, where)
        self.seed, self.practice = int(experiment_seed), int(practice)
        self.kind = self.task["kind"]

    @property
    def sequences(self) -> list[str]:
        return self.clips.sequences

    @property
    def groups(self) -> list[str]:
        return list(self.clips.groups)

    def practice_trials(self, pid: str) -> list[dict]:
        """The participant's practice as the lab's session.json lists it: the trial (the test
        clip's file, teams, ranks) with ``intensity`` and ``test_interval`` (the lab's draws)."""
        picks = practice_picks(self.study, self.groups, self.sequences,
                               participant_seed(self.seed, pid), self.practice)
        out = []
        for k, p in enumerate(picks, start=1):
            c = self.clip(p["condition"], p["sequence_id"], p["level"])
            t = Trial(trial=k, phase="practice", phase_trial=k, sequence_id=p["sequence_id"],
                      condition=p["condition"], file=c.file, sha256=c.sha256, frames=c.frames,
                      team_a=c.team_a, team_b=c.team_b, rank_a=c.rank_a, rank_b=c.rank_b)
            out.append({**t.to_dict(), "intensity": p["level"], "test_interval": p["test_interval"]})
        return out

    def procedure(self, pid: str, rows) -> Procedure:
        """The participant's procedure after the stored rows (trials.csv dicts, in order)."""
        return rebuild(self.study, self.sequences, self.seed, pid, rows)

    def clip(self, condition: str, sequence_id: str, level: float):
        return self.clips.clip(condition, sequence_id, level)

    def shown(self, condition: str, sequence_id: str, level: float, interval):
        """The clips of a trial in the order shown (2ifc: test and reference by interval)."""
        test = self.clip(condition, sequence_id, level)
        if self.kind != "2ifc":
            return [test]
        ref = self.clip(condition, sequence_id, self.task["reference"])
        return [test, ref] if int(interval) == 1 else [ref, test]

    def answer_fields(self, level: float, interval, answer: str, rt: float, device: str,
                      confidence, rt_confidence) -> dict:
        """A task row's answer columns, as the lab's session writes them (practice rows: these
        only; main rows get the procedure's columns on top)."""
        distance = abs(float(self.task["reference"]) - float(level))
        return {"reviews": 0, "axis": self.proc["axis"], "intensity": fmt(float(level)),
                "distance": fmt(distance), "test_interval": "" if interval is None else int(interval),
                "response": response_of(self.kind, answer, interval), "answer": answer,
                "rt_answer_s": f"{rt:.4f}", "device_answer": device,
                "confidence": "" if confidence is None else int(confidence),
                "rt_confidence_s": "" if rt_confidence is None else f"{rt_confidence:.4f}"}

    def site_config(self, pool: list, lang: str) -> dict:
        """What the page needs (config.js ``task``): the resolved study, the groups and
        sequences, the question and each (condition, sequence, level)'s index in ``pool``."""
        index = {c.file: i for i, c in enumerate(pool)}
        levels = self.clips.levels()
        clips = {g: {q: [[lv, index[self.clip(g, q, lv).file]] for lv in levels[g]]
                     for q in self.sequences} for g in self.groups}
        return {"study": {k: self.study[k] for k in ("task", "procedure", "conditions")},
                "kind": self.kind, "groups": self.groups, "sequences": self.sequences,
                "question": question(self.task, lang), "clips": clips,
                "default_observer": default_observer(self.task, self.proc)}
