"""The whole study on the bundled logs: stimulus set -> one simulated participant in the real
PsychoPy session -> seven more simulated observers -> analysis and report.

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
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _vrc(*args: str) -> list[str]:
    return [sys.executable, "-m", "vrc", *args]


def _num(x, fmt: str) -> str:
    return "n/a" if x is None or x != x else format(x, fmt)


def _session_status(folder: Path) -> str | None:
    f = folder / "session.json"
    if not f.exists():
        return None
    try:
        return json.loads(f.read_text()).get("status")
    except (OSError, ValueError):
        return "unreadable"


def run_demo(out: Path, *, logs: list[Path], participant: str = "P01", observers: int = 8,
             speed: float = 10.0, jobs: int | None = None, resolution: str = "1280x720",
             study: Path | None = None) -> int:
    out = Path(out)
    if study is not None:           # a bad study file: one line now, before anything is built
        from stimuli.stimset.study import load_study
        st = load_study(study)
        label = f"{len(st.conditions)} conditions: {', '.join(st.names)}"
    else:
        label = "48 clips"
    stim, sessions, report = out / "stimuli", out / "sessions", out / "report"
    times: dict[str, float] = {}

    def step(name, cmd):
        print(f"\n== {name} ==\n$ vrc {' '.join(cmd[3:])}", flush=True)
        t = time.perf_counter()
        rc = subprocess.call(cmd)
        times[name] = time.perf_counter() - t
        if rc != 0:
            raise SystemExit(f"vrc demo: step '{name}' failed (exit {rc}); see the messages above")

    build = ["stimuli", "build", *map(str, logs), "--out", str(stim), "--resolution", resolution]
    if study is not None:
        build += ["--study", str(study)]
    if jobs:
        build += ["--jobs", str(jobs)]
    step(f"1. stimulus set ({label})", _vrc(*build))

    status = _session_status(sessions / participant)
    if status == "complete":
        print(f"\n== 2. simulated participant ==\nkept: {sessions / participant} is complete")
        times["2. simulated participant in the PsychoPy session"] = 0.0
    else:
        cmd = ["session", "run", "--stimuli", str(stim), "--participant", participant,
               "--data", str(sessions), "--simulate", "--speed", str(speed), "--windowed"]
        if status is not None:
            cmd.append("--resume")
        from stimuli.xdisplay import x_display

        with x_display():
            step("2. simulated participant in the PsychoPy session", _vrc(*cmd))

    others = observers - 1
    have = sorted(p.name for p in sessions.glob("sim*") if (p / "trials.csv").exists())
    if len(have) >= others:
        print(f"\n== 3. simulated observers ==\nkept: {len(have)} simulated observers in {sessions}")
        times["3. simulated observers"] = 0.0
    else:
        for p in have:  # an incomplete earlier set is replaced as a whole (simulated data only)
            shutil.rmtree(sessions / p)
        step("3. simulated observers", _vrc("simulate", str(sessions), "--participants", str(others),
                                             "--stimuli", str(stim)))

    step("4. analysis and report", _vrc("analyze", str(sessions), "--stimuli", str(stim), "--out", str(report)))

    res = json.loads((report / "results.json").read_text())
    a = res["anova"]
    print("\n== 5. results ==")
    print(f"stimulus set : {stim}  (manifest.json, videos/, contact_sheet.png)")
    print(f"session data : {sessions}  ({participant} ran through the real PsychoPy window; "
          f"{others} more simulated observers)")
    print(f"report       : {report / 'report.html'}  (and report.md, results.json, figures)")
    from analysis.report import apa_anova

    paper_note = "   (paper: F(3, 21) = 3.28, p = .041)" if study is None else ""
    print(f"ANOVA        : {apa_anova(a)}{paper_note}")
    c = res["correlation"]
    print(f"skill        : r = {_num(c['r'], '.2f')}, p = {_num(c['p'], '.2g')}, n = {c['n']}; "
          f"rm_corr r = {_num(res['rm_corr']['r'], '.2f')}   (paper: r = .51, p < .0001)")
    print(f"higher-ranked team graded higher: {_num(res['higher_ranked_higher_grade'], '.1%')} "
          f"(ties {_num(res['ties'], '.1%')}); forced choice named it: "
          f"{_num(res['choice_agrees_with_rank'], '.1%')}   (paper: 75.1 %)")
    print("\nstep times: " + "; ".join(f"{k}: {v:.0f} s" for k, v in times.items()))
    return 0
