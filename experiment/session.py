"""One participant's session: the paper's procedure, trial by trial, never losing an answer.

:func:`run_session` checks the stimulus set (every clip's sha256), creates (or, with ``resume``,
reopens) the participant folder, opens the PsychoPy window and runs: instructions -> practice
trials -> main trials (breaks every N) -> debrief questions -> end. Every trial's row is on disk
(fsync) before the next trial starts. Esc -> confirm -> status "aborted", files saved, window
closed; a later ``resume`` run shows the remaining trials in the same order (an interrupted trial
again). docs/session.md describes the files.
"""
from __future__ import annotations

import contextlib
import json
import os
import platform
import re
import socket
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from experiment import defaults
from experiment.design import Trial, apply_study, make_trials
from experiment.study import anchors, grade_range, simulated_condition_effect
from experiment.errors import SessionError
from experiment.stimset import (ClipChanged, StimulusSet, load_stimulus_set,
                                 manifest_content_sha256, read_clip)
from experiment.store import (RESERVE_BYTES, TEXT_COLUMNS, TRIAL_COLUMNS, SessionStore,
                              check_free_space, is_disk_full, session_bytes)
from formats.cells import escape_cell
from formats.ids import participant_id_problem
from formats.signals import SignalGuard


def _utc(ts: float | None = None) -> str:
    dt = datetime.now(timezone.utc) if ts is None else datetime.fromtimestamp(ts, timezone.utc)
    return dt.isoformat(timespec="milliseconds")


@dataclass
class SessionConfig:
    """Options of one run of `vrc session run` (see defaults.py for the meaning of each)."""

    stimuli: Path
    participant: str
    data_dir: Path = Path(defaults.DATA_DIR)
    seed: int = defaults.EXPERIMENT_SEED
    practice: int | None = None        # None: the set's study (paper: defaults.PRACTICE_TRIALS)
    break_every: int | None = None     # None: the set's study (paper: defaults.BREAK_EVERY)
    fullscreen: bool = defaults.FULLSCREEN
    window_size: tuple[int, int] = defaults.WINDOW_SIZE
    screen: int = defaults.SCREEN
    lang: str = defaults.LANG
    texts_dir: Path | None = None
    session: str = defaults.SESSION_LABEL
    resume: bool = False
    simulate: bool = False
    simulate_seed: int = defaults.SIM_SEED
    simulate_abort_at: int | None = None
    simulate_cancel_at: int | None = None
    speed: float = 1.0
    refresh_hz: float = defaults.REFRESH_HZ          # nominal rate where no vsync paces flips
    late_policy: str = defaults.LATE_POLICY
    observer: str | None = None     # --observer "weibull:..." (simulated 2ifc/yesno sessions)


@dataclass
class SessionResult:
    folder: Path
    status: str                 # complete | aborted
    run: int
    trials_this_run: int
    trials_done: int
    trials_planned: int
    lines: list[str] = field(default_factory=list)   # the summary for the experimenter


def _software() -> dict:
    from importlib import metadata
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for dist in ("virtual-robocup", "psychopy", "pyglet", "ffpyplayer", "av", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _check_config(cfg: SessionConfig) -> None:
    if not re.match(defaults.PARTICIPANT_PATTERN, cfg.participant or ""):
        raise SessionError(f"--participant {cfg.participant!r}: use letters and digits only "
                           f"(1-32 characters, e.g. P01); it names the data folder and the "
                           f"BIDS files")
    _check_id(cfg)
    if not cfg.speed > 0:
        raise SessionError(f"--speed must be > 0, got {cfg.speed}")
    if cfg.break_every is not None and cfg.break_every < 0:
        raise SessionError(f"--break-every must be 0 (no breaks) or more, got {cfg.break_every}")
    if cfg.observer is not None and not cfg.simulate:
        raise SessionError("--observer is for simulated sessions only (add --simulate)")
    if cfg.speed != 1.0 and not cfg.simulate:
        raise SessionError("--speed is for simulated sessions only (a participant must see the "
                           "clips at their own frame rate)")


def _check_id(cfg: SessionConfig) -> None:
    """A Windows reserved name, or a folder that differs only in case, is refused for a new
    session; a resume is refused only where the ID's own folder is missing but such a one is
    there (on macOS and Windows it would open the other participant's folder)."""
    if cfg.resume:
        try:
            if cfg.participant in os.listdir(cfg.data_dir):
                return
        except OSError:
            return                        # no data folder: "no data to resume" says it
    problem = participant_id_problem(cfg.data_dir, cfg.participant)
    if problem:
        raise SessionError(problem)


def _open_store(cfg: SessionConfig, sset: StimulusSet, plan: "TaskPlan | None" = None
                ) -> tuple[SessionStore, dict, list[Trial], list[str]]:
    """The participant folder and its session.json (new, or the one to resume).

    A new folder is checked here but only created by the caller (once the window is open), so
    a session that cannot open its window leaves nothing behind.
    """
    store = SessionStore(Path(cfg.data_dir) / cfg.participant)
    if not cfg.resume:
        if store.exists():
            raise SessionError(
                f"{store.folder}: participant {cfg.participant} already has data; nothing was "
                f"changed. Continue that session with --resume, or choose another participant ID")
        info, trials = _new_session(cfg, sset, plan)
        return store, info, trials, []
    if not store.exists():
        raise SessionError(f"{store.folder}: no data for participant {cfg.participant} to resume "
                           f"(leave out --resume to start a new session)")
    store.lock()          # held for the whole run: a second run on this folder is refused
    try:
        info, trials, notes = _reopen_session(cfg, sset, plan, store)
        return store, info, trials, notes
    except BaseException:
        store.unlock()
        raise


def _new_session(cfg: SessionConfig, sset: StimulusSet, plan: "TaskPlan | None"
                 ) -> tuple[dict, list[Trial]]:
    """A new session's session.json (not yet written) and its planned trials: the rating
    task's whole order; a 2ifc or yesno study's practice (the procedure chooses the rest)."""
    if plan is None:
        trials, pseed = make_trials(sset, cfg.participant, cfg.seed, cfg.practice)
        order = [t.to_dict() for t in trials]
    else:       # 2ifc, yesno: the practice here; the procedure chooses the main trials
        from experiment.design import participant_seed
        pseed = participant_seed(cfg.seed, cfg.participant)
        order = _task_practice(plan, sset, pseed, cfg.practice)
        trials = [Trial.from_dict(t) for t in order]
    info = _session_info(cfg, sset, trials, order, pseed)
    if plan is not None:
        handler = _task_handler(plan, info, None)
        info["n_main"] = int(handler.planned[1])
        info["n_trials"] = len(trials) + info["n_main"]
        info["procedure"] = {"kind": plan.proc["kind"], "axis": plan.proc["axis"],
                             "planned_main": [int(x) for x in handler.planned],
                             "conditions": plan.clips.groups,
                             "practice_rule": "default_rng([participant_seed, 1]): per "
                             "trial condition, sequence (integers), 2ifc interval "
                             "(random() < 0.5: first); level: the easiest"}
    return info, trials


def _session_info(cfg: SessionConfig, sset: StimulusSet, trials: list[Trial], order: list[dict],
                  pseed: int) -> dict:
    """session.json of a new session (docs/session.md): who, the seeds, the settings, the
    study, the stimulus set and the trial order."""
    return {
        "format": "vrc-session", "format_version": 1,
        "participant": cfg.participant, "session": cfg.session, "task": defaults.TASK,
        "status": "in_progress", "created_utc": _utc(), "end_utc": None,
        "experiment_seed": int(cfg.seed), "participant_seed": int(pseed),
        "seed_rule": "sha256('<experiment_seed>:<participant>')[:8] big-endian -> "
                     "numpy default_rng: practice = choice(pool, n, replace=False), "
                     "main = permutation(pool); pool = clips sorted by (sequence_id, condition)",
        "settings": {"practice": cfg.practice, "break_every": cfg.break_every,
                     "lang": cfg.lang, "ready_s": defaults.READY_S,
                     "grade_min": grade_range(sset.study)[0],
                     "grade_max": grade_range(sset.study)[1],
                     "max_reviews": defaults.MAX_REVIEWS},
        "study": sset.study,          # the design the analysis reads (docs/study.md)
        "stimuli": {"folder": str(sset.folder), "manifest_sha256": sset.manifest_sha256,
                    "content_sha256": manifest_content_sha256(sset.manifest),
                    "created": sset.manifest.get("created"),
                    "settings": sset.manifest.get("settings", {}),
                    "teams": sset.manifest.get("teams", []), "clips": len(sset.clips)},
        "n_trials": len(trials),
        "n_practice": sum(t.phase == "practice" for t in trials),
        "n_main": sum(t.phase == "main" for t in trials),
        "trial_order": order,
        "runs": [],
    }


def _reopen_session(cfg: SessionConfig, sset: StimulusSet, plan: "TaskPlan | None",
                    store: SessionStore) -> tuple[dict, list[Trial], list[str]]:
    """A session to resume (its folder locked): refused if complete or started with another
    set; runs that never closed are marked killed, the files repaired, the rows checked."""
    notes: list[str] = []
    info = store.read_session()
    if info.get("status") == "complete":
        raise SessionError(f"{store.session_path}: the session of {cfg.participant} is already "
                           f"complete; nothing to resume")
    if not _same_set(info.get("stimuli", {}), sset):
        raise SessionError(f"{Path(cfg.stimuli) / 'manifest.json'}: not the stimulus set this "
                           f"session started with ({info.get('stimuli', {}).get('folder')}); "
                           f"resume with that set")
    if cfg.seed != info["experiment_seed"] or cfg.practice != info["settings"]["practice"]:
        notes.append(f"--seed/--practice ignored on resume: the recorded order is used "
                     f"(seed {info['experiment_seed']}, {info['settings']['practice']} practice)")
    _close_killed_runs(info, store, notes)
    repaired = store.repair()
    if repaired:
        notes.append(repaired)
    order = info["trial_order"]
    if plan is not None:    # the main rows: as the procedure chose them (rebuild checks)
        n_prac = len(order)
        order = order + [{"trial": int(r["trial"]), "phase": "main",
                          "sequence_id": r["sequence_id"], "condition": r["condition"]}
                         for r in store.read_trials()
                         if r.get("phase") == "main" and str(r.get("trial", "")).isdigit()
                         and int(r["trial"]) > n_prac]
    store.check_rows(order)     # a repeated or foreign row: refused
    trials = [Trial.from_dict(t) for t in info["trial_order"]]
    return info, trials, notes


def _close_killed_runs(info: dict, store: SessionStore, notes: list[str]) -> None:
    """A run still "in_progress" never closed (crash, kill, power cut): it becomes "killed",
    with its trials counted from trials.csv."""
    per_run: dict[str, int] = {}
    for row in store.read_trials():
        per_run[str(row.get("run"))] = per_run.get(str(row.get("run")), 0) + 1
    for r in info.get("runs", []):
        if r.get("status") == "in_progress":
            r["status"] = "killed"
            r["trials_done"] = per_run.get(str(r.get("run")), 0)   # its rows in trials.csv
            notes.append(f"run {r['run']} ended without closing (crash, kill or power cut)")


def _same_set(recorded: dict, sset: StimulusSet) -> bool:
    """Is ``sset`` the set a session started with? Its content decides, not the manifest's
    ``created`` time: a rebuild that gives the same set is the same set."""
    if recorded.get("manifest_sha256") == sset.manifest_sha256:
        return True
    if recorded.get("content_sha256"):
        return recorded["content_sha256"] == manifest_content_sha256(sset.manifest)
    # session.json of an older version: put the recorded `created` into this manifest's bytes
    raw = (sset.folder / "manifest.json").read_bytes()
    old, new = recorded.get("created"), sset.manifest.get("created")
    if not (isinstance(old, str) and isinstance(new, str)):
        return False
    import hashlib
    swapped = raw.replace(json.dumps(new).encode(), json.dumps(old).encode(), 1)
    return hashlib.sha256(swapped).hexdigest() == recorded.get("manifest_sha256")


def _open_window(cfg: SessionConfig, sset: StimulusSet):
    """The window, its screen description for session.json, and how its flips are paced.

    The refresh rate is measured here (experiment.player.measure_refresh); a rate below twice
    the fastest clip's frame rate is refused before any folder is made.
    """
    import pyglet
    pyglet.options["shadow_window"] = False
    pyglet.options["debug_gl"] = False      # as PsychoPy means it to be (see experiment.screens)
    from psychopy import logging, visual
    logging.console.setLevel(logging.ERROR)
    # checkTiming=False: PsychoPy's start-up refresh check fails without vsync (Xvfb); the frame
    # rate is measured below and every clip's flips are logged instead.
    win = visual.Window(size=cfg.window_size, fullscr=cfg.fullscreen, screen=cfg.screen,
                        units="height", color=defaults.BACKGROUND, colorSpace="rgb",
                        allowGUI=not cfg.fullscreen, winType="pyglet", checkTiming=False)
    win.mouseVisible = False
    from experiment.player import check_rate, measure_refresh
    try:
        refresh = measure_refresh(win, cfg.refresh_hz)
        fastest = max(sset.clips, key=lambda c: c.fps)
        check_rate(refresh.hz, fastest.fps, f"{sset.folder / fastest.file}")
    except SessionError:
        win.close()
        raise
    rate = refresh.measured_hz
    try:
        from pyglet import gl
        renderer = gl.gl_info.get_renderer()
    except Exception:  # informative only
        renderer = None
    screen = {"size": [int(v) for v in win.size], "fullscreen": bool(cfg.fullscreen),
              "screen": cfg.screen, "frame_rate_hz": None if rate is None else round(rate, 3),
              "renderer": renderer, "display": os.environ.get("DISPLAY"),
              **refresh.to_dict(), "late_policy": cfg.late_policy}
    return win, screen, refresh


def _run_trial(display, trial: Trial, sset: StimulusSet, cfg: SessionConfig, run: int,
               n_phase: int, store: SessionStore, interrupts: "_Interrupts | None" = None) -> dict:
    """Show one trial; return its trials.csv row.

    Each viewing's flips go to frames.csv (fsync) as soon as that viewing ends, so the frame
    log of every trial with a row is complete even after a kill; the frames of a trial that was
    interrupted (no row in trials.csv for that trial and run) are kept as they are.
    """
    from experiment.player import summarize
    clip = sset.clip(trial.sequence_id, trial.condition)
    start_utc = _utc()
    display.interruptions = 0
    data = read_clip(clip)      # read once and hashed: the player shows these very bytes
    # decoded up to the first frame before the ready screen, so the clip's onset is on time
    display.load_clip(data, fps=clip.fps, frames=clip.frames, name=clip.file)
    display.ready(trial, total=n_phase)
    first, stats = None, None
    reviews = 0
    viewing = 0
    while True:
        log = display.play_clip(trial, viewing)
        with interrupts.held() if interrupts else contextlib.nullcontext():
            store.append_frames(_frame_rows(cfg, trial, run, viewing, log))
        if first is None:
            first, stats = log, summarize(log, display.last_player)
        if not display.ask_review(trial, reviews):
            break
        reviews += 1
        viewing += 1
    choice, rt_choice, dev_choice = display.ask_choice(trial)
    grade_a, rt_a, dev_a = display.ask_grade(trial, "A")
    grade_b, rt_b, dev_b = display.ask_grade(trial, "B")
    display.unload_clip()
    row = _presented_row(cfg, trial, run, display, clip, first, stats, start_utc)
    row.update({   # the 2ifc/yesno columns stay empty in the rating task
        "choice": choice, "grade_a": grade_a, "grade_b": grade_b, "reviews": reviews,
        "rt_choice_s": f"{rt_choice:.4f}", "rt_grade_a_s": f"{rt_a:.4f}",
        "rt_grade_b_s": f"{rt_b:.4f}", "device_choice": dev_choice, "device_grade_a": dev_a,
        "device_grade_b": dev_b})
    return row


# ---------------------------------------------------------------------------------------
# 2ifc and yesno studies: the procedure chooses the main trials (docs/session.md)
# ---------------------------------------------------------------------------------------
@dataclass
class TaskPlan:
    """A 2ifc or yesno study's task, procedure and the set's clips by level."""

    task: dict
    proc: dict
    clips: "LevelClips"
    study: dict                 # the study with the procedure conditions (LevelClips.procedure_study)
    observer: object = None     # the simulated participant's Weibull (--simulate)
    handler: object = None      # experiment.procedures.Procedure, made when the run starts

    @property
    def sequences(self) -> list[str]:
        return self.clips.sequences

    @property
    def max_main(self) -> int:
        return int(self.handler.planned[1]) if self.handler is not None else 0


def _task_plan(sset: StimulusSet, study: dict, cfg: SessionConfig) -> TaskPlan | None:
    """The plan of a 2ifc or yesno study (None: the rating task); refuses, in one line and
    before any window or folder, a set that cannot serve the task or lacks a level."""
    from experiment.procedures import (check_levels, default_observer, parse_observer,
                                       procedure_of, task_of)
    from experiment.stimset import LevelClips
    where = str(sset.folder / "manifest.json")
    task = task_of(study)
    if task["kind"] == "rating":
        if cfg.observer is not None:
            raise SessionError(f"--observer: {where}: the set's study is the rating task; "
                               "expected a set built from a 2ifc or yesno study")
        return None
    proc = procedure_of(study)
    if proc is None:
        raise SessionError(f"{where}: the study's [task] kind = {task['kind']!r} has no "
                           "[procedure]; expected a set built from a study with one")
    clips = LevelClips(sset, study, proc["axis"])
    levels = clips.levels()
    if task["kind"] == "2ifc":
        ref = float(task["reference"])
        for g, have in levels.items():
            if not any(abs(h - ref) < 1e-9 for h in have):
                raise SessionError(
                    f"{where}: the 2ifc task shows a reference clip at {proc['axis']} = {ref:g}, "
                    f"but condition {g} holds clips at {', '.join(f'{h:g}' for h in have) or 'none'}"
                    f"; expected a set with the reference level of every sequence")
    pstudy = clips.procedure_study(study)
    check_levels(pstudy, levels, where)
    observer = None
    if cfg.simulate:
        spec = cfg.observer or default_observer(task, proc)
        observer = parse_observer(spec, task["kind"])
    return TaskPlan(task=task, proc=proc, clips=clips, study=pstudy, observer=observer)


def _task_practice(plan: TaskPlan, sset: StimulusSet, pseed: int, n: int) -> list[dict]:
    """The practice trials of a 2ifc or yesno study, as
    :func:`experiment.procedures.practice_picks` draws them (the online server checks the
    page's practice against the same function)."""
    from experiment.procedures import practice_picks
    picks = practice_picks(plan.study, list(plan.clips.groups), list(plan.sequences), pseed, n)
    out = []
    for k, p in enumerate(picks, 1):
        c = plan.clips.clip(p["condition"], p["sequence_id"], p["level"])
        t = Trial(trial=k, phase="practice", phase_trial=k, sequence_id=p["sequence_id"],
                  condition=p["condition"], file=c.file, sha256=c.sha256, frames=c.frames,
                  team_a=c.team_a, team_b=c.team_b, rank_a=c.rank_a, rank_b=c.rank_b)
        out.append({**t.to_dict(), "intensity": p["level"], "test_interval": p["test_interval"]})
    return out


def _main_trial(plan: TaskPlan, pick, n_practice: int) -> Trial:
    c = plan.clips.clip(pick.condition, pick.sequence_id, pick.level)
    return Trial(trial=n_practice + pick.n, phase="main", phase_trial=pick.n,
                 sequence_id=pick.sequence_id, condition=pick.condition, file=c.file,
                 sha256=c.sha256, frames=c.frames, team_a=c.team_a, team_b=c.team_b,
                 rank_a=c.rank_a, rank_b=c.rank_b)


def _task_handler(plan: TaskPlan, info: dict, rows: list[dict] | None):
    """The procedure of this participant: new, or (``rows``: trials.csv on --resume) rebuilt
    from the answers written, so the next trial is the one an uninterrupted run would show."""
    from experiment.procedures import make_procedure, rebuild
    args = (plan.study, plan.sequences, info["experiment_seed"], info["participant"])
    return make_procedure(*args) if rows is None else rebuild(*args, rows)


def _presented_row(cfg: SessionConfig, trial: Trial, run: int, display, clip, first, stats,
                   start_utc: str) -> dict:
    """A trial row's columns that every task fills alike: the trial, the clip shown (``first``:
    its first viewing's flips, ``stats`` their summary) and the run; the rest empty."""
    from psychopy import core

    shown = stats.frames_shown if first else 0
    onset = first[0].t if first else float("nan")
    row = {c: "" for c in TRIAL_COLUMNS}
    row.update({
        "participant": cfg.participant, "session": cfg.session, "trial": trial.trial,
        "phase": trial.phase, "phase_trial": trial.phase_trial,
        "sequence_id": trial.sequence_id, "condition": trial.condition,
        "team_a": trial.team_a, "team_b": trial.team_b, "rank_a": trial.rank_a,
        "rank_b": trial.rank_b, "clip_onset_s": f"{onset - display.t0:.4f}",
        "clip_onset_utc": _utc(time.time() - (core.getTime() - onset)),
        "clip_duration_s": f"{stats.duration_s if first else 0.0:.4f}",
        "frames_expected": clip.frames, "frames_shown": shown,
        "frames_dropped": max(clip.frames - shown, 0), "flips": len(first or []),
        "stimulus_file": clip.file, "stimulus_sha256": clip.sha256,
        "trial_start_utc": start_utc, "trial_end_utc": _utc(), "run": run,
        "simulated": int(cfg.simulate), "speed": cfg.speed,
        "interruptions": display.interruptions,
        "frames_late": stats.frames_late if first else 0,
        "max_flip_interval_ms": f"{stats.max_flip_interval_ms if first else 0.0:.3f}",
        "refresh_hz": f"{display.refresh.hz:g}",
    })
    return row


def _frame_rows(cfg: SessionConfig, trial: Trial, run: int, viewing: int, log) -> list[dict]:
    t0 = log[0].t if log else 0.0
    return [{"participant": cfg.participant, "trial": trial.trial, "run": run,
             "viewing": viewing, "flip": i, "flip_time_s": f"{f.t - t0:.6f}",
             "pts_s": f"{f.pts:.6f}", "video_frame": f.frame,
             "new_frame": int(i == 0 or f.frame != log[i - 1].frame),
             "scheduled_frame": f.scheduled, "late": f.late} for i, f in enumerate(log)]


def _trials_of(remaining: list[Trial], plan: "TaskPlan | None", info: dict):
    """(trial, (level, test interval, pick)) in the order they are shown: the rating task's
    planned trials (spec None); a 2ifc or yesno study's practice, then the procedure's picks."""
    if plan is None:
        for t in remaining:
            yield t, None
        return
    extra = {int(t["trial"]): t for t in info["trial_order"]}
    for t in remaining:
        e = extra[t.trial]
        yield t, (float(e["intensity"]), e.get("test_interval"), None)
    n_practice = len(info["trial_order"])
    while (pick := plan.handler.next_trial()) is not None:
        yield _main_trial(plan, pick, n_practice), (pick.level, pick.test_interval, pick)


def _run_task_trial(display, trial: Trial, level: float, interval, plan: TaskPlan,
                    cfg: SessionConfig, run: int, n_phase: int, store: SessionStore,
                    interrupts: "_Interrupts | None" = None) -> tuple[dict, int]:
    """Show one 2ifc trial (the test and the reference clip in ``interval``'s order, a blank
    between) or yesno trial (the test clip); return its row (without the procedure's columns)
    and the response as the procedure takes it (2ifc: 1 = correct, yesno: 1 = "reduced")."""
    from experiment.player import summarize
    from experiment.procedures import question
    task = plan.task
    test = plan.clips.clip(trial.condition, trial.sequence_id, level)
    shown = [test]
    if task["kind"] == "2ifc":
        ref = plan.clips.clip(trial.condition, trial.sequence_id, task["reference"])
        shown = [test, ref] if int(interval) == 1 else [ref, test]
    start_utc = _utc()
    display.interruptions = 0
    data = [read_clip(c) for c in shown]   # read once and hashed: the player shows these bytes
    display.load_clip(data[0], fps=shown[0].fps, frames=shown[0].frames, name=shown[0].file)
    display.ready(trial, total=n_phase)
    stats = first = None
    for viewing, clip in enumerate(shown):
        if viewing:
            display.blank(task.get("blank_ms", 500), trial, during=lambda c=clip, d=data[viewing]:
                          display.load_clip(d, fps=c.fps, frames=c.frames, name=c.file))
        log = display.play_clip(trial, viewing)
        with interrupts.held() if interrupts else contextlib.nullcontext():
            store.append_frames(_frame_rows(cfg, trial, run, viewing, log))
        if clip is test:          # the row describes the test clip's presentation
            first, stats = log, summarize(log, display.last_player)
    display.unload_clip()
    distance = abs(float(task["reference"]) - float(level))
    info = {"distance": distance, "test_interval": interval}
    answer, rt, device = display.ask_answer(trial, task["kind"], question(task, cfg.lang), **info)
    conf = rt_conf = None
    if task.get("confidence"):
        conf, rt_conf, _ = display.ask_confidence(trial, int(task["confidence_points"]),
                                                  task=task["kind"], **info)
    response = int(answer != str(interval)) if task["kind"] == "2ifc" else int(answer == "reduced")
    row = _presented_row(cfg, trial, run, display, test, first, stats, start_utc)
    row.update({
        "reviews": 0,
        # practice rows: the level and answer, no procedure (rebuild skips them)
        "axis": plan.proc["axis"], "intensity": _num(level), "distance": _num(distance),
        "test_interval": "" if interval is None else int(interval), "response": response,
        "answer": answer, "rt_answer_s": f"{rt:.4f}", "device_answer": device,
        "confidence": "" if conf is None else conf,
        "rt_confidence_s": "" if rt_conf is None else f"{rt_conf:.4f}",
    })
    return row, response


def _num(v) -> str:
    from experiment.procedures.base import fmt
    return fmt(float(v))


def _psychopy_output(store: SessionStore, info: dict, run: int) -> Path:
    """PsychoPy's own ExperimentHandler files (wide csv + pickle) built from trials.csv."""
    from psychopy import data
    out = store.folder / defaults.PSYCHOPY_DIR
    out.mkdir(exist_ok=True)
    stem = out / f"{info['participant']}_{defaults.TASK}_run{run}"
    version = info["software"].get("virtual-robocup") or ""
    exp = data.ExperimentHandler(name="vrc-skill", version=version,
                                 extraInfo={"participant": info["participant"],
                                            "session": info["session"],
                                            "participant_seed": info["participant_seed"]},
                                 savePickle=False, saveWideText=False, autoLog=False,
                                 dataFileName=str(stem))
    for row in store.read_trials():
        for k in TRIAL_COLUMNS:      # a spreadsheet opens this file too: text cells escaped
            exp.addData(k, escape_cell(row[k]) if k in TEXT_COLUMNS else row[k])
        exp.nextEntry()
    exp.saveAsWideText(str(stem) + ".csv", delim=",", fileCollisionMethod="overwrite")
    exp.saveAsPickle(str(stem), fileCollisionMethod="overwrite")
    exp.abort()
    return stem


class _Interrupts(SignalGuard):
    """SIGTERM and Ctrl+C end the run as KeyboardInterrupt, but never inside a write.

    Inside ``with interrupts.held():`` (a trial's rows going to disk) a signal waits until the
    block ends. Once one interrupt has been raised, later signals are ignored, so that a
    repeated Ctrl+C or ``kill`` cannot cut the ending short (window closed, session.json,
    the BIDS and PsychoPy copies written). Installed only in the main thread
    (:class:`formats.signals.SignalGuard`).
    """

    def __init__(self):
        super().__init__(("SIGTERM", "SIGINT"), interrupt=KeyboardInterrupt)


#: SessionConfig field -> its `vrc session run` option, for the "to continue" command. The
#: simulated participant's one-off events (--simulate-abort-at, --simulate-cancel-at) are left
#: out: repeated, the resumed run would stop in the very trial it shows again.
_OPTIONS: tuple[tuple[str, str], ...] = (
    ("seed", "--seed"), ("practice", "--practice"), ("break_every", "--break-every"),
    ("window_size", "--window-size"), ("screen", "--screen"), ("lang", "--lang"),
    ("texts_dir", "--texts"), ("session", "--session"), ("simulate_seed", "--simulate-seed"),
    ("speed", "--speed"), ("refresh_hz", "--refresh-hz"), ("late_policy", "--late-policy"),
    ("observer", "--observer"),
)


def continue_command(cfg: SessionConfig) -> str:
    """The `vrc session run ... --resume` command that continues ``cfg``'s session: every
    option the run was given (as given, before the study filled in its values)."""
    import shlex
    base = SessionConfig(stimuli=cfg.stimuli, participant=cfg.participant)
    words = ["vrc", "session", "run", "--stimuli", str(cfg.stimuli),
             "--participant", cfg.participant, "--data", str(cfg.data_dir)]
    if not cfg.fullscreen:
        words.append("--windowed")
    if cfg.simulate:
        words.append("--simulate")
    for name, opt in _OPTIONS:
        value = getattr(cfg, name)
        if value is None or value == getattr(base, name):
            continue
        if name == "simulate_seed" and not cfg.simulate:
            continue
        if name == "window_size":
            value = f"{value[0]}x{value[1]}"
        words += [opt, f"{value:g}" if isinstance(value, float) else str(value)]
    return shlex.join(words + ["--resume"])


def _responder(cfg: SessionConfig, sset: StimulusSet, study: dict, plan=None):
    """Who answers: the simulated participant (--simulate) or the person at the computer."""
    if cfg.simulate:
        from experiment.responders import SimulatedModel, SimulatedParticipant
        gmin, gmax = grade_range(study)
        model = SimulatedModel(condition_effect=simulated_condition_effect(study),
                               grade_min=gmin, grade_max=gmax)
        return SimulatedParticipant(cfg.simulate_seed, sset.n_teams, cfg.speed, model=model,
                                    abort_at=cfg.simulate_abort_at,
                                    cancel_at=cfg.simulate_cancel_at,
                                    observer=plan.observer if plan is not None else None)
    from experiment.responders import HumanResponder
    return HumanResponder()


class StartupInterrupted(SessionError):
    """SIGTERM or Ctrl+C during the start-up check: one line, `vrc session run` exits 3."""


def _startup_interrupted(cfg: SessionConfig, interrupts: "_Interrupts", win,
                         store: SessionStore | None) -> StartupInterrupted:
    """Undo what the start-up made (window, a new folder without trials, the lock)."""
    interrupts.restore()
    if win is not None:
        try:
            win.close()
        except Exception:
            pass
    what = "no trial was changed" if cfg.resume else "nothing was kept"
    if store is not None:
        # a new folder is this run's once it holds the lock (made by store.create)
        if not cfg.resume and store.locked() and not store.discard_new():
            what = f"{store.folder} was kept"
        store.unlock()
    return StartupInterrupted(f"interrupted by {interrupts.signal_name or 'a signal'} during the "
                              f"start-up check, before the first trial; {what}. Run the same "
                              f"command again to start")


@dataclass
class _Run:
    """One run's state, filled as the run goes: the start-up check fills the set, the folder
    and the window; the trials and the ending update the counts and the status."""

    cfg: SessionConfig
    sset: StimulusSet | None = None
    texts: dict | None = None
    plan: TaskPlan | None = None
    store: SessionStore | None = None
    info: dict = field(default_factory=dict)
    trials: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    win: object = None
    screen: dict | None = None
    refresh: object = None
    study: dict | None = None
    responder: object = None
    display: object = None
    done: set = field(default_factory=set)        # trials done before this run
    remaining: list[Trial] = field(default_factory=list)
    upcoming: int | None = None                   # the first trial this run shows
    run: int = 0
    run_info: dict = field(default_factory=dict)
    debrief_done: bool = False
    status: str = "aborted"
    error: str | None = None
    stopped: str | None = None                    # why the run stopped early (one line)
    this_run: int = 0
    n_done: int = 0


def run_session(cfg: SessionConfig, log=print) -> SessionResult:
    """Run (or resume) one participant's session; see the module docstring."""
    _check_config(cfg)
    if cfg.texts_dir is None and cfg.lang not in defaults.LANGS:
        raise SessionError(f"--lang {cfg.lang!r}: texts exist for {', '.join(defaults.LANGS)}")
    given = cfg                    # the options as given, for the "to continue" command
    # SIGTERM and Ctrl+C from here on: during the start-up check (the clips' hashes, the
    # window) they give one line and exit 3 (nothing is written), later they save and quit.
    interrupts = _Interrupts()
    interrupts.install()
    s = _start_up(cfg, interrupts, log)
    # SIGTERM (e.g. `kill PID`, a shutdown) ends the run like Ctrl+C: saved, status aborted.
    # The start-up's guard stays installed: a second, uninstalled one would neither hold
    # signals during a trial's writes nor ignore them while the run is saved.
    _run_and_save(s, interrupts, log)
    return _summary(s, given, log)


def _start_up(cfg: SessionConfig, interrupts: "_Interrupts", log) -> _Run:
    """The start-up check: the set, the folder (new or reopened), the window and session.json
    with this run in it. A signal here undoes what was made (StartupInterrupted)."""
    s = _Run(cfg=cfg)
    try:
        _load_set_and_folder(s, log)
        _check_room_and_open_window(s)
        if not s.cfg.resume:
            try:
                with interrupts.held():        # a signal waits until the folder is whole
                    s.store.create()           # locked from here on
            except SessionError:
                s.win.close()
                raise
        _begin_run(s, log)
    except KeyboardInterrupt:
        raise _startup_interrupted(s.cfg, interrupts, s.win, s.store) from None
    except BaseException:
        interrupts.restore()
        raise
    return s


def _load_set_and_folder(s: _Run, log) -> None:
    """The stimulus set (every clip's sha256), the study's settings, the texts, the task's plan
    and the participant folder (on resume: locked)."""
    log(f"checking the stimulus set {s.cfg.stimuli} (sha256 of every clip) ...")
    s.sset = load_stimulus_set(s.cfg.stimuli)
    log(f"  {len(s.sset.clips)} clips ok")
    s.cfg = apply_study(s.cfg, s.sset.study)   # practice, breaks: the command line's, else the study's
    from experiment.screens import load_texts
    s.texts = load_texts(s.cfg.lang, s.cfg.texts_dir)
    s.plan = _task_plan(s.sset, s.sset.study, s.cfg)   # 2ifc, yesno: the levels are checked here
    s.store, s.info, s.trials, s.notes = _open_store(s.cfg, s.sset, s.plan)   # on resume: locked


def _check_room_and_open_window(s: _Run) -> None:
    """The procedure (rebuilt from the rows on --resume), the disk's room for the trials left,
    and the window; the folder's lock is released if any of them fails."""
    cfg, store, plan = s.cfg, s.store, s.plan
    try:
        n_left = len(s.trials) - (len(store.completed_trials()) if cfg.resume else 0)
        if plan is not None:
            plan.handler = _task_handler(plan, s.info, store.read_trials() if cfg.resume
                                         else None)
            n_left = max(n_left, 0) + (plan.max_main - plan.handler.done) * (
                2 if plan.task["kind"] == "2ifc" else 1)
        longest = max(s.sset.clips, key=lambda c: c.frames / c.fps)
        check_free_space(store.folder if cfg.resume else cfg.data_dir,
                         session_bytes(n_left, longest.frames, longest.fps),
                         f"a session of {n_left} trials")
        s.win, s.screen, s.refresh = _open_window(cfg, s.sset)
    except SessionError:
        store.unlock()
        raise
    except Exception as exc:
        store.unlock()
        raise SessionError(f"cannot open the PsychoPy window ({type(exc).__name__}: {exc}); on a "
                           f"machine without a screen use Xvfb (xvfb-run -a vrc session run ...)"
                           ) from None


def _begin_run(s: _Run, log) -> None:
    """This run's entry in session.json (written, with the disk's reserve behind it), the
    trials left to show and who answers them."""
    cfg, store, plan, info = s.cfg, s.store, s.plan, s.info
    info["screen"] = s.screen
    for n in s.notes:
        log(f"note: {n}")
    s.done = store.completed_trials()
    s.remaining = [t for t in s.trials if t.trial not in s.done]
    if plan is not None:
        pick = plan.handler.next_trial()
        s.upcoming = s.remaining[0].trial if s.remaining else (
            None if pick is None else len(s.trials) + pick.n)
    else:
        s.upcoming = s.remaining[0].trial if s.remaining else None
    s.run = len(info["runs"]) + 1
    s.run_info = {"run": s.run, "start_utc": _utc(), "end_utc": None, "status": "in_progress",
                  "host": socket.gethostname(), "pid": os.getpid(), "simulated": cfg.simulate,
                  "simulate_seed": cfg.simulate_seed if cfg.simulate else None,
                  "speed": cfg.speed, "lang": cfg.lang,
                  "texts": str(cfg.texts_dir) if cfg.texts_dir else "built-in",
                  "first_trial": s.upcoming, "observer": cfg.observer,
                  "trials_done": 0, "notes": s.notes, "screen": s.screen}
    if s.plan is not None and s.plan.observer is not None:     # the simulated function itself
        import dataclasses
        s.run_info["observer_model"] = dataclasses.asdict(s.plan.observer)
    info["runs"].append(s.run_info)
    info["status"] = "in_progress"
    info["software"] = _software()
    try:
        store.write_session(info)
        if not store.reserve(RESERVE_BYTES):
            raise OSError(28, "no room for the reserve")
    except OSError as exc:
        s.win.close()
        kept = "nothing was kept" if not cfg.resume and store.discard_new() else "nothing was lost"
        store.unlock()
        raise SessionError(f"{store.folder}: cannot write the session's files "
                           f"({exc.strerror or exc}); {kept}. Free some disk space and try "
                           f"again") from None
    s.study = info.get("study") or s.sset.study   # the design this session runs (docs/study.md)
    s.responder = _responder(cfg, s.sset, s.study, plan)
    log(f"participant {cfg.participant}: data in {store.folder} (run {s.run}; "
        f"{len(s.done)} of {info['n_trials']} trials done before)")


def _run_and_save(s: _Run, interrupts: "_Interrupts", log) -> None:
    """The run's screens and trials; however they end (done, Esc, Ctrl+C, SIGTERM, a changed
    clip, a full disk, a crash), the run is saved with its status (:func:`_save_run`)."""
    from experiment.screens import Abort
    s.status, s.error, s.this_run, s.stopped = "aborted", None, 0, None
    s.debrief_done = s.store.debrief_path.is_file()
    try:
        _show_session(s, interrupts, log)
        s.status = "complete"
    except Abort:
        s.status = "aborted"
    except KeyboardInterrupt:         # Ctrl+C in the terminal, or SIGTERM
        s.status = "aborted"
        s.run_info["notes"].append("interrupted from the terminal (Ctrl+C or SIGTERM)")
    except ClipChanged as exc:        # checked as the trial loaded it: stop, keep, resumable
        s.status, s.stopped = "aborted", str(exc)
        s.run_info["notes"].append(f"stopped: {exc}")
    except OSError as exc:
        if not is_disk_full(exc):
            s.status, s.error = "error", f"{type(exc).__name__}: {exc}"
            raise
        s.status = "aborted"
        s.stopped = (f"{getattr(exc, 'filename', None) or s.store.folder}: the disk is full "
                     f"({exc.strerror})")
        s.run_info["notes"].append(f"stopped: {s.stopped}")
    except BaseException as exc:      # a crash: record it, keep the data, re-raise
        s.status, s.error = "error", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        interrupts.ending()           # a second Ctrl+C or kill must not cut the saving short
        _save_run(s, log)
        interrupts.restore()


def _show_session(s: _Run, interrupts: "_Interrupts", log) -> None:
    """What the participant sees: the instructions (or the resume screen), the trials with
    their breaks, the debrief questions and the end screen."""
    from experiment.screens import Display
    from psychopy import logging as plog
    plog.LogFile(str(s.store.folder / "psychopy.log"), level=plog.WARNING, filemode="a")
    s.display = Display(s.win, s.texts, s.responder, s.sset.colours, s.cfg.speed,
                        refresh=s.refresh, late_policy=s.cfg.late_policy,
                        grades=grade_range(s.study), anchors=anchors(s.study, s.texts))
    _show_opening(s)
    for k, (trial, spec) in enumerate(_trials_of(s.remaining, s.plan, s.info)):
        _show_pause_before(s, k, trial)
        row = _show_trial(s, trial, spec, interrupts)
        with interrupts.held():       # on disk (fsync) before anything else happens
            s.store.append_trial(row)
        s.this_run += 1
        _log_trial(s, trial, row, log)
    if not s.debrief_done:
        _ask_debrief(s)
    s.display.text_screen("end", s.texts["end"], min_s=1.0)


def _show_opening(s: _Run) -> None:
    """The first run's instructions (the task's own in a 2ifc or yesno study); a later run's
    resume screen, where trials are left."""
    from experiment.screens import colour_name
    display, texts, info = s.display, s.texts, s.info
    n_main = info["n_main"]
    if s.run == 1 and s.plan is not None:
        from experiment.procedures import question
        display.text_screen("instructions", texts[f"instructions_{s.plan.task['kind']}"].format(
            question=question(s.plan.task, s.cfg.lang), n_practice=info["n_practice"],
            n_main=n_main), min_s=1.0)
    elif s.run == 1:
        display.text_screen("instructions", texts["instructions"].format(
            colour_a=colour_name(s.sset.colours["A"], texts),
            colour_b=colour_name(s.sset.colours["B"], texts),
            n_practice=info["n_practice"], n_main=n_main,
            clip_s=f"{max(c.frames / c.fps for c in s.sset.clips):.0f}"), min_s=1.0)
    elif s.upcoming is not None:
        display.text_screen("resume", texts["resume"].format(next=s.upcoming,
                                                             total=info["n_trials"]))


def _show_pause_before(s: _Run, k: int, trial: Trial) -> None:
    """The screen before the ``k``-th trial of this run, if any: the end of the practice, or a
    break every ``break_every`` main trials."""
    info, texts, n_main = s.info, s.texts, s.info["n_main"]
    if trial.phase == "main" and trial.phase_trial == 1 and info["n_practice"] and k > 0:
        s.display.text_screen("practice_done", texts["practice_done"].format(n=n_main))
    elif (trial.phase == "main" and s.cfg.break_every and k > 0 and trial.phase_trial > 1
          and (trial.phase_trial - 1) % s.cfg.break_every == 0):
        s.display.text_screen("break", texts["break"].format(done=trial.phase_trial - 1,
                                                             total=n_main), min_s=2.0)


def _show_trial(s: _Run, trial: Trial, spec, interrupts: "_Interrupts") -> dict:
    """One trial shown and answered; its trials.csv row (a procedure's trial: the procedure
    has learnt the answer and added its columns)."""
    info, plan = s.info, s.plan
    n_phase = info["n_main"] if trial.phase == "main" else info["n_practice"]
    if plan is None:
        return _run_trial(s.display, trial, s.sset, s.cfg, s.run, n_phase, s.store, interrupts)
    level, interval, pick = spec
    row, response = _run_task_trial(s.display, trial, level, interval, plan, s.cfg,
                                    s.run, n_phase, s.store, interrupts)
    if pick is not None:      # the procedure learns the answer, then its columns
        plan.handler.add_response(response)
        row.update(plan.handler.row_fields(pick, response))
    return row


def _log_trial(s: _Run, trial: Trial, row: dict, log) -> None:
    """The experimenter's line for a saved trial, and a warning for a short or late clip."""
    log(f"  trial {trial.trial}/{s.info['n_trials']} saved ({trial.phase}; frames shown "
        f"{row['frames_shown']}/{row['frames_expected']}, reviews {row['reviews']})")
    short = row["frames_shown"] < defaults.MIN_FRAME_SHARE * row["frames_expected"]
    if short and s.cfg.speed == 1:
        log(f"  warning: trial {trial.trial} showed only {row['frames_shown']} of "
            f"{row['frames_expected']} frames (busy or slow computer? see frames.csv)")
    if row["frames_late"] and s.cfg.speed == 1:
        log(f"  warning: trial {trial.trial}: {row['frames_late']} late flip(s) (a frame "
            f"not decoded in time was held; see frames.csv, `vrc session check-display`)")


def _ask_debrief(s: _Run) -> None:
    """The debrief questions, their answers written to the debrief file."""
    cfg, texts = s.cfg, s.texts
    s.display.text_screen("debrief_intro", texts["debrief_intro"])
    answers = []
    for qid in ("debrief_1", "debrief_2"):
        answer, rt = s.display.ask_text(qid, texts[qid])
        answers.append({"id": qid, "question": texts[qid], "answer": answer,
                        "rt_s": round(rt, 3)})
    s.store.write_debrief({"participant": cfg.participant, "session": cfg.session,
                           "lang": cfg.lang, "time_utc": _utc(),
                           "simulated": cfg.simulate, "answers": answers})


def _save_run(s: _Run, log) -> None:
    """The run's ending, whatever stopped it: the window closed, the status decided,
    session.json written (a full disk: its last version stays), the BIDS and PsychoPy copies
    made, the folder unlocked."""
    s.store.free_reserve()          # room for the status, even on a full disk
    _close_window(s)
    _decide_status(s)
    store, info = s.store, s.info
    s.run_info.update(end_utc=_utc(), status=s.status, trials_done=s.this_run, error=s.error)
    info["status"] = s.status
    info["end_utc"] = s.run_info["end_utc"]
    info["trials_done"] = s.n_done
    try:
        store.write_session(info)
    except OSError as exc:
        if not is_disk_full(exc) or s.error is not None:
            raise
        # session.json keeps its last version (this run "in_progress"): the next --resume
        # marks the run ended and counts its trials from trials.csv
        s.stopped = s.stopped or f"{store.session_path}: the disk is full ({exc.strerror})"
        log(f"warning: could not write {store.session_path} (disk full)")
    try:
        store.write_bids(s.cfg.participant, s.cfg.session,
                         kind=s.plan.task["kind"] if s.plan is not None else "rating")
        _psychopy_output(store, info, s.run)
    except Exception as exc:  # derived files: never let them hide the real outcome
        log(f"warning: could not write the BIDS/PsychoPy copies: {exc}")
    store.unlock()


def _close_window(s: _Run) -> None:
    """The clip's decoding stopped and the stimuli freed while their GL context exists, then
    the window closed."""
    if s.win is None:
        return
    import gc
    if s.display is not None:
        s.display.unload_clip()    # stop the clip's decoding thread
    s.display = None
    gc.collect()
    try:
        s.win.close()
    except Exception:
        pass


def _decide_status(s: _Run) -> None:
    """``complete`` only where every trial was done once (and the procedure has no trial
    left), never with extra rows; otherwise the status the run ended with."""
    s.n_done = len(s.store.completed_trials())
    n_rows = len(s.store.read_trials())
    plan = s.plan
    if plan is not None and plan.handler is not None:     # the main trials actually run
        s.trials = s.trials + [None] * plan.handler.done
        if plan.handler.next_trial() is not None:
            s.status = "aborted" if s.status == "complete" else s.status
    if s.status == "complete" and (s.n_done < len(s.trials) or n_rows != s.n_done):
        s.status = "aborted"        # complete = every trial once, never extra rows


def _summary(s: _Run, given: SessionConfig, log) -> SessionResult:
    """The experimenter's summary (logged) and the result; a run stopped by a changed clip or
    a full disk raises its one line for the CLI once everything is saved."""
    store, status, n_done = s.store, s.status, s.n_done
    files = [p.name for p in sorted(store.folder.iterdir()) if p.is_file()]
    n_total = len(s.trials) if status == "complete" else s.info["n_trials"]
    lines = [f"session {status}: participant {s.cfg.participant}, {n_done} of {n_total} trials "
             f"done ({s.this_run} in this run)",
             f"data: {store.folder}  ({', '.join(files)})"]
    if status != "complete":
        lines.append(f"to continue: {continue_command(given)}")
    for line in lines:
        log(line)
    if s.stopped:      # one line for the CLI (exit 2); everything above is saved
        raise SessionError(f"{s.stopped}; the session stopped after {n_done} of {n_total} "
                           f"trials (status aborted, every finished trial kept); fix that, then "
                           f"continue with --resume")
    return SessionResult(folder=store.folder, status=status, run=s.run,
                         trials_this_run=s.this_run, trials_done=n_done,
                         trials_planned=n_total, lines=lines)
