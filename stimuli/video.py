"""Video files: a streaming H.264 encoder, probing, and the synthesised kick sound.

Frames stream to the ``ffmpeg`` binary shipped by imageio-ffmpeg through a pipe (raw RGBA
in, H.264 yuv420p MP4 with ``+faststart`` out). A writer thread hashes and pipes each frame
while the caller renders the next one, and ffmpeg encodes in its own process: rendering and
encoding overlap on separate cores, and at most a few frames are held in memory whatever the
clip's length.

The kick sound (optional) is synthesised - a short low "thump" plus a damped noise click - and
written as a WAV file per clip; :func:`mux_audio` makes a copy of a video with it as an AAC
track (the videos themselves have no audio track: PsychoPy plays those best).
"""
from __future__ import annotations

import hashlib
import queue
import subprocess
import threading
import time
import wave
from pathlib import Path

import numpy as np

from formats.files import sha256_file  # noqa: F401  (re-exported: the one helper is formats.files)
from formats.options import check_option
from stimuli.errors import StimuliError
from stimuli.render import defaults as D


FRAME_BYTES = {"yuv420p": 1.5, "rgba": 4, "rgb24": 3}


def ffmpeg_exe() -> str:
    """Path of the ffmpeg binary (imageio-ffmpeg's, or ``$IMAGEIO_FFMPEG_EXE``)."""
    try:
        import imageio_ffmpeg
        return imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:   # pragma: no cover - imageio-ffmpeg is a dependency
        raise StimuliError(f"no ffmpeg binary for video encoding: {exc}") from exc


def ffmpeg_version() -> str:
    out = subprocess.run([ffmpeg_exe(), "-version"], capture_output=True, text=True)
    return out.stdout.split("\n", 1)[0].replace("ffmpeg version ", "").split(" ")[0]


def _widen_pipe(pipe, size: int = 1 << 20) -> None:
    """Make the pipe to ffmpeg hold a whole frame or most of one (Linux: F_SETPIPE_SZ, up to
    /proc/sys/fs/pipe-max-size): a 64 KiB pipe wakes both processes 20 times a 720p frame."""
    try:
        import fcntl
        fcntl.fcntl(pipe.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), size)
    except (ImportError, OSError, ValueError):
        pass             # another system, or a lower limit: the default pipe works as well


class VideoWriter:
    """Encode frames to an MP4 file as they come.

    Parameters
    ----------
    path : output file (written as MP4 whatever its suffix).
    width, height : frame size; both even (yuv420p).
    fps : frames per second (default 20).
    pix_fmt : layout of the frames given to :meth:`write`: 'yuv420p' (I420, BT.709 limited
        range, as :class:`stimuli.render.renderer.Renderer` makes with ``output='yuv420p'``),
        'rgba' or 'rgb24' (converted by ffmpeg with the same BT.709 matrix).
    preset, crf : libx264 speed preset and quality.
    threads : encoder threads (None: ffmpeg's choice).
    queue_frames : frames buffered between the caller and the encoder.

    Attributes
    ----------
    frames : number of frames written.
    frames_sha256 : hex SHA-256 over the raw frames in order (after :meth:`close`).
    hash_cpu_s, pipe_cpu_s : CPU seconds the writer thread spent hashing and writing to the
        pipe (for ``vrc bench render``).
    """

    def __init__(self, path, width: int, height: int, fps: int = D.FPS, *, pix_fmt: str = "rgba",
                 preset: str = D.VIDEO_PRESET, crf: int = D.VIDEO_CRF, threads: int | None = None,
                 queue_frames: int = 3):
        if width % 2 or height % 2:
            raise StimuliError(f"video size {width}x{height}: width and height must be even "
                               "(H.264 yuv420p)")
        self.path = Path(path)
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        check_option(pix_fmt, FRAME_BYTES, "pixel format", error=StimuliError)
        self.pix_fmt = pix_fmt
        self.bytes_per_frame = int(self.width * self.height * FRAME_BYTES[pix_fmt])
        self.frames = 0
        self.hash_cpu_s = self.pipe_cpu_s = 0.0    # CPU of the writer thread (benchmarks)
        self._hash = hashlib.sha256()
        self.frames_sha256 = None
        tags = ["-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709",
                "-color_range", "tv"]
        cmd = [ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin", "-y",
               "-f", "rawvideo", "-pix_fmt", pix_fmt, "-s", f"{self.width}x{self.height}",
               "-r", str(self.fps)]
        if pix_fmt == "yuv420p":
            # the I420 frames are BT.709 limited range already: said so, ffmpeg passes them to
            # the encoder as they are. Untagged, it took them for BT.601 and converted them to
            # the output's BT.709 through RGB: a colour shift, and 5 ms of CPU a 720p frame.
            cmd += tags
        cmd += ["-i", "pipe:0", "-an"]
        if pix_fmt != "yuv420p":      # RGB in: ffmpeg converts, with the same matrix
            cmd += ["-vf", "scale=out_color_matrix=bt709:out_range=tv"]
        cmd += ["-c:v", D.VIDEO_CODEC, "-preset", preset, "-crf", str(crf),
               "-pix_fmt", D.PIXEL_FORMAT, "-r", str(self.fps), *tags,
               "-flags", "+bitexact", "-fflags", "+bitexact", "-map_metadata", "-1",
               "-movflags", "+faststart"]
        if threads:
            cmd += ["-threads", str(int(threads))]
        cmd += ["-f", "mp4", str(self.path)]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StimuliError(f"{self.path.parent}: cannot create the folder ({exc.strerror})") from exc
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE)
        _widen_pipe(self._proc.stdin)
        self._err: list[bytes] = []
        self._errt = threading.Thread(target=lambda: self._err.append(self._proc.stderr.read()),
                                      daemon=True)
        self._errt.start()
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, queue_frames))
        self._fail: BaseException | None = None
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()
        self._closed = False

    def _pump(self) -> None:
        clock = time.thread_time
        while True:
            frame = self._queue.get()
            if frame is None:
                return
            if self._fail is not None:
                continue
            try:
                t0 = clock()
                self._hash.update(frame)
                t1 = clock()
                self._proc.stdin.write(frame)
                self.hash_cpu_s += t1 - t0
                self.pipe_cpu_s += clock() - t1
            except BaseException as exc:   # broken pipe: ffmpeg died (reported by close)
                self._fail = exc

    def write(self, frame) -> None:
        """Queue one frame (bytes-like, ``width * height * 1.5 / 4 / 3`` bytes for yuv420p /
        rgba / rgb24)."""
        if len(frame) != self.bytes_per_frame:
            raise StimuliError(f"frame of {len(frame)} bytes: expected {self.bytes_per_frame}")
        if self._fail is not None:
            self.close()
        self._queue.put(frame)
        self.frames += 1

    def close(self) -> dict:
        """Finish the file; raises :class:`StimuliError` if ffmpeg failed (e.g. disk full)."""
        if self._closed:
            return self.info()
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        rc = self._proc.wait()
        self._errt.join(timeout=5)
        if rc != 0 or self._fail is not None:
            msg = b"".join(self._err).decode(errors="replace").strip().splitlines()
            tail = msg[-1] if msg else f"ffmpeg exited with status {rc}"
            raise StimuliError(f"{self.path}: video encoding failed: {tail}")
        self.frames_sha256 = self._hash.hexdigest()
        return self.info()

    def abort(self) -> None:
        """Stop encoding and remove the partial file."""
        self._closed = True
        try:
            self._proc.kill()
        except OSError:
            pass
        self._queue.put(None)
        self._thread.join(timeout=5)
        self._proc.wait()
        try:
            self.path.unlink()
        except OSError:
            pass

    def info(self) -> dict:
        return {"frames": self.frames, "fps": self.fps, "width": self.width,
                "height": self.height, "frames_sha256": self.frames_sha256}

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


def probe(path) -> dict:
    """Frames, fps, width, height, duration (s), codec, pixel format, audio of a video file.

    The frame count is counted by demuxing (packets), not taken from the header.
    """
    import av
    path = Path(path)
    try:
        with av.open(str(path)) as box:
            vs = [s for s in box.streams if s.type == "video"]
            if not vs:
                raise StimuliError(f"{path}: no video stream")
            v = vs[0]
            n = sum(1 for p in box.demux(v) if p.size)
            rate = v.average_rate or v.guessed_rate
            fps = float(rate) if rate else 0.0
            dur = float(v.duration * v.time_base) if v.duration is not None else (
                float(box.duration) / 1e6 if box.duration else 0.0)
            return {"frames": n, "fps": fps, "width": v.codec_context.width,
                    "height": v.codec_context.height, "duration_s": dur,
                    "codec": v.codec_context.name, "pix_fmt": v.codec_context.pix_fmt or "",
                    "audio": any(s.type == "audio" for s in box.streams)}
    except StimuliError:
        raise
    except Exception as exc:
        raise StimuliError(f"{path}: not a readable video ({exc})") from exc


def frame_at(path, index: int) -> np.ndarray:
    """Decode frame ``index`` of a video as an (H, W, 3) uint8 RGB array."""
    import av
    with av.open(str(path)) as box:
        for i, fr in enumerate(box.decode(video=0)):
            if i == index:
                return fr.to_ndarray(format="rgb24")
    raise StimuliError(f"{path}: has no frame {index}")


# ---------------------------------------------------------------------------------------
# Kick sound
# ---------------------------------------------------------------------------------------
def kick_sample(rate: int = D.SOUND_RATE, seconds: float = D.KICK_SOUND_S) -> np.ndarray:
    """One synthesised kick: a falling 150->60 Hz thump plus a 2 ms-damped noise click.

    Deterministic (fixed noise seed); float in [-1, 1].
    """
    t = np.arange(int(rate * seconds)) / rate
    freq = 60 + 90 * np.exp(-t / 0.02)
    phase = 2 * np.pi * np.cumsum(freq) / rate
    thump = np.sin(phase) * np.exp(-t / 0.035)
    noise = np.random.default_rng(0).standard_normal(len(t))
    click = noise * np.exp(-t / 0.002)
    s = 0.8 * thump + 0.35 * click
    return s / np.max(np.abs(s))


def kick_track(kick_times_s, duration_s: float, rate: int = D.SOUND_RATE,
               level: float = D.KICK_SOUND_LEVEL) -> np.ndarray:
    """A mono int16 track of ``duration_s`` with one kick sound at each time (seconds)."""
    n = int(round(duration_s * rate))
    out = np.zeros(n)
    kick = kick_sample(rate) * level
    for t in kick_times_s:
        i = int(round(float(t) * rate))
        if 0 <= i < n:
            m = min(len(kick), n - i)
            out[i:i + m] += kick[:m]
    return (np.clip(out, -1, 1) * 32767).astype("<i2")


def write_wav(path, samples: np.ndarray, rate: int = D.SOUND_RATE) -> None:
    """Write mono 16-bit PCM."""
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.asarray(samples, dtype="<i2").tobytes())


def mux_audio(video, wav, out) -> None:
    """Copy ``video`` with ``wav`` as an AAC audio track into ``out`` (video not re-encoded)."""
    cmd = [ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin", "-y",
           "-i", str(video), "-i", str(wav), "-map", "0:v:0", "-map", "1:a:0",
           "-c:v", "copy", "-c:a", "aac", "-b:a", "128k", "-shortest",
           "-flags", "+bitexact", "-fflags", "+bitexact", "-map_metadata", "-1",
           "-movflags", "+faststart", "-f", "mp4", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        tail = (res.stderr.strip().splitlines() or [f"status {res.returncode}"])[-1]
        raise StimuliError(f"{out}: muxing the kick sound failed: {tail}")
