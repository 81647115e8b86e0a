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
        if antialias not in ANTIALIAS:
            raise StimuliError(f"antialias {antialias!r}: expected one of {', '.join(ANTIALIAS)}")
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

        # programs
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

        # geometry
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
        self.vao_ground = ctx.vertex_array(
            self.p_ground, [(ctx.buffer(scene.ground_quad().tobytes()), "3f", "in_pos")])
        nets = scene.net_quads(self.goal_width)
        self.vao_net = ctx.vertex_array(self.p_net, [(ctx.buffer(nets.tobytes()), "3f 2f",
                                                      "in_pos", "in_uv")])
        self.vao_sky = ctx.vertex_array(self.p_sky, [])
        self.vao_resolve = ctx.vertex_array(self.p_resolve, [])
        # (the resolve pass only runs inside the antialiased rectangles)

        # render targets: the main image (read back) and the multisampled one for the
        # antialiased rectangles
        size = (width, height)
        self.main_tex = ctx.texture(size, 4)
        self.fbo_main = ctx.framebuffer(color_attachments=[self.main_tex],
                                        depth_attachment=ctx.depth_renderbuffer(size))
        if self.samples:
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
            self.fbo_read = ctx.framebuffer(
                color_attachments=[ctx.renderbuffer((width // 4, height * 3 // 2), 4)])
            self.frame_bytes = width * height * 3 // 2
        else:
            self.fbo_read = self.fbo_main
            self.frame_bytes = width * height * 4
        self.pbos = [ctx.buffer(reserve=self.frame_bytes) for _ in range(2)]
        self.max_rects = 6         # more passes cost more than the area they save
        self.boxes_per_player = 15
        self.last_rects: list = []

    def describe(self) -> dict:
        """Settings that change the frames (for the manifest)."""
        return {"antialias": self.antialias, "samples": self.samples, "output": self.output,
                "goal_width": self.goal_width, "sun_direction": [float(v) for v in self.sun],
                "ambient": D.AMBIENT, "shadow_strength": D.SHADOW_STRENGTH,
                "shadows": "analytic soft capsules", "shadow_penumbra": list(D.SHADOW_PENUMBRA),
                "ball_min_radius": D.BALL_MIN_RADIUS}

    # -----------------------------------------------------------------------------------
    def _draw_scene(self, fbo, vp: bytes, inv_vp: bytes, eye, n: int, ball4) -> None:
        """Every draw call of the scene into ``fbo`` (bound, cleared to alpha 0)."""
        import moderngl

        ctx = self.ctx
        ctx.enable(ctx.DEPTH_TEST)
        ctx.front_face = "cw"              # the flipped projection mirrors the winding
        ctx.depth_func = "<="
        # the ground (its alpha 0, for the shadows; written whole: a masked channel would
        # make the software rasteriser read the image back)
        self.p_ground["u_viewproj"].write(vp)
        self.p_ground["u_eye"].value = eye
        self.vao_ground.render()
        # soft shadows (scene.SHADOW_FS), no depth test (they lie on the ground): their
        # coverage into the alpha channel (MAX: where shadows overlap the darkest counts),
        # then the same quads darken the colour by it once (colour * (1 - alpha), and the
        # alpha back to 0, so that an overlapping quad finds nothing left to darken). Only
        # the shadows' pixels are blended, never the whole ground.
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_equation = moderngl.MAX
        _mask(fbo, (False, False, False, True))
        self.p_shadow["u_viewproj"].write(vp)
        self.vao_shadow.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=n + 1)
        _mask(fbo, (True, True, True, True))
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = moderngl.ZERO, moderngl.ONE_MINUS_DST_ALPHA, moderngl.ZERO, moderngl.ZERO
        self.p_shadow_apply["u_viewproj"].write(vp)
        self.vao_shadow_apply.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=n + 1)
        ctx.disable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        ctx.enable(ctx.DEPTH_TEST)
        ctx.enable(ctx.CULL_FACE)
        self.p_box["u_viewproj"].write(vp)
        self.vao_box.render(instances=n)
        self.p_ball["u_viewproj"].write(vp)
        self.p_ball["u_ball"].value = ball4
        self.vao_ball.render(vertices=self.n_sphere)
        ctx.disable(ctx.CULL_FACE)
        self.p_sky["u_inv_viewproj"].write(inv_vp)
        self.vao_sky.render(vertices=3)
        ctx.enable(ctx.BLEND)
        ctx.depth_mask = False
        self.p_net["u_viewproj"].write(vp)
        self.vao_net.render()
        ctx.depth_mask = True
        ctx.disable(ctx.BLEND | ctx.DEPTH_TEST)

    def draw(self, viewproj: np.ndarray, eye: np.ndarray, boxes: np.ndarray, ball) -> None:
        """Render one frame into ``fbo_main`` / ``main_tex`` (GPU side; nothing is read back).

        The live viewer shows ``main_tex`` in its window; clips read frames back with
        :meth:`render` or :meth:`frames`.
        """
        allboxes = np.concatenate([self.static_boxes, np.asarray(boxes, dtype="f4")])
        n = len(allboxes)
        if n > self.max_boxes:
            raise StimuliError(f"{n} boxes in a frame: more than the renderer's {self.max_boxes}")
        self.inst.write(np.ascontiguousarray(np.concatenate([allboxes, scene.ball_box(ball)])).tobytes())
        ball4 = tuple(float(v) for v in ball)
        m = FLIP_Y @ viewproj
        vp, inv_vp = _f4(m), _f4(np.linalg.inv(m))
        eye3 = tuple(float(v) for v in eye)
        self.fbo_main.use()
        self.fbo_main.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self._draw_scene(self.fbo_main, vp, inv_vp, eye3, n, ball4)
        if not self.samples:
            self.last_rects = []
            return
        n_static = len(self.static_boxes)
        groups = np.concatenate([np.arange(n_static) * 2 // n_static,
                                 2 + np.arange(n - n_static) // self.boxes_per_player])
        rects = edge_rects(m, allboxes, ball, self.sun, self.width, self.height, self.max_rects,
                           groups=groups)
        self.last_rects = rects
        if not rects:
            return
        self.fbo_ms.use()
        for rect in rects:
            # clear only the rectangle: a whole clear makes llvmpipe touch (and later store)
            # the whole multisampled image, which costs more than the rectangles themselves
            self.fbo_ms.scissor = rect
            self.fbo_ms.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=rect)
            self._draw_scene(self.fbo_ms, vp, inv_vp, eye3, n, ball4)
        self.fbo_ms.scissor = None
        self.fbo_main.use()
        self.ms_tex.use(0)
        for rect in rects:
            self.fbo_main.scissor = rect
            self.vao_resolve.render(vertices=3)
        self.fbo_main.scissor = None

    def _convert(self) -> None:
        if self.output == "yuv420p":
            self.fbo_read.use()
            self.main_tex.use(0)
            for vao, rect in zip(self.vao_yuv, self.yuv_rects):
                self.fbo_read.scissor = rect
                vao.render(vertices=3)
            self.fbo_read.scissor = None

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
        boxes, ball = clip_geometry(motion, defender_side, colours)
        self.boxes_per_player = max(1, len(motion.segment_names))
        path = camera if isinstance(camera, cam.CameraPath) else cam.camera_path(
            camera, motion, defender_side, self.aspect)
        ks = range(len(ball)) if frames is None else frames
        pending = None
        for i, k in enumerate(ks):
            self.draw(cam.view_projection(path, k, self.aspect), path.eye[k], boxes[k], ball[k])
            self._convert()
            pbo = self.pbos[i % 2]
            self.fbo_read.read_into(pbo, components=4, alignment=1)
            if pending is not None:
                yield pending.read()
            pending = pbo
        if pending is not None:
            yield pending.read()


def _mask(fbo, mask) -> None:
    """Set a framebuffer's colour mask for the draws that follow (moderngl applies a
    framebuffer's mask to the GL state when it is bound: bind it again)."""
    fbo.color_mask = mask
    fbo.use()


_CUBE_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5)
                          for z in (-0.5, 0.5)])


def edge_rects(viewproj: np.ndarray, boxes: np.ndarray, ball, sun, width: int, height: int,
               max_rects: int = 6, margin: int = 3, groups=None) -> list[tuple[int, int, int, int]]:
    """Screen rectangles (x, y, w, h; framebuffer pixels) holding every box, the ball and
    their shadows, merged into at most ``max_rects``.

    ``groups`` (one int per box) gathers boxes into one rectangle before merging (a player,
    a goal); default: every box on its own.
    """
    b = np.asarray(boxes, dtype=np.float64)
    c = b[:, None, 0:3] + _CUBE_CORNERS[None, :, 0:1] * b[:, None, 3:6] \
        + _CUBE_CORNERS[None, :, 1:2] * b[:, None, 6:9] + _CUBE_CORNERS[None, :, 2:3] * b[:, None, 9:12]
    pts = c.reshape(-1, 3)
    r = float(ball[3])
    bc = np.asarray(ball[:3], dtype=np.float64)
    ball_pts = bc + r * _CUBE_CORNERS * 2.0
    pts = np.concatenate([pts, ball_pts])
    # shadows: the same points flattened along the sun onto the ground
    sh = pts.copy()
    sh[:, 0:2] -= sun[None, 0:2] * (np.maximum(sh[:, 2:3], 0.0) / sun[2])
    sh[:, 2] = 0.0
    n_box = len(b)
    owner = np.concatenate([np.repeat(np.arange(n_box), 8), np.full(8, n_box)])
    allp = np.concatenate([pts, sh])
    owner = np.concatenate([owner, owner])
    h = np.concatenate([allp, np.ones((len(allp), 1))], axis=1) @ viewproj.T
    w = h[:, 3]
    gbox = np.arange(n_box) if groups is None else np.asarray(groups, dtype=np.int64)
    gball = int(gbox.max()) + 1 if n_box else 0
    groups = np.concatenate([gbox, [gball]])[owner]
    ngroups = gball + 1
    behind = np.zeros(ngroups, bool)
    np.logical_or.at(behind, groups, w <= 1e-3)
    ndc = h[:, 0:2] / np.where(w > 1e-3, w, 1.0)[:, None]
    px = (ndc[:, 0] + 1) * 0.5 * width
    py = (ndc[:, 1] + 1) * 0.5 * height
    x0 = np.full(ngroups, np.inf)
    y0 = np.full(ngroups, np.inf)
    x1 = np.full(ngroups, -np.inf)
    y1 = np.full(ngroups, -np.inf)
    np.minimum.at(x0, groups, px)
    np.minimum.at(y0, groups, py)
    np.maximum.at(x1, groups, px)
    np.maximum.at(y1, groups, py)
    # a group with a point behind the eye may cover anything: take the whole screen
    x0[behind], y0[behind], x1[behind], y1[behind] = 0, 0, width, height
    x0 = np.clip(np.floor(x0) - margin, 0, width)
    y0 = np.clip(np.floor(y0) - margin, 0, height)
    x1 = np.clip(np.ceil(x1) + margin, 0, width)
    y1 = np.clip(np.ceil(y1) + margin, 0, height)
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
