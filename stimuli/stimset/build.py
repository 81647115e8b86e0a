"""The build: logs -> selected attack sequences -> animated clips per condition -> one folder.

:func:`build_stimulus_set` writes into ``DIR``::

    videos/<sequence_id>_<condition>.mp4   H.264 yuv420p, 20 fps, 2 frames per cycle
    videos/<sequence_id>_<condition>.wav   (optional) synthesised kick sounds
    videos/<sequence_id>_<condition>_sound.mp4   (optional) the video with that sound muxed in
    teams.csv        the standings (team, rank, games, wins, ..., goals_for, goals_against)
    selection.csv    the selected sequences with every selection column
    contact_sheet.png   one thumbnail (the middle frame) per clip
    manifest.json    everything a session and a reader need (docs/manifest.md); written LAST
    .build/          per-clip records (hashes, the settings they were made with) and thumbnails

Resuming: a build on an existing DIR first removes its manifest (so an interrupted build never
leaves one that claims missing clips), then keeps every clip whose record matches the current
settings and whose file still has the recorded hash; only the rest is rendered. Clips are
encoded to ``*.part`` files and renamed when complete.

Executors (:mod:`stimuli.stimset.executors`): in this process (``jobs=1``), a local process
pool (``jobs=N``), or a Dask distributed cluster (``executor="dask://HOST:PORT"``).
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

from stimuli.digest import sha256_file
from stimuli.errors import StimuliError
from stimuli.files import writable_error
from stimuli.attacks.windows import check_cycles
from stimuli.stimset import manifest as M
from stimuli.stimset.clip import ClipJob
from stimuli.stimset.executors import default_jobs, run_dask, run_pool, run_serial
from stimuli.stimset.sheet import contact_sheet
from stimuli.stimset.software import software_versions
from stimuli.stimset.study import (STUDY_FILE, Study, animation_of, check_study, load_study,
                                   paper_study, parse_resolution, study_toml)


def _check_writable(out: Path) -> None:
    """Fail early on an output folder that cannot be written; leave nothing behind (the set's
    sub-folders are made only once the inputs are checked)."""
    exc = writable_error(out)
    if exc is not None:
        raise StimuliError(f"{out}: the output folder is not writable "
                           f"({exc.strerror or exc})") from exc


def _check_log(p: Path) -> None:
    if p.is_dir():
        raise StimuliError(f"{p}: is a directory; expected a game log file (.rcg or .rcg.gz)")
    if not p.exists():
        raise StimuliError(f"{p}: no such log file")
    if not p.is_file():
        raise StimuliError(f"{p}: not a regular file; expected a game log file (.rcg or .rcg.gz)")


def _make_folders(out: Path) -> None:
    try:
        (out / "videos").mkdir(parents=True, exist_ok=True)
        (out / M.STATE_DIR / "thumbs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StimuliError(f"{out}: cannot create the set's folders "
                           f"({exc.strerror or exc})") from exc


def _load_record(out: Path, job: ClipJob, key: str) -> dict | None:
    """The record of a finished clip that is still valid, else None."""
    path = out / M.STATE_DIR / f"{job.name}.json"
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if rec.get("key") != key:
        return None
    files = [(rec.get("file"), rec.get("sha256"))]
    snd = rec.get("sound") or {}
    if job.sound and not snd:
        return None
    if job.mux_sound and "video" not in snd:
        return None
    if snd:
        files.append((snd.get("file"), snd.get("sha256")))
        if "video" in snd:
            files.append((snd.get("video"), snd.get("video_sha256")))
    for f, sha in files:
        p = out / str(f)
        if not f or not p.is_file() or sha256_file(p) != sha:
            return None
    return rec


def _check_player_cameras(st: Study, table, games: dict, cycles: int) -> None:
    """A condition seen through a player's eyes (``player:ID``) needs that player on the field
    in every sequence: checked before anything is rendered, not clip by clip."""
    from stimuli.animation.timeline import build_timeline
    from stimuli.render.camera import parse as parse_camera
    for cond in st.conditions:
        spec = st.camera_of(cond)
        kind, arg = parse_camera(spec)
        if kind != "player":
            continue
        for row in table.itertuples(index=False):
            start = int(row.start_cycle)
            players = [str(p) for p in build_timeline(games[row.log], start, cycles).players]
            if arg not in players:
                raise StimuliError(
                    f"condition {cond.name!r}, camera {spec!r}: no player {arg!r} in sequence "
                    f"{row.sequence_id} ({row.log}, cycles {start}..{start + cycles - 1}; "
                    f"players there: {', '.join(players)})")


def resolve_study(study=None, *, cycles=None, resolution=None, camera=None, fps=None,
                  antialias=None, preset=None, crf=None, sound=None, mux_sound=None,
                  conditions=None, per_pair=None) -> Study:
    """The study a build makes: ``study`` (a :class:`Study`, a study file's path, or None for
    the paper's) with every given setting replacing the study's; checked.

    ``fps`` and ``camera`` replace the study's [render] defaults (a condition with its own
    keeps it); ``conditions`` keeps only the named conditions, in the study's order.
    """
    if study is None:
        base = paper_study()
    elif isinstance(study, Study):
        base = study
    else:
        base = load_study(study)
    over = {k: v for k, v in dict(cycles=cycles, resolution=resolution, camera=camera, fps=fps,
                                    antialias=antialias, preset=preset, crf=crf, sound=sound,
                                    mux_sound=mux_sound, per_pair=per_pair).items()
            if v is not None}
    if "crf" in over and not isinstance(over["crf"], bool):
        try:
            over["crf"] = int(over["crf"])
        except (TypeError, ValueError):
            raise StimuliError(f"crf {over['crf']!r}: expected 0 (lossless) ... 51") from None
    if "cycles" in over:
        over["cycles"] = check_cycles(over["cycles"])
    if "resolution" in over:
        over["resolution"] = parse_resolution(over["resolution"])
    s = replace(base, **over)
    if s.mux_sound:
        s = replace(s, sound=True)
    if conditions is not None:
        names = list(conditions)
        bad = [c for c in names if c not in s.names]
        if bad or not names:
            raise StimuliError(f"conditions {bad or names}: expected some of {', '.join(s.names)}")
        s = replace(s, conditions=tuple(c for c in s.conditions if c.name in names))
    return check_study(s)


def build_stimulus_set(logs, out_dir, *, study=None, cycles: int | None = None, resolution=None,
                       jobs: int | None = None, camera: str | None = None,
                       fps: int | None = None, progress: bool = True,
                       executor: str | None = None, antialias: str | None = None,
                       preset: str | None = None, crf: int | None = None,
                       sound: bool | None = None, mux_sound: bool | None = None,
                       conditions=None) -> dict:
    """Select, animate, render and encode a whole stimulus set; return its manifest.

    Parameters
    ----------
    logs : paths of game logs (.rcg / .rcg.gz).
    out_dir : the set's folder (created; an existing set there is resumed).
    study : a :class:`~stimuli.stimset.study.Study` or the path of a study file (default: the
        paper's study). The settings below, where given, replace the study's.
    cycles : sequence length in simulation cycles (200 = 20 s = 400 frames at 20 fps).
    resolution : (width, height) or 'WxH'.
    jobs : clips made at once by local worker processes (default
        :func:`~stimuli.stimset.executors.default_jobs`; 1 renders in this process, its
        encoder running beside it in its own process).
    camera : camera specification (see :mod:`stimuli.render.camera`).
    fps : clip frames per second (the 20 Hz motion sampled at k / fps; default 20).
    progress : show a progress bar.
    executor : ``'dask://HOST:PORT'`` to send the clip jobs to a Dask cluster.
    antialias, preset, crf : rendering and encoding quality.
    sound : also write a kick-sound WAV per clip; ``mux_sound``: and a video copy with it.
    conditions : names of the study's conditions to build (default all).
    """
    from stimuli.attacks import select_sequences

    st = resolve_study(study, cycles=cycles, resolution=resolution, camera=camera, fps=fps,
                       antialias=antialias, preset=preset, crf=crf, sound=sound,
                       mux_sound=mux_sound, conditions=conditions)
    cycles, (width, height), camera = st.cycles, st.resolution, st.camera
    antialias, preset, crf, sound, mux_sound = (st.antialias, st.preset, st.crf, st.sound,
                                                st.mux_sound)
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 1:
        raise StimuliError(f"--jobs {jobs}: expected at least 1")
    logs = [Path(p) for p in logs]
    if not logs:
        raise StimuliError("no logs given: expected at least one game log")
    for p in logs:
        _check_log(p)
    names = [p.name for p in logs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise StimuliError(f"the same log file name is given twice: {', '.join(dup)}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StimuliError(f"{out}: exists and is not a folder")
    _check_writable(out)

    from stimuli.rcg import read_game
    games = {p.name: read_game(p) for p in logs}
    selection = select_sequences(list(games.values()), cycles=cycles, per_pair=st.per_pair)
    if selection.warnings:
        raise StimuliError("the logs do not give a complete set of sequences:\n  "
                           + "\n  ".join(selection.warnings))
    table = selection.table
    if not len(table):
        raise StimuliError("no attack sequences found in the logs")
    _check_player_cameras(st, table, games, cycles)
    del games

    # The inputs are checked: only now may the old manifest go (so that it never claims clips
    # this build may not finish). A copy in .build/ keeps its `created` time for a rebuild
    # that ends up with the same set, even after a failed build in between.
    _make_folders(out)
    manifest_path = out / M.MANIFEST
    previous = out / M.STATE_DIR / "manifest.previous.json"
    old_manifest = manifest_path.read_bytes() if manifest_path.is_file() else None
    if old_manifest is not None:
        M.atomic_write(previous, old_manifest)
    elif previous.is_file():
        old_manifest = previous.read_bytes()
    if manifest_path.exists():
        try:
            manifest_path.unlink()
        except OSError as exc:
            raise StimuliError(f"{manifest_path}: cannot remove the old manifest ({exc.strerror})") from exc

    software = software_versions()
    by_name = {p.name: p for p in logs}
    log_sha = {p.name: sha256_file(p) for p in logs}
    threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
    all_jobs = []
    for row in table.itertuples(index=False):
        defender_side = "l" if row.attacker_side == "r" else "r"
        for cond in st.conditions:
            all_jobs.append(ClipJob(
                log_path=str(by_name[row.log]), log=row.log, sequence_id=row.sequence_id,
                condition=cond.name, start_cycle=int(row.start_cycle), cycles=int(cycles),
                defender_side=defender_side, width=width, height=height,
                camera=st.camera_of(cond), antialias=antialias, preset=preset, crf=int(crf),
                sound=sound, mux_sound=mux_sound, threads=threads, fps=st.fps_of(cond),
                view_span=st.view_span_of(cond), animation=animation_of(cond),
                detail=float(cond.detail)))

    state = out / M.STATE_DIR
    records: dict[str, dict] = {}
    todo = []
    for job in all_jobs:
        key = job.key(log_sha[job.log], software)
        rec = _load_record(out, job, key)
        if rec is not None:
            records[job.name] = rec
        else:
            todo.append((job, key))

    def finished(job: ClipJob, key: str, rec: dict) -> None:
        thumb = rec.pop("_thumb", None)
        if thumb:
            M.atomic_write(state / "thumbs" / f"{job.name}.png", thumb)
        rec["key"] = key
        M.atomic_write(state / f"{job.name}.json", M.dumps(rec, indent=1))
        records[job.name] = rec

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(all_jobs), initial=len(all_jobs) - len(todo), unit="clip",
                   desc="rendering clips", dynamic_ncols=True)
    try:
        if todo and executor:
            run_dask(executor, todo, out, finished, bar)
        elif todo and jobs > 1:
            run_pool(todo, out, finished, jobs, bar)
        else:
            run_serial(todo, out, finished, bar)
    finally:
        if bar:
            bar.close()
        for p in (out / "videos").glob("*.part"):
            try:
                p.unlink()
            except OSError:
                pass
        if sys.exc_info()[0] is not None:    # a failed build leaves no empty videos/ behind
            try:
                (out / "videos").rmdir()
            except OSError:
                pass

    clips = [records[j.name] for j in all_jobs]
    for c in clips:       # the keys docs/manifest.md promises (experiment/ and analysis/ read them)
        missing = [k for k in M.CLIP_KEYS if k not in c]
        if missing:
            raise StimuliError(f"{out / M.STATE_DIR / Path(c.get('file', '?')).stem}.json: "
                               f"the clip record lacks {', '.join(missing)}")
    # the shared files, then the manifest - last, atomically
    teams = selection.standings.copy()
    cols = ["team", "rank"] + [c for c in teams.columns if c not in ("team", "rank")]
    teams = teams[cols].sort_values(["rank", "team"], kind="mergesort")
    M.atomic_write(out / "teams.csv", teams.to_csv(index=False).encode())
    M.atomic_write(out / "selection.csv", table.to_csv(index=False).encode())
    sheet = contact_sheet(out, clips)
    manifest = {
        "format": M.FORMAT, "format_version": M.FORMAT_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": software,
        "settings": M.settings(st, selection, gl=(clips[0].get("gl") if clips else {}) or {}),
        "logs": [{"file": p.name, "sha256": log_sha[p.name]} for p in logs],
        "teams": M.records(teams, M.TEAM_KEYS),
        "sequences": M.sequences(table),
        "clips": [{k: v for k, v in c.items() if k not in ("key", "gl")} for c in clips],
        "contact_sheet": sheet,
    }
    manifest = M.keep_creation_time(old_manifest, manifest)
    # the study as a file beside the manifest (what `vrc study init` writes; reads back equal)
    M.atomic_write(out / STUDY_FILE, study_toml(st).encode())
    M.write_manifest(out, manifest)
    return manifest
