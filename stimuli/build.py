"""The stimulus set: logs -> selected attack sequences -> 4 animated clips each -> one folder.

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

Executors: in this process (``jobs=1``), a local process pool (``jobs=N``), or a Dask
distributed cluster (``executor="dask://HOST:PORT"``): each Dask job renders one clip from its
motion and returns the file's bytes and hashes, so workers need no shared file system.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from stimuli.errors import StimuliError
from stimuli.render import defaults as D

FORMAT = "vrc-stimulus-set"
FORMAT_VERSION = 1
CONDITIONS = ("none", "run", "kick", "both")
MANIFEST = "manifest.json"
STATE_DIR = ".build"
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow",
                "slower", "veryslow", "placebo")


@dataclass(frozen=True)
class ClipJob:
    """Everything needed to render one clip (picklable; sent to worker processes)."""

    log_path: str
    log: str                 # file name (as in the selection)
    sequence_id: str
    condition: str
    start_cycle: int
    cycles: int
    defender_side: str       # team A
    width: int
    height: int
    camera: str
    antialias: str
    preset: str
    crf: int
    sound: bool
    mux_sound: bool
    threads: int | None = None

    @property
    def name(self) -> str:
        return f"{self.sequence_id}_{self.condition}"

    @property
    def file(self) -> str:
        return f"videos/{self.name}.mp4"

    def key(self, log_sha256: str, software: dict) -> str:
        """Hash of everything that determines the clip's frames and file."""
        d = asdict(self)
        d.pop("log_path")
        d.pop("threads")
        d["log_sha256"] = log_sha256
        d["software"] = software
        d["colours"] = D.TEAM_COLOURS
        d["camera_settings"] = D.CAMERA_SETTINGS
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


# ---------------------------------------------------------------------------------------
# Rendering one clip (runs in workers)
# ---------------------------------------------------------------------------------------
_RENDERERS: dict = {}
_GAMES: dict = {}


def _renderer(width, height, antialias, goal_width):
    from stimuli.render.renderer import Renderer, yuv_ok
    key = (width, height, antialias, round(float(goal_width), 4))
    if key not in _RENDERERS:
        _RENDERERS.clear()       # one at a time: GL memory stays bounded
        # I420 straight from the GPU where the size allows (cheaper to read back and encode)
        _RENDERERS[key] = Renderer(width, height, antialias=antialias, goal_width=goal_width,
                                   output="yuv420p" if yuv_ok(width, height) else "rgba")
    return _RENDERERS[key]


def _game(path: str):
    from stimuli.rcg import read_game
    if path not in _GAMES:
        if len(_GAMES) >= 2:
            _GAMES.pop(next(iter(_GAMES)))
        _GAMES[path] = read_game(path)
    return _GAMES[path]


def goal_width_of(game) -> float:
    try:
        return float(game.server_param.get("goal_width", D.GOAL_WIDTH))
    except (TypeError, ValueError):
        return D.GOAL_WIDTH


def clip_motion(job: ClipJob):
    """Read the log (cached) and animate the job's window in its condition."""
    from stimuli.animation import animate
    game = _game(job.log_path)
    return animate(game, job.start_cycle, job.cycles, condition=job.condition), goal_width_of(game)


def render_motion_clip(job: ClipJob, motion, goal_width: float, out_dir: Path) -> dict:
    """Render and encode one clip into ``out_dir`` (atomically: ``.part`` then rename).

    Returns the clip's record: file, hashes, frames, fps, size, duration, and the thumbnail
    (PNG bytes of the middle frame).
    """
    from PIL import Image

    from stimuli.render.renderer import rgb, yuv420_to_rgb
    from stimuli.video import VideoWriter, kick_track, mux_audio, sha256_file, write_wav

    out_dir = Path(out_dir)
    final = out_dir / job.file
    part = final.with_name(final.name + ".part")
    renderer = _renderer(job.width, job.height, job.antialias, goal_width)
    n_frames = len(motion.time)
    mid = n_frames // 2
    thumb = None
    writer = VideoWriter(part, job.width, job.height, D.FPS, pix_fmt=renderer.output,
                         preset=job.preset, crf=job.crf, threads=job.threads)
    try:
        for k, frame in enumerate(renderer.frames(motion, job.camera, job.defender_side)):
            if k == mid:
                to_rgb = yuv420_to_rgb if renderer.output == "yuv420p" else rgb
                img = Image.fromarray(np.ascontiguousarray(to_rgb(frame, job.width, job.height)))
                h = max(1, round(D.THUMB_WIDTH * job.height / job.width))
                thumb = img.resize((D.THUMB_WIDTH, h), Image.LANCZOS)
            writer.write(frame)
        info = writer.close()
    except BaseException:
        writer.abort()
        raise
    os.replace(part, final)
    rec = {"file": job.file, "sequence_id": job.sequence_id, "condition": job.condition,
           "frames": info["frames"], "fps": D.FPS, "width": job.width, "height": job.height,
           "duration_s": round(info["frames"] / D.FPS, 6), "sha256": sha256_file(final),
           "frames_sha256": info["frames_sha256"], "frames_format": renderer.output,
           "kicks": int(len(motion.kicks)), "gl": _gl_info()}
    if job.sound:
        wav = final.with_suffix(".wav")
        times = [int(k[0]) / D.FPS for k in np.asarray(motion.kicks).reshape(-1, 4)]
        write_wav(wav, kick_track(times, rec["duration_s"]))
        rec["sound"] = {"file": f"videos/{wav.name}", "sha256": sha256_file(wav),
                        "kick_times_s": times}
        if job.mux_sound:
            muxed = final.with_name(f"{job.name}_sound.mp4")
            tmp = muxed.with_name(muxed.name + ".part")
            mux_audio(final, wav, tmp)
            os.replace(tmp, muxed)
            rec["sound"]["video"] = f"videos/{muxed.name}"
            rec["sound"]["video_sha256"] = sha256_file(muxed)
    if thumb is not None:
        import io
        buf = io.BytesIO()
        thumb.save(buf, format="PNG")
        rec["_thumb"] = buf.getvalue()
    return rec


def render_clip(job: ClipJob, out_dir: str) -> dict:
    """Worker entry point (local processes): animate + render + encode one clip."""
    if job.threads and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(job.threads)
    motion, gw = clip_motion(job)
    return render_motion_clip(job, motion, gw, Path(out_dir))


def render_clip_remote(job: ClipJob, motion, goal_width: float) -> dict:
    """Dask job: render one clip in a scratch folder on the worker; return its files' bytes."""
    with tempfile.TemporaryDirectory(prefix="vrc-clip-") as tmp:
        rec = render_motion_clip(job, motion, goal_width, Path(tmp))
        files = {}
        for key in ("file",):
            files[rec[key]] = (Path(tmp) / rec[key]).read_bytes()
        snd = rec.get("sound") or {}
        for key in ("file", "video"):
            if key in snd:
                files[snd[key]] = (Path(tmp) / snd[key]).read_bytes()
        rec["_files"] = files
    return rec


# ---------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------
def software_versions() -> dict:
    """Versions of what makes the frames and files (for the manifest and the resume key)."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("virtual-robocup", "numpy", "scipy", "moderngl", "imageio-ffmpeg", "av", "pillow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    try:
        from stimuli.video import ffmpeg_version
        out["ffmpeg"] = ffmpeg_version()
    except Exception:
        out["ffmpeg"] = None
    out["stimuli_code_sha256"] = code_fingerprint()
    return out


def code_fingerprint() -> str:
    """SHA-256 over the source of every module that shapes a clip (reader, events, animation,
    motion, renderer, video): a clip made by other code is not resumed."""
    root = Path(__file__).resolve().parent
    files = sorted(p for pat in ("*.py", "rcg/*.py", "animation/*.py", "render/*.py")
                   for p in root.glob(pat))
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _gl_info() -> dict:
    from stimuli.render.gl import describe
    return describe()


def _sha256_path(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise StimuliError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "videos").mkdir(exist_ok=True)
        (out / STATE_DIR / "thumbs").mkdir(parents=True, exist_ok=True)
        probe = out / STATE_DIR / ".write-test"
        probe.write_bytes(b"ok")
        probe.unlink()
    except OSError as exc:
        raise StimuliError(f"{out}: the output folder is not writable "
                           f"({exc.strerror or exc})") from exc


def default_jobs() -> int:
    """Clips made at once by default: one per core up to 4 cores, then one per 2 cores.

    A single clip leaves the cores idle while its renderer waits for the encoder and the other
    way round; two clips at a time fill them. On the idle 2-core reference machine
    ``vrc bench render --jobs 1,2`` measured 34.2 frames/s end to end with one clip at a
    time and 42.5 with two (with other heavy load present the order can reverse: pass
    ``--jobs 1`` on a busy machine).
    """
    n = os.cpu_count() or 1
    return n if n <= 4 else n // 2


def parse_resolution(text) -> tuple[int, int]:
    """'1280x720' -> (1280, 720); both even and at least 16."""
    if isinstance(text, (tuple, list)):
        w, h = (int(v) for v in text)
    else:
        try:
            w, h = (int(v) for v in str(text).lower().split("x"))
        except ValueError:
            raise StimuliError(f"resolution {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if w < 16 or h < 16 or w > 8192 or h > 8192 or w % 2 or h % 2:
        raise StimuliError(f"resolution {w}x{h}: width and height must be even and between "
                           "16 and 8192 pixels")
    return w, h


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _executor_address(executor: str) -> str:
    if executor.startswith("dask://"):
        return "tcp://" + executor[len("dask://"):]
    if executor.startswith(("tcp://", "tls://", "inproc://")):
        return executor
    raise StimuliError(f"executor {executor!r}: expected dask://HOST:PORT")


# ---------------------------------------------------------------------------------------
# The build
# ---------------------------------------------------------------------------------------
def build_stimulus_set(logs, out_dir, *, cycles: int = 200, resolution=D.RESOLUTION,
                       jobs: int | None = None, camera: str = D.CAMERA, progress: bool = True,
                       executor: str | None = None, antialias: str = D.ANTIALIAS,
                       preset: str = D.VIDEO_PRESET, crf: int = D.VIDEO_CRF,
                       sound: bool = False, mux_sound: bool = False,
                       conditions=CONDITIONS) -> dict:
    """Select, animate, render and encode a whole stimulus set; return its manifest.

    Parameters
    ----------
    logs : paths of game logs (.rcg / .rcg.gz).
    out_dir : the set's folder (created; an existing set there is resumed).
    cycles : sequence length in simulation cycles (200 = 20 s = 400 frames).
    resolution : (width, height) or 'WxH'.
    jobs : clips made at once by local worker processes (default :func:`default_jobs`; 1
        renders in this process, its encoder running beside it in its own process).
    camera : camera specification (see :mod:`stimuli.render.camera`).
    progress : show a progress bar.
    executor : ``'dask://HOST:PORT'`` to send the clip jobs to a Dask cluster.
    antialias, preset, crf : rendering and encoding quality.
    sound : also write a kick-sound WAV per clip; ``mux_sound``: and a video copy with it.
    conditions : animation conditions (default all four).
    """
    from stimuli.attacks import select_sequences
    from stimuli.render.camera import parse as parse_camera

    width, height = parse_resolution(resolution)
    parse_camera(camera)
    if antialias not in ("msaa4", "msaa2", "none"):
        raise StimuliError(f"antialias {antialias!r}: expected msaa4, msaa2 or none")
    if preset not in X264_PRESETS:
        raise StimuliError(f"preset {preset!r}: expected one of {', '.join(X264_PRESETS)}")
    if not 0 <= int(crf) <= 51:
        raise StimuliError(f"crf {crf}: expected 0 (lossless) ... 51")
    bad = [c for c in conditions if c not in CONDITIONS]
    if bad or not conditions:
        raise StimuliError(f"conditions {bad or conditions}: expected some of {', '.join(CONDITIONS)}")
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 1:
        raise StimuliError(f"--jobs {jobs}: expected at least 1")
    if mux_sound:
        sound = True
    logs = [Path(p) for p in logs]
    if not logs:
        raise StimuliError("no logs given: expected at least one game log")
    for p in logs:
        if not p.is_file():
            raise StimuliError(f"{p}: no such log file")
    names = [p.name for p in logs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise StimuliError(f"the same log file name is given twice: {', '.join(dup)}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise StimuliError(f"{out}: exists and is not a folder")
    _check_writable(out)

    # never leave a manifest that could claim clips this build may not finish
    manifest_path = out / MANIFEST
    old_manifest = manifest_path.read_bytes() if manifest_path.is_file() else None
    if manifest_path.exists():
        try:
            manifest_path.unlink()
        except OSError as exc:
            raise StimuliError(f"{manifest_path}: cannot remove the old manifest ({exc.strerror})") from exc

    selection = select_sequences([str(p) for p in logs], cycles=cycles)
    if selection.warnings:
        raise StimuliError("the logs do not give a complete set of sequences:\n  "
                           + "\n  ".join(selection.warnings))
    table = selection.table
    if not len(table):
        raise StimuliError("no attack sequences found in the logs")

    software = software_versions()
    by_name = {p.name: p for p in logs}
    log_sha = {p.name: _sha256_path(p) for p in logs}
    threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
    all_jobs = []
    for row in table.itertuples(index=False):
        defender_side = "l" if row.attacker_side == "r" else "r"
        for cond in conditions:
            all_jobs.append(ClipJob(
                log_path=str(by_name[row.log]), log=row.log, sequence_id=row.sequence_id,
                condition=cond, start_cycle=int(row.start_cycle), cycles=int(cycles),
                defender_side=defender_side, width=width, height=height, camera=camera,
                antialias=antialias, preset=preset, crf=int(crf), sound=sound,
                mux_sound=mux_sound, threads=threads))

    state = out / STATE_DIR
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
            _atomic_write(state / "thumbs" / f"{job.name}.png", thumb)
        rec["key"] = key
        _atomic_write(state / f"{job.name}.json",
                      json.dumps(rec, indent=1, default=_json_default).encode())
        records[job.name] = rec

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(all_jobs), initial=len(all_jobs) - len(todo), unit="clip",
                   desc="rendering clips", dynamic_ncols=True)
    try:
        if todo and executor:
            _run_dask(executor, todo, out, finished, bar)
        elif todo and jobs > 1:
            import multiprocessing as mp
            with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(render_clip, job, str(out)): (job, key) for job, key in todo}
                try:
                    for fut in as_completed(futs):
                        job, key = futs[fut]
                        finished(job, key, fut.result())
                        if bar:
                            bar.update(1)
                except BaseException:
                    for f in futs:
                        f.cancel()
                    raise
        else:
            for job, key in todo:
                finished(job, key, render_clip(job, str(out)))
                if bar:
                    bar.update(1)
    finally:
        if bar:
            bar.close()
        for p in (out / "videos").glob("*.part"):
            try:
                p.unlink()
            except OSError:
                pass

    clips = [records[j.name] for j in all_jobs]
    # the shared files, then the manifest - last, atomically
    teams = selection.standings.copy()
    cols = ["team", "rank"] + [c for c in teams.columns if c not in ("team", "rank")]
    teams = teams[cols].sort_values(["rank", "team"], kind="mergesort")
    _atomic_write(out / "teams.csv", teams.to_csv(index=False).encode())
    _atomic_write(out / "selection.csv", table.to_csv(index=False).encode())
    sheet = contact_sheet(out, clips)
    manifest = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": software,
        "settings": _settings(cycles, width, height, camera, antialias, preset, crf, sound,
                              mux_sound, conditions, selection,
                              gl=(clips[0].get("gl") if clips else {}) or {}),
        "logs": [{"file": p.name, "sha256": log_sha[p.name]} for p in logs],
        "teams": _records(teams, ["team", "rank", "games", "wins", "draws", "losses",
                                  "goals_for", "goals_against", "points"]),
        "sequences": _sequences(table),
        "clips": [{k: v for k, v in c.items() if k not in ("key", "gl")} for c in clips],
        "contact_sheet": sheet,
    }
    manifest = _keep_creation_time(old_manifest, manifest)
    _atomic_write(manifest_path, json.dumps(manifest, indent=2, default=_json_default).encode())
    return manifest


def _keep_creation_time(old_bytes: bytes | None, manifest: dict) -> dict:
    """A resumed build that changed nothing leaves the manifest byte for byte as it was, so a
    session started on this set (it records the manifest's hash) can still be resumed."""
    try:
        old = json.loads(old_bytes) if old_bytes else None
    except ValueError:
        old = None
    if not isinstance(old, dict):
        return manifest

    def text(m):  # compared as text: NaN values never compare equal as numbers
        return json.dumps({k: v for k, v in m.items() if k != "created"}, sort_keys=True,
                          default=_json_default)

    if text(old) == text(manifest):
        return {**manifest, "created": old.get("created", manifest["created"])}
    return manifest


def _load_record(out: Path, job: ClipJob, key: str) -> dict | None:
    """The record of a finished clip that is still valid, else None."""
    from stimuli.video import sha256_file
    path = out / STATE_DIR / f"{job.name}.json"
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


def _run_dask(executor: str, todo, out: Path, finished, bar) -> None:
    """Send the jobs to a Dask cluster: motions are made here, frames and files there."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as exc:   # pragma: no cover - distributed is a dependency
        raise StimuliError(f"--executor needs dask.distributed: {exc}") from exc
    address = _executor_address(executor)
    try:
        client = Client(address, timeout="10s")
    except Exception as exc:
        raise StimuliError(f"cannot connect to the Dask scheduler at {executor} ({exc})") from exc
    try:
        futs = {}
        for job, key in todo:
            motion, gw = clip_motion(job)
            fut = client.submit(render_clip_remote, job, motion, gw, pure=False,
                                key=f"vrc-clip-{job.name}-{key[:12]}")
            futs[fut] = (job, key)
        for fut in dask_completed(list(futs)):
            job, key = futs[fut]
            try:
                rec = fut.result()
            except StimuliError:
                raise
            except Exception as exc:
                raise StimuliError(f"clip {job.name} failed on the Dask cluster: {exc}") from exc
            for rel, data in rec.pop("_files").items():
                target = out / rel
                part = target.with_name(target.name + ".part")
                try:
                    part.write_bytes(data)
                    os.replace(part, target)
                except OSError as exc:
                    raise StimuliError(f"{target}: cannot write ({exc.strerror or exc})") from exc
            finished(job, key, rec)
            if bar:
                bar.update(1)
    finally:
        client.close()


def _settings(cycles, width, height, camera, antialias, preset, crf, sound, mux_sound,
              conditions, selection, gl) -> dict:
    # (the OpenGL strings come from the clip records: this process need not open a context)
    from stimuli.render.camera import parse as parse_camera
    kind, arg = parse_camera(camera)
    return {
        "cycles": int(cycles), "fps": D.FPS, "frames_per_cycle": 2,
        "frames": 2 * int(cycles), "width": width, "height": height,
        "camera": {"spec": camera, "kind": kind, "argument": arg,
                   **D.CAMERA_SETTINGS.get(kind, {}),
                   "world_frame": "x = log x, y = -log y, z up (right-handed; not mirrored)"},
        "colours": dict(D.TEAM_COLOURS),
        "team_roles": {"A": "defender", "B": "attacker"},
        "conditions": list(conditions),
        "render": {"antialias": antialias, "skin": D.SKIN_COLOUR, "boots": D.BOOT_COLOUR,
                   "shorts_darken": D.SHORTS_DARKEN, "ball_min_radius": D.BALL_MIN_RADIUS,
                   "sun_direction": list(D.SUN_DIRECTION), "ambient": D.AMBIENT,
                   "shadow_strength": D.SHADOW_STRENGTH, "gl": gl},
        "video": {"codec": "h264", "encoder": D.VIDEO_CODEC, "preset": preset, "crf": int(crf),
                  "pix_fmt": D.PIXEL_FORMAT, "faststart": True, "audio": False,
                  "colour": "BT.709 limited range (tagged)",
                  "frames_sha256": "SHA-256 over the raw frames given to the encoder, in "
                                   "order, in the clip's frames_format: yuv420p = I420 planes "
                                   "converted on the GPU, rgba = RGBA rows top first"},
        "sound": {"wav": bool(sound), "muxed_copy": bool(mux_sound), "rate": D.SOUND_RATE,
                  "kick_sound_s": D.KICK_SOUND_S},
        "selection": {"cycles": selection.cycles, **selection.settings.as_dict()},
    }


def _records(df, cols) -> list[dict]:
    out = []
    for row in df.to_dict(orient="records"):
        out.append({c: (row[c].item() if isinstance(row.get(c), np.generic) else row.get(c))
                    for c in cols if c in row})
    return out


SEQUENCE_KEYS = ["sequence_id", "log", "start_cycle", "end_cycle", "attacker", "defender",
                 "attacker_side", "attacker_rank", "defender_rank", "ends_in_goal", "goal_cycle",
                 "ball_progress_m"]


def _sequences(table) -> list[dict]:
    out = _records(table, SEQUENCE_KEYS)
    for s in out:
        s["defender_side"] = "l" if s["attacker_side"] == "r" else "r"
        s["team_a"], s["team_b"] = s["defender"], s["attacker"]
        s["ends_in_goal"] = bool(s["ends_in_goal"])
    return out


# ---------------------------------------------------------------------------------------
def contact_sheet(out: Path, clips: list[dict]) -> str:
    """One thumbnail per clip (rows: sequences, columns: conditions) -> contact_sheet.png."""
    from PIL import Image, ImageDraw, ImageFont

    from stimuli.video import frame_at
    seqs = list(dict.fromkeys(c["sequence_id"] for c in clips))
    conds = list(dict.fromkeys(c["condition"] for c in clips))
    tw = D.THUMB_WIDTH
    th = max(1, round(tw * clips[0]["height"] / clips[0]["width"])) if clips else 180
    pad, label = 6, 18
    sheet = Image.new("RGB", (pad + len(conds) * (tw + pad), pad + len(seqs) * (th + label + pad)),
                      (32, 32, 32))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.truetype("DejaVuSans.ttf", 13)
    except OSError:
        font = ImageFont.load_default()
    for c in clips:
        name = Path(c["file"]).stem
        tp = out / STATE_DIR / "thumbs" / f"{name}.png"
        try:
            img = Image.open(tp).convert("RGB")
        except OSError:
            img = Image.fromarray(frame_at(out / c["file"], c["frames"] // 2))
        img = img.resize((tw, th))
        i, j = seqs.index(c["sequence_id"]), conds.index(c["condition"])
        x, y = pad + j * (tw + pad), pad + i * (th + label + pad)
        draw.text((x + 2, y + 1), f"{c['sequence_id']}  {c['condition']}", fill=(235, 235, 235),
                  font=font)
        sheet.paste(img, (x, y + label))
    path = out / "contact_sheet.png"
    tmp = path.with_name("contact_sheet.tmp.png")
    try:
        sheet.save(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise StimuliError(f"{path}: cannot write ({exc.strerror or exc})") from exc
    return "contact_sheet.png"


# ---------------------------------------------------------------------------------------
def verify_stimulus_set(out_dir, *, check_hashes: bool = True) -> list[str]:
    """Check a stimulus set; return its problems (an empty list: the set is complete).

    Checks the manifest's format, that every sequence has a clip in every condition, and for
    every clip (and sound file) that the file exists, its SHA-256 matches, and that the video
    is H.264 yuv420p with the recorded frame count (2 per cycle), frame rate, size and
    duration; and that teams.csv, selection.csv and the contact sheet exist.
    """
    from stimuli.video import probe, sha256_file

    out = Path(out_dir)
    problems: list[str] = []
    mpath = out / MANIFEST
    if not out.is_dir():
        return [f"{out}: no such folder"]
    try:
        m = json.loads(mpath.read_text())
    except OSError:
        return [f"{mpath}: missing (the set is incomplete or was never built)"]
    except ValueError as exc:
        return [f"{mpath}: not valid JSON ({exc})"]
    if m.get("format") != FORMAT:
        return [f"{mpath}: format is {m.get('format')!r}, expected {FORMAT!r}"]
    if m.get("format_version") != FORMAT_VERSION:
        problems.append(f"{mpath}: format_version {m.get('format_version')!r}, "
                        f"expected {FORMAT_VERSION}")
    settings = m.get("settings", {})
    want_frames = 2 * int(settings.get("cycles", 0))
    fps = settings.get("fps", D.FPS)
    conds = settings.get("conditions", list(CONDITIONS))
    clips = m.get("clips", [])
    have = {(c.get("sequence_id"), c.get("condition")) for c in clips}
    for s in m.get("sequences", []):
        for cond in conds:
            if (s.get("sequence_id"), cond) not in have:
                problems.append(f"sequence {s.get('sequence_id')}: no clip for condition {cond}")
    for name in ("teams.csv", "selection.csv", m.get("contact_sheet", "contact_sheet.png")):
        if not (out / name).is_file():
            problems.append(f"{out / name}: missing")
    for c in clips:
        rel = c.get("file", "?")
        p = out / rel
        if not p.is_file():
            problems.append(f"{rel}: missing")
            continue
        if check_hashes and sha256_file(p) != c.get("sha256"):
            problems.append(f"{rel}: SHA-256 does not match the manifest (changed or damaged)")
        try:
            info = probe(p)
        except StimuliError as exc:
            problems.append(f"{rel}: {exc}")
            continue
        if info["frames"] != c.get("frames"):
            problems.append(f"{rel}: {info['frames']} frames, the manifest says {c.get('frames')}")
        if want_frames and c.get("frames") != want_frames:
            problems.append(f"{rel}: {c.get('frames')} frames, expected {want_frames} "
                            f"(2 per cycle x {settings.get('cycles')} cycles)")
        if abs(info["fps"] - fps) > 1e-3 or c.get("fps") != fps:
            problems.append(f"{rel}: {info['fps']:g} frames/s, expected {fps}")
        if (info["width"], info["height"]) != (c.get("width"), c.get("height")):
            problems.append(f"{rel}: {info['width']}x{info['height']}, the manifest says "
                            f"{c.get('width')}x{c.get('height')}")
        dur = c.get("frames", 0) / fps if fps else 0
        if abs(info["duration_s"] - dur) > 1.5 / fps or abs(c.get("duration_s", -1) - dur) > 1e-3:
            problems.append(f"{rel}: lasts {info['duration_s']:.3f} s, expected {dur:.3f} s")
        if info["codec"] != "h264" or info["pix_fmt"] != "yuv420p":
            problems.append(f"{rel}: {info['codec']} {info['pix_fmt']}, expected h264 yuv420p")
        if info["audio"]:
            problems.append(f"{rel}: has an audio track (stimulus videos must not)")
        snd = c.get("sound") or {}
        for key, hkey in (("file", "sha256"), ("video", "video_sha256")):
            if key in snd:
                sp = out / snd[key]
                if not sp.is_file():
                    problems.append(f"{snd[key]}: missing")
                elif check_hashes and sha256_file(sp) != snd.get(hkey):
                    problems.append(f"{snd[key]}: SHA-256 does not match the manifest")
    return problems
