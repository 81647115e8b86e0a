"""Simulated observers: sessions in exactly the ``trials.csv`` format, from a documented model.

Observer model (all parameters in :mod:`analysis.defaults`, grade points)::

    latent(i, s, c, team) = GRADE_MEAN + o_i + SKILL_SLOPE * (skill(team) - mean skill)
                            + E * PATTERN[c] + u_ic + e_isct
    grade = clip(round(latent), 0, 12)

with o_i ~ N(0, OBSERVER_SD) (observer offset), u_ic ~ N(0, OBSERVER_CONDITION_SD) (observer's
personal condition deviation: the ANOVA's error term), e ~ N(0, TRIAL_SD) (one grade's noise),
skill = n_teams + 1 - rank, PATTERN the paper's ordering of the levels scaled to both - none = 1,
and E the effect (both - none, grade points). The forced choice names the team with the higher
grade; on a tie the one with the higher latent grade (so choices are always consistent with the
grades). Reviews ~ Poisson(0.3); response times log-normal; clip timing fields as a perfect
display would give them (every frame shown).

``effect="paper"`` picks the E whose expected non-centrality at N = 8 equals the paper's
F(3, 21) = 3.28 (see :func:`paper_effect`).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import asdict, dataclass, field
from itertools import permutations
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.load import Ranks
from formats.observer import DEFAULT_GUESS
from formats.trials import PROCEDURE_COLUMNS


@dataclass
class ObserverModel:
    """Parameters of the simulated observers (defaults from :mod:`analysis.defaults`)."""

    grade_mean: float = defaults.SIM_GRADE_MEAN
    observer_sd: float = defaults.SIM_OBSERVER_SD
    skill_slope: float = defaults.SIM_SKILL_SLOPE
    observer_condition_sd: float = defaults.SIM_OBSERVER_CONDITION_SD
    trial_sd: float = defaults.SIM_TRIAL_SD
    pattern: dict = field(default_factory=lambda: dict(defaults.SIM_CONDITION_PATTERN))

    def pattern_vector(self, conditions=None) -> np.ndarray:
        """The centred condition pattern for ``conditions`` (default the paper's four); a
        study's condition gets the value of the paper's condition with its run/kick features."""
        conds = _names(conditions)
        feats = conditions_features_to_paper(conditions)
        p = np.array([self.pattern.get(feats.get(c, c), 0.0) for c in conds], dtype=float)
        return p - p.mean()

    def dv_error_var(self, n_sequences: int) -> float:
        """Variance of one observer's condition mean (of the two teams' mean grade) around its
        expectation: u_ic plus the averaged trial noise (+ 1/12 for rounding to whole grades)."""
        return self.observer_condition_sd ** 2 + (self.trial_sd ** 2 + 1.0 / 12.0) / (2.0 * n_sequences)


def paper_lambda(bias_corrected: bool = False) -> float:
    """Non-centrality of the paper's F(3, 21) = 3.28 (N = 8).

    The plug-in estimate is F * df1; the bias-corrected one solves E[F] = df2/(df2-2) (1 + lambda/df1).
    """
    F, d1, d2 = float(defaults.PAPER["anova_F"]), int(defaults.PAPER["anova_ddof1"]), int(defaults.PAPER["anova_ddof2"])
    if bias_corrected:
        return max(0.0, d1 * (F * (d2 - 2) / d2 - 1.0))
    return F * d1


def paper_effect(model: ObserverModel | None = None, n_sequences: int = defaults.POWER_SEQUENCES,
                 bias_corrected: bool = False) -> float:
    """The effect E (both - none, grade points) that gives the paper's non-centrality at N = 8.

    lambda = N * sum(E * pattern)^2 / var(DV error)  =>  E = sqrt(lambda var / (N sum pattern^2)).
    """
    model = model or ObserverModel()
    n = int(defaults.PAPER["n_participants"])
    lam = paper_lambda(bias_corrected)
    return math.sqrt(lam * model.dv_error_var(n_sequences) / (n * float((model.pattern_vector() ** 2).sum())))


def resolve_effect(effect, model: ObserverModel | None = None) -> float:
    """A number, or "paper" for :func:`paper_effect`."""
    if effect is None or (isinstance(effect, str) and effect.strip().lower() == "paper"):
        return paper_effect(model)
    try:
        return float(effect)
    except (TypeError, ValueError):
        raise AnalysisError(f"--effect {effect!r}: expected a number (both - none, grade points) "
                            f"or 'paper'") from None


def _utc(t0: _dt.datetime, seconds: float) -> str:
    return (t0 + _dt.timedelta(seconds=seconds)).isoformat(timespec="milliseconds")


def _clip_info(ranks: Ranks) -> dict:
    """stimulus file -> sha256 (and '_frames') from the stimulus set's manifest, if there is one."""
    if not ranks.source.endswith("manifest.json"):
        return {}
    try:
        clips = json.loads(Path(ranks.source).read_text(encoding="utf-8")).get("clips") or []
    except (OSError, json.JSONDecodeError):
        return {}
    out = {c["file"]: c.get("sha256", "") for c in clips if isinstance(c, dict) and "file" in c}
    frames = [c.get("frames") for c in clips if isinstance(c, dict) and c.get("frames")]
    if frames:
        out["_frames"] = int(frames[0])
    return out


def _stimuli_record(ranks: Ranks) -> dict:
    """session.json's ``stimuli`` as `vrc session run` writes it (docs/session.md), so that
    the analysis knows which set the simulated observers saw."""
    m = ranks.manifest or {}
    return {"folder": str(Path(ranks.source).parent), "manifest_sha256": ranks.manifest_sha256,
            "content_sha256": ranks.content_sha256, "created": m.get("created"),
            "settings": m.get("settings", {}), "teams": m.get("teams", []),
            "clips": len(m.get("clips") or [])}


def design(ranks: Ranks) -> pd.DataFrame:
    """The sequences to show: ``sequence_id, team_a (defender), team_b (attacker)``.

    From the stimulus set's manifest when ranks came from one, else every ordered pair of the
    teams (12 for 4 teams), named s01, s02, ...
    """
    if ranks.sequences is not None and len(ranks.sequences):
        s = ranks.sequences
        return pd.DataFrame({"sequence_id": s["sequence_id"].astype(str),
                             "team_a": s["defender"].astype(str), "team_b": s["attacker"].astype(str)})
    teams = ranks.table["team"].tolist()
    if len(teams) < 2:
        raise AnalysisError(f"{ranks.source}: at least 2 teams are needed to simulate sessions")
    pairs = [(d, a) for a, d in permutations(teams, 2)]
    return pd.DataFrame({"sequence_id": [f"s{i + 1:02d}" for i in range(len(pairs))],
                         "team_a": [p[0] for p in pairs], "team_b": [p[1] for p in pairs]})


def latent_grades(rng: np.random.Generator, n_obs: int, skill_a: np.ndarray, skill_b: np.ndarray,
                  effect: float, model: ObserverModel, size: tuple = (),
                  conditions=None) -> np.ndarray:
    """Latent (unrounded) grades, shape ``size + (n_obs, S, k conditions, 2 teams)``.

    Vectorised over ``size`` (simulated data sets, for the power analysis). ``conditions``:
    a study's condition tables or names (default the paper's four).
    """
    skill = np.stack([skill_a, skill_b], axis=-1).astype(float)         # (S, 2)
    skill = skill - skill.mean()
    names = _names(conditions)
    S, k = skill.shape[0], len(names)
    o = rng.normal(0.0, model.observer_sd, size + (n_obs, 1, 1, 1))
    u = rng.normal(0.0, model.observer_condition_sd, size + (n_obs, 1, k, 1))
    e = rng.normal(0.0, model.trial_sd, size + (n_obs, S, k, 2))
    cond = (effect * model.pattern_vector(conditions))[:, None]         # (k, 1)
    return model.grade_mean + o + model.skill_slope * skill[:, None, :] + cond + u + e


def to_grades(latent: np.ndarray, grades=(defaults.GRADE_MIN, defaults.GRADE_MAX)) -> np.ndarray:
    """Round to whole grades and clip to the scale (a study's other scale: the 0..12 model
    mapped linearly onto it)."""
    lo, hi = grades
    if (lo, hi) != (defaults.GRADE_MIN, defaults.GRADE_MAX):
        latent = lo + (latent - defaults.GRADE_MIN) * (hi - lo) / (defaults.GRADE_MAX - defaults.GRADE_MIN)
    return np.clip(np.rint(latent), lo, hi)


def conditions_features_to_paper(conditions) -> dict[str, str]:
    """{study condition name: the paper's condition with the same run/kick features}."""
    out = {}
    by_feat = {(v["run"], v["kick"]): k for k, v in defaults.CONDITION_FEATURES.items()}
    for c in conditions or []:
        if isinstance(c, dict) and "run" in c and "kick" in c:
            name = by_feat.get((bool(c["run"]), bool(c["kick"])))
            if name is not None:
                out[c["name"]] = name
    return out


def _names(conditions) -> list[str]:
    if conditions is None:
        return list(defaults.CONDITIONS)
    return [c["name"] if isinstance(c, dict) else str(c) for c in conditions]


def simulate_sessions(data_dir: str | Path, n_participants: int, ranks: Ranks, *, effect="paper",
                      seed: int = defaults.SIM_SEED, model: ObserverModel | None = None,
                      practice: int = defaults.SIM_PRACTICE_TRIALS, prefix: str = "sim",
                      study: dict | None = None) -> list[Path]:
    """Write ``DATA_DIR/<participant>/trials.csv`` (+ session.json) for simulated observers.

    Each session: ``practice`` practice trials drawn at random from the 48-trial pool
    (phase=practice), then the 48 main trials in a random order; trials numbered 1, 2, ...
    through both phases. Refuses to overwrite an existing participant folder.

    ``study``: the design (conditions, grade scale; docs/study.md), default the stimulus set's
    ``settings.study`` when the ranks came from a manifest, else the paper's. It is written
    into each session.json (``study``), as the real session does.

    Returns the paths of the written trials.csv files.
    """
    from analysis.study import grade_range, paper_study, study_of_manifest_file
    if study is None and Path(ranks.source).name == "manifest.json":
        study = study_of_manifest_file(ranks.source)[0]
    recorded = study                # written into session.json only where there is one
    study = study or paper_study()
    if n_participants < 1:
        raise AnalysisError(f"--participants {n_participants}: expected at least 1")
    model = model or ObserverModel()
    eff = resolve_effect(effect, model)
    ids = [f"{prefix}{i + 1:02d}" for i in range(n_participants)]
    for pid in ids:
        _refuse_existing(Path(data_dir) / pid)
    ctx = _RatingDesign(ranks, study["conditions"], grade_range(study))
    rng = np.random.default_rng(seed)
    t0 = _dt.datetime(2026, 1, 1, 9, 0, tzinfo=_dt.timezone.utc) + _dt.timedelta(days=int(seed) % 365)
    lat = [ctx.latent(rng, n_participants, eff, model) for _ in ("main", "practice")]
    meta = {"seed": int(seed), "status": "complete", "simulated": True,
            "effect_both_minus_none": eff, "model": asdict(model), "ranks_source": ranks.source,
            "teams": {t: int(r) for t, r in ctx.rank_of.items()}}
    if recorded is not None:
        meta["study"] = recorded
    if ranks.manifest_sha256 is not None:       # the set, as a lab session records it
        meta["stimuli"] = _stimuli_record(ranks)
    written = []
    for i, pid in enumerate(ids):
        rows = ctx.session_rows(pid, rng, practice, lat[1][i], lat[0][i], t0)
        written.append(_write_session(Path(data_dir) / pid, rows, defaults.SESSION_TRIAL_COLUMNS,
                                      {"participant": pid, **meta}))
    return written


def _refuse_existing(folder: Path) -> None:
    if folder.exists():
        raise AnalysisError(f"{folder}: already exists; simulate into an empty data directory "
                            f"(never overwrites)")


def _write_session(out: Path, rows: list[dict], columns, meta: dict) -> Path:
    """trials.csv (``columns``) and session.json of one simulated participant, in a new folder."""
    _refuse_existing(out)
    out.mkdir(parents=True)
    path = out / defaults.TRIALS_FILE
    pd.DataFrame(rows, columns=list(columns)).to_csv(path, index=False)
    (out / "session.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return path


class _RatingDesign:
    """The rating task's sequences, conditions, teams and clips, for :func:`simulate_sessions`."""

    def __init__(self, ranks: Ranks, conds, grades):
        self.conds, self.names, self.grades = conds, _names(conds), grades
        self.des = design(ranks)
        skill_of, self.rank_of = ranks.skill_of(), ranks.rank_of()
        self.skill_a = self.des["team_a"].map(skill_of).to_numpy(float)
        self.skill_b = self.des["team_b"].map(skill_of).to_numpy(float)
        self.clips = _clip_info(ranks)
        self.frames = int(self.clips.get("_frames", 400))

    def latent(self, rng, n: int, eff: float, model: ObserverModel) -> np.ndarray:
        return latent_grades(rng, n, self.skill_a, self.skill_b, eff, model, conditions=self.conds)

    def session_rows(self, pid: str, rng, practice: int, lat_prac, lat_main, t0) -> list[dict]:
        """Practice trials drawn from the pool, then every cell once, in a random order."""
        pool = [(s, c) for s in range(len(self.des)) for c in range(len(self.names))]
        prac = [pool[j] for j in rng.choice(len(pool), size=min(practice, len(pool)), replace=False)]
        main = [pool[j] for j in rng.permutation(len(pool))]
        rows: list[dict] = []
        clock = [0.0]    # seconds since the session start
        for phase, cells, lat in (("practice", prac, lat_prac), ("main", main, lat_main)):
            for phase_trial, (s, c) in enumerate(cells, start=1):
                rows.append(self.row(pid, rng, len(rows) + 1, phase, phase_trial, s, c, lat,
                                     clock, t0))
        return rows

    def row(self, pid, rng, trial, phase, phase_trial, s, c, lat, clock, t0) -> dict:
        """One trial's row; ``clock`` (a one-item list) moves on by the trial's duration."""
        la, lb = lat[s, c, 0], lat[s, c, 1]
        ga, gb = to_grades(la, self.grades), to_grades(lb, self.grades)
        choice = "A" if (ga > gb or (ga == gb and la >= lb)) else "B"
        cond, sid = self.names[c], self.des["sequence_id"].iloc[s]
        ta, tb = self.des["team_a"].iloc[s], self.des["team_b"].iloc[s]
        reviews = int(rng.poisson(0.3))
        rts = rng.lognormal(np.log([2.0, 3.0, 2.5]), 0.4)
        dur = (self.frames - 1) / 20.0
        start = clock[0]
        onset = start + 1.0
        clock[0] = onset + dur * (1 + reviews) + float(rts.sum()) + 0.5
        file = f"videos/{sid}_{cond}.mp4"
        return {
            "participant": pid, "session": "1", "trial": trial, "phase": phase,
            "phase_trial": phase_trial, "sequence_id": sid, "condition": cond,
            "team_a": ta, "team_b": tb, "rank_a": self.rank_of[ta], "rank_b": self.rank_of[tb],
            "choice": choice, "grade_a": int(ga), "grade_b": int(gb), "reviews": reviews,
            "rt_choice_s": f"{rts[0]:.4f}", "rt_grade_a_s": f"{rts[1]:.4f}",
            "rt_grade_b_s": f"{rts[2]:.4f}",
            "device_choice": "keys", "device_grade_a": "keys", "device_grade_b": "keys",
            "clip_onset_s": f"{onset:.4f}", "clip_onset_utc": _utc(t0, onset),
            "clip_duration_s": f"{dur:.4f}", "frames_expected": self.frames,
            "frames_shown": self.frames, "frames_dropped": 0, "flips": self.frames,
            "stimulus_file": file, "stimulus_sha256": self.clips.get(file, ""),
            "trial_start_utc": _utc(t0, start), "trial_end_utc": _utc(t0, clock[0]),
            "run": 1, "simulated": 1, "speed": 1.0, "interruptions": 0,
        }


# --- detection and discrimination tasks (issue 23) ---------------------------------------------
#: The procedures' columns after the session's (docs/trials.md), as the lab writes them.
TASK_COLUMNS = PROCEDURE_COLUMNS
#: A yes/no observer's false-alarm rate (its ``guess``) where the spec gives none: 0, as the
#: session's observer (experiment/procedures/observer.py), so that one spec is one observer.
YESNO_GUESS = DEFAULT_GUESS["yesno"]


def task_observer(spec: str, task: str):
    """The simulated observer of a 2ifc or yesno task from ``"weibull:threshold=T,slope=B,
    lapse=L[,guess=G]"`` (:func:`analysis.psychometric.parse_observer`).

    2ifc: P(correct | d) of the distance d = |reference - level| (guess 0.5). yesno: P("reduced"
    | d), the same function with ``guess`` the false-alarm rate at d = 0 (default
    :data:`YESNO_GUESS`): a simple yes/no observer whose hits rise with the distance.
    """
    from analysis.psychometric import parse_observer
    return parse_observer(spec, task)     # yesno without guess=: formats.observer's 0


def constant_picks(study: dict, sequences: list[str], rng: np.random.Generator) -> list[dict]:
    """The main trials of the method of constant stimuli: conditions x sequences x levels x
    repeats in a random order (and, for 2ifc, a random test interval per trial)."""
    from analysis.study import procedure_of, task_of
    proc, task = procedure_of(study), task_of(study)
    cells = [(c["name"], s, float(lv)) for c in study["conditions"] for s in sequences
             for lv in proc["levels"] for _ in range(int(proc.get("repeats", 1)))]
    picks = []
    for j in rng.permutation(len(cells)):
        cond, seq, lv = cells[j]
        picks.append({"condition": cond, "sequence_id": seq, "level": lv, "stair_id": cond,
                      "test_interval": (1 if rng.random() < 0.5 else 2)
                      if task["kind"] == "2ifc" else None, "estimate": None})
    return picks


def _fmt(v) -> str:
    """A number as the procedures write it: '' for none, whole numbers as such, else the
    shortest round-trip text (experiment.procedures' cells)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


def task_rows(pid: str, study: dict, picks: list[dict], responses, ranks: Ranks,
              rng: np.random.Generator, practice: int = 0) -> list[dict]:
    """trials.csv rows of one 2ifc / yesno session: ``practice`` practice trials (the first
    picks' clips, no procedure columns), then one main row per pick with the answer given
    (1/0) and the procedure's columns. Choice and grades are empty (not asked in these tasks)."""
    from analysis.study import procedure_of, task_of
    proc, task = procedure_of(study), task_of(study)
    ref = float(task.get("reference", 1.0))
    des = design(ranks).set_index("sequence_id")
    rank_of = ranks.rank_of()
    t0 = _dt.datetime(2026, 1, 1, 9, 0, tzinfo=_dt.timezone.utc)
    rows, clock, frames = [], 0.0, 400
    trials = [("practice", p, None) for p in picks[:practice]] + \
             [("main", p, r) for p, r in zip(picks, responses)]
    for n, (phase, p, resp) in enumerate(trials, start=1):
        ta, tb = des.loc[p["sequence_id"], "team_a"], des.loc[p["sequence_id"], "team_b"]
        rt = float(rng.lognormal(np.log(1.5), 0.4))
        dur = (frames - 1) / 20.0 * (2 if task["kind"] == "2ifc" else 1)
        start, onset = clock, clock + 1.0
        clock = onset + dur + rt + 0.5
        main = phase == "main"
        rows.append({
            "participant": pid, "session": "1", "trial": n, "phase": phase,
            "phase_trial": n if not main else n - min(practice, len(picks)),
            "sequence_id": p["sequence_id"], "condition": p["condition"], "team_a": ta,
            "team_b": tb, "rank_a": rank_of[ta], "rank_b": rank_of[tb], "choice": "",
            "grade_a": "", "grade_b": "", "reviews": 0, "rt_choice_s": f"{rt:.4f}",
            "device_choice": "keys", "clip_onset_s": f"{onset:.4f}",
            "clip_onset_utc": _utc(t0, onset), "clip_duration_s": f"{dur:.4f}",
            "frames_expected": frames, "frames_shown": frames, "frames_dropped": 0,
            "flips": frames, "stimulus_file": f"videos/{p['sequence_id']}_{p['condition']}_"
                                              f"{proc['axis']}{p['level']:g}.mp4",
            "trial_start_utc": _utc(t0, start), "trial_end_utc": _utc(t0, clock), "run": 1,
            "simulated": 1, "speed": 1.0, "interruptions": 0,
            "procedure": proc["kind"] if main else "", "axis": proc["axis"] if main else "",
            "intensity": _fmt(p["level"]) if main else "",
            "distance": _fmt(round(abs(ref - p["level"]), 10)) if main else "",
            "stair_id": p["stair_id"] if main else "",
            "test_interval": _fmt(p["test_interval"]) if main else "",
            "response": str(int(resp)) if main else "", "estimate": _fmt(p["estimate"])
            if main else ""})
    return rows


def write_task_session(data_dir: str | Path, pid: str, study: dict, rows: list[dict],
                       meta: dict | None = None) -> Path:
    """Write ``DATA_DIR/<pid>/trials.csv`` (the session's columns, then the procedure's) and
    session.json with the study; never over an existing folder."""
    cols = [*defaults.SESSION_TRIAL_COLUMNS,
            *(c for c in TASK_COLUMNS if c not in defaults.SESSION_TRIAL_COLUMNS)]
    info = {"participant": pid, "status": "complete", "simulated": True, "study": study,
            **(meta or {})}
    return _write_session(Path(data_dir) / pid, rows, cols, info)


def simulate_task_sessions(data_dir: str | Path, n_participants: int, ranks: Ranks,
                           study: dict, observers, *, seed: int = defaults.SIM_SEED,
                           practice: int = 2, prefix: str = "sim",
                           procedures=None) -> list[Path]:
    """Sessions of a 2ifc / yesno study answered by simulated observers
    (:func:`task_observer`; ``observers``: one spec, or one per participant, cycled). Seeded:
    the same seed gives the same files.

    The method of constant stimuli is drawn here (:func:`constant_picks`). Staircases and
    QUEST+ choose each trial from the answers: ``procedures`` is the session's own procedure
    maker, ``procedures(study, sequences, seed, participant)`` -> an object with
    ``next_trial()`` (a pick with condition, sequence_id, level, distance, stair_id,
    test_interval; None when done), ``add_response(0/1)`` and ``estimate(stair_id)``
    (`vrc simulate` passes ``experiment.procedures.make_procedure``: the trials a lab session
    with these answers would show); it may serve the constant method too."""
    from analysis.study import procedure_of, task_of
    task, proc = task_of(study)["kind"], procedure_of(study)
    if task not in ("2ifc", "yesno") or proc is None:
        raise AnalysisError(f"the study's task is {task!r}: expected 2ifc or yesno with a "
                            f"[procedure] to simulate its observers")
    if proc.get("kind") != "constant" and procedures is None:
        raise AnalysisError(f"[procedure] kind = {proc.get('kind')!r}: staircases and QUEST+ "
                            f"choose trials from the answers: simulate them with vrc simulate "
                            f"or vrc session run --simulate --observer")
    if n_participants < 1:
        raise AnalysisError(f"--participants {n_participants}: expected at least 1")
    specs = [observers] if isinstance(observers, str) else list(observers)
    for i in range(n_participants):
        _refuse_existing(Path(data_dir) / f"{prefix}{i + 1:02d}")
    seqs = design(ranks)["sequence_id"].tolist()
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n_participants):
        pid, spec = f"{prefix}{i + 1:02d}", specs[i % len(specs)]
        obs = task_observer(spec, task)
        if procedures is None:
            picks, resp = _constant_session(study, seqs, obs, rng)
        else:
            picks, resp = adaptive_session(procedures(study, seqs, int(seed), pid), obs, rng)
        rows = task_rows(pid, study, picks, resp, ranks, rng, practice)
        meta = {"seed": int(seed), "observer": spec, "observer_model": asdict(obs),
                "ranks_source": ranks.source}
        if ranks.manifest_sha256 is not None:       # the set, as a lab session records it
            meta["stimuli"] = _stimuli_record(ranks)
        paths.append(write_task_session(data_dir, pid, study, rows, meta))
    return paths


def _constant_session(study: dict, seqs: list[str], obs, rng) -> tuple[list[dict], list[int]]:
    from analysis.study import task_of
    ref = float(task_of(study).get("reference", 1.0))
    picks = constant_picks(study, seqs, rng)
    dist = np.array([abs(ref - p["level"]) for p in picks])
    return picks, [int(r) for r in obs.respond(dist, rng)]


def adaptive_session(proc, obs, rng) -> tuple[list[dict], list[int]]:
    """Run a procedure to its end with a simulated observer answering each pick (one
    ``rng.random()`` per trial): the picks (as :func:`task_rows` takes them, with the running
    estimate after the answer) and the answers."""
    picks, resp = [], []
    while (pick := proc.next_trial()) is not None:
        r = int(rng.random() < float(obs.p_correct(pick.distance)))
        proc.add_response(r)
        picks.append({"condition": pick.condition, "sequence_id": pick.sequence_id,
                      "level": float(pick.level), "stair_id": pick.stair_id,
                      "test_interval": pick.test_interval,
                      "estimate": proc.estimate(pick.stair_id)})
        resp.append(r)
    return picks, resp
