"""One clip: the job that describes it and the worker that animates, renders and encodes it.

A :class:`ClipJob` is picklable: local worker processes and Dask workers receive it. Renderers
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

from stimuli.digest import sha256_bytes, sha256_file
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
    # the clip's file name without .mp4 (None: its name); a rebuild writes a clip of the live
    # set's under another (<name>-2): the old set stays whole until the manifest is swapped
    file_stem: str | None = None

    @property
    def name(self) -> str:
        return f"{self.sequence_id}_{self.condition}"

    @property
    def file(self) -> str:
        return f"videos/{self.file_stem or self.name}.mp4"

    def key(self, log_sha256: str, software: dict) -> str:
        """Hash of everything that determines the clip's frames and file."""
        d = asdict(self)
        d.pop("log_path")
        d.pop("threads")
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
    return (animate(game, job.start_cycle, job.cycles, condition=job.animation or job.condition),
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


def render_motion_clip(job: ClipJob, motion, goal_width: float, out_dir: Path) -> dict:
    """Render and encode one clip into ``out_dir`` (atomically: ``.part`` then rename).

    Returns the clip's record: file, hashes, frames, fps, size, duration, and the thumbnail
    (PNG bytes of the middle frame).
    """
    from PIL import Image

    from stimuli.render.renderer import rgb, yuv420_to_rgb
    from stimuli.video import VideoWriter, kick_track, mux_audio, write_wav

    out_dir = Path(out_dir)
    final = out_dir / job.file
    part = final.with_name(final.name + ".part")
    from stimuli.stimset.resample import resample_motion, resample_path

    renderer = _renderer(job.width, job.height, job.antialias, goal_width)
    path = resample_path(clip_camera(job, motion), job.fps)
    shown = resample_motion(motion, job.fps)
    n_frames = len(shown.time)
    mid = n_frames // 2
    thumb = None
    writer = VideoWriter(part, job.width, job.height, job.fps, pix_fmt=renderer.output,
                         preset=job.preset, crf=job.crf, threads=job.threads)
    try:
        for k, frame in enumerate(renderer.frames(shown, path, job.defender_side)):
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
           "frames": info["frames"], "fps": job.fps, "width": job.width, "height": job.height,
           "duration_s": round(info["frames"] / job.fps, 6), "sha256": sha256_file(final),
           "frames_sha256": info["frames_sha256"], "frames_format": renderer.output,
           "kicks": int(len(motion.kicks)), "camera": job.camera, "gl": gl_info()}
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
    if thumb is not None:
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
        files = {rec["file"]: (Path(tmp) / rec["file"]).read_bytes()}
        snd = rec.get("sound") or {}
        for key in ("file", "video"):
            if key in snd:
                files[snd[key]] = (Path(tmp) / snd[key]).read_bytes()
        rec["_files"] = files
    return rec
