"""Frame-locked clip player: every frame of a clip on screen for its exact number of flips.

PsychoPy's MovieStim picks the frame by the wall clock and skips frames when a flip is late.
:class:`ClipPlayer` picks it by **flip count**: at refresh rate R and clip rate f, frame i is on
screen from flip ``floor(i*R/f)`` to the flip before ``floor((i+1)*R/f)`` (60 Hz, 20 fps: 3 flips
each; 60 Hz, 7 fps: 8 or 9). A thread decodes the clip with PyAV ahead of the screen into a
bounded queue (:data:`experiment.defaults.PLAYER_QUEUE_FRAMES` frames, RGBA, about 3.5 MiB each
at 1280x720, so memory stays flat); the main thread uploads each frame once into a texture (two
textures in turn, the next frame uploaded while the current one is held) and draws it. The
frames are RGBA because software OpenGL (llvmpipe) copies RGBA into an RGBA texture as it is
but converts RGB pixel by pixel: 0.5 instead of 5 ms a 1280x720 frame on the main thread,
while PyAV's conversion to RGBA costs the decoding thread no more than to RGB.

A frame that is not decoded when its flip comes is never skipped: the previous frame is held one
more flip and that flip is recorded as late. Policy ``"hold"`` (the default) then gives every
frame its full number of flips, so the clip ends later by the late flips; ``"catch-up"``
shortens the following frames (one flip at least) until the nominal schedule is reached again.
docs/trials.md ("Presentation") explains why ``hold`` is the default.

Where no vsync paces the flips (Xvfb, some remote desktops) :func:`measure_refresh` says so and
the player paces its flips to a nominal rate itself (``--refresh-hz``, default 60).

This module needs PsychoPy's window (OpenGL through pyglet) only when a clip is played;
:func:`flips_per_frame`, :func:`check_rate` and :func:`measure_refresh` are plain functions.
"""
from __future__ import annotations

import ctypes
import io
import queue
import threading
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Callable, NamedTuple

from experiment import defaults
from experiment.errors import SessionError
from formats.options import check_option

_EOF = object()


@dataclass(frozen=True)
class Refresh:
    """How flips are paced in this window.

    Attributes
    ----------
    measured_hz : float or None
        ``win.getActualFrameRate`` at start (None: no stable rate could be measured).
    hz : float
        The rate the frame schedule uses (whole Hz: a 59.94 Hz display shows every 20 fps frame
        for 3 refreshes, i.e. the clip runs 0.1 % slow, rather than 2 or 3 refreshes).
    paced : bool
        True where the player paces the flips itself (no vsync); False where vsync does.
    reason : str
        One line for session.json and the display check.
    """

    measured_hz: float | None
    hz: float
    paced: bool
    reason: str

    def to_dict(self) -> dict:
        return {"measured_hz": None if self.measured_hz is None else round(self.measured_hz, 3),
                "refresh_hz": self.hz, "pacing": "player" if self.paced else "vsync",
                "pacing_reason": self.reason}


#: OpenGL renderers that draw in software (Mesa's llvmpipe, softpipe and swrast, Google's
#: SwiftShader): their flips are never locked to a display's refresh.
SOFTWARE_RENDERERS: tuple[str, ...] = ("llvmpipe", "softpipe", "swrast", "software rasterizer",
                                       "swiftshader")


def is_software_renderer(renderer: str | None) -> bool:
    """Whether a GL_RENDERER string names a software rasteriser (:data:`SOFTWARE_RENDERERS`)."""
    return bool(renderer) and any(k in renderer.lower() for k in SOFTWARE_RENDERERS)


def refresh_from_rate(measured: float | None, nominal_hz: float = defaults.REFRESH_HZ,
                      again: float | None = None, renderer: str | None = None) -> Refresh:
    """The pacing that follows from a measured frame rate (see :class:`Refresh`).

    ``again``: a second measurement; unpaced flips (no vsync) run at whatever rate the machine
    allows at the moment, so two measurements that differ by more than 2 % mean no vsync, even
    inside the plausible range (a busy machine under Xvfb can flip at a steady-looking 150 Hz).
    ``renderer``: the window's GL_RENDERER; a software renderer has no vsync however steady its
    flips look (two Xvfb windows side by side once measured 125.04 Hz twice).
    """
    lo, hi = defaults.VSYNC_RANGE_HZ
    if not nominal_hz > 0:
        raise SessionError(f"--refresh-hz must be > 0, got {nominal_hz}")
    if is_software_renderer(renderer):
        return Refresh(None if measured is None else float(measured), float(nominal_hz), True,
                       f"software OpenGL ({renderer}) has no vsync: flips paced by the player to "
                       f"a nominal {nominal_hz:g} Hz (--refresh-hz)")
    if measured is None or (again is not None and not abs(again - measured) <= 0.02 * measured):
        what = ("no stable refresh rate measured" if measured is None or again is None else
                f"two measurements differ ({measured:.1f} and {again:.1f} Hz)")
        return Refresh(measured, float(nominal_hz), True,
                       f"{what} (no vsync): flips paced by the player to a nominal "
                       f"{nominal_hz:g} Hz (--refresh-hz)")
    if not lo <= measured <= hi:
        return Refresh(float(measured), float(nominal_hz), True,
                       f"measured {measured:.1f} Hz is outside {lo:g}-{hi:g} Hz (no vsync): flips "
                       f"paced by the player to a nominal {nominal_hz:g} Hz (--refresh-hz)")
    return Refresh(float(measured), float(round(measured)), False,
                   f"vsync at {measured:.2f} Hz paces the flips; schedule at {round(measured)} Hz")


def measure_refresh(win, nominal_hz: float = defaults.REFRESH_HZ) -> Refresh:
    """Measure the window's refresh rate twice (``win.getActualFrameRate``); decide the pacing.

    Once only where the first finds no stable rate or the renderer is software OpenGL: the
    second measurement could not change the decision (:func:`refresh_from_rate`)."""
    def rate():
        return win.getActualFrameRate(nIdentical=10, nMaxFrames=60, nWarmUpFrames=10,
                                      threshold=1)
    renderer = gl_renderer()
    first = rate()
    again = None if first is None or is_software_renderer(renderer) else rate()
    return refresh_from_rate(first, nominal_hz, again, renderer=renderer)


def gl_renderer() -> str | None:
    """The current OpenGL context's GL_RENDERER (None where it cannot be read)."""
    try:
        from pyglet import gl
        name = gl.glGetString(gl.GL_RENDERER)
        return ctypes.cast(name, ctypes.c_char_p).value.decode("utf-8", "replace") if name else None
    except Exception:           # no pyglet context: the measurement decides alone
        return None


def check_rate(refresh_hz: float, fps: float, what: str = "the clip") -> None:
    """Refuse a refresh rate below twice the clip rate (a frame needs 2 flips at least)."""
    if not fps > 0:
        raise SessionError(f"{what}: frame rate {fps!r} fps; expected a rate > 0")
    if refresh_hz < 2 * fps:
        raise SessionError(
            f"{what}: {fps:g} frames per second need a display of at least {2 * fps:g} Hz "
            f"(2 refreshes per frame), but the refresh rate is {refresh_hz:g} Hz; use a faster "
            f"display or, without vsync, a higher --refresh-hz")


def _frac(x: float) -> Fraction:
    return Fraction(str(float(x)))


def first_flip(i: int, refresh_hz: float, fps: float) -> int:
    """The flip on which frame ``i`` first appears in the nominal schedule: floor(i*R/f)."""
    return int(i * _frac(refresh_hz) // _frac(fps))


def flips_per_frame(i: int, refresh_hz: float, fps: float) -> int:
    """Flips of frame ``i``: floor((i+1)*R/f) - floor(i*R/f)."""
    return first_flip(i + 1, refresh_hz, fps) - first_flip(i, refresh_hz, fps)


def frame_at_flip(k: int, refresh_hz: float, fps: float) -> int:
    """The frame the nominal schedule shows on flip ``k`` (the largest i with first_flip <= k)."""
    r, f = _frac(refresh_hz), _frac(fps)
    i = int(k * f // r)
    while first_flip(i + 1, refresh_hz, fps) <= k:      # exact rational floor corrections
        i += 1
    while i > 0 and first_flip(i, refresh_hz, fps) > k:
        i -= 1
    return i


class Flip(NamedTuple):
    """One flip of a presentation (a row of frames.csv)."""

    t: float            # flip time (core.getTime clock)
    pts: float          # presentation time stamp of the frame on screen (s)
    frame: int          # index of the clip frame on screen after this flip
    scheduled: int      # the frame the schedule called for
    late: int           # 1 where frame != scheduled


@dataclass
class PlayStats:
    """Summary of one presentation (first viewing -> trials.csv)."""

    flips: int
    frames_shown: int
    frames_late: int
    max_flip_interval_ms: float
    duration_s: float
    decode_ms_per_frame: float
    upload_ms_per_frame: float
    policy: str
    refresh_hz: float


def summarize(log: list[Flip], player: "ClipPlayer | None" = None) -> PlayStats:
    """Counts and timings of one presentation's flip log."""
    ts = [f.t for f in log]
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    return PlayStats(
        flips=len(log), frames_shown=len({f.frame for f in log}),
        frames_late=sum(f.late for f in log),
        max_flip_interval_ms=1000.0 * max(gaps) if gaps else 0.0,
        duration_s=(ts[-1] - ts[0]) if ts else 0.0,
        decode_ms_per_frame=player.decode_ms_per_frame if player else float("nan"),
        upload_ms_per_frame=player.upload_ms_per_frame if player else float("nan"),
        policy=player.policy if player else "", refresh_hz=player.refresh.hz if player else 0.0)


class _Decoder(threading.Thread):
    """Decodes the clip into a bounded queue of (index, pts, RGBA array); then _EOF."""

    def __init__(self, source, maxsize: int, delay: Callable[[int], float] | None):
        super().__init__(daemon=True, name="clip-decoder")
        self.source = source
        self.q: queue.Queue = queue.Queue(maxsize=maxsize)
        self.stop = threading.Event()
        self.delay = delay
        self.error: str | None = None
        self.decode_s: list[float] = []
        self.size: tuple[int, int] | None = None
        self.rate: float | None = None

    def _put(self, item) -> bool:
        while not self.stop.is_set():
            try:
                self.q.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def run(self) -> None:
        import av
        import numpy as np
        try:
            src = io.BytesIO(self.source) if isinstance(self.source, (bytes, bytearray,
                                                                       memoryview)) else str(self.source)
            with av.open(src) as box:
                st = box.streams.video[0]
                st.thread_type = "AUTO"
                self.rate = float(st.average_rate) if st.average_rate else None
                frames = box.decode(st)
                i = 0
                while not self.stop.is_set():
                    t0 = time.perf_counter()
                    try:
                        fr = next(frames)
                    except StopIteration:
                        break
                    arr = np.ascontiguousarray(fr.to_ndarray(format="rgba"))
                    self.decode_s.append(time.perf_counter() - t0)
                    if self.delay is not None:           # test hook: a slow decoder
                        d = self.delay(i)
                        if d:
                            time.sleep(d)
                    pts = float(fr.time) if fr.time is not None else float("nan")
                    if not self._put((i, pts, arr)):
                        return
                    i += 1
        except Exception as exc:  # noqa: BLE001 - reported to the main thread as one line
            self.error = f"{type(exc).__name__}: {exc}"
        self._put(_EOF)


class _Textures:
    """Two GL textures in turn: the frame on screen and the next one, uploaded ahead.

    A texture is put on screen by a framebuffer blit (a copy; with software OpenGL about 4x
    cheaper than drawing a textured quad at 1280x720), else by a textured quad.
    """

    def __init__(self, win, width: int, height: int):
        from pyglet import gl as GL
        self.GL, self.win = GL, win
        self.w, self.h = width, height
        self.ids = [GL.GLuint(0), GL.GLuint(0)]
        self.frame = [-1, -1]            # clip frame held by each texture
        for tid in self.ids:
            GL.glGenTextures(1, ctypes.byref(tid))
            GL.glBindTexture(GL.GL_TEXTURE_2D, tid)
            GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA8, width, height, 0, GL.GL_RGBA,
                            GL.GL_UNSIGNED_BYTE, None)
            for p in (GL.GL_TEXTURE_MAG_FILTER, GL.GL_TEXTURE_MIN_FILTER):
                GL.glTexParameteri(GL.GL_TEXTURE_2D, p, GL.GL_LINEAR)
            for p in (GL.GL_TEXTURE_WRAP_S, GL.GL_TEXTURE_WRAP_T):
                GL.glTexParameteri(GL.GL_TEXTURE_2D, p, GL.GL_CLAMP_TO_EDGE)
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        self.upload_s: list[float] = []
        self.covered = False             # the last draw filled the window (see _Stim.covers)
        self.fbos = [GL.GLuint(0), GL.GLuint(0)]
        try:
            prev = GL.GLint(0)
            GL.glGetIntegerv(GL.GL_READ_FRAMEBUFFER_BINDING, ctypes.byref(prev))
            ok = True
            for fbo, tid in zip(self.fbos, self.ids):
                GL.glGenFramebuffers(1, ctypes.byref(fbo))
                GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, fbo)
                GL.glFramebufferTexture2D(GL.GL_READ_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                          GL.GL_TEXTURE_2D, tid, 0)
                ok = ok and GL.glCheckFramebufferStatus(
                    GL.GL_READ_FRAMEBUFFER) == GL.GL_FRAMEBUFFER_COMPLETE
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, prev.value)
            self.blit = ok
        except Exception:  # noqa: BLE001 - no framebuffer objects: draw a quad instead
            self.blit = False

    def slot_of(self, frame: int) -> int | None:
        return self.frame.index(frame) if frame in self.frame else None

    def upload(self, frame: int, arr, keep: int) -> int:
        """Put ``arr`` (h x w x 4 uint8, RGBA) into the texture not holding frame ``keep``."""
        GL = self.GL
        slot = 1 if self.frame[0] == keep else 0
        t0 = time.perf_counter()
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.ids[slot])
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 4)
        GL.glTexSubImage2D(GL.GL_TEXTURE_2D, 0, 0, 0, self.w, self.h, GL.GL_RGBA,
                           GL.GL_UNSIGNED_BYTE, arr.ctypes.data_as(ctypes.c_void_p))
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        self.upload_s.append(time.perf_counter() - t0)
        self.frame[slot] = frame
        return slot

    def draw(self, slot: int) -> None:
        """The texture fills the window, aspect kept."""
        if self.blit:
            self._blit(slot)
        else:
            self._quad(slot)

    def _blit(self, slot: int) -> None:
        GL = self.GL
        vp = (GL.GLint * 4)()
        GL.glGetIntegerv(GL.GL_VIEWPORT, vp)
        read, draw = GL.GLint(0), GL.GLint(0)
        GL.glGetIntegerv(GL.GL_READ_FRAMEBUFFER_BINDING, ctypes.byref(read))
        GL.glGetIntegerv(GL.GL_DRAW_FRAMEBUFFER_BINDING, ctypes.byref(draw))
        fw, fh = vp[2], vp[3]
        s = min(fw / self.w, fh / self.h)
        dw, dh = int(round(self.w * s)), int(round(self.h * s))
        x0, y0 = vp[0] + (fw - dw) // 2, vp[1] + (fh - dh) // 2
        win_w, win_h = (int(v) for v in self.win.size)
        self.covered = (x0, y0, dw, dh) == (0, 0, win_w, win_h)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self.fbos[slot])
        # texture row 0 is the image's top row: flipped onto the window's top
        GL.glBlitFramebuffer(0, 0, self.w, self.h, x0, y0 + dh, x0 + dw, y0,
                             GL.GL_COLOR_BUFFER_BIT,
                             GL.GL_NEAREST if (dw, dh) == (self.w, self.h) else GL.GL_LINEAR)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, read.value)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, draw.value)

    def _quad(self, slot: int) -> None:
        """Fallback: a textured quad (window units: pixels, origin centre)."""
        GL, win = self.GL, self.win
        ww, wh = (float(v) for v in win.size)
        s = min(ww / self.w, wh / self.h)
        x, y = self.w * s / 2.0, self.h * s / 2.0
        GL.glEnable(GL.GL_TEXTURE_2D)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glColor4f(1, 1, 1, 1)
        GL.glPushMatrix()
        win.setScale("pix")
        # texture row 0 is the image's top row: t = 0 at the top edge
        arr = (GL.GLfloat * 20)(0, 1, -x, -y, 0.0,
                                1, 1, x, -y, 0.0,
                                1, 0, x, y, 0.0,
                                0, 0, -x, y, 0.0)
        GL.glPushAttrib(GL.GL_ENABLE_BIT)
        GL.glBindTexture(GL.GL_TEXTURE_2D, self.ids[slot])
        GL.glPushClientAttrib(GL.GL_CLIENT_VERTEX_ARRAY_BIT)
        GL.glInterleavedArrays(GL.GL_T2F_V3F, 0, arr)
        GL.glDrawArrays(GL.GL_QUADS, 0, 4)
        GL.glPopClientAttrib()
        GL.glPopAttrib()
        GL.glPopMatrix()
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        GL.glDisable(GL.GL_TEXTURE_2D)

    def free(self) -> None:
        try:
            for fbo in self.fbos:
                if fbo.value:
                    self.GL.glDeleteFramebuffers(1, ctypes.byref(fbo))
                    fbo.value = 0
            for tid in self.ids:
                if tid.value:
                    self.GL.glDeleteTextures(1, ctypes.byref(tid))
                    tid.value = 0
        except Exception:  # noqa: BLE001 - the GL context may already be gone
            pass


class _Stim:
    """What the flip callback draws: the texture slot of the frame on screen."""

    def __init__(self, tex: _Textures):
        self.tex, self.slot = tex, 0

    def draw(self) -> None:
        self.tex.draw(self.slot)

    @property
    def covers(self) -> bool:
        """Whether the last draw filled the whole window (nothing of the frame before shows)."""
        return self.tex.covered


@dataclass
class ClipPlayer:
    """One presentation of one clip, frame-locked (see the module docstring).

    Parameters
    ----------
    win : psychopy.visual.Window
    source : bytes or path
        The clip file's content (the bytes whose sha256 was checked) or its path.
    refresh : Refresh
        From :func:`measure_refresh`.
    fps : float, optional
        The clip's frame rate (the manifest's); default: the stream's rate.
    frames : int, optional
        The clip's frame count (the manifest's); the player then knows the last frame without
        waiting for the end of the stream. Default: play until the stream ends.
    speed : float
        Simulated sessions only: the clip runs ``speed`` times faster (one flip per frame at
        least, still never a skipped frame).
    policy : "hold" or "catch-up"
    queue_frames : int
        Decoded frames held ahead of the screen.
    decode_delay : callable(frame index) -> seconds, optional
        Test hook: the decoding thread sleeps this long after decoding the frame.
    name : str
        The clip's name for messages.
    """

    win: object
    source: object
    refresh: Refresh
    fps: float | None = None
    frames: int | None = None
    speed: float = 1.0
    policy: str = defaults.LATE_POLICY
    queue_frames: int = defaults.PLAYER_QUEUE_FRAMES
    decode_delay: Callable[[int], float] | None = None
    name: str = "clip"
    _dec: _Decoder | None = field(default=None, init=False, repr=False)
    _tex: _Textures | None = field(default=None, init=False, repr=False)
    _items: dict = field(default_factory=dict, init=False, repr=False)
    _eof_at: int | None = field(default=None, init=False, repr=False)
    _n_seen: int = field(default=0, init=False, repr=False)
    _upload_s: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self):
        check_option(self.policy, defaults.LATE_POLICIES, "late policy", sep=";",
                     error=SessionError)
        if isinstance(self.source, (str, Path)) and not Path(self.source).is_file():
            raise SessionError(f"{self.source}: clip file not found")

    # --- decoding --------------------------------------------------------------------------------
    def prepare(self, timeout: float = 20.0) -> None:
        """Start decoding and wait for the first frame, uploaded (call before the ready screen)."""
        if self._dec is not None:
            return
        self._dec = _Decoder(self.source, max(2, int(self.queue_frames)), self.decode_delay)
        self._dec.start()
        first = self._fetch(0, time.perf_counter() + timeout)
        if first is None:
            raise SessionError(f"{self.name}: the first frame was not decoded within "
                               f"{timeout:g} s")
        if first is _EOF:
            raise SessionError(f"{self.name}: no video frame could be decoded"
                               + (f" ({self._dec.error})" if self._dec.error else ""))
        _, _, arr = first
        h, w = arr.shape[:2]
        if self.fps is None:
            self.fps = self._dec.rate or 0.0
        check_rate(self.refresh.hz, float(self.fps), self.name)
        self._tex = _Textures(self.win, w, h)
        self._tex.upload(0, arr, keep=-1)

    def _fetch(self, i: int, until: float):
        """Frame ``i`` as (i, pts, arr) if decoded by ``until`` (perf_counter), else None;
        _EOF if the stream ended before frame ``i``."""
        if i in self._items:
            return self._items[i]
        while self._eof_at is None:
            wait = until - time.perf_counter()
            try:
                item = self._dec.q.get(timeout=wait) if wait > 0 else self._dec.q.get_nowait()
            except queue.Empty:
                return None
            if item is _EOF:
                self._eof_at = self._n_seen
                if self._dec.error:
                    raise SessionError(f"{self.name}: decoding failed at frame "
                                       f"{self._eof_at} ({self._dec.error})")
                break
            self._n_seen += 1
            self._items[item[0]] = item
            if item[0] == i:
                return item
        return _EOF

    def _is_last(self, i: int) -> bool:
        if self.frames is not None and i >= self.frames - 1:
            return True
        return self._eof_at is not None and i >= self._eof_at - 1

    @property
    def buffered(self) -> int:
        """Frames decoded and waiting (the decoder's queue plus those fetched, not yet shown)."""
        return (self._dec.q.qsize() if self._dec else 0) + len(self._items)

    @property
    def decoder_done(self) -> bool:
        return self._dec is not None and not self._dec.is_alive()

    @property
    def decode_ms_per_frame(self) -> float:
        d = self._dec.decode_s if self._dec else []
        return 1000.0 * sum(d) / len(d) if d else float("nan")

    @property
    def upload_ms_per_frame(self) -> float:
        u = self._tex.upload_s if self._tex else self._upload_s
        return 1000.0 * sum(u) / len(u) if u else float("nan")

    # --- playing ---------------------------------------------------------------------------------
    def play(self, flip: Callable[[object, float | None], float]) -> list[Flip]:
        """Show every frame, in order, for its flips; return the flip log.

        ``flip(stim, not_before)`` draws ``stim`` (and whatever else the screen shows), flips no
        sooner than ``not_before`` (core.getTime clock; None: at once) and returns the flip time.
        """
        self.prepare()
        if 0 not in self._items:
            raise RuntimeError(f"{self.name}: a ClipPlayer plays once; a replay needs a new one")
        fps = float(self.fps)
        rate = self.refresh.hz
        if self.speed != 1.0:
            rate = max(rate / self.speed, fps)     # simulated sessions: faster, one flip at least
        period = 1.0 / (rate * self.speed)          # wall time between flips when we pace them
        margin = min(0.004, period / 4.0)
        tex, stim = self._tex, _Stim(self._tex)
        stim.slot = tex.slot_of(0)
        hold = self.policy == "hold"
        log: list[Flip] = []
        cur, cur_flips, k = 0, 0, 0
        pts = {0: self._items[0][1]}
        target = None                               # pacing: time of the next flip
        pace = self.refresh.paced or self.speed != 1.0
        while True:
            plan = self._schedule(cur, cur_flips, k, rate, fps, hold)
            if plan is None:                        # the last frame had its flips
                break
            want, scheduled = plan
            held = 0
            if want > cur:
                due = target if target is not None else log[-1].t + 1.0 / self.refresh.hz
                shown = self._show_frame(want, cur, due - margin, stim, pts)
                if shown is None:                   # the stream ended: cur was the last frame
                    break
                if shown == cur:
                    held = 1
                else:
                    cur, cur_flips = shown, 0
            t = flip(stim, target if pace else None)
            log.append(Flip(t, pts[cur], cur, scheduled, int(held or cur != scheduled)))
            cur_flips += 1
            k += 1
            # pacing on a fixed grid; a late flip moves the grid (no burst of quick flips after it)
            if pace:
                target = t + period if target is None or t > target + period / 2 else target + period
            # upload the next frame while this one is held
            nxt = self._items.get(cur + 1)
            if nxt is not None and tex.slot_of(cur + 1) is None:
                tex.upload(cur + 1, nxt[2], keep=cur)
        return log

    def _schedule(self, cur: int, cur_flips: int, k: int, rate: float, fps: float,
                  hold: bool) -> tuple[int, int] | None:
        """(the frame to show at flip ``k``, the frame the schedule calls for), with frame
        ``cur`` on screen for ``cur_flips`` flips so far; None once the clip is over. "hold":
        every frame gets its flips, late or not; otherwise the schedule may skip ahead."""
        last = self._is_last(cur)
        if hold:
            full = cur_flips >= flips_per_frame(cur, rate, fps)
            if full and last:
                return None
            want = cur + 1 if full else cur
            return want, want
        end = (self.frames - 1) if self.frames else (
            self._eof_at - 1 if self._eof_at is not None else 10 ** 9)
        if last and cur_flips >= 1 and k >= first_flip(cur + 1, rate, fps):
            return None
        scheduled = min(frame_at_flip(k, rate, fps), end)
        return (cur if last else max(cur, min(scheduled, cur + 1))), scheduled

    def _show_frame(self, want: int, cur: int, deadline: float, stim: "_Stim",
                    pts: dict[int, float]) -> int | None:
        """Put frame ``want`` on ``stim``, waiting for the decoder until ``deadline``
        (core.getTime clock, shortly before the flip is due); return the frame now on ``stim``
        (``cur`` where the frame was not decoded in time: it is held), None at the stream's end."""
        from psychopy import core
        until = time.perf_counter() + max(0.0, deadline - core.getTime())
        item = self._fetch(want, until)
        if item is _EOF:
            return None
        if item is None:
            return cur
        slot = self._tex.slot_of(want)
        if slot is None:
            slot = self._tex.upload(want, item[2], keep=cur)
        stim.slot = slot
        pts[want] = item[1]
        self._items.pop(cur, None)      # shown: its memory can go
        return want

    def close(self) -> None:
        """Stop the decoding thread and free the textures."""
        if self._dec is not None:
            self._dec.stop.set()
            try:
                while True:
                    self._dec.q.get_nowait()
            except queue.Empty:
                pass
            # start() may have been interrupted (Ctrl+C, SIGTERM) after the thread began but
            # before it was marked started: join would raise; the daemon thread sees `stop`
            if self._dec.ident is not None:
                try:
                    self._dec.join(timeout=2.0)
                except RuntimeError:
                    pass
        if self._tex is not None:
            self._upload_s = self._tex.upload_s
            self._tex.free()
            self._tex = None
        self._items.clear()
