"""One clip: the job that describes it and the worker that animates, renders and encodes it.

The clips of one sequence are made by one worker together (:func:`render_clips`): the layer
their frames share is rendered once. A :class:`ClipJob` is picklable: local worker processes and Dask workers receive it. Renderers
and parsed logs are cached per process (one renderer at a time, so GL memory stays bounded).
"""
from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from formats.files import sha256_bytes, sha256_file
from stimuli.render import defaults as D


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
    fps: int = D.FPS                  # clip frames per second (the motion sampled at k / fps)
    view_span: float | None = None    # corner/broadcast zoom: metres across (None: default)
    animation: str | None = None      # the engine's condition (none/run/kick/both); None: condition
    detail: float = 1.0               # graded animation detail (0 neutral pose .. 1 full)
    # a [procedure]'s axis ("detail" or "fps") on a clip the build adds to its condition at one
    # of the levels (named <sequence>_<condition>_<axis><level>); None: the condition's own clip
    axis: str | None = None
    # the clip's file name without .mp4 (None: its name); a rebuild writes a clip of the live
    # set's under another (<name>-2): the old set stays whole until the manifest is swapped
    file_stem: str | None = None

    @property
    def level(self) -> float | int:
        """The clip's level on ``axis`` (its detail or fps; the detail where axis is None)."""
        return int(self.fps) if self.axis == "fps" else float(self.detail)

    @property
    def name(self) -> str:
        if self.axis is not None:
            return f"{self.sequence_id}_{self.condition}_{self.axis}{self.level:.10g}"
        return f"{self.sequence_id}_{self.condition}"

    @property
    def file(self) -> str:
        return f"videos/{self.file_stem or self.name}.mp4"

    def key(self, log_sha256: str, software: dict) -> str:
        """Hash of everything that determines the clip's frames and file."""
        d = asdict(self)
        d.pop("log_path")
        d.pop("threads")
        if d["detail"] == 1.0:
            d.pop("detail")           # full detail: the same keys (and clips) as before
        if d["axis"] is None:
            d.pop("axis")             # a condition's own clip: the same keys as before
        d.pop("file_stem")          # where it is written does not change its bytes
        d["log_sha256"] = log_sha256
        d["software"] = software
        d["colours"] = D.TEAM_COLOURS
        d["camera_settings"] = D.CAMERA_SETTINGS
        return sha256_bytes(json.dumps(d, sort_keys=True).encode())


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
    """The goal width (m) of the game's server parameters (:attr:`stimuli.game.Game.goal_width`)."""
    return game.goal_width


def clip_motion(job: ClipJob):
    """Read the log (cached) and animate the job's window in its condition."""
    from stimuli.animation import animate
    game = _game(job.log_path)
    return (animate(game, job.start_cycle, job.cycles, condition=job.animation or job.condition,
                    detail=job.detail),
            goal_width_of(game))


def clip_camera(job: ClipJob, motion):
    """The camera path of the job's clip at the animation's 20 Hz (zoom and smoothing are
    computed there, then sampled with the motion)."""
    from stimuli.render.camera import camera_path
    settings = {"view_span": float(job.view_span)} if job.view_span is not None else None
    return camera_path(job.camera, motion, job.defender_side, job.width / job.height, settings)


def gl_info() -> dict:
    from stimuli.render.gl import describe
    return describe()


def _thumbnail(frame: bytes, output: str, width: int, height: int):
    from PIL import Image

    from stimuli.render.renderer import rgb, yuv420_to_rgb
    to_rgb = yuv420_to_rgb if output == "yuv420p" else rgb
    img = Image.fromarray(np.ascontiguousarray(to_rgb(frame, width, height)))
    h = max(1, round(D.THUMB_WIDTH * height / width))
    return img.resize((D.THUMB_WIDTH, h), Image.LANCZOS)


def shared_groups(jobs, paths) -> list[list[int]]:
    """Indices of the jobs that can share one render pass: the same sequence, size,
    antialiasing and fps, and the very same camera path (a camera that follows a player
    differs with the player's animation). In the jobs' order."""
    groups: list[list[int]] = []
    for i, (job, path) in enumerate(zip(jobs, paths)):
        for g in groups:
            j = jobs[g[0]]
            p = paths[g[0]]
            if (job.log_path, job.start_cycle, job.cycles, job.defender_side, job.width,
                    job.height, job.antialias, job.fps) == (
                    j.log_path, j.start_cycle, j.cycles, j.defender_side, j.width, j.height,
                    j.antialias, j.fps) and all(
                    np.array_equal(getattr(path, a), getattr(p, a))
                    for a in ("eye", "target", "fov", "up")):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def render_motion_clips(jobs, motions, goal_width: float, out_dir: Path) -> list[dict]:
    """Render and encode the clips of one sequence into ``out_dir`` (each atomically:
    ``.part`` then rename). Clips seen by the same camera path are rendered together: the
    layer they share (ground, sky) once a frame, then each clip's players over it, one
    encoder per clip. A clip's frames are the same whichever clips it is rendered with.

    Returns one record per job (in order): file, hashes, frames, fps, size, duration, and the
    thumbnail (PNG bytes of the middle frame).
    """
    from stimuli.stimset.resample import resample_motion, resample_path

    out_dir = Path(out_dir)
    jobs = list(jobs)
    paths = [resample_path(clip_camera(job, m), job.fps) for job, m in zip(jobs, motions)]
    shown = [resample_motion(m, job.fps) for job, m in zip(jobs, motions)]
    recs: list = [None] * len(jobs)
    for group in shared_groups(jobs, paths):
        done = _render_group([jobs[i] for i in group], [shown[i] for i in group],
                             paths[group[0]], goal_width, out_dir)
        for i, info in zip(group, done):
            recs[i] = _clip_record(jobs[i], motions[i], info, out_dir)
    return recs


def _render_group(jobs, shown, path, goal_width: float, out_dir: Path) -> list[dict]:
    """Frames of clips that share one camera path -> one encoder each; returns per clip the
    writer's info, the renderer's output format and the thumbnail."""
    from stimuli.video import VideoWriter

    job0 = jobs[0]
    renderer = _renderer(job0.width, job0.height, job0.antialias, goal_width)
    n_frames = len(shown[0].time)
    mid = n_frames // 2
    thumbs: list = [None] * len(jobs)
    writers = []
    try:
        for job in jobs:
            part = out_dir / job.file
            writers.append(VideoWriter(part.with_name(part.name + ".part"), job.width,
                                       job.height, job.fps, pix_fmt=renderer.output,
                                       preset=job.preset, crf=job.crf, threads=job.threads))
        for k, frames in enumerate(renderer.frames_multi(shown, path, job0.defender_side)):
            for c, frame in enumerate(frames):
                if k == mid:
                    thumbs[c] = _thumbnail(frame, renderer.output, job0.width, job0.height)
                writers[c].write(frame)
        infos = [w.close() for w in writers]
    except BaseException:
        for w in writers:
            w.abort()
        raise
    for job, w in zip(jobs, writers):
        os.replace(w.path, out_dir / job.file)
    return [{**info, "frames_format": renderer.output, "thumb": t}
            for info, t in zip(infos, thumbs)]


def _clip_record(job: ClipJob, motion, info: dict, out_dir: Path) -> dict:
    """The record of a finished clip (and its sound files, written here)."""
    from stimuli.video import kick_track, mux_audio, write_wav

    final = out_dir / job.file
    rec = {"file": job.file, "sequence_id": job.sequence_id, "condition": job.condition,
           "frames": info["frames"], "fps": job.fps, "width": job.width, "height": job.height,
           "duration_s": round(info["frames"] / job.fps, 6), "sha256": sha256_file(final),
           "frames_sha256": info["frames_sha256"], "frames_format": info["frames_format"],
           "kicks": int(len(motion.kicks)), "camera": job.camera, "gl": gl_info(),
           "detail": float(job.detail)}
    if job.view_span is not None:
        rec["view_span"] = float(job.view_span)
    if job.sound:
        wav = final.with_suffix(".wav")
        # kick times from the 20 Hz animation: the sound is not quantised to the clip's frames
        times = [int(k[0]) / D.FPS for k in np.asarray(motion.kicks).reshape(-1, 4)]
        write_wav(wav, kick_track(times, rec["duration_s"]))
        rec["sound"] = {"file": f"videos/{wav.name}", "sha256": sha256_file(wav),
                        "kick_times_s": times}
        if job.mux_sound:
            muxed = final.with_name(f"{final.stem}_sound.mp4")
            tmp = muxed.with_name(muxed.name + ".part")
            mux_audio(final, wav, tmp)
            os.replace(tmp, muxed)
            rec["sound"]["video"] = f"videos/{muxed.name}"
            rec["sound"]["video_sha256"] = sha256_file(muxed)
    if info.get("thumb") is not None:
        buf = io.BytesIO()
        info["thumb"].save(buf, format="PNG")
        rec["_thumb"] = buf.getvalue()
    return rec


def render_motion_clip(job: ClipJob, motion, goal_width: float, out_dir: Path) -> dict:
    """Render and encode one clip into ``out_dir`` (see :func:`render_motion_clips`)."""
    return render_motion_clips([job], [motion], goal_width, out_dir)[0]


def render_clips(jobs, out_dir: str) -> list[dict]:
    """Worker entry point (local processes): the clips of one sequence (see
    :func:`render_motion_clips`); one record per job."""
    jobs = list(jobs)
    threads = jobs[0].threads if jobs else None
    if threads and "LP_NUM_THREADS" not in os.environ:
        os.environ["LP_NUM_THREADS"] = str(threads)
    motions, gws = zip(*(clip_motion(job) for job in jobs))
    return render_motion_clips(jobs, list(motions), gws[0], Path(out_dir))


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
        files = {rec["file"]: (Path(tmp) / rec["file"]).read_bytes()}
        snd = rec.get("sound") or {}
        for key in ("file", "video"):
            if key in snd:
                files[snd[key]] = (Path(tmp) / snd[key]).read_bytes()
        rec["_files"] = files
    return rec
