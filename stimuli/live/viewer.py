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
"""
from __future__ import annotations

import multiprocessing as mp
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from stimuli.animation import CONDITIONS, body
from stimuli.errors import StimuliError
from stimuli.game import PLAYMODES, slot_name
from stimuli.live import defaults as D
from stimuli.live.animator import STATE_DTYPE, run_pipeline
from stimuli.live.latest import LatestBuffer
from stimuli.render import camera as cam
from stimuli.render import defaults as RD
from stimuli.render import scene

CAMERAS = ("corner", "broadcast", "free", "player")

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
    """A strip of text drawn with PIL into a texture (re-uploaded only when the text changes)."""

    def __init__(self, ctx, width: int, height: int, size: int):
        self.ctx, self.w, self.h = ctx, int(width), int(height)
        self.tex = ctx.texture((self.w, self.h), 4)
        self.font = _font(size)
        self.text = None

    def set(self, parts, background=(0, 0, 0, 150)):
        """``parts``: [(text, x, rgb)], drawn left to right at their x (px)."""
        key = tuple(parts)
        if key == self.text:
            return
        from PIL import Image, ImageDraw

        img = Image.new("RGBA", (self.w, self.h), background)
        d = ImageDraw.Draw(img)
        for text, x, rgb in parts:
            d.text((x, self.h // 2), text, fill=tuple(rgb) + (255,), font=self.font, anchor="lm")
        self.tex.write(img.tobytes())
        self.text = key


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
                 stamina: bool = False, notice=None):
        if camera not in CAMERAS:
            raise StimuliError(f"camera {camera!r}: expected one of {', '.join(CAMERAS)}")
        self.spec = dict(spec)
        self.notice = notice or (lambda msg: print(msg, file=sys.stderr))
        self.width, self.height = int(size[0]), int(size[1])
        self.camera = camera
        self.player_index = 0
        self.show_stamina = stamina
        self.show_help = False
        self.sound_on = sound
        self.orbit = dict(D.ORBIT)
        self.defender = "l"
        self._target = None
        self._last_t = None
        self.condition = self.spec.get("condition", "both")
        # statistics
        self.rendered = 0
        self.render_times: list[float] = []
        self.delays: list[float] = []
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
        self._start_pipeline()
        try:
            self._open_window(visible, antialias)
        except Exception:
            self.close()
            raise
        from stimuli.live.sound import KickSound
        self.sound = KickSound(sound, notice=self.notice)

    # -- processes ------------------------------------------------------------------------------
    def _start_pipeline(self):
        ctx = mp.get_context("spawn")
        self.buffer = LatestBuffer(STATE_DTYPE)
        self.control = ctx.Queue()
        self.stop_event = ctx.Event()
        ready = ctx.Queue()
        self.proc = ctx.Process(target=run_pipeline, name="vrc-view-animation",
                                args=(self.spec, self.buffer.name, self.control,
                                      self.stop_event, ready), daemon=True)
        self.proc.start()
        try:
            status = ready.get(timeout=120)
        except Exception:
            status = "the animation process did not start within 120 s"
        if status != "ok":
            self.close()
            raise StimuliError(status)

    def send(self, *cmd):
        self.control.put(cmd)

    # -- window ---------------------------------------------------------------------------------
    def _open_window(self, visible, antialias):
        import moderngl
        import pyglet
        from pyglet import gl

        from stimuli.render.renderer import Renderer

        config = gl.Config(double_buffer=True, depth_size=24, major_version=3,
                           minor_version=3, forward_compatible=True)
        try:
            self.window = pyglet.window.Window(self.width, self.height, caption=D.TITLE,
                                               config=config, visible=visible, vsync=False,
                                               resizable=True)
        except Exception as exc:      # no display, no GL 3.3 configuration
            raise StimuliError(f"cannot open a window ({exc}); is there an X display "
                               "(DISPLAY, or Xvfb)?") from None
        self.ctx = moderngl.create_context()
        self.renderer = Renderer(self.width, self.height, antialias=antialias, ctx=self.ctx)
        self.p_present = self.ctx.program(vertex_shader=PRESENT_VS, fragment_shader=PRESENT_FS)
        self.p_present["u_image"].value = 0
        self.vao_present = self.ctx.vertex_array(self.p_present, [])
        self.top = TextStrip(self.ctx, self.width, 40, 20)
        self.bottom = TextStrip(self.ctx, self.width, 24, 13)
        self.help = TextStrip(self.ctx, self.width, 24, 13)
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

    def _on_resize(self, width, height):
        if (width, height) != (self.width, self.height):
            self._resized = (time.monotonic(), width, height)
        return True

    def _apply_resize(self):
        """A new render size once the window has kept its new size for 0.3 s."""
        t, width, height = self._resized
        if time.monotonic() - t < 0.3 or width < 64 or height < 64:
            return
        from stimuli.render.renderer import Renderer

        self._resized = None
        self.width, self.height = int(width), int(height)
        self.renderer = Renderer(self.width, self.height, antialias=self.renderer.antialias,
                                 ctx=self.ctx)
        self.top = TextStrip(self.ctx, self.width, 40, 20)
        self.bottom = TextStrip(self.ctx, self.width, 24, 13)
        self.help = TextStrip(self.ctx, self.width, 24, 13)

    def _on_close(self):
        self.closed = True

    def _on_key(self, symbol, modifiers):
        from pyglet.window import key

        if symbol in (key.ESCAPE, key.Q):
            self.closed = True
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

    def _camera(self, rec, present, ids, dt):
        """Eye, target, vertical FOV (world frame) of the current camera."""
        aspect = self.width / self.height
        ball = scene.to_world(np.asarray(rec["ball"], np.float64))
        a = 1.0 if self._target is None else 1.0 - np.exp(-dt / D.CAMERA_SMOOTH_S)
        self._target = ball.copy() if self._target is None else self._target + a * (ball - self._target)
        target = self._target.copy()
        target[2] = np.clip(target[2], 0.0, 3.0) * 0.5
        kind = self.camera
        if kind == "player" and len(present):
            p = self.player_index % len(present)
            slot = present[p]
            head = body.JOINT_NAMES.index("head") if "head" in body.JOINT_NAMES else 0
            eye = scene.to_world(np.asarray(rec["joints"][slot, head], np.float64))
            s = RD.CAMERA_SETTINGS["player"]
            yaw = -np.radians(float(rec["head_yaw"][slot]))
            pitch = np.radians(s["pitch"])
            fwd = np.array([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), np.sin(pitch)])
            eye = eye + 0.12 * fwd * np.array([1, 1, 0])
            self.view_label = f"player {ids[p]}"
            return eye, eye + 10 * fwd, s["fov"]
        if kind == "free":
            o = self.orbit
            az, el = np.radians(o["azimuth"]), np.radians(o["elevation"])
            centre = np.array([0.0, 0.0, 0.0])
            eye = centre + o["distance"] * np.array([np.cos(el) * np.cos(az),
                                                     np.cos(el) * np.sin(az), np.sin(el)])
            self.view_label = "free orbit"
            return eye, centre, o["fov"]
        if kind == "broadcast":
            s = RD.CAMERA_SETTINGS["broadcast"]
            # on the stand of the monitor's lower touch line (log y > 0), as the renderer's
            eye = np.array([s["x"], -(RD.PITCH_WIDTH / 2 + s["distance"]), s["height"]])
            fov = float(cam._zoom(eye[None], target[None], aspect, s["view_span"],
                                  s["fov_min"], s["fov_max"])[0])
            self.view_label = "broadcast"
            return eye, target, fov
        # corner: behind the defending team's goal; the ends change with the ball's half
        bx = float(rec["ball"][0])
        if self.defender == "l" and bx > D.CORNER_SWITCH_M:
            self.defender = "r"
        elif self.defender == "r" and bx < -D.CORNER_SWITCH_M:
            self.defender = "l"
        s = RD.CAMERA_SETTINGS["corner"]
        eye = cam.corner_eye(self.defender)
        fov = float(cam._zoom(eye[None], target[None], aspect, s["view_span"], s["fov_min"],
                              s["fov_max"])[0])
        self.view_label = f"corner ({'left' if self.defender == 'l' else 'right'} goal)"
        return eye, target, fov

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
        names = [t.decode() or "?" for t in rec["teams"]]
        mode = PLAYMODES[int(rec["playmode"])] if 0 <= int(rec["playmode"]) < len(PLAYMODES) else "?"
        cyc = int(rec["cycle"])
        mins, secs = divmod(cyc // 10, 60)
        # the team colours, lightened to read well on the dark band
        a, b = (tuple(int(0.55 * int(RD.TEAM_COLOURS[t][i:i + 2], 16) + 0.45 * 255)
                      for i in (1, 3, 5)) for t in ("A", "B"))
        white = (240, 240, 240)
        w = self.width
        flags = []
        if rec["paused"]:
            flags.append("PAUSED")
        if not rec["live"] and abs(float(rec["speed"]) - 1.0) > 1e-3:
            flags.append(f"x{float(rec['speed']):g}")
        score = f"{int(rec['score'][0])} : {int(rec['score'][1])}"
        right = (f"{mins:02d}:{secs:02d}   {'cycle ' if w >= 960 else ''}{cyc}   "
                 f"{mode.replace('_', ' ')}"
                 + ("   " + " ".join(flags) if flags else ""))
        font = self.top.font
        sw = font.getlength(score)
        self.top.set([(names[0], 14, a), (score, int(w / 2 - sw / 2), white),
                      (names[1], int(w / 2 + sw / 2 + 24), b),
                      (right, int(w - 14 - font.getlength(right)), white)])
        delay = np.median(self.delays[-50:]) if self.delays else float("nan")
        status = (f"input {float(rec['input_hz']):4.1f} Hz | animation {float(rec['anim_hz']):4.1f}"
                  f" fps ({float(rec['anim_ms']):.0f} ms/call) | render {self.render_hz:4.1f} fps"
                  f" | delay {delay:.2f} s | {getattr(self, 'view_label', self.camera)} |"
                  f" {CONDITIONS[int(rec['condition'])]}"
                  f"{' | stamina' if self.show_stamina else ''}"
                  f"{'' if self.sound.available and self.sound_on else ' | no sound'}")
        msg = rec["message"].decode(errors="replace")
        if msg:
            status += f" | {msg}"
        now = time.monotonic()
        if now - self._status_drawn >= 0.5 or msg != self._status_msg:   # legible, cheap
            self.bottom.set([(status, 8, (230, 230, 230))])
            self._status_drawn, self._status_msg = now, msg
        if self.show_help:
            self.help.set([("space pause  <- -> seek 5 s  up/down speed  c/1-4 camera  tab player"
                            "  d detail  s stamina  m sound  drag/scroll orbit  q quit", 8,
                            (255, 255, 200))])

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
        ctx = self.ctx
        t0 = time.perf_counter()
        fbw, fbh = self.window.get_framebuffer_size()
        if rec["step"] >= 0:
            present, ids = self._players(rec)
            eye, target, fov = self._camera(rec, present, ids, dt)
            vp = cam.perspective(fov, self.width / self.height) @ cam.look_at(
                eye, target, np.array([0.0, 0.0, 1.0]))
            boxes, ball = self._geometry(rec, present, ids)
            self.renderer._draw(vp, eye, boxes, ball)
            self.last_viewproj = vp
        ctx.screen.use()
        ctx.viewport = (0, 0, fbw, fbh)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        ctx.clear(0.1, 0.1, 0.1)
        if rec["step"] >= 0:
            self.renderer.main_tex.use(0)
            self.p_present["u_rect"].value = (-1.0, -1.0, 1.0, 1.0)
            self.vao_present.render(mode=ctx.TRIANGLE_STRIP, vertices=4)
        self._overlay(rec)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        for strip, y0 in ((self.top, fbh - self.top.h), (self.bottom, 0)) + (
                ((self.help, self.bottom.h),) if self.show_help else ()):
            strip.tex.use(0)
            y1 = y0 + strip.h
            self.p_present["u_rect"].value = (-1.0, 2 * y0 / fbh - 1, 2 * strip.w / fbw - 1,
                                              2 * y1 / fbh - 1)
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
        t_first = None
        counted = 0
        img = None
        while not self.closed:
            now = time.monotonic()
            if seconds is not None and now - t_start > seconds:
                break
            if t_first is None and now - t_start > wait_for_players and frames is not None:
                break
            pyglet.clock.tick()
            self.window.dispatch_events()
            if not self.proc.is_alive():
                self.notice("vrc view: the animation process ended")
                break
            seq = self.buffer.sequence
            if continuous or seq != self.seq or self._status_frames == 0:
                if self.draw():
                    has_players = self.record["step"] >= 0 and self.record["present"].any()
                    if has_players and t_first is None:
                        t_first = time.monotonic()
                    if frames is not None and has_players:
                        counted += 1
                        if counted >= frames and screenshot is not None:
                            img = self.screenshot(screenshot)
                    self.flip()
                    if frames is not None and counted >= frames:
                        break
            else:
                time.sleep(0.002)
        if screenshot is not None and img is None and self.record is not None:
            img = self.screenshot(screenshot)
        return self.stats(time.monotonic() - (t_first or t_start))

    def stats(self, elapsed: float) -> dict:
        rt = np.array(self.render_times[5:] or self.render_times or [np.nan])
        d = np.array(self.delays or [np.nan])
        rec = self.record
        return {"frames_drawn": self.rendered, "elapsed_s": elapsed,
                "render_fps": self.rendered / elapsed if elapsed > 0 else float("nan"),
                "draw_ms_median": float(np.median(rt) * 1000),
                "steps_displayed": self.displayed_steps,
                "delay_s_median": float(np.median(d)), "delay_s_p95": float(np.percentile(d, 95)),
                "delay_s_max": float(np.max(d)),
                "input_hz": float(rec["input_hz"]) if rec is not None else float("nan"),
                "anim_fps": float(rec["anim_hz"]) if rec is not None else float("nan"),
                "anim_ms_per_call": float(rec["anim_ms"]) if rec is not None else float("nan"),
                "kicks": int(rec["kick_seq"]) if rec is not None else 0,
                "buffer_retries": self.buffer.retries}

    def close(self):
        stop = getattr(self, "stop_event", None)
        if stop is not None:
            stop.set()
        proc = getattr(self, "proc", None)
        if proc is not None:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        if getattr(self, "window", None) is not None:
            try:
                self.window.close()
            except Exception:
                pass
            self.window = None
        if getattr(self, "buffer", None) is not None:
            self.buffer.close()
            self.buffer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
