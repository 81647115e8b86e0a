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

A rebuild replaces a set whole or not at all: the old manifest.json and every file it names
stay byte for byte as they are (sessions can run on the old set) until the new manifest
replaces it in one atomic rename, last. A clip that must be made again while the old set names
a good file under its name is written under another (``<name>-2.mp4``); the files a build is
writing are listed in ``.build/pending.json`` first (`vrc stimuli verify` does not count them as
extra files). Only after the swap are the old set's files that the new one does not name
removed.

Resuming: a build on an existing DIR keeps every clip whose record (``.build/<file>.json``)
matches the current settings and whose file still has the recorded hash; only the rest is
rendered. Clips are encoded to ``*.part`` files and renamed when complete.

One build at a time: a build holds an exclusive ``flock`` on ``.build/build.lock`` for its whole
run (the kernel drops it when the process dies); a second one is refused, naming the first.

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

from formats.files import sha256_file
from stimuli.errors import StimuliError
from stimuli.files import FolderLock, participant_data_error, writable_error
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


#: File names a clip may take (``<name>.mp4``, ``<name>-2.mp4``, ...): one the live set names
#: stays untouched while a rebuild writes the other.
SLOTS = 4
PENDING = "pending.json"
LOCK = "build.lock"


def slot_stems(name: str) -> list[str]:
    return [name] + [f"{name}-{k}" for k in range(2, SLOTS + 1)]


def _files_of(c: dict) -> list[tuple[str, str | None]]:
    """(file, sha256) of a clip entry or record: the video, its WAV and its muxed copy."""
    out = [(c.get("file"), c.get("sha256"))]
    snd = c.get("sound") or {}
    if snd.get("file"):
        out.append((snd.get("file"), snd.get("sha256")))
    if snd.get("video"):
        out.append((snd.get("video"), snd.get("video_sha256")))
    return [(str(f), sha) for f, sha in out if f]


def _record_ok(out: Path, job: ClipJob, key: str, rec) -> bool:
    if not isinstance(rec, dict) or rec.get("key") != key:
        return False
    snd = rec.get("sound") or {}
    if (job.sound and not snd) or (job.mux_sound and "video" not in snd):
        return False
    files = _files_of(rec)
    return bool(files) and files[0][0] == rec.get("file") and all(
        (out / f).is_file() and sha256_file(out / f) == sha for f, sha in files)


def _load_record(out: Path, job: ClipJob, key: str) -> dict | None:
    """The record of a finished clip that is still valid (in any of its slots), else None."""
    for stem in slot_stems(job.name):
        try:
            rec = json.loads((out / M.STATE_DIR / f"{stem}.json").read_text())
        except (OSError, ValueError):
            continue
        if _record_ok(out, job, key, rec):
            return rec
    return None


class _LiveSet:
    """The files of the set's current manifest that are still intact: a rebuild never writes
    over them (hashes computed only for the names a rebuild would write)."""

    def __init__(self, out: Path, manifest_bytes: bytes | None):
        self.out, self.sha, self._ok = out, {}, {}
        try:
            m = json.loads(manifest_bytes) if manifest_bytes else {}
        except ValueError:
            m = {}
        clips = m.get("clips") if isinstance(m, dict) else None
        for c in clips if isinstance(clips, list) else []:
            if isinstance(c, dict):
                self.sha.update(_files_of(c))

    def intact(self, rel: str) -> bool:
        if rel not in self._ok:
            p = self.out / rel
            self._ok[rel] = rel in self.sha and p.is_file() and sha256_file(p) == self.sha[rel]
        return self._ok[rel]

    def free_stem(self, name: str) -> str:
        """The first file name of the clip whose video the live set does not use intact (a
        damaged old clip is already lost: its name, sound files included, may be reused)."""
        for stem in slot_stems(name):
            if not self.intact(f"videos/{stem}.mp4"):
                return stem
        raise StimuliError(f"{self.out / M.MANIFEST}: names every file a new clip {name} could "
                           f"take ({', '.join(slot_stems(name))}); remove the set's folder or "
                           f"build into a new one")


def _write_pending(out: Path, jobs) -> set[str]:
    """List the files this build will write (with those an interrupted one listed) in
    ``.build/pending.json`` before it writes any: a check of the old set knows them."""
    path = out / M.STATE_DIR / PENDING
    try:
        files = set(json.loads(path.read_text()).get("files", []))
    except (OSError, ValueError, AttributeError, TypeError):
        files = set()
    for job in jobs:
        stem = job.file[:-len(".mp4")]
        files.update({job.file, f"{stem}.wav", f"{stem}_sound.mp4"})
    M.atomic_write(path, M.dumps({"files": sorted(files)}, indent=1))
    return files


def _remove_replaced(out: Path, live: _LiveSet, pending: set[str], manifest: dict) -> None:
    """After the swap: remove the old set's files and the unfinished ones that the new
    manifest does not name (with their records and thumbnails), then the pending list."""
    keep = {f for c in manifest["clips"] for f, _ in _files_of(c)}
    for rel in sorted((set(live.sha) | pending) - keep):
        gone = [out / rel]
        if rel.endswith(".mp4") and not rel.endswith("_sound.mp4"):
            stem = Path(rel).stem
            gone += [out / M.STATE_DIR / f"{stem}.json", out / M.STATE_DIR / "thumbs" / f"{stem}.png"]
        for p in gone:
            try:
                p.unlink()
            except OSError:
                pass
    try:
        (out / M.STATE_DIR / PENDING).unlink()
    except OSError:
        pass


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
    st = resolve_study(study, cycles=cycles, resolution=resolution, camera=camera, fps=fps,
                       antialias=antialias, preset=preset, crf=crf, sound=sound,
                       mux_sound=mux_sound, conditions=conditions)
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 1:
        raise StimuliError(f"--jobs {jobs}: expected at least 1")
    logs, out = _check_inputs(logs, out_dir)
    lock = FolderLock(out, f"{M.STATE_DIR}/{LOCK}", "`vrc stimuli build`")
    lock.acquire()
    try:
        manifest = _build_locked(st, logs, out, jobs, progress, executor)
    except BaseException:
        lock.release(tidy=True)       # a fresh folder that failed: nothing left behind
        raise
    lock.release()
    return manifest


def _check_inputs(logs, out_dir) -> tuple[list[Path], Path]:
    """The logs and the output folder, checked before anything is read or made."""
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
    why = participant_data_error(out)
    if why:
        raise StimuliError(f"{out}: {why}; a stimulus set needs a folder of its own "
                           f"(choose another --out; nothing was changed)")
    _check_writable(out)
    return logs, out


def _build_locked(st: Study, logs: list[Path], out: Path, jobs: int, progress: bool,
                  executor: str | None) -> dict:
    """The build proper, with ``out`` locked: select, plan, render, then swap the manifest."""
    from stimuli.attacks import select_sequences
    from stimuli.rcg import read_game
    cycles = st.cycles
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

    # The inputs are checked. The old manifest stays until the new one replaces it; a copy in
    # .build/ keeps its `created` time for a rebuild that ends up with the same set.
    _make_folders(out)
    manifest_path = out / M.MANIFEST
    previous = out / M.STATE_DIR / "manifest.previous.json"
    old_manifest = manifest_path.read_bytes() if manifest_path.is_file() else None
    if old_manifest is not None:
        M.atomic_write(previous, old_manifest)
    elif previous.is_file():
        old_manifest = previous.read_bytes()
    live = _LiveSet(out, manifest_path.read_bytes() if manifest_path.is_file() else None)

    software = software_versions()
    log_sha = {p.name: sha256_file(p) for p in logs}
    all_jobs = _clip_jobs(st, table, logs, jobs)
    records: dict[str, dict] = {}
    todo = []
    for job in all_jobs:
        key = job.key(log_sha[job.log], software)
        rec = _load_record(out, job, key)
        if rec is not None:
            records[job.name] = rec
        else:           # never over a file of the live set: that one stays whole
            todo.append((replace(job, file_stem=live.free_stem(job.name)), key))
    pending = _write_pending(out, [j for j, _ in todo])   # with an interrupted build's
    _render(todo, out, records, len(all_jobs), jobs, progress, executor)

    clips = _clip_entries(st, all_jobs, records)
    for c in clips:       # the keys docs/manifest.md promises (experiment/ and analysis/ read them)
        missing = [k for k in M.CLIP_KEYS if k not in c]
        if missing:
            raise StimuliError(f"{out / M.STATE_DIR / Path(c.get('file', '?')).stem}.json: "
                               f"the clip record lacks {', '.join(missing)}")
    manifest = _swap(out, st, selection, software, logs, log_sha, clips, old_manifest)
    _remove_replaced(out, live, pending, manifest)
    return manifest


def required_levels(st: Study) -> list:
    """Every level the study's [procedure] can ask for: its ``levels`` and a 2ifc task's
    reference (what ``experiment.procedures.required_levels`` reads from ``settings.study``);
    empty without a [procedure]."""
    if st.procedure is None:
        return []
    out = list(st.procedure["levels"])
    ref = (st.task or {}).get("reference")
    if st.task["kind"] == "2ifc" and not any(abs(float(ref) - float(x)) < 1e-9 for x in out):
        out.append(ref)
    return out


#: With the other axis, the features of the conditions that are the levels of one procedure
#: condition (the session groups a set's conditions by the same: experiment.stimset.level_groups)
LEVEL_FEATURES = ("run", "kick", "camera", "view_span")


def level_clips(st: Study) -> dict[str, list]:
    """{condition: the levels the build adds to it as clips of their own}.

    The conditions that differ only on the procedure's axis are one procedure condition; each
    of them holds its own level (its ``detail`` or ``fps``). Every level the procedure can ask
    for (:func:`required_levels`) that none of them holds becomes a clip of the first of them,
    ``<sequence>_<condition>_<axis><level>``: a study of one condition gets one clip per level.
    """
    if st.procedure is None:
        return {}
    axis = st.procedure["axis"]
    other = "fps" if axis == "detail" else "detail"
    groups: dict[tuple, list[dict]] = {}
    for c in st.to_dict()["conditions"]:      # resolved, as settings.study gives them
        key = tuple(str(c.get(k)) for k in LEVEL_FEATURES) + (
            str(c.get(other, 1.0 if other == "detail" else None)),)
        groups.setdefault(key, []).append(c)
    need = required_levels(st)
    out = {}
    for members in groups.values():
        held = [float(c.get(axis, 1.0)) for c in members]
        out[members[0]["name"]] = [x for x in need
                                   if not any(abs(float(x) - h) < 1e-9 for h in held)]
    return out


def _clip_jobs(st: Study, table, logs: list[Path], jobs: int) -> list[ClipJob]:
    """One job per sequence and condition, each followed by its condition's added levels
    (:func:`level_clips`), in the manifest's order. The jobs of one sequence, levels included,
    go to one worker together (executors.sequence_units): their shared layer is drawn once."""
    by_name = {p.name: p for p in logs}
    threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
    (width, height) = st.resolution
    extra = level_clips(st)
    axis = st.procedure["axis"] if st.procedure else None
    out = []
    for row in table.itertuples(index=False):
        defender_side = "l" if row.attacker_side == "r" else "r"
        for cond in st.conditions:
            own = ClipJob(
                log_path=str(by_name[row.log]), log=row.log, sequence_id=row.sequence_id,
                condition=cond.name, start_cycle=int(row.start_cycle), cycles=int(st.cycles),
                defender_side=defender_side, width=width, height=height,
                camera=st.camera_of(cond), antialias=st.antialias, preset=st.preset,
                crf=int(st.crf), sound=st.sound, mux_sound=st.mux_sound, threads=threads,
                fps=st.fps_of(cond), view_span=st.view_span_of(cond),
                animation=animation_of(cond), detail=float(cond.detail))
            out.append(own)
            for lv in extra.get(cond.name, []):
                at = {"detail": float(lv)} if axis == "detail" else {"fps": int(lv)}
                out.append(replace(own, axis=axis, **at))
    return out


def _clip_entries(st: Study, jobs: list[ClipJob], records: dict) -> list[dict]:
    """The clips' records in the jobs' order; in a [procedure] study each with its ``level``
    on the axis (its detail or fps: the condition's own clip too), which the session reads."""
    axis = st.procedure["axis"] if st.procedure else None
    out = []
    for j in jobs:
        rec = records[j.name]
        if axis is not None:
            rec = {**rec, "level": replace(j, axis=axis).level}
        out.append(rec)
    return out


def _render(todo, out: Path, records: dict, total: int, jobs: int, progress: bool,
            executor: str | None) -> None:
    """Render the clips of ``todo``; each finished one's record (and thumbnail) is written
    to .build/ at once, so an interrupted build resumes from there."""
    state = out / M.STATE_DIR

    def finished(job: ClipJob, key: str, rec: dict) -> None:
        stem = Path(rec["file"]).stem
        thumb = rec.pop("_thumb", None)
        if thumb:
            M.atomic_write(state / "thumbs" / f"{stem}.png", thumb)
        rec["key"] = key
        M.atomic_write(state / f"{stem}.json", M.dumps(rec, indent=1))
        records[job.name] = rec

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, initial=total - len(todo), unit="clip",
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


def _swap(out: Path, st: Study, selection, software: dict, logs: list[Path], log_sha: dict,
          clips: list[dict], old_manifest: bytes | None) -> dict:
    """Write the shared files, then the manifest: last, in one atomic rename (the swap)."""
    teams = selection.standings.copy()
    cols = ["team", "rank"] + [c for c in teams.columns if c not in ("team", "rank")]
    teams = teams[cols].sort_values(["rank", "team"], kind="mergesort")
    manifest = {
        "format": M.FORMAT, "format_version": M.FORMAT_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": software,
        "settings": M.settings(st, selection, gl=(clips[0].get("gl") if clips else {}) or {}),
        "logs": [{"file": p.name, "sha256": log_sha[p.name]} for p in logs],
        "teams": M.records(teams, M.TEAM_KEYS),
        "sequences": M.sequences(selection.table),
        "clips": [{k: v for k, v in c.items() if k not in ("key", "gl")} for c in clips],
        "contact_sheet": "contact_sheet.png",
    }
    manifest = M.keep_creation_time(old_manifest, manifest)
    M.atomic_write(out / "teams.csv", teams.to_csv(index=False).encode())
    M.atomic_write(out / "selection.csv", selection.table.to_csv(index=False).encode())
    manifest["contact_sheet"] = contact_sheet(out, clips)
    # the study as a file beside the manifest (what `vrc study init` writes; reads back equal)
    M.atomic_write(out / STUDY_FILE, study_toml(st).encode())
    M.write_manifest(out, manifest)
    return manifest
