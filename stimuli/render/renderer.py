"""Offscreen renderer: motion + camera -> frames (RGBA bytes, top row first).

Per frame, on one moderngl (EGL) context:

1. the scene, straight into the image that is read back (no multisampling): the ground
   (procedural pitch with analytically antialiased markings) darkened by the shadows (soft,
   analytic: every box and the ball casts a capsule along the sun with a penumbra; two
   instanced draws of small quads, see ``scene.SHADOW_FS``), all boxes of players and goals in ONE
   instanced draw, the ball, the sky (only where nothing else is), the nets (blended). The
   projection is flipped vertically, so the image in memory is top row first;
2. antialiasing where it is needed: only the boxes, ball and shadows have aliased edges (the
   markings and nets are antialiased in their shaders), and they cover a small part of the
   image. Their screen rectangles (merged into a few) are rendered again into a 4x
   multisampled image, scissored to those rectangles, and resolved by a shader into the
   image. On llvmpipe, multisampling the whole frame costs about as much as all the rest;
   this costs a fraction of it, with the same result inside the rectangles and identical
   pixels outside (where there is no geometry edge);
3. read-back into one of two pixel buffers: frame k is fetched while frame k+1 renders.

Frames come as ``output='rgba'`` (alpha always 255; reading 4 bytes a pixel is a plain copy,
3 would be a conversion) or ``output='yuv420p'``: the planar I420 layout H.264 is encoded
from, converted on the GPU (BT.709, limited range; see ``scene.YUV_FS``), 1.5 bytes a pixel.
:func:`rgb` and :func:`yuv420_to_rgb` turn either into an RGB array.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from formats.options import check_option
from stimuli.errors import StimuliError
from stimuli.render import camera as cam
from stimuli.render import defaults as D
from stimuli.render import scene
from stimuli.render.gl import context

ANTIALIAS = {"msaa4": 4, "msaa2": 2, "none": 0}
FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def _f4(m: np.ndarray) -> bytes:
    """A 4x4 matrix as column-major float32 bytes (what GLSL's mat4 expects)."""
    return np.asarray(m, dtype="f4").T.tobytes()


def rgb(frame: bytes, width: int, height: int) -> np.ndarray:
    """An RGBA frame as an (height, width, 3) uint8 array."""
    return np.frombuffer(frame, np.uint8).reshape(height, width, 4)[:, :, :3]


def yuv420_to_rgb(frame: bytes, width: int, height: int) -> np.ndarray:
    """An I420 frame (BT.709 limited range) as an (height, width, 3) uint8 array."""
    b = np.frombuffer(frame, np.uint8)
    n = width * height
    y = b[:n].reshape(height, width).astype(np.float64)
    u = b[n:n + n // 4].reshape(height // 2, width // 2).astype(np.float64)
    v = b[n + n // 4:n + n // 2].reshape(height // 2, width // 2).astype(np.float64)
    u = np.repeat(np.repeat(u, 2, 0), 2, 1)
    v = np.repeat(np.repeat(v, 2, 0), 2, 1)
    yl = (y - 16) / 219
    pb, pr = (u - 128) / 224, (v - 128) / 224
    r = yl + 1.5748 * pr
    bb = yl + 1.8556 * pb
    g = (yl - 0.2126 * r - 0.0722 * bb) / 0.7152
    return (np.clip(np.stack([r, g, bb], -1), 0, 1) * 255 + 0.5).astype(np.uint8)


def yuv_ok(width: int, height: int) -> bool:
    """Whether the GPU I420 packing works at this size (width % 8 == 0, height % 4 == 0)."""
    return width % 8 == 0 and height % 4 == 0


class Renderer:
    """Renders frames at one resolution; reuse it for many clips (context setup is paid once).

    Parameters
    ----------
    width, height : image size in pixels (16 ... 8192).
    antialias : 'msaa4' (default), 'msaa2' or 'none'.
    goal_width : metres between the posts (rcssserver: server_param goal_width, 14.02).
    max_boxes : capacity of the instance buffer (22 players x 15 segments + goals fits).
    ctx : a moderngl context to draw with (default: the process's offscreen EGL context);
        the live viewer passes its window's context and shows ``main_tex``.
    output : what :meth:`frames` yields: 'rgba' (4 bytes a pixel) or 'yuv420p' (I420,
        BT.709 limited range, converted on the GPU; needs width % 8 == 0, height % 4 == 0).
    """

    def __init__(self, width: int = D.RESOLUTION[0], height: int = D.RESOLUTION[1], *,
                 antialias: str = D.ANTIALIAS, goal_width: float = D.GOAL_WIDTH,
                 max_boxes: int = 512, ctx=None, output: str = "rgba"):
        width, height = int(width), int(height)
        if width < 16 or height < 16 or width > 8192 or height > 8192:
            raise StimuliError(f"resolution {width}x{height}: width and height must be "
                               "between 16 and 8192 pixels")
        check_option(antialias, ANTIALIAS, "antialias", error=StimuliError)
        if output not in ("rgba", "yuv420p"):
            raise StimuliError(f"output {output!r}: expected rgba or yuv420p")
        if output == "yuv420p" and not yuv_ok(width, height):
            raise StimuliError(f"output yuv420p at {width}x{height}: needs a width divisible "
                               "by 8 and a height divisible by 4")
        self.output = output
        self.width, self.height, self.antialias = width, height, antialias
        self.aspect = width / height
        self.goal_width = float(goal_width)
        self.max_boxes = int(max_boxes)
        ctx = self.ctx = context() if ctx is None else ctx
        samples = min(ANTIALIAS[antialias], ctx.max_samples)
        self.samples = samples if samples > 1 else 0
        self.sun = np.asarray(D.SUN_DIRECTION, dtype=np.float64)
        self.sun /= np.linalg.norm(self.sun)
        self.static_boxes = scene.goal_boxes(self.goal_width)

        self._make_programs(ctx)
        self._make_geometry(ctx)
        self._make_targets(ctx, width, height, output)
        self.max_rects = 16        # (the objects are drawn once, whatever the count)
        self.boxes_per_player = 15
        self.last_rects: list = []
        self.timer = None          # a StageTimer: per-stage times (vrc bench render)

    def _make_programs(self, ctx) -> None:
        """The shader programs and their constant uniforms (sun, ambient, shadows)."""
        self.p_box = ctx.program(vertex_shader=scene.BOX_VS, fragment_shader=scene.LIT_FS)
        self.p_ball = ctx.program(vertex_shader=scene.BALL_VS, fragment_shader=scene.LIT_FS)
        self.p_shadow = ctx.program(vertex_shader=scene.SHADOW_VS, fragment_shader=scene.SHADOW_FS)
        self.p_shadow_apply = ctx.program(vertex_shader=scene.SHADOW_VS,
                                          fragment_shader=scene.SHADOW_APPLY_FS)
        self.p_ground = ctx.program(vertex_shader=scene.GROUND_VS,
                                    fragment_shader=scene.ground_fs(self.goal_width))
        self.p_net = ctx.program(vertex_shader=scene.NET_VS, fragment_shader=scene.NET_FS)
        self.p_sky = ctx.program(vertex_shader=scene.SKY_VS, fragment_shader=scene.SKY_FS)
        self.p_resolve = ctx.program(vertex_shader=scene.RESOLVE_VS,
                                     fragment_shader=scene.resolve_fs(self.samples))
        for p in (self.p_box, self.p_ball):
            p["u_sun"].value = tuple(self.sun)
            p["u_ambient"].value = D.AMBIENT
        for p in (self.p_shadow, self.p_shadow_apply):
            p["u_sun"].value = tuple(self.sun)
            p["u_penumbra"].value = D.SHADOW_PENUMBRA
        self.p_shadow["u_strength"].value = D.SHADOW_STRENGTH
        self.p_resolve["u_image"].value = 0

    def _make_geometry(self, ctx) -> None:
        """The meshes, the instance buffer of the boxes and their vertex arrays."""
        cube = ctx.buffer(scene.unit_cube().tobytes())
        sphere_mesh = scene.uv_sphere()
        sphere = ctx.buffer(sphere_mesh.tobytes())
        self.n_sphere = len(sphere_mesh)
        # the boxes, then the ball as a box (its shadow's caster only)
        self.inst = ctx.buffer(reserve=(self.max_boxes + 1) * scene.INSTANCE_FLOATS * 4,
                               dynamic=True)
        names = ("i_centre", "i_ax", "i_ay", "i_az", "i_colour")
        self.vao_box = ctx.vertex_array(self.p_box, [(cube, "3f 3f", "in_pos", "in_normal"),
                                                     (self.inst, "3f 3f 3f 3f 3f/i", *names)])
        quad = ctx.buffer(scene.shadow_quad().tobytes())
        self.vao_shadow, self.vao_shadow_apply = (
            ctx.vertex_array(prog, [(quad, "2f", "in_corner"),
                                    (self.inst, "3f 3f 3f 3f 12x/i", *names[:4])])
            for prog in (self.p_shadow, self.p_shadow_apply))
        self.vao_ball = ctx.vertex_array(self.p_ball, [(sphere, "3f 3f", "in_pos", "in_normal")])
        self._ground_buf = ctx.buffer(scene.ground_quad().tobytes())
        self.vao_ground = ctx.vertex_array(self.p_ground, [(self._ground_buf, "3f", "in_pos")])
        nets = scene.net_quads(self.goal_width)
        self.vao_net = ctx.vertex_array(self.p_net, [(ctx.buffer(nets.tobytes()), "3f 2f",
                                                      "in_pos", "in_uv")])
        self.vao_sky = ctx.vertex_array(self.p_sky, [])
        self.vao_resolve = ctx.vertex_array(self.p_resolve, [])
        # (the resolve pass only runs inside the antialiased rectangles)

    def _make_targets(self, ctx, width: int, height: int, output: str) -> None:
        """The render targets: the shared layer, the main image (read back), the
        multisampled one, and for ``yuv420p`` the I420 conversion's; the read-back buffers."""
        # render targets: the shared layer (ground and sky; its colour is sampled by the
        # per-condition passes), the main image (read back) and the multisampled one for the
        # rectangles that hold the players, goals, ball and shadows
        size = (width, height)
        self.shared_tex = ctx.texture(size, 4)
        self.fbo_shared = ctx.framebuffer(color_attachments=[self.shared_tex],
                                          depth_attachment=ctx.depth_renderbuffer(size))
        self.p_copy = ctx.program(vertex_shader=scene.COPY_VS, fragment_shader=scene.COPY_FS)
        self.p_copy["u_colour"].value = 0
        self.vao_copy = ctx.vertex_array(self.p_copy, [])
        self.p_copy_ground = ctx.program(vertex_shader=scene.GROUND_VS,
                                         fragment_shader=scene.COPY_FS)
        self.p_copy_ground["u_colour"].value = 0
        self.vao_copy_ground = ctx.vertex_array(self.p_copy_ground,
                                                [(self._ground_buf, "3f", "in_pos")])
        self.main_tex = ctx.texture(size, 4)
        self.fbo_main = ctx.framebuffer(color_attachments=[self.main_tex],
                                        depth_attachment=ctx.depth_renderbuffer(size))
        # (with antialias 'none' the rectangles are drawn the same way, one sample a pixel)
        self.ms_tex = ctx.texture(size, 4, samples=self.samples)
        self.fbo_ms = ctx.framebuffer(
            color_attachments=[self.ms_tex],
            depth_attachment=ctx.depth_renderbuffer(size, samples=self.samples))
        if output == "yuv420p":
            self.vao_yuv = []
            for fs in (scene.YUV_Y_FS, scene.YUV_UV_FS):
                prog = ctx.program(vertex_shader=scene.RESOLVE_VS, fragment_shader=fs)
                prog["u_image"].value = 0
                if "u_size" in prog:
                    prog["u_size"].value = (width, height)
                self.vao_yuv.append(ctx.vertex_array(prog, []))
            self.yuv_rects = [(0, 0, width // 4, height), (0, height, width // 4, height // 2)]
            yuv_size = (width // 4, height * 3 // 2)
            self.fbo_read = ctx.framebuffer(color_attachments=[ctx.renderbuffer(yuv_size, 4)])
            self.fbo_yuv_shared = ctx.framebuffer(
                color_attachments=[ctx.renderbuffer(yuv_size, 4)])
            self.frame_bytes = width * height * 3 // 2
        else:
            self.fbo_read = self.fbo_main
            self.frame_bytes = width * height * 4
        self.pbos = [ctx.buffer(reserve=self.frame_bytes) for _ in range(2)]

    def describe(self) -> dict:
        """Settings that change the frames (for the manifest)."""
        return {"antialias": self.antialias, "samples": self.samples, "output": self.output,
                "goal_width": self.goal_width, "sun_direction": [float(v) for v in self.sun],
                "ambient": D.AMBIENT, "shadow_strength": D.SHADOW_STRENGTH,
                "shadows": "analytic soft capsules", "shadow_penumbra": list(D.SHADOW_PENUMBRA),
                "ball_min_radius": D.BALL_MIN_RADIUS}

    # -----------------------------------------------------------------------------------
    def _stage(self, name: str) -> None:
        if self.timer is not None:
            self.timer.lap(name, self.ctx)

    def _frame_state(self, viewproj: np.ndarray, eye) -> tuple:
        m = FLIP_Y @ np.asarray(viewproj, dtype=np.float64)
        return m, _f4(m), _f4(np.linalg.inv(m)), tuple(float(v) for v in eye)

    def _draw_shared(self, st) -> None:
        """The layer every condition of a frame shares: the ground (alpha 0, for the shadows)
        and the sky where the ground is not, colour and depth, into ``fbo_shared``."""
        _, vp, inv_vp, eye = st
        ctx = self.ctx
        self.fbo_shared.use()
        self.fbo_shared.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.front_face = "cw"              # the flipped projection mirrors the winding
        ctx.depth_func = "<="
        # (the ground written whole: a masked channel makes the software rasteriser read
        # the image back)
        self.p_ground["u_viewproj"].write(vp)
        self.p_ground["u_eye"].value = eye
        self.vao_ground.render()
        # the sky at the far plane, only where the ground is not; anything drawn later is
        # nearer and covers it, as if the sky were drawn last
        self.p_sky["u_inv_viewproj"].write(inv_vp)
        self.vao_sky.render(vertices=3)
        ctx.disable(ctx.DEPTH_TEST)
        self._stage("shared layer (ground, sky)")

    def _draw_objects(self, vp: bytes, n: int, ball4) -> None:
        """The draws of one condition over the shared layer (copied into the bound
        framebuffer): shadows, boxes (players and goals), the ball, the nets."""
        import moderngl

        ctx = self.ctx
        # soft shadows (scene.SHADOW_FS), no depth test (they lie on the ground): their
        # coverage into the alpha channel (MAX: where shadows overlap the darkest counts),
        # then the same quads darken the colour by it once (colour * (1 - alpha), and the
        # alpha back to 0, so that an overlapping quad finds nothing left to darken). Only
        # the shadows' pixels are blended, never the whole ground. The sky (alpha 1) is never
        # under a shadow: the quads lie on the ground.
        # (MAX leaves the colour as it is: the shadows' colour is 0; no colour mask, whose
        # change would bind the framebuffer again)
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_equation = moderngl.MAX
        self.p_shadow["u_viewproj"].write(vp)
        self.vao_shadow.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=n + 1)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = moderngl.ZERO, moderngl.ONE_MINUS_DST_ALPHA, moderngl.ZERO, moderngl.ZERO
        self.p_shadow_apply["u_viewproj"].write(vp)
        self.vao_shadow_apply.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=n + 1)
        ctx.disable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<="
        ctx.front_face = "cw"
        ctx.enable(ctx.CULL_FACE)
        self.p_box["u_viewproj"].write(vp)
        self.vao_box.render(instances=n)
        self.p_ball["u_viewproj"].write(vp)
        self.p_ball["u_ball"].value = ball4
        self.vao_ball.render(vertices=self.n_sphere)
        ctx.disable(ctx.CULL_FACE)
        ctx.enable(ctx.BLEND)
        ctx.depth_mask = False
        self.p_net["u_viewproj"].write(vp)
        self.vao_net.render()
        ctx.depth_mask = True
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST)

    def _draw_condition(self, st, boxes: np.ndarray, ball) -> list:
        """One condition's players over the shared layer: every object lies inside a few
        screen rectangles (aligned to the I420 packing: 8 pixels across, 4 down); each is
        filled with the shared layer's colour and depth, the objects are drawn there
        (multisampled), and the samples are resolved into ``main_tex``. Outside them the
        frame is the shared layer. Returns the rectangles."""
        m, vp, _, _ = st
        allboxes = np.concatenate([self.static_boxes, np.asarray(boxes, dtype="f4")])
        n = len(allboxes)
        if n > self.max_boxes:
            raise StimuliError(f"{n} boxes in a frame: more than the renderer's {self.max_boxes}")
        shadow_casters = np.concatenate([allboxes, scene.ball_box(ball)])
        self.inst.write(np.ascontiguousarray(shadow_casters).tobytes())
        ball4 = tuple(float(v) for v in ball)
        n_static = len(self.static_boxes)
        groups = np.concatenate([np.arange(n_static) * 2 // n_static,
                                 2 + np.arange(n - n_static) // self.boxes_per_player])
        rects = edge_rects(m, allboxes, ball, self.sun, self.width, self.height, self.max_rects,
                           groups=groups, align=(8, 4))
        self.last_rects = rects
        self._stage("rectangles (CPU)")
        if not rects:
            return rects
        ctx = self.ctx
        self.fbo_ms.use()
        self.shared_tex.use(0)
        ctx.enable(ctx.DEPTH_TEST)
        self.p_copy_ground["u_viewproj"].write(vp)
        # (no framebuffer is bound again until the rectangles are done: on llvmpipe every
        # binding after a draw submits the multisampled image's scene, about 1 ms each)
        for rect in rects:
            self.fbo_ms.scissor = rect
            ctx.depth_func = "1"                 # always: colour, and depth 1 (the sky's)
            self.vao_copy.render(vertices=3)
            ctx.depth_func = "<="
            self.vao_copy_ground.render()        # the same colour, the ground's depth
        self.fbo_ms.scissor = None
        self._stage("shared layer into the rectangles")
        # every object lies inside the rectangles: one pass draws them all (no scissor;
        # the image outside the rectangles is never read)
        self._draw_objects(vp, n, ball4)
        self._stage("players, goals, ball, shadows (multisampled rectangles)")
        self.fbo_main.use()
        self.ms_tex.use(0)
        for rect in rects:
            self.fbo_main.scissor = rect
            self.vao_resolve.render(vertices=3)
        self.fbo_main.scissor = None
        self._stage("MSAA resolve")
        return rects

    def draw(self, viewproj: np.ndarray, eye: np.ndarray, boxes: np.ndarray, ball) -> None:
        """Render one whole frame into ``fbo_main`` / ``main_tex`` (GPU side; nothing is read
        back). The live viewer shows ``main_tex`` in its window."""
        st = self._frame_state(viewproj, eye)
        self._draw_shared(st)
        self.ctx.copy_framebuffer(self.fbo_main, self.fbo_shared)
        self._draw_condition(st, boxes, ball)

    def _convert_shared(self) -> None:
        """The shared layer as I420 into ``fbo_yuv_shared`` (once a frame)."""
        self.fbo_yuv_shared.use()
        self.shared_tex.use(0)
        for vao, rect in zip(self.vao_yuv, self.yuv_rects):
            self.fbo_yuv_shared.scissor = rect
            vao.render(vertices=3)
        self.fbo_yuv_shared.scissor = None
        self._stage("I420 conversion (shared layer)")

    def _convert_condition(self, rects) -> None:
        """A condition's I420 frame into ``fbo_read``: the shared layer's, with the
        rectangles converted again from ``main_tex``. A rectangle is aligned to 8 x 4 pixels:
        its Y texels (4 pixels each) and chroma texels (4 chroma samples = 8 pixels across,
        two chroma rows = 4 pixel rows) hold nothing from outside it."""
        self.ctx.copy_framebuffer(self.fbo_read, self.fbo_yuv_shared)
        self.fbo_read.use()
        self.main_tex.use(0)
        w, h = self.width, self.height
        vao_y, vao_uv = self.vao_yuv
        for x, y, rw, rh in rects:
            self.fbo_read.scissor = (x // 4, y, rw // 4, rh)
            vao_y.render(vertices=3)
            for row0 in (h, h + h // 4):             # the U plane, then the V plane
                for col0 in (0, w // 8):             # even chroma rows, odd chroma rows
                    self.fbo_read.scissor = (col0 + x // 8, row0 + y // 4, rw // 8, rh // 4)
                    vao_uv.render(vertices=3)
        self.fbo_read.scissor = None
        self._stage("I420 conversion (rectangles)")

    def render(self, viewproj, eye, boxes, ball) -> bytes:
        """One frame, synchronously: RGBA bytes, top row first (whatever ``output`` is)."""
        self.draw(viewproj, eye, boxes, ball)
        return self.fbo_main.read(components=4, alignment=1)

    # -----------------------------------------------------------------------------------
    def frames(self, motion, camera: str | cam.CameraPath = D.CAMERA, defender_side: str = "l",
               colours: dict | None = None, frames=None) -> Iterator[bytes]:
        """Every frame of a clip as bytes (``output``), streamed (two frames in flight).

        Parameters
        ----------
        motion : :class:`stimuli.motion.Motion` (log coordinates).
        camera : a camera specification (see :mod:`stimuli.render.camera`) or a path.
        defender_side : 'l' or 'r': the defending team, shown as team A.
        colours : {'A': hex, 'B': hex}; default :data:`defaults.TEAM_COLOURS`.
        frames : which frame indices (default all).
        """
        for frs in self.frames_multi([motion], camera, defender_side, colours, frames):
            yield frs[0]

    def frames_multi(self, motions, camera: str | cam.CameraPath = D.CAMERA,
                     defender_side: str = "l", colours: dict | None = None,
                     frames=None) -> Iterator[list[bytes]]:
        """Every frame of several conditions of one sequence seen by ONE camera path: a list
        (one frame per motion) per frame. The shared layer is drawn once a frame; each
        condition's frame is exactly what :meth:`frames` makes of its motion alone.

        ``camera`` given as a specification is computed from the first motion; pass a
        :class:`~stimuli.render.camera.CameraPath` when the motions' paths are compared by
        the caller (they must be the same path).
        """
        motions = list(motions)
        geos = [clip_geometry(m, defender_side, colours) for m in motions]
        self.boxes_per_player = max(1, len(motions[0].segment_names))
        path = camera if isinstance(camera, cam.CameraPath) else cam.camera_path(
            camera, motions[0], defender_side, self.aspect)
        ks = range(len(geos[0][1])) if frames is None else frames
        while len(self.pbos) < 2 * len(motions):
            self.pbos.append(self.ctx.buffer(reserve=self.frame_bytes))
        yuv = self.output == "yuv420p"
        pending = None
        for i, k in enumerate(ks):
            st = self._frame_state(cam.view_projection(path, k, self.aspect), path.eye[k])
            self._draw_shared(st)
            if yuv:
                self._convert_shared()
            current = []
            for c, (boxes, ball) in enumerate(geos):
                if not yuv:
                    self.ctx.copy_framebuffer(self.fbo_main, self.fbo_shared)
                rects = self._draw_condition(st, boxes[k], ball[k])
                if yuv:
                    self._convert_condition(rects)
                pbo = self.pbos[2 * c + i % 2]
                self.fbo_read.read_into(pbo, components=4, alignment=1)
                current.append(pbo)
                self._stage("read-back (into a pixel buffer)")
            if pending is not None:
                yield [p.read() for p in pending]
                self._stage("pixel buffer -> bytes")
            pending = current
        if pending is not None:
            yield [p.read() for p in pending]


class StageTimer:
    """Wall and CPU time (this process, every thread: Mesa's rasteriser threads included)
    per stage of the per-frame path (``vrc bench render``). The GPU is made to finish at
    every stage (``ctx.finish``), so the stages add up to more than a normal frame, where
    they overlap."""

    def __init__(self):
        import time
        self._clock, self._cpu = time.perf_counter, time.process_time
        self.totals: dict[str, tuple[float, float]] = {}     # name -> (wall s, CPU s)
        self.reset()

    def reset(self) -> None:
        self.t, self.c = self._clock(), self._cpu()

    def lap(self, name: str, ctx=None) -> None:
        if ctx is not None:
            ctx.finish()
        now, cpu = self._clock(), self._cpu()
        wall, c = self.totals.get(name, (0.0, 0.0))
        self.totals[name] = (wall + now - self.t, c + cpu - self.c)
        self.t, self.c = now, cpu


_CUBE_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5)
                          for z in (-0.5, 0.5)])


def shadow_quads(casters: np.ndarray, sun) -> np.ndarray:
    """(N, 4, 3) ground corners of the shadow quads that ``scene.SHADOW_VS`` draws for the
    box instances ``casters`` (N, >= 12): the whole extent of every shadow's penumbra."""
    b = np.asarray(casters, dtype=np.float64)
    axes = np.stack([b[:, 3:6], b[:, 6:9], b[:, 9:12]], axis=1)          # (N, 3, 3)
    lens = np.linalg.norm(axes, axis=2)                                   # (N, 3)
    lx, ly, lz = lens[:, 0], lens[:, 1], lens[:, 2]
    pick = np.where((lx > ly) & (lx > lz), 0, np.where((ly > lx) & (ly > lz), 1, 2))
    ax = axes[np.arange(len(b)), pick]
    others = np.sort(lens, axis=1)[:, :2]          # the two axes not picked when it is longest
    r = 0.5 * np.where(pick == 2, np.maximum(lx, ly), others.max(axis=1))
    pa, pb = b[:, 0:3] - 0.5 * ax, b[:, 0:3] + 0.5 * ax
    sun = np.asarray(sun, dtype=np.float64)

    def flat(p):
        return p[:, :2] - sun[None, :2] * (np.maximum(p[:, 2:3], 0.0) / sun[2])

    a2, b2 = flat(pa), flat(pb)
    pen = D.SHADOW_PENUMBRA[0] + D.SHADOW_PENUMBRA[1] * np.maximum(
        np.maximum(pa[:, 2], pb[:, 2]), 0.0)
    m = (r + pen + 0.05)[:, None]
    lo, hi = np.minimum(a2, b2) - m, np.maximum(a2, b2) + m
    out = np.zeros((len(b), 4, 3))
    out[:, 0, :2], out[:, 3, :2] = lo, hi
    out[:, 1, 0], out[:, 1, 1] = lo[:, 0], hi[:, 1]
    out[:, 2, 0], out[:, 2, 1] = hi[:, 0], lo[:, 1]
    return out


def edge_rects(viewproj: np.ndarray, boxes: np.ndarray, ball, sun, width: int, height: int,
               max_rects: int = 6, margin: int = 3, groups=None,
               align=(1, 1)) -> list[tuple[int, int, int, int]]:
    """Screen rectangles (x, y, w, h; framebuffer pixels) holding every box, the ball and
    their shadows (the whole quads their penumbrae are drawn on), merged into at most
    ``max_rects``; ``align`` (ax, ay): their edges on multiples of ax across and ay down
    (``width`` and ``height`` must be multiples).

    ``groups`` (one int per box) gathers boxes into one rectangle before merging (a player,
    a goal); default: every box on its own.
    """
    b = np.asarray(boxes, dtype=np.float64)
    n_box = len(b)
    casters = np.concatenate([b[:, :12], scene.ball_box(ball)[:, :12].astype(np.float64)])
    # every caster's 8 corners (the ball's box holds the ball), the same flattened along the
    # sun onto the ground, and the corners of its shadow quad: (N + 1, 20, 3)
    c = casters[:, None, 0:3] + _CUBE_CORNERS[None, :, 0:1] * casters[:, None, 3:6] \
        + _CUBE_CORNERS[None, :, 1:2] * casters[:, None, 6:9] \
        + _CUBE_CORNERS[None, :, 2:3] * casters[:, None, 9:12]
    sh = c.copy()
    sh[..., 0:2] -= sun[None, None, 0:2] * (np.maximum(sh[..., 2:3], 0.0) / sun[2])
    sh[..., 2] = 0.0
    allp = np.concatenate([c, sh, shadow_quads(casters, sun)], axis=1)
    vp = np.asarray(viewproj, dtype=np.float64)
    h = allp @ vp[:, :3].T + vp[:, 3]
    w = h[..., 3]
    ok = w > 1e-3
    sw = np.where(ok, w, 1.0)
    px = (h[..., 0] / sw + 1) * 0.5 * width
    py = (h[..., 1] / sw + 1) * 0.5 * height
    gbox = np.arange(n_box) if groups is None else np.asarray(groups, dtype=np.int64)
    gball = int(gbox.max()) + 1 if n_box else 0
    g = np.concatenate([gbox, [gball]])
    order = np.argsort(g, kind="stable")
    gs = g[order]
    starts = np.flatnonzero(np.r_[True, gs[1:] != gs[:-1]])

    def per_group(ufunc, v):
        return ufunc.reduceat(v[order], starts)

    x0 = per_group(np.minimum, px.min(axis=1))
    y0 = per_group(np.minimum, py.min(axis=1))
    x1 = per_group(np.maximum, px.max(axis=1))
    y1 = per_group(np.maximum, py.max(axis=1))
    # a group with a point behind the eye may cover anything: take the whole screen
    behind = per_group(np.logical_or, ~ok.all(axis=1))
    x0[behind], y0[behind], x1[behind], y1[behind] = 0, 0, width, height
    ax_, ay_ = int(align[0]), int(align[1])
    x0 = np.clip(np.floor((np.floor(x0) - margin) / ax_) * ax_, 0, width)
    y0 = np.clip(np.floor((np.floor(y0) - margin) / ay_) * ay_, 0, height)
    x1 = np.clip(np.ceil((np.ceil(x1) + margin) / ax_) * ax_, 0, width)
    y1 = np.clip(np.ceil((np.ceil(y1) + margin) / ay_) * ay_, 0, height)
    keep = (x1 > x0) & (y1 > y0)
    rects = [list(v) for v in zip(x0[keep], y0[keep], x1[keep], y1[keep])]
    rects = _merge_rects(rects, max_rects)
    return [(int(a), int(b_), int(c_ - a), int(d - b_)) for a, b_, c_, d in rects]


def _merge_rects(rects: list, max_rects: int) -> list:
    """Merge overlapping rectangles, then the cheapest pairs until at most ``max_rects``."""
    def area(r):
        return (r[2] - r[0]) * (r[3] - r[1])

    def union(a, b):
        return [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]

    rects = [r for r in rects]
    changed = True
    while changed and len(rects) > 1:
        changed = False
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                a, b = rects[i], rects[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    rects[i] = union(a, b)
                    rects.pop(j)
                    changed = True
                    break
            if changed:
                break
    while len(rects) > max_rects:
        best = None
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                u = union(rects[i], rects[j])
                cost = area(u) - area(rects[i]) - area(rects[j])
                if best is None or cost < best[0]:
                    best = (cost, i, j, u)
        _, i, j, u = best
        rects[i] = u
        rects.pop(j)
        rects = _merge_rects(rects, len(rects))    # the union may now overlap others
    return rects


def clip_geometry(motion, defender_side: str = "l", colours: dict | None = None):
    """Per-frame player boxes (F, P*B, 15) and ball (F, 4: world centre, radius) of a clip."""
    colours = {**D.TEAM_COLOURS, **(colours or {})}
    if defender_side not in ("l", "r"):
        raise StimuliError(f"defending side must be 'l' or 'r', not {defender_side!r}")
    players = [str(p) for p in motion.players]
    names = [str(n) for n in motion.segment_names]
    per_team = {t: scene.segment_colours(names, colours[t]) for t in ("A", "B")}
    pc = np.array([per_team["A" if p[0] == defender_side else "B"] for p in players]) \
        if players else np.zeros((0, len(names), 3))
    seg_j = np.asarray(motion.segment_joints, dtype=np.int64)
    heads = [i for i, n in enumerate(names) if "head" in n.lower() or "neck" in n.lower()]
    boxes = scene.player_boxes(motion.joints, motion.heading, seg_j, motion.segment_size, pc,
                               head_yaw=getattr(motion, "head_yaw", None), head_segments=heads)
    # players off the field (disconnected, state 0) are not drawn while absent: their boxes
    # shrink to nothing (no fragments, no shadow; the box count stays fixed per frame)
    present = getattr(motion, "present", None)
    if present is not None and not np.all(present):
        gone = np.repeat(~np.asarray(present, bool), len(names), axis=1)
        boxes[gone, 3:12] = 0.0
    ball_w = scene.to_world(np.asarray(motion.ball, dtype=np.float64))
    r_log = float(motion.ball_radius)
    r = max(r_log, D.BALL_MIN_RADIUS)
    ball_w[:, 2] += r - r_log                      # a bigger ball still rests on the ground
    ball = np.concatenate([ball_w, np.full((len(ball_w), 1), r)], axis=1)
    return boxes, ball
