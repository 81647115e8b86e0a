"""The live viewer window: pyglet + moderngl on the window's GL context, the renderer's scene.

The window process only draws: the source and the animation run in a child process
(:func:`stimuli.live.animator.run_pipeline`) that publishes the newest animated frame into a
shared latest-value buffer; every time the window draws, it takes whatever is newest (frames
it was too slow for are simply never drawn). The 3D scene is
:class:`stimuli.render.renderer.Renderer` drawing into a texture on the window's context,
which is then shown in the window with the overlay (team names, score, game time, play mode)
and a status line (input, animation and render rates, show-to-display delay).

Keys: space pause; left/right seek -/+5 s; up/down (or +/-) speed; c next camera (1 corner,
2 broadcast, 3 free orbit - drag with the mouse, scroll to zoom, 4 player view); tab /
shift-tab next / previous player (player view); d animation detail none/run/kick/both;
s stamina display; m sound; h help; escape / q quit.

Shutting down: q, escape and closing the window end the viewer with status 0; SIGINT
(ctrl-c), SIGTERM and SIGHUP end it cleanly with 128 + the signal's number, and so does the
loss of the X display (as a hangup, 129). Cleanly means: the animation process is told to
stop and joined (it also ends by itself when this process is gone: its pipe closes), the
shared-memory buffer is unlinked, no traceback. The control channel is a pipe, not queues
and events, so that no named semaphore exists to be leaked.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from formats.options import check_option
from formats.signals import SignalGuard
from stimuli.animation import CONDITIONS, body
from stimuli.errors import StimuliError
from stimuli.game import slot_name
from stimuli.live import defaults as D
from stimuli.live.animator import STATE_DTYPE, run_pipeline
from stimuli.live.latest import LatestBuffer
from stimuli.live import connection as C
from stimuli.live import overlay as O
from stimuli.render import camera as cam
from stimuli.render import defaults as RD
from stimuli.render import scene

CAMERAS = ("corner", "broadcast", "free", "player")
#: The key help line (h).
HELP = ("space pause  <- -> seek 5 s  up/down speed  c/1-4 camera  tab player  d detail  "
        "s stamina  m sound  drag/scroll orbit  h help  q quit")
#: The signals that end the viewer cleanly (exit status 128 + number).
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(BaseException):
    """A signal arrived while the viewer was starting (or outside its draw loop)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)


def exit_status(signum) -> int:
    """0 for a user's quit (no signal), 128 + the signal's number otherwise."""
    return 0 if not signum else 128 + int(signum)

PRESENT_VS = """
#version 330
uniform vec4 u_rect;      // x0 y0 x1 y1 in NDC
out vec2 v_uv;
void main() {
    vec2 c = vec2((gl_VertexID & 1) == 1 ? 1.0 : 0.0, (gl_VertexID & 2) == 2 ? 1.0 : 0.0);
    v_uv = vec2(c.x, 1.0 - c.y);      // images are stored top row first
    gl_Position = vec4(mix(u_rect.xy, u_rect.zw, c), 0.0, 1.0);
}
"""
PRESENT_FS = """
#version 330
uniform sampler2D u_image;
in vec2 v_uv;
out vec4 f_colour;
void main() { f_colour = texture(u_image, v_uv); }
"""


def _font(size: int):
    from PIL import ImageFont

    for path in ("/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
                 "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        if Path(path).exists():
            return ImageFont.truetype(path, size)
    try:
        return ImageFont.load_default(size=size)
    except TypeError:     # Pillow < 10.1
        return ImageFont.load_default()


class TextStrip:
    """A strip of text drawn with PIL into a texture (re-uploaded only when the text changes).

    ``badge``: the strip is transparent but for a dark box behind its texts."""

    def __init__(self, ctx, width: int, height: int, size: int, badge: bool = False):
        self.ctx, self.w, self.h = ctx, int(width), int(height)
        self.tex = ctx.texture((self.w, self.h), 4)
        self.font = _font(size)
        self.badge = badge
        self.text = None

    def set(self, parts, background=(0, 0, 0, 150)):
        """``parts``: [(text, x, rgb)], drawn left to right at their x (px)."""
        key = tuple(parts)
        if key == self.text:
            return
        from PIL import Image, ImageDraw

        img = Image.new("RGBA", (self.w, self.h), (0, 0, 0, 0) if self.badge else background)
        d = ImageDraw.Draw(img)
        if self.badge and parts:
            x0 = min(x for _, x, _ in parts) - 8
            x1 = max(x + self.font.getlength(t) for t, x, _ in parts) + 8
            d.rounded_rectangle((x0, 0, x1, self.h - 1), radius=4, fill=background)
        for text, x, rgb in parts:
            d.text((x, self.h // 2), text, fill=tuple(rgb) + (255,), font=self.font, anchor="lm")
        self.tex.write(img.tobytes())
        self.text = key

    @property
    def shown(self) -> bool:
        """Whether the strip holds any text (an empty badge is not drawn)."""
        return bool(self.text) or not self.badge


class Viewer:
    """The viewer: a window, a child process for source + animation, the draw loop.

    Parameters
    ----------
    spec : what to show: {'log': path, 'start': cycle, 'speed': x} or
        {'server': (host, port), 'version': N}; optional 'condition', 'lookahead'.
    size : window size in pixels.
    camera : initial camera (corner, broadcast, free, player).
    sound : try to play the kick sound.
    visible : show the window (False: an invisible window, for checks).
    """

    def __init__(self, spec: dict, size=D.WINDOW_SIZE, camera: str = "corner",
                 sound: bool = True, visible: bool = True, antialias: str = RD.ANTIALIAS,
                 stamina: bool = False, notice=None, adaptive: bool = True,
                 connect_timeout: float | None = D.CONNECT_TIMEOUT_S, wait: bool = False):
        check_option(camera, CAMERAS, "camera", error=StimuliError)
        self.spec = dict(spec)
        self.notice = notice or (lambda msg: print(msg, file=sys.stderr))
        self.width, self.height = int(size[0]), int(size[1])
        self.camera = camera
        self.player_index = 0
        self.show_stamina = stamina
        self.show_help = False
        self.sound_on = sound
        self.orbit = dict(D.ORBIT)
        self._last_t = None
        self.condition = self.spec.get("condition", "both")
        self.connect_timeout, self.wait = connect_timeout, bool(wait)
        self.exit_signal = None           # the signal that ended the viewer (None: a quit)
        self.exit_reason = ""             # '', 'quit', 'closed', 'signal', 'no server', ...
        self._running = self._closing = False
        self.state, self.state_text = None, ""
        self.states_seen: list[str] = []
        self._said = None                 # the headline of the state text printed last
        self.cams = cam.LiveCamera(self.width / self.height, "l", D.CAMERA_SMOOTH_S,
                                   switch_m=D.CORNER_SWITCH_M)
        # adaptive quality: an index into D.QUALITY_STEPS, starting at the asked antialiasing
        self.adaptive = bool(adaptive)
        self.quality = next((i for i, (aa, sc) in enumerate(D.QUALITY_STEPS)
                             if aa == antialias and sc == 1.0), 0)
        self._quality_top = self.quality
        self.quality_changes = 0
        self._frame_times: list[float] = []
        self._under_since = None
        self._signals = SignalGuard(SIGNALS, on_signal=self._on_signal)
        self._watch_signals()
        # statistics
        self.rendered = 0
        self.render_times: list[float] = []
        self.delays: list[float] = []
        self.live_delays: list[float] = []   # those since the game became live (the overlay's)
        self.displayed_steps = 0
        self._last_step = None
        self._last_kick = None
        self._status_t = 0.0
        self._status_frames = 0
        self.render_hz = 0.0
        self.record = None
        self.seq = 0
        self.last_viewproj = None
        self._status_drawn, self._status_msg = 0.0, None
        try:
            self._start_pipeline()
            self._open_window(visible, antialias)
        except BaseException:
            self.close()
            raise
        from stimuli.live.sound import KickSound
        self.sound = KickSound(sound, notice=self.notice)

    # -- signals ------------------------------------------------------------------------------
    def _watch_signals(self):
        """SIGINT, SIGTERM, SIGHUP: in the draw loop they end it (then a clean close);
        before it, they interrupt the start (:class:`Interrupted`, then a clean close). The
        shared guard (:class:`formats.signals.SignalGuard`): main thread only."""
        self._signals.install()

    def _on_signal(self, signum, frame=None):
        if self.exit_signal is None:
            self.exit_signal = int(signum)
        self.exit_reason = self.exit_reason or "signal"
        self.closed = True
        if not self._running and not self._closing:
            raise Interrupted(signum)

    def _restore_signals(self):
        self._signals.restore()

    def _watch_display(self):
        """Losing the X connection makes Xlib call its I/O error handler and then exit(): so
        the handler cleans up (stops the animation process, unlinks the buffer) and ends
        the process itself, as a hangup."""
        try:
            from pyglet.libs.x11 import xlib
        except Exception:           # not X11 (nothing to watch)
            return

        def lost(display):
            try:
                self.notice("vrc view: the X display was lost; stopping")
                self.exit_signal, self.exit_reason = int(signal.SIGHUP), "display lost"
                self._closing = True
                self._stop_pipeline()
            finally:
                os._exit(exit_status(signal.SIGHUP))
            return 0

        self._xio_handler = xlib.XIOErrorHandler(lost)       # kept alive with the viewer
        xlib.XSetIOErrorHandler(self._xio_handler)

    # -- processes ------------------------------------------------------------------------------
    def _start_pipeline(self):
        ctx = mp.get_context("spawn")
        self.buffer = LatestBuffer(STATE_DTYPE)
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=run_pipeline, name="vrc-view-animation",
                                args=(self.spec, self.buffer.name, child), daemon=True)
        self.proc.start()
        child.close()
        status = "the animation process did not start within 120 s"
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end:
            if self.conn.poll(0.1):
                try:
                    status = self.conn.recv()
                except EOFError:
                    status = "the animation process ended at its start"
                break
            if not self.proc.is_alive():
                status = "the animation process ended at its start"
                break
        if status != "ok":
            raise StimuliError(status)

    def send(self, *cmd):
        try:
            self.conn.send(cmd)
        except (OSError, ValueError):      # the animation process is gone: run() notices
            pass

    # -- window ---------------------------------------------------------------------------------
    def _open_window(self, visible, antialias):
        import moderngl

        try:
            import pyglet
            from pyglet import gl

            config = gl.Config(double_buffer=True, depth_size=24, major_version=3,
                               minor_version=3, forward_compatible=True)
            self.window = pyglet.window.Window(self.width, self.height, caption=D.TITLE,
                                               config=config, visible=visible, vsync=False,
                                               resizable=True)
        except Exception as exc:      # no display, no GL 3.3 configuration
            raise StimuliError(f"cannot open a window ({exc}); is there an X display "
                               "(DISPLAY, or Xvfb)?") from None
        self._watch_display()
        self.ctx = moderngl.create_context()
        self.goal_width = RD.GOAL_WIDTH
        aa, scale = D.QUALITY_STEPS[self.quality]
        if aa != antialias:                 # an antialiasing that is not a quality step
            aa, scale, self.adaptive = antialias, 1.0, False
        self._antialias = aa
        self.renderer = self._make_renderer(aa, scale)
        self.p_present = self.ctx.program(vertex_shader=PRESENT_VS, fragment_shader=PRESENT_FS)
        self.p_present["u_image"].value = 0
        self.vao_present = self.ctx.vertex_array(self.p_present, [])
        self._make_strips()
        self.seg_names = body.SEGMENT_NAMES
        self.colours = {t: scene.segment_colours(self.seg_names, RD.TEAM_COLOURS[t])
                        for t in ("A", "B")}
        w = self.window
        w.on_key_press = self._on_key
        w.on_mouse_drag = self._on_drag
        w.on_mouse_scroll = self._on_scroll
        w.on_close = self._on_close
        w.on_resize = self._on_resize              # (pyglet 1.5's default uses legacy GL)
        self._resized = None
        w.on_draw = lambda: None
        self.closed = False

    def _make_renderer(self, antialias: str, scale: float = 1.0):
        """The 3D renderer at the window's size times ``scale`` (the picture is stretched
        to the window when shown), with the current goal width."""
        from stimuli.render.renderer import Renderer

        w, h = max(16, int(round(self.width * scale))), max(16, int(round(self.height * scale)))
        key = (w, h, antialias, round(self.goal_width, 4))
        cache = self.__dict__.setdefault("_renderers", {})
        if key not in cache:              # kept: switching back and forth costs nothing
            if len(cache) >= 6:
                cache.pop(next(iter(cache)))
            cache[key] = Renderer(w, h, antialias=antialias, ctx=self.ctx,
                                  goal_width=self.goal_width)
        self.render_scale = scale
        return cache[key]

    def _set_quality(self, index: int):
        aa, scale = D.QUALITY_STEPS[index]
        self.quality = index
        self.quality_changes += 1
        self._antialias = aa
        self.renderer = self._make_renderer(aa, scale)
        self._frame_times.clear()
        self._under_since = None

    def _adapt(self, seconds: float):
        """Adaptive quality: one step down when the median frame time of the last
        ADAPT_FRAMES frames misses the budget; one step back up (never above the asked
        antialiasing) when it has stayed well under it for ADAPT_UP_S seconds."""
        if not self.adaptive:
            return
        ft = self._frame_times
        ft.append(seconds)
        if len(ft) < D.ADAPT_FRAMES:
            return
        del ft[:-D.ADAPT_FRAMES]
        med = float(np.median(ft))
        now = time.monotonic()
        wait = getattr(self, "_up_wait", D.ADAPT_UP_S)
        if med > D.FRAME_BUDGET_S and self.quality < len(D.QUALITY_STEPS) - 1:
            # a step up that had to be taken back soon: wait twice as long before the next
            # try (no see-saw); otherwise the wait starts again at ADAPT_UP_S
            recent_up = now - getattr(self, "_up_t", -1e9) < 3 * D.ADAPT_UP_S
            self._up_wait = min(2 * wait, 64.0) if recent_up else D.ADAPT_UP_S
            self._set_quality(self.quality + 1)
        elif med < D.UPGRADE_SHARE * D.FRAME_BUDGET_S and self.quality > self._quality_top:
            if self._under_since is None:
                self._under_since = now
            elif now - self._under_since >= wait:
                self._up_t = now
                self._set_quality(self.quality - 1)
        else:
            self._under_since = None

    def quality_label(self) -> str:
        aa, scale = D.QUALITY_STEPS[self.quality] if self.adaptive else (self._antialias, 1.0)
        text = {"msaa4": "4x MSAA", "msaa2": "2x MSAA", "none": "no AA"}[aa]
        if scale != 1.0:
            text += f" {int(round(100 * scale))}% res"
        if self.adaptive and self.quality != self._quality_top:
            text += " (adaptive)"
        return text

    def _on_resize(self, width, height):
        if (width, height) != (self.width, self.height):
            self._resized = (time.monotonic(), width, height)
        return True

    def _apply_resize(self):
        """A new render size once the window has kept its new size for 0.3 s."""
        t, width, height = self._resized
        if time.monotonic() - t < 0.3 or width < 64 or height < 64:
            return
        self._resized = None
        self.width, self.height = int(width), int(height)
        self.cams.aspect = self.width / self.height
        self.renderer = self._make_renderer(self._antialias, self.render_scale)
        self._make_strips()

    def _make_strips(self):
        """The overlay's strips at the window's width: the top band, the badge under it
        (flags, and what did not fit in the band), the status line and the key help."""
        self.top = TextStrip(self.ctx, self.width, 40, 20)
        self.badge = TextStrip(self.ctx, self.width, 24, 15, badge=True)
        self.bottom = TextStrip(self.ctx, self.width, 24, 13)
        self.help = TextStrip(self.ctx, self.width, 24, 13)

    def strips(self) -> list[tuple["TextStrip", int]]:
        """The strips drawn now and their top edge (px from the window's top)."""
        out = [(self.top, 0)]
        if self.badge.shown:
            out.append((self.badge, self.top.h))
        out.append((self.bottom, self.height - self.bottom.h))
        if self.show_help:
            out.append((self.help, self.height - self.bottom.h - self.help.h))
        return out

    def _on_close(self):
        self.closed = True
        self.exit_reason = self.exit_reason or "window closed"

    def _on_key(self, symbol, modifiers):
        from pyglet.window import key

        if symbol in (key.ESCAPE, key.Q):
            self.closed = True
            self.exit_reason = self.exit_reason or "quit"
        elif symbol == key.SPACE:
            self.send("pause")
        elif symbol == key.LEFT:
            self.send("seek", -D.SEEK_S)
        elif symbol == key.RIGHT:
            self.send("seek", D.SEEK_S)
        elif symbol in (key.UP, key.PLUS, key.EQUAL, key.NUM_ADD):
            self._speed(+1)
        elif symbol in (key.DOWN, key.MINUS, key.NUM_SUBTRACT):
            self._speed(-1)
        elif symbol == key.C:
            self.camera = CAMERAS[(CAMERAS.index(self.camera) + 1) % len(CAMERAS)]
        elif symbol in (key._1, key._2, key._3, key._4):
            self.camera = CAMERAS[symbol - key._1]
        elif symbol == key.TAB:
            self.camera = "player"
            self.player_index += -1 if modifiers & key.MOD_SHIFT else 1
        elif symbol == key.D:
            self.condition = CONDITIONS[(CONDITIONS.index(self.condition) + 1) % 4]
            self.send("condition", self.condition)
        elif symbol == key.S:
            self.show_stamina = not self.show_stamina
        elif symbol == key.M:
            self.sound_on = not self.sound_on
        elif symbol == key.H:
            self.show_help = not self.show_help

    def _speed(self, direction):
        cur = float(self.record["speed"]) if self.record is not None else 1.0
        speeds = D.SPEEDS
        i = int(np.argmin([abs(s - cur) for s in speeds]))
        i = min(max(i + direction, 0), len(speeds) - 1)
        self.send("speed", speeds[i])

    def _on_drag(self, x, y, dx, dy, buttons, modifiers):
        if self.camera != "free":
            self.camera = "free"
        o = self.orbit
        o["azimuth"] -= dx * o["deg_per_px"]
        o["elevation"] = float(np.clip(o["elevation"] - dy * o["deg_per_px"], 3.0, 89.0))

    def _on_scroll(self, x, y, sx, sy):
        o = self.orbit
        o["distance"] = float(np.clip(o["distance"] * o["zoom_per_click"] ** sy, 5.0, 250.0))

    # -- one frame ------------------------------------------------------------------------------
    def _players(self, rec):
        present = np.flatnonzero(rec["present"])
        return present, [slot_name(int(s)) for s in present]

    def _camera(self, rec, present, ids, dt) -> "cam.CameraFrame":
        """The current camera's frame, from the clips' camera model (its per-frame variant,
        :class:`stimuli.render.camera.LiveCamera`)."""
        c = self.cams
        kind = self.camera
        if kind == "player" and len(present):
            p = self.player_index % len(present)
            head = body.JOINT_NAMES.index("head") if "head" in body.JOINT_NAMES else 0
            slot = present[p]
            c.follow(rec["ball"], dt)           # keep the ball filter current
            return c.player_camera(rec["joints"][slot, head], float(rec["head_yaw"][slot]),
                                   f"player {ids[p]}")
        if kind == "free":
            c.follow(rec["ball"], dt)
            o = self.orbit
            return c.orbit_camera(o["distance"], o["elevation"], o["azimuth"], o["fov"])
        # corner (behind the defending goal; it changes ends with the ball's half) or broadcast
        return c.ball_camera("broadcast" if kind == "broadcast" else "corner", rec["ball"], dt)

    def _geometry(self, rec, present, ids):
        """Boxes and ball of the frame, through the renderer's own clip geometry."""
        from stimuli.render.renderer import clip_geometry

        motion = SimpleNamespace(
            players=np.array(ids), segment_names=self.seg_names,
            segment_joints=body.SEGMENT_JOINTS, segment_size=body.SEGMENT_SIZE,
            joints=rec["joints"][present][None].astype(np.float64),
            heading=rec["heading"][present][None].astype(np.float64),
            ball=np.asarray(rec["ball"], np.float64)[None], ball_radius=float(rec["ball_radius"]) or 0.085)
        boxes, ball = clip_geometry(motion, defender_side="l")   # left = colour A, right = B
        boxes = boxes[0]
        if self.camera == "player" and len(present):
            # one's own view: without one's own body in front of the eye
            nb = len(self.seg_names)
            me = self.player_index % len(present)
            boxes = np.delete(boxes, np.s_[me * nb:(me + 1) * nb], axis=0)
        if self.show_stamina and len(present):
            boxes = np.concatenate([boxes, self._stamina_boxes(rec, present)])
        return boxes, ball[0]

    def _stamina_boxes(self, rec, present):
        """A bar above every head: length and colour (green full .. red empty) by stamina."""
        head = body.JOINT_NAMES.index("head")
        length, width, height = D.STAMINA_BAR
        out = []
        for s in present:
            st = float(np.clip(rec["stamina"][s], 0, 1))
            c = scene.to_world(np.asarray(rec["joints"][s, head], np.float64))
            c[2] += D.STAMINA_LIFT
            colour = np.array([1.0 - st, 0.25 + 0.7 * st, 0.15])
            ln = max(length * st, 0.03)
            out.append(scene.box_instance(c, [ln, 0, 0], [0, width, 0], [0, 0, height], colour))
            out.append(scene.box_instance(c + [0, 0, -0.002], [length + 0.04, 0, 0],
                                          [0, width * 0.8, 0], [0, 0, height * 0.6],
                                          np.array([0.15, 0.15, 0.15])))
        return np.array(out, dtype="f4")

    def _overlay(self, rec):
        """Lay out and fill the overlay's strips (:mod:`stimuli.live.overlay`)."""
        w = self.width
        # the team colours, lightened to read well on the dark band
        colours = [tuple(int(0.55 * int(RD.TEAM_COLOURS[t][i:i + 2], 16) + 0.45 * 255)
                         for i in (1, 3, 5)) for t in ("A", "B")]
        parts, moved = O.top_band(rec, w, self.top.font, colours)
        self.top.set(parts)
        self.badge.set(O.badge(moved, w, self.badge.font))
        state = rec["state_text"].decode(errors="replace")
        message = rec["message"].decode(errors="replace")
        delay = self.delay()
        # the parts of the status line in their order, each with a rank: when the line is
        # too long for the window, the parts of the highest rank go first
        parts = [(0, state), (4, f"input {float(rec['input_hz']):4.1f} Hz"),
                 (5, f"animation {float(rec['anim_hz']):4.1f} fps"),
                 (10, f"{float(rec['anim_ms']):.0f} ms/call"),
                 (2, f"render {self.render_hz:4.1f} fps {self.quality_label()}"),
                 (3, f"delay {delay:.2f} s" if delay is not None else ""), (1, message),
                 (6, getattr(self, "view_label", self.camera)),
                 (7, CONDITIONS[int(rec["condition"])]),
                 (8, "stamina" if self.show_stamina else ""),
                 (9, "" if self.sound.available and self.sound_on else "no sound")]
        status = O.status_line(parts, w, self.bottom.font)
        msg = message + state + str(delay is None)
        now = time.monotonic()
        if now - self._status_drawn >= 0.5 or msg != self._status_msg:   # legible, cheap
            self.bottom.set([(status, 8, (230, 230, 230))])
            self._status_drawn, self._status_msg = now, msg
        if self.show_help:
            self.help.set([(O.shorten(self.help.font, HELP, w - 16), 8, (255, 255, 200))])

    @staticmethod
    def _playing(rec) -> bool:
        """A live game's picture is shown: players on it, the server sending shows with
        players (not 'waiting for players', not silent, not over)."""
        return bool(rec["live"] and rec["playing"] and rec["step"] >= 0
                    and int(rec["state"]) in (C.LIVE, C.RECONNECTED) and rec["present"].any())

    def delay(self) -> float | None:
        """The median show-to-display delay of the last 50 steps, only while the game is
        live and only of steps shown since it became so (None otherwise: nothing is
        displayed live, or the delays are of an earlier game)."""
        rec = self.record
        if rec is None or not self._playing(rec) or not self.live_delays:
            return None
        return float(np.median(self.live_delays[-50:]))

    def _follow_state(self, rec):
        """Print the connection state's text whenever it says something new (the overlay
        always shows it; the same words, only the counting seconds are not repeated); the
        delays of the steps shown live start afresh at every change of state."""
        state = int(rec["state"])
        text = rec["state_text"].decode(errors="replace")
        if state != C.LOG and text and C.headline(text) != self._said:
            self.notice(f"vrc view: {text}")
            self._said = C.headline(text)
        if state != self.state and text and state != C.LOG:
            self.states_seen.append(C.NAMES[state])
        if state != self.state or not self._playing(rec):
            self.live_delays.clear()
        self.state, self.state_text = state, text

    def draw(self) -> bool:
        """Draw the newest state; returns True if a record was drawn."""
        seq, rec = self.buffer.read()
        if seq == 0:
            return False
        if self._resized is not None:
            self._apply_resize()
        now = time.monotonic()
        dt = 0.05 if self._last_t is None else min(max(now - self._last_t, 0.0), 1.0)
        self._last_t = now
        self.record, self.seq = rec, seq
        self._follow_state(rec)
        gw = float(rec["goal_width"])
        if gw > 0 and abs(gw - self.goal_width) > 1e-3:   # the server's parameters came
            self.goal_width = gw
            self.renderer = self._make_renderer(self._antialias, self.render_scale)
        ctx = self.ctx
        t0 = self._t_draw0 = time.perf_counter()
        fbw, fbh = self.window.get_framebuffer_size()
        if rec["step"] >= 0:
            present, ids = self._players(rec)
            frame = self._camera(rec, present, ids, dt)
            self.view_label = frame.label
            vp = frame.view_projection(self.width / self.height)
            boxes, ball = self._geometry(rec, present, ids)
            draw = self.renderer.draw
            draw(vp, frame.eye, boxes, ball)
            self.last_viewproj = vp
        ctx.screen.use()
        ctx.viewport = (0, 0, fbw, fbh)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        if rec["step"] < 0:       # (a drawn scene covers the whole window: no clear)
            ctx.clear(0.1, 0.1, 0.1)
        if rec["step"] >= 0:
            self.renderer.main_tex.use(0)
            self.p_present["u_rect"].value = (-1.0, -1.0, 1.0, 1.0)
            self.vao_present.render(mode=ctx.TRIANGLE_STRIP, vertices=4)
        self._overlay(rec)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        sx, sy = fbw / self.width, fbh / self.height      # (window px -> framebuffer px)
        for strip, top in self.strips():
            strip.tex.use(0)
            y1 = fbh - top * sy
            y0 = y1 - strip.h * sy
            self.p_present["u_rect"].value = (-1.0, 2 * y0 / fbh - 1,
                                              2 * strip.w * sx / fbw - 1, 2 * y1 / fbh - 1)
            self.vao_present.render(mode=ctx.TRIANGLE_STRIP, vertices=4)
        ctx.disable(ctx.BLEND)
        # kick sound: one per kick animated since the last drawn frame
        if self._last_kick is None:
            self._last_kick = int(rec["kick_seq"])
        elif int(rec["kick_seq"]) > self._last_kick:
            if self.sound_on:
                self.sound.play()
            self._last_kick = int(rec["kick_seq"])
        self.render_times.append(time.perf_counter() - t0)
        return True

    def flip(self):
        """Show the drawn frame; records the show-to-display delay of a new step."""
        self.window.flip()
        now = time.monotonic()
        t0 = getattr(self, "_t_draw0", None)
        if t0 is not None:
            self._adapt(time.perf_counter() - t0)
            self._t_draw0 = None
        rec = self.record
        self.rendered += 1
        self._status_frames += 1
        if now - self._status_t >= D.STATUS_S:
            self.render_hz = self._status_frames / (now - self._status_t) if self._status_t else 0.0
            self._status_t, self._status_frames = now, 0
        if rec is not None and rec["step"] >= 0:
            step = float(rec["step"])
            if step != self._last_step:
                self.displayed_steps += 1
                if step == int(step) and rec["arrival"] > 0:
                    self.delays.append(now - float(rec["arrival"]))
                    if rec["live"]:
                        self.live_delays.append(self.delays[-1])
                        del self.live_delays[:-50]
                self._last_step = step

    def screenshot(self, path=None) -> np.ndarray:
        """The window's current back buffer as an (H, W, 3) uint8 array (top row first)."""
        fbw, fbh = self.window.get_framebuffer_size()
        data = self.ctx.screen.read(viewport=(0, 0, fbw, fbh), components=3, alignment=1)
        img = np.frombuffer(data, np.uint8).reshape(fbh, fbw, 3)[::-1].copy()
        if path is not None:
            from PIL import Image
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(img).save(path)
        return img

    # -- loop -----------------------------------------------------------------------------------
    def run(self, frames: int | None = None, seconds: float | None = None, screenshot=None,
            wait_for_players: float = 30.0, continuous: bool = False) -> dict:
        """The draw loop until the window closes (or ``frames`` drawn / ``seconds`` passed).

        ``screenshot``: save the last drawn frame there (PNG). ``continuous``: draw every
        pass even without a new record (benchmarks); normally a frame is drawn when a new
        record arrived. ``frames`` count only frames that show players (after waiting at
        most ``wait_for_players`` seconds for the first).
        """
        import pyglet

        t_start = time.monotonic()
        loop = {"t_first": None, "counted": 0, "img": None, "said_wait": False}
        live = "server" in self.spec
        if live and self.state is None:
            self._announce_connecting()
        self._running = True
        try:
            while not self.closed:
                now = time.monotonic()
                if seconds is not None and now - t_start > seconds:
                    break
                if (loop["t_first"] is None and now - t_start > wait_for_players
                        and frames is not None):
                    break
                if live and self.state in (None, C.CONNECTING) and self._gave_up(now - t_start, loop):
                    break
                pyglet.clock.tick()
                self.window.dispatch_events()
                if not self.proc.is_alive():
                    self.notice("vrc view: the animation process ended")
                    self.exit_reason = "animation process ended"
                    break
                seq = self.buffer.sequence
                if continuous or seq != self.seq or self._status_frames == 0:
                    if self._draw_pass(loop, frames, screenshot):
                        break
                else:
                    time.sleep(0.002)
            if screenshot is not None and loop["img"] is None and self.record is not None:
                loop["img"] = self.screenshot(screenshot)
        finally:
            self._running = False
        return self.stats(time.monotonic() - (loop["t_first"] or t_start))

    def _announce_connecting(self) -> None:
        """Enter the connecting state and say so (a live view before its first record)."""
        host, port = self.spec["server"]
        self.state, self.state_text = C.CONNECTING, f"connecting to {host}:{port}"
        self.notice(f"vrc view: {self.state_text}")
        self._said = C.headline(self.state_text)
        self.states_seen.append(C.NAMES[C.CONNECTING])

    def _gave_up(self, waited: float, loop: dict) -> bool:
        """While connecting: say once (after 1 s) that it waits with ``--wait``; without it,
        give up after ``connect_timeout`` seconds.

        Parameters
        ----------
        waited
            Seconds since the loop started.
        loop
            The loop's state (``said_wait`` is set).

        Returns
        -------
        bool
            True when the loop ends (``exit_reason`` 'no server').
        """
        if self.wait and not loop["said_wait"] and waited > 1.0:
            host, port = self.spec["server"]
            self.notice(f"vrc view: no server at {host}:{port} yet; waiting "
                        "(--wait; ctrl-c ends)")
            loop["said_wait"] = True
        elif (not self.wait and self.connect_timeout is not None
              and waited > self.connect_timeout):
            self.exit_reason = "no server"
            return True
        return False

    def _draw_pass(self, loop: dict, frames: int | None, screenshot) -> bool:
        """Draw the newest record and show it; count the frames that show players.

        Parameters
        ----------
        loop
            The loop's state: ``t_first`` (when players were first shown), ``counted``
            (frames with players), ``img`` (the screenshot taken).
        frames, screenshot
            As for :meth:`run`.

        Returns
        -------
        bool
            True when ``frames`` frames with players have been shown (the loop ends).
        """
        if not self.draw():                 # nothing published yet
            time.sleep(0.005)
            return False
        has_players = self.record["step"] >= 0 and self.record["present"].any()
        if has_players and loop["t_first"] is None:
            loop["t_first"] = time.monotonic()
        if frames is not None and has_players:
            loop["counted"] += 1
            if loop["counted"] >= frames and screenshot is not None:
                loop["img"] = self.screenshot(screenshot)
        self.flip()
        return frames is not None and loop["counted"] >= frames

    def stats(self, elapsed: float) -> dict:
        """The measured figures; what was not measured is None (JSON null, never NaN)."""
        rt = np.array(self.render_times[5:] or self.render_times)
        d = np.array(self.delays)
        rec = self.record

        def num(x):
            return float(x) if x is not None and np.isfinite(x) else None

        res = {"frames_drawn": self.rendered, "elapsed_s": num(elapsed),
               "render_fps": num(self.rendered / elapsed) if elapsed > 0 else None,
               "draw_ms_median": num(np.median(rt) * 1000) if rt.size else None,
               "steps_displayed": self.displayed_steps,
               "delay_s_median": num(np.median(d)) if d.size else None,
               "delay_s_p95": num(np.percentile(d, 95)) if d.size else None,
               "delay_s_max": num(np.max(d)) if d.size else None,
               "input_hz": num(rec["input_hz"]) if rec is not None else None,
               "anim_fps": num(rec["anim_hz"]) if rec is not None else None,
               "anim_ms_per_call": num(rec["anim_ms"]) if rec is not None else None,
               "kicks": int(rec["kick_seq"]) if rec is not None else 0,
               "buffer_retries": self.buffer.retries if self.buffer is not None else 0,
               "quality": self.quality_label(), "quality_changes": self.quality_changes,
               "state": self.state_text or None, "states": list(self.states_seen),
               "behind_s": num(rec["behind_s"]) if rec is not None and rec["live"] else None,
               "goal_width": self.goal_width, "exit": self.exit_reason or "done"}
        return res

    def _stop_pipeline(self):
        """Tell the animation process to stop and wait for it (terminate it if it hangs);
        unlink the shared buffer."""
        conn = getattr(self, "conn", None)
        if conn is not None:
            try:
                conn.send(("stop",))
            except (OSError, ValueError):
                pass
        proc = getattr(self, "proc", None)
        if proc is not None:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
        if conn is not None:
            conn.close()
            self.conn = None
        if getattr(self, "buffer", None) is not None:
            self.buffer.close()
            self.buffer = None

    def close(self):
        """End everything this viewer started: the animation process, the window, the
        shared buffer; signals go back to their old handlers. Safe to call twice."""
        self._closing = True
        try:
            self._stop_pipeline()
            if getattr(self, "window", None) is not None:
                try:
                    self.window.close()
                except Exception:
                    pass
                self.window = None
            sound = getattr(self, "sound", None)
            if sound is not None and hasattr(sound, "close"):
                sound.close()
        finally:
            self._restore_signals()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
