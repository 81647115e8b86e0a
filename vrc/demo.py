"""The whole study on the bundled logs: stimulus set -> simulated participants in the real
PsychoPy session -> analysis and report.

The paper's rating study (and any rating study file): one simulated participant in the real
window, seven more simulated observers (`vrc simulate`), the ANOVA and the skill correlation.
A 2ifc or yes/no study (``[task]``, ``[procedure]``): a small, fast set by default (320x180,
3 s sequences), then simulated observers of known thresholds (``--observer "weibull:..."``),
each through the real window with the study's procedure, and the psychometric fits: the
recovered thresholds printed beside the true ones.

Every step runs as its own ``vrc`` command (exactly what an experimenter would type) and reuses
finished work: the stimulus build resumes, a complete session is kept, existing simulated
observers are kept, so a second run re-renders nothing that is unchanged.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A 2ifc / yes-no study's demo set unless --resolution / --cycles say otherwise: small and fast
TASK_RESOLUTION = "320x180"
TASK_CYCLES = 30
#: Its practice trials per session (the study's own count with --practice)
TASK_PRACTICE = 2
#: Its observers' thresholds: spread over this share of the largest distance from the reference
TASK_THRESHOLDS = (0.2, 0.5)


def _vrc(*args: str) -> list[str]:
    return [sys.executable, "-m", "vrc", *args]


def _num(x, fmt: str) -> str:
    return "n/a" if x is None or x != x else format(x, fmt)


def _session_info(folder: Path) -> dict | None:
    f = folder / "session.json"
    if not f.exists():
        return None
    try:
        info = json.loads(f.read_text())
    except (OSError, ValueError):
        return {"status": "unreadable"}
    return info if isinstance(info, dict) else {"status": "unreadable"}


def _session_status(folder: Path) -> str | None:
    info = _session_info(folder)
    return None if info is None else info.get("status")


@dataclass
class Steps:
    """The demo's steps: each a ``vrc`` command, timed; a failed one ends the demo."""

    times: dict = field(default_factory=dict)

    def run(self, name: str, cmd: list[str]) -> None:
        print(f"\n== {name} ==\n$ vrc {' '.join(cmd[3:])}", flush=True)
        t = time.perf_counter()
        rc = subprocess.call(cmd)
        self.times[name] = time.perf_counter() - t
        if rc != 0:
            raise SystemExit(f"vrc demo: step '{name}' failed (exit {rc}); see the messages above")

    def kept(self, name: str, what: str) -> None:
        print(f"\n== {name} ==\nkept: {what}")
        self.times[name] = 0.0


@dataclass
class Plan:
    """What the demo makes of a study file (None: the paper's study)."""

    study: Path | None
    label: str
    task: dict | None = None          # the study's [task] and [procedure] (2ifc / yesno)
    procedure: dict | None = None


def plan_of(study: Path | None) -> Plan:
    """Read the study file (a bad one: one line now, before anything is built)."""
    if study is None:
        return Plan(None, "48 clips")
    from stimuli.stimset.build import required_levels
    from stimuli.stimset.study import load_study
    st = load_study(study)
    label = f"{len(st.conditions)} conditions: {', '.join(st.names)}"
    if st.procedure is None or (st.task or {}).get("kind", "rating") == "rating":
        return Plan(study, label)
    levels = ", ".join(f"{x:g}" for x in required_levels(st))
    label = (f"{len(st.conditions)} condition{'s' * (len(st.conditions) > 1)}: "
             f"{', '.join(st.names)}, at {st.procedure['axis']} {levels}")
    return Plan(study, label, dict(st.task), dict(st.procedure))


def observer_specs(task: dict, procedure: dict, n: int) -> list[str]:
    """``n`` observers whose thresholds spread evenly over :data:`TASK_THRESHOLDS` of the
    largest distance from the reference (0.2, 0.35, 0.5 on detail 0 ... 1); slope 3, lapse
    0.02 (yes/no: false-alarm rate 0.05)."""
    far = max(abs(float(task["reference"]) - float(x)) for x in procedure["levels"])
    lo, hi = TASK_THRESHOLDS
    shares = [lo + (hi - lo) * k / (n - 1) for k in range(n)] if n > 1 else [(lo + hi) / 2]
    extra = ",guess=0.05" if task["kind"] == "yesno" else ""
    return [f"weibull:threshold={round(far * s, 4):g},slope=3,lapse=0.02{extra}"
            for s in shares]


def check_observers(plan: Plan, specs: list[str] | None) -> None:
    """``--observer`` specs: only for a 2ifc / yes-no study, each a psychometric function
    (one line naming the bad one, before anything is built)."""
    if not specs:
        return
    from experiment.errors import SessionError
    from experiment.procedures import parse_observer
    if plan.task is None:
        raise SessionError("--observer: the study is a rating study; expected a 2ifc or yesno "
                           "study (--study FILE with a [task] and a [procedure])")
    for spec in specs:
        parse_observer(spec, plan.task["kind"])


def build_step(steps: Steps, plan: Plan, logs, stim: Path, jobs: int | None,
               resolution: str | None, cycles: int | None) -> None:
    build = ["stimuli", "build", *map(str, logs), "--out", str(stim)]
    if plan.study is not None:
        build += ["--study", str(plan.study)]
    small = plan.task is not None
    res = resolution or (TASK_RESOLUTION if small else "1280x720")
    build += ["--resolution", res]
    cyc = cycles or (TASK_CYCLES if small else None)
    if cyc:
        build += ["--cycles", str(cyc)]
    if jobs:
        build += ["--jobs", str(jobs)]
    if small and not (resolution and cycles):
        print(f"\na small, fast set for the demo: {res}, {cyc / 10:g} s sequences (give "
              "--resolution and --cycles for the study's own)")
    steps.run(f"1. stimulus set ({plan.label})", _vrc(*build))


def run_demo(out: Path, *, logs: list[Path], participant: str = "P01",
             observers: int | None = None, speed: float = 10.0, jobs: int | None = None,
             resolution: str | None = None, study: Path | None = None,
             cycles: int | None = None, observer: list[str] | None = None,
             practice: int | None = None) -> int:
    """Run the demo into ``out`` (``stimuli/``, ``sessions/``, ``report/``); print the results."""
    out = Path(out)
    plan = plan_of(study)
    check_observers(plan, observer)
    stim, sessions, report = out / "stimuli", out / "sessions", out / "report"
    steps = Steps()
    build_step(steps, plan, logs, stim, jobs, resolution, cycles)
    if plan.task is None:
        rating_sessions(steps, stim, sessions, participant, observers or 8, speed)
    else:
        specs = observer or observer_specs(plan.task, plan.procedure, observers or 3)
        task_sessions(steps, stim, sessions, specs, speed,
                      TASK_PRACTICE if practice is None else practice)
    steps.run("4. analysis and report" if plan.task is None else "3. analysis and report",
              _vrc("analyze", str(sessions), "--stimuli", str(stim), "--out", str(report)))
    res = json.loads((report / "results.json").read_text())
    print(f"\n== {'5' if plan.task is None else '4'}. results ==")
    print(f"stimulus set : {stim}  (manifest.json, videos/, contact_sheet.png)")
    print(f"report       : {report / 'report.html'}  (and report.md, results.json, figures)")
    if plan.task is None:
        print_rating_results(res, sessions, participant, (observers or 8) - 1, study)
    else:
        print_task_results(res, sessions, plan)
    print("\nstep times: " + "; ".join(f"{k}: {v:.0f} s" for k, v in steps.times.items()))
    return 0


# -- the rating task (the paper's) ------------------------------------------------------
def rating_sessions(steps: Steps, stim: Path, sessions: Path, participant: str,
                    observers: int, speed: float) -> None:
    """One simulated participant in the real window, then simulated observers to ``observers``."""
    name = "2. simulated participant in the PsychoPy session"
    status = _session_status(sessions / participant)
    if status == "complete":
        steps.kept(name, f"{sessions / participant} is complete")
    else:
        cmd = ["session", "run", "--stimuli", str(stim), "--participant", participant,
               "--data", str(sessions), "--simulate", "--speed", str(speed), "--windowed"]
        if status is not None:
            cmd.append("--resume")
        from stimuli.xdisplay import x_display

        with x_display():
            steps.run(name, _vrc(*cmd))
    others = observers - 1
    have = sorted(p.name for p in sessions.glob("sim*") if (p / "trials.csv").exists())
    if len(have) >= others:
        steps.kept("3. simulated observers", f"{len(have)} simulated observers in {sessions}")
        return
    for p in have:  # an incomplete earlier set is replaced as a whole (simulated data only)
        shutil.rmtree(sessions / p)
    steps.run("3. simulated observers", _vrc("simulate", str(sessions), "--participants",
                                             str(others), "--stimuli", str(stim)))


def print_rating_results(res: dict, sessions: Path, participant: str, others: int,
                         study: Path | None) -> None:
    from analysis.report import apa_anova

    print(f"session data : {sessions}  ({participant} ran through the real PsychoPy window; "
          f"{others} more simulated observers)")
    paper_note = "   (paper: F(3, 21) = 3.28, p = .041)" if study is None else ""
    print(f"ANOVA        : {apa_anova(res['anova'])}{paper_note}")
    c = res["correlation"]
    print(f"skill        : r = {_num(c['r'], '.2f')}, p = {_num(c['p'], '.2g')}, n = {c['n']}; "
          f"rm_corr r = {_num(res['rm_corr']['r'], '.2f')}   (paper: r = .51, p < .0001)")
    print(f"higher-ranked team graded higher: {_num(res['higher_ranked_higher_grade'], '.1%')} "
          f"(ties {_num(res['ties'], '.1%')}); forced choice named it: "
          f"{_num(res['choice_agrees_with_rank'], '.1%')}   (paper: 75.1 %)")


# -- 2ifc and yes/no studies --------------------------------------------------------------
def task_sessions(steps: Steps, stim: Path, sessions: Path, specs: list[str], speed: float,
                  practice: int) -> None:
    """Observer k (``P01``, ``P02``, ...) through the real window with ``specs[k]``; a complete
    session is kept, an interrupted one resumed."""
    from stimuli.xdisplay import x_display

    with x_display():
        for k, spec in enumerate(specs, start=1):
            pid = f"P{k:02d}"
            name = f"2.{k} simulated observer {pid} ({spec}) in the PsychoPy session"
            status = _session_status(sessions / pid)
            if status == "complete":
                steps.kept(name, f"{sessions / pid} is complete")
                continue
            cmd = ["session", "run", "--stimuli", str(stim), "--participant", pid, "--data",
                   str(sessions), "--simulate", "--observer", spec, "--speed", str(speed),
                   "--windowed", "--practice", str(practice)]
            if status is not None:
                cmd.append("--resume")
            steps.run(name, _vrc(*cmd))


def true_threshold(folder: Path) -> float | None:
    """The threshold of the observer that answered a simulated session (its last run's
    ``--observer``, recorded in session.json)."""
    from experiment.procedures import parse_observer
    info = _session_info(folder) or {}
    for run in reversed(info.get("runs") or []):
        spec = run.get("observer") if isinstance(run, dict) else None
        if spec:
            return parse_observer(spec).threshold
    return None


def _quest_estimate(res: dict, participant: str, condition: str) -> float | None:
    """QUEST+'s final posterior estimate of a participant's condition (results.json)."""
    for q in ((res.get("quest_plus") or {}).get(participant) or {}).values():
        if q.get("condition") == condition and q.get("estimate") is not None:
            return float(q["estimate"])
    return None


def print_task_results(res: dict, sessions: Path, plan: Plan) -> None:
    """Each observer's true threshold beside the recovered one (psignifit, results.json's
    ``psychometric``) and, for QUEST+, the procedure's own final estimate."""
    axis, ref = plan.procedure["axis"], float(plan.task["reference"])
    print(f"session data : {sessions}  (simulated observers of known thresholds, each through "
          f"the real PsychoPy window)")
    print(f"thresholds   : distances |{ref:g} - {axis}| at psignifit's threshold "
          f"({'75 % correct' if plan.task['kind'] == '2ifc' else 'halfway up P(reduced)'})")
    fits, failed = res.get("psychometric") or {}, res.get("psychometric_failed") or {}
    covered = n = 0
    for p in sorted(set(fits) | set(failed)):
        true = true_threshold(sessions / p)
        for c in sorted(set(fits.get(p, {})) | set(failed.get(p, {}))):
            f = fits.get(p, {}).get(c)
            t = (f or {}).get("true_threshold", true)
            est = _quest_estimate(res, p, c)
            text = f"  {p} {c}: true {_num(t, '.3f')}, "
            if f is None:
                text += f"no fit ({failed[p][c]})"
            else:
                hit = t is not None and f["ci_low"] <= t <= f["ci_high"]
                n, covered = n + (t is not None), covered + hit
                text += (f"recovered {f['threshold']:.3f} (95 % CI {f['ci_low']:.3f}-"
                         f"{f['ci_high']:.3f}, {f['n_trials']} trials)")
                text += "" if t is None else ": covered" if hit else ": NOT covered"
            print(text + ("" if est is None else f"; QUEST+ estimate {est:.3f}"))
    if n:
        print(f"recovery     : {covered} of {n} 95 % intervals cover the true threshold")
    if res.get("sdt"):
        print("detection    : d' and c per observer (every reduced level pooled; results.json sdt)")
    for p, cells in sorted((res.get("sdt") or {}).items()):
        for c, s in cells.items():
            print(f"  {p} {c}: d' = {_num(s.get('d_prime'), '.2f')}, c = {_num(s.get('c'), '.2f')}"
                  f" (hits {_num(s.get('hits'), '.2f')}, false alarms "
                  f"{_num(s.get('false_alarms'), '.2f')})")
