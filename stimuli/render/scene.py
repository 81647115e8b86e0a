"""What is in the 3D scene: the pitch with its markings, goals with nets, the ball, the
players' boxes and their shadows, the sky. Geometry (numpy) and shaders (GLSL 330).

World frame (used by every renderer module)
-------------------------------------------
The log's frame is x to the right and y *down* on rcssserver's 2D monitor, seen from above;
with z up that frame is left-handed, so drawing log (x, y, z) directly would show the game
mirrored. The renderer's world frame is right-handed with z up::

    world = (x, -y, z)      # log -> world (see :func:`to_world`)

Seen from above (from +z, world +y at the top of the image) the world then looks exactly like
the 2D monitor: the left team's goal on the left, a player with log y > 0 in the lower half.
Angles flip too: a log direction of ``a`` degrees is ``-a`` in the world. A player facing log
heading ``h`` has his left side along world ``(sin h, cos h)`` (for h = 0, facing +x, his left
is the monitor's top, log -y), which is where a real person's left hand would be.
"""
from __future__ import annotations

import numpy as np

from stimuli.render import defaults as D

FLIP = np.array([1.0, -1.0, 1.0])


def to_world(points: np.ndarray) -> np.ndarray:
    """Log coordinates (..., 2 or 3) -> right-handed world coordinates (y negated)."""
    pts = np.array(points, dtype=np.float64, copy=True)
    pts[..., 1] *= -1.0
    return pts


def hex_rgb(colour: str) -> np.ndarray:
    """'#RRGGBB' -> float RGB in [0, 1]."""
    c = colour.lstrip("#")
    if len(c) != 6:
        raise ValueError(f"colour {colour!r} is not #RRGGBB")
    return np.array([int(c[i:i + 2], 16) / 255.0 for i in (0, 2, 4)])


# ---------------------------------------------------------------------------------------
# Meshes
# ---------------------------------------------------------------------------------------
def unit_cube() -> np.ndarray:
    """36 vertices (position, normal) of the cube [-0.5, 0.5]^3, float32 (36, 6)."""
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            v = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v[(axis + 2) % 3] = 1.0
            if sign < 0:
                u, v = v, u          # keep counter-clockwise winding seen from outside
            c = n * 0.5
            quad = [c - u / 2 - v / 2, c + u / 2 - v / 2, c + u / 2 + v / 2, c - u / 2 + v / 2]
            for i in (0, 1, 2, 0, 2, 3):
                faces.append(np.concatenate([quad[i], n]))
    return np.array(faces, dtype="f4")


def uv_sphere(n_lat: int = 10, n_lon: int = 16) -> np.ndarray:
    """Unit sphere triangles (position = normal), float32 (N, 6)."""
    verts = []
    for i in range(n_lat):
        t0, t1 = np.pi * i / n_lat, np.pi * (i + 1) / n_lat
        for j in range(n_lon):
            p0, p1 = 2 * np.pi * j / n_lon, 2 * np.pi * (j + 1) / n_lon
            def pt(t, p):
                return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
            a, b, c, d = pt(t0, p0), pt(t1, p0), pt(t1, p1), pt(t0, p1)
            for q in (a, b, c, a, c, d):
                verts.append(np.concatenate([q, q]))
    return np.array(verts, dtype="f4")


def ground_quad(half: float = 450.0) -> np.ndarray:
    """Two triangles covering the ground plane z = 0 (positions only), float32 (6, 3)."""
    a, b, c, d = (-half, -half, 0), (half, -half, 0), (half, half, 0), (-half, half, 0)
    return np.array([a, b, c, a, c, d], dtype="f4")


# ---------------------------------------------------------------------------------------
# Boxes (instances: centre, three scaled axes, colour = 15 floats)
# ---------------------------------------------------------------------------------------
INSTANCE_FLOATS = 15


def box_instance(centre, ax, ay, az, colour) -> np.ndarray:
    return np.concatenate([centre, ax, ay, az, colour]).astype("f4")


def goal_boxes(goal_width: float) -> np.ndarray:
    """Posts, crossbars and the nets' back frame of both goals, as box instances (N, 15)."""
    white = hex_rgb("#F2F2F2")
    grey = hex_rgb("#B8B8B8")
    hx, hw, h, pw, depth = D.PITCH_LENGTH / 2, goal_width / 2, D.GOAL_HEIGHT, D.POST_WIDTH, D.GOAL_DEPTH
    out = []
    for sx in (-1.0, 1.0):
        xp = sx * (hx + pw / 2)
        for sy in (-1.0, 1.0):   # posts
            out.append(box_instance([xp, sy * (hw + pw / 2), (h + pw) / 2], [pw, 0, 0], [0, pw, 0],
                                    [0, 0, h + pw], white))
        out.append(box_instance([xp, 0, h + pw / 2], [pw, 0, 0], [0, 2 * hw + 2 * pw, 0],
                                [0, 0, pw], white))          # crossbar
        xb = sx * (hx + depth)
        thin = 0.05
        for sy in (-1.0, 1.0):   # back stanchions and top side bars holding the net
            out.append(box_instance([xb, sy * (hw + pw / 2), h / 2], [thin, 0, 0], [0, thin, 0],
                                    [0, 0, h], grey))
            out.append(box_instance([sx * (hx + depth / 2), sy * (hw + pw / 2), h], [depth, 0, 0],
                                    [0, thin, 0], [0, 0, thin], grey))
        out.append(box_instance([xb, 0, h], [thin, 0, 0], [0, 2 * hw, 0], [0, 0, thin], grey))
    return np.array(out, dtype="f4")


def net_quads(goal_width: float) -> np.ndarray:
    """Net panels of both goals: triangles with (position xyz, panel uv in metres), (N, 5)."""
    hx, hw, h, depth = D.PITCH_LENGTH / 2, goal_width / 2, D.GOAL_HEIGHT, D.GOAL_DEPTH
    tris = []

    def quad(p0, p1, p2, p3, uv):
        for i in (0, 1, 2, 0, 2, 3):
            tris.append(np.concatenate([(p0, p1, p2, p3)[i], uv[i]]))

    for sx in (-1.0, 1.0):
        x0, x1 = sx * hx, sx * (hx + depth)
        w = 2 * hw
        quad([x1, -hw, 0], [x1, hw, 0], [x1, hw, h], [x1, -hw, h],
             [(0, 0), (w, 0), (w, h), (0, h)])                       # back
        quad([x0, -hw, h], [x1, -hw, h], [x1, hw, h], [x0, hw, h],
             [(0, 0), (depth, 0), (depth, w), (0, w)])               # roof
        for sy in (-1.0, 1.0):                                       # sides
            y = sy * hw
            quad([x0, y, 0], [x1, y, 0], [x1, y, h], [x0, y, h],
                 [(0, 0), (depth, 0), (depth, h), (0, h)])
    return np.array(tris, dtype="f4")


# Segment colouring by name: 'skin', 'boot', 'shorts' or the shirt colour.
def segment_roles(segment_names) -> list[str]:
    """Which part of the kit each body segment shows (by its name)."""
    roles = []
    for name in segment_names:
        n = str(name).lower()
        if "head" in n or "neck" in n or "hand" in n:
            roles.append("skin")
        elif "foot" in n or "toe" in n or "boot" in n:
            roles.append("boot")
        elif "thigh" in n or "pelvis" in n or "hip" in n or "upper_leg" in n:
            roles.append("shorts")
        else:
            roles.append("shirt")
    return roles


def segment_colours(segment_names, team_colour: str) -> np.ndarray:
    """(B, 3) RGB of each segment for a team colour."""
    shirt = hex_rgb(team_colour)
    table = {"skin": hex_rgb(D.SKIN_COLOUR), "boot": hex_rgb(D.BOOT_COLOUR),
             "shorts": shirt * D.SHORTS_DARKEN, "shirt": shirt}
    return np.array([table[r] for r in segment_roles(segment_names)])


def player_boxes(joints: np.ndarray, heading: np.ndarray, segment_joints: np.ndarray,
                 segment_size: np.ndarray, colours: np.ndarray, head_yaw: np.ndarray | None = None,
                 head_segments=None) -> np.ndarray:
    """Box instances of every player segment in every frame, in the world frame.

    Parameters
    ----------
    joints : (F, P, J, 3) joint positions in LOG coordinates (x, y as in the log, z up).
    heading : (F, P) body heading, log degrees.
    head_yaw : (F, P) head direction, log degrees; used (when given) for the segments whose
        indices are in ``head_segments`` (neck, head), so the head turns on the body.
    segment_joints : (B, 2) joint indices a, b: the box runs from joint a to joint b.
    segment_size : (B, 2) width (across the body) and depth (front-back), metres.
    colours : (P, B, 3) RGB per player and segment.

    Returns
    -------
    (F, P * B, 15) float32: centre, width axis * width, depth axis * depth, long axis, colour.
    """
    j = np.asarray(joints, dtype=np.float64) * FLIP            # -> world
    a = j[:, :, segment_joints[:, 0], :]                       # (F, P, B, 3)
    b = j[:, :, segment_joints[:, 1], :]
    long_axis = b - a
    length = np.linalg.norm(long_axis, axis=-1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0])
    u = np.where(length > 1e-6, long_axis / np.maximum(length, 1e-9), up)
    hb = np.asarray(heading, dtype=np.float64)
    h = np.broadcast_to(hb[:, :, None], u.shape[:3]).copy()
    if head_yaw is not None and head_segments is not None and len(head_segments):
        h[:, :, list(head_segments)] = np.asarray(head_yaw, dtype=np.float64)[:, :, None]
    h = np.radians(h)                                          # (F, P, B), log degrees
    # the player's left in the world frame (log direction h is world direction -h)
    left = np.stack([np.sin(h), np.cos(h), np.zeros_like(h)], axis=-1)
    # width axis: the player's left-right axis made perpendicular to the long axis
    w = left - np.sum(left * u, axis=-1, keepdims=True) * u
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    fwd = np.stack([np.cos(h), -np.sin(h), np.zeros_like(h)], axis=-1)
    alt = np.cross(u, fwd)                                     # long axis along left: use fwd
    w = np.where(wn > 1e-4, w / np.maximum(wn, 1e-9), alt / np.maximum(
        np.linalg.norm(alt, axis=-1, keepdims=True), 1e-9))
    d = np.cross(w, u)
    size = np.asarray(segment_size, dtype=np.float64)
    F, P, B = u.shape[:3]
    out = np.empty((F, P, B, INSTANCE_FLOATS), dtype="f4")
    out[..., 0:3] = (a + b) / 2
    out[..., 3:6] = w * size[None, None, :, 0:1]
    out[..., 6:9] = d * size[None, None, :, 1:2]
    out[..., 9:12] = u * np.maximum(length, 1e-3)
    out[..., 12:15] = np.broadcast_to(colours[None], (F, P, B, 3))
    return out.reshape(F, P * B, INSTANCE_FLOATS)


# ---------------------------------------------------------------------------------------
# Shaders
# ---------------------------------------------------------------------------------------
def _vec3(rgb) -> str:
    return "vec3({:.5f}, {:.5f}, {:.5f})".format(*rgb)


BOX_VS = """
#version 330
uniform mat4 u_viewproj;
in vec3 in_pos; in vec3 in_normal;
in vec3 i_centre; in vec3 i_ax; in vec3 i_ay; in vec3 i_az; in vec3 i_colour;
out vec3 v_normal; out vec3 v_colour; out float v_height;
void main() {
    mat3 m = mat3(i_ax, i_ay, i_az);
    vec3 p = i_centre + m * in_pos;
    v_normal = normalize(m * in_normal);   // axes are orthogonal: faces keep their normals
    v_colour = i_colour;
    v_height = p.z;
    gl_Position = u_viewproj * vec4(p, 1.0);
}
"""

LIT_FS = """
#version 330
uniform vec3 u_sun;        // direction the light travels (normalised)
uniform float u_ambient;
in vec3 v_normal; in vec3 v_colour; in float v_height;
out vec4 f_colour;
void main() {
    vec3 n = normalize(v_normal);
    float diffuse = max(dot(n, -u_sun), 0.0);
    float sky = 0.5 + 0.5 * n.z;                       // hemisphere light from above
    float ao = mix(0.8, 1.0, clamp(v_height / 0.6, 0.0, 1.0));   // darker near the ground
    vec3 c = v_colour * (u_ambient * (0.75 + 0.25 * sky) + 0.55 * diffuse) * ao;
    f_colour = vec4(c, 1.0);
}
"""

BALL_VS = """
#version 330
uniform mat4 u_viewproj;
uniform vec4 u_ball;       // centre xyz, radius
in vec3 in_pos; in vec3 in_normal;
out vec3 v_normal; out vec3 v_colour; out float v_height;
void main() {
    vec3 p = u_ball.xyz + u_ball.w * in_pos;
    v_normal = in_normal;
    v_colour = BALL_COLOUR;
    v_height = 1.0;
    gl_Position = u_viewproj * vec4(p, 1.0);
}
""".replace("BALL_COLOUR", _vec3(hex_rgb(D.BALL_COLOUR)))

# Shadows, analytic and soft: every box (and the ball, as a box around it) casts a capsule
# on the ground: the segment between its longest axis' two end centres, flattened along the
# sun, widened by the box's half thickness. Each is one screen quad (its 2D bounding rectangle
# plus the penumbra) whose fragments compute their coverage in closed form: full inside,
# fading out over a penumbra that grows with the height of the casting point (sharp where a
# foot touches the ground, soft under the head) and is never narrower than a pixel, so there
# are no jagged edges, holes or aliasing at any camera distance and no shadow map at all.
# Their coverage goes into the ALPHA channel only (after the ground, whose alpha stays 0),
# with MAX blending (where shadows overlap, the darkest counts, independent of order); then
# the same quads, with SHADOW_APPLY_FS, multiply the colour by (1 - alpha) and set the alpha
# to 0, so a pixel is darkened once however many quads cover it.
SHADOW_VS = """
#version 330
uniform mat4 u_viewproj;
uniform vec3 u_sun;
uniform vec2 u_penumbra;        // metres at the ground, metres per metre of height
in vec2 in_corner;
in vec3 i_centre; in vec3 i_ax; in vec3 i_ay; in vec3 i_az;
out vec2 v_xy;
flat out vec2 v_a; flat out vec2 v_b; flat out vec3 v_rp;
vec2 flat2(vec3 p) { return p.xy - u_sun.xy * (max(p.z, 0.0) / u_sun.z); }
void main() {
    // the capsule runs along the box's longest axis (a limb's, a crossbar's)
    float lx = length(i_ax), ly = length(i_ay), lz = length(i_az);
    vec3 ax = i_az;
    float r = 0.5 * max(lx, ly);
    if (lx > ly && lx > lz) { ax = i_ax; r = 0.5 * max(ly, lz); }
    else if (ly > lx && ly > lz) { ax = i_ay; r = 0.5 * max(lx, lz); }
    vec3 pa = i_centre - 0.5 * ax, pb = i_centre + 0.5 * ax;
    vec2 a = flat2(pa), b = flat2(pb);
    float qa = u_penumbra.x + u_penumbra.y * max(min(pa.z, pb.z), 0.0);
    float qb = u_penumbra.x + u_penumbra.y * max(max(pa.z, pb.z), 0.0);
    if (pa.z > pb.z) { float t = qa; qa = qb; qb = t; }
    float m = r + max(qa, qb) + 0.05;
    // a box shrunk to nothing (an absent player's) casts nothing: a degenerate quad
    vec2 g = (lx + ly + lz > 0.0) ? mix(min(a, b) - m, max(a, b) + m, in_corner * 0.5 + 0.5) : a;
    v_xy = g; v_a = a; v_b = b; v_rp = vec3(r, qa, qb);
    gl_Position = u_viewproj * vec4(g, 0.0, 1.0);
}
"""
SHADOW_FS = """
#version 330
uniform float u_strength;
in vec2 v_xy;
flat in vec2 v_a; flat in vec2 v_b; flat in vec3 v_rp;
out vec4 f_colour;
void main() {
    vec2 ab = v_b - v_a;
    float t = clamp(dot(v_xy - v_a, ab) / max(dot(ab, ab), 1e-8), 0.0, 1.0);
    float d = length(v_xy - (v_a + t * ab));
    float pen = max(mix(v_rp.y, v_rp.z, t), 1.5 * fwidth(d));
    float cov = 1.0 - smoothstep(v_rp.x - pen, v_rp.x + pen, d);
    f_colour = vec4(0.0, 0.0, 0.0, u_strength * cov);
}
"""


SHADOW_APPLY_FS = """
#version 330
out vec4 f_colour;
void main() { f_colour = vec4(0.0); }
"""


def shadow_quad() -> np.ndarray:
    """(4, 2) float32 corners of the shadow quad (a triangle strip)."""
    return np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype="f4")


def ball_box(ball4) -> np.ndarray:
    """(1, INSTANCE_FLOATS) float32: the ball (world centre, radius) as a box, for its shadow."""
    x, y, z, r = (float(v) for v in ball4)
    out = np.zeros((1, INSTANCE_FLOATS), "f4")
    out[0, 0:3] = (x, y, z)
    out[0, 3], out[0, 7], out[0, 11] = 2 * r, 2 * r, 2 * r
    return out


GROUND_VS = """
#version 330
uniform mat4 u_viewproj;
in vec3 in_pos;
out vec2 v_xy;
void main() { v_xy = in_pos.xy; gl_Position = u_viewproj * vec4(in_pos, 1.0); }
"""

# The pitch is procedural: markings are distance fields in metres, antialiased by the exact
# coverage of a pixel-wide box filter (fwidth), so lines stay solid - never dashed - at any
# distance and grazing angle, with no texture to sample. All markings are symmetric in x and
# y, so the fragment folds itself into one quadrant.
GROUND_FS = """
#version 330
uniform vec3 u_eye;
in vec2 v_xy;
out vec4 f_colour;

const float HX = HALF_LENGTH, HY = HALF_WIDTH, LW = LINE_WIDTH;

// nearest-marking bookkeeping: distance d to a line's centre and the line's normal n there.
// Every straight marking is axis-aligned: its distance needs no square root (square ends).
void hseg(vec2 p, float y, float x0, float x1, inout float d, inout vec2 n) {
    float e = max(abs(p.y - y), max(x0 - p.x, p.x - x1));
    if (e < d) { d = e; n = vec2(0.0, 1.0); }
}
void vseg(vec2 p, float x, float y0, float y1, inout float d, inout vec2 n) {
    float e = max(abs(p.x - x), max(y0 - p.y, p.y - y1));
    if (e < d) { d = e; n = vec2(1.0, 0.0); }
}
void circle(vec2 p, vec2 c, float r, bool keep, inout float d, inout vec2 n) {
    vec2 v = p - c;
    float l = length(v);
    float e = abs(l - r);
    if (keep && e < d) { d = e; n = v / max(l, 1e-6); }
}
// fraction of a pixel footprint [d - w/2, d + w/2] covered by a band |d| < r
float cover(float d, float r, float w) {
    w = max(w, 1e-4);
    return clamp((min(d + 0.5 * w, r) - max(d - 0.5 * w, -r)) / w, 0.0, 1.0);
}
// integral of a 0/1 square wave of period 2 (for box-filtered mowing stripes)
float sqint(float x) { return floor(0.5 * x) + max(0.0, x - 2.0 * floor(0.5 * x) - 1.0); }

void main() {
    vec2 q = v_xy;
    vec2 p = abs(q);                       // all markings are symmetric in x and in y
    vec2 qx = dFdx(q), qy = dFdy(q);      // smooth: q is linear over the ground quad
    float d = 1e3;
    vec2 n = vec2(1.0, 0.0);
    hseg(p, HY, 0.0, HX, d, n);                                  // touch line
    vseg(p, HX, 0.0, HY, d, n);                                  // goal line
    vseg(p, 0.0, 0.0, HY, d, n);                                 // halfway line
    vseg(p, HX - PA_D, 0.0, PA_HW, d, n);                        // penalty area
    hseg(p, PA_HW, HX - PA_D, HX, d, n);
    vseg(p, HX - GA_D, 0.0, GA_HW, d, n);                        // goal area
    hseg(p, GA_HW, HX - GA_D, HX, d, n);
    circle(p, vec2(0.0), CC_R, true, d, n);                      // centre circle
    vec2 spot = vec2(HX - PS_D, 0.0);
    circle(p, spot, CC_R, p.x < HX - PA_D, d, n);                // penalty arc
    circle(p, vec2(HX, HY), CA_R, p.x <= HX && p.y <= HY, d, n); // corner arc
    // pixel footprint across the nearest line, from the derivatives of the (unfolded)
    // position: free of the kink that fwidth(d) has on a line's centre (broken lines)
    vec2 nq = n * sign(q + 1e-7);
    float fw = abs(dot(nq, qx)) + abs(dot(nq, qy));
    float line = cover(d, 0.5 * LW, fw);
    // spots (filled discs)
    float ds = min(length(p - spot) - 0.11, length(p) - 0.15);
    float fs = max(abs(qx.x) + abs(qy.x), abs(qx.y) + abs(qy.y));
    line = max(line, clamp(0.5 - ds / max(fs, 1e-4), 0.0, 1.0));

    // grass: mowing stripes inside the pitch area, plain surround, far ground to the horizon
    float s = (q.x + HX) / STRIPE;
    float sw = max(abs(qx.x) + abs(qy.x), 1e-4) / STRIPE;
    float stripe = (sqint(s + 0.5 * sw) - sqint(s - 0.5 * sw)) / sw;
    vec3 grass = mix(GRASS_A, GRASS_B, stripe);
    vec2 m = p - vec2(HX + 3.0, HY + 3.0);                       // pitch + 3 m run-off
    float mm = max(m.x, m.y);
    float outside = clamp(0.5 + mm / max(fs, 1e-4), 0.0, 1.0);
    vec3 c = mix(grass, SURROUND, outside);
    float far = smoothstep(HX + 25.0, HX + 60.0, max(p.x, p.y * 1.4));
    c = mix(c, FAR_GROUND, far);
    c = mix(c, vec3(0.96, 0.96, 0.94), line);
    // haze towards the horizon
    float dist = length(vec3(q, 0.0) - u_eye);
    c = mix(c, SKY_HORIZON, smoothstep(120.0, 440.0, dist));
    f_colour = vec4(c, 0.0);     // alpha 0: the shadows' coverage goes there (SHADOW_FS)
}
"""


def ground_fs(goal_width: float = D.GOAL_WIDTH) -> str:
    subs = {
        "HALF_LENGTH": D.PITCH_LENGTH / 2, "HALF_WIDTH": D.PITCH_WIDTH / 2,
        "LINE_WIDTH": D.LINE_WIDTH, "CC_R": D.CENTRE_CIRCLE_R, "PA_D": D.PENALTY_AREA_DEPTH,
        "PA_HW": D.PENALTY_AREA_WIDTH / 2, "GA_D": D.GOAL_AREA_DEPTH,
        "GA_HW": D.GOAL_AREA_WIDTH / 2, "PS_D": D.PENALTY_SPOT_DIST, "CA_R": D.CORNER_ARC_R,
        "STRIPE": D.STRIPE_LENGTH,
    }
    src = GROUND_FS
    for key in sorted(subs, key=len, reverse=True):
        src = src.replace(key, f"{float(subs[key]):.5f}")
    cols = {"GRASS_A": hex_rgb(D.GRASS_COLOURS[0]), "GRASS_B": hex_rgb(D.GRASS_COLOURS[1]),
            "SURROUND": hex_rgb(D.SURROUND_COLOUR), "FAR_GROUND": hex_rgb(D.FAR_GROUND_COLOUR),
            "SKY_HORIZON": hex_rgb(D.SKY_COLOURS[1])}
    for key, rgb in cols.items():
        src = src.replace(key, _vec3(rgb))
    return src


NET_VS = """
#version 330
uniform mat4 u_viewproj;
in vec3 in_pos; in vec2 in_uv;
out vec2 v_uv;
void main() { v_uv = in_uv; gl_Position = u_viewproj * vec4(in_pos, 1.0); }
"""
# The net is an analytic grid: exact cord coverage up close, fading to its mean coverage
# (cord / cell) when a cell shrinks below a pixel, so it never shimmers or aliases.
NET_FS = """
#version 330
in vec2 v_uv;
out vec4 f_colour;
float cover(float d, float r, float w) {
    return clamp((min(d + 0.5 * w, r) - max(d - 0.5 * w, -r)) / w, 0.0, 1.0);
}
void main() {
    vec2 g = v_uv / CELL;                          // in cells
    vec2 w = max(fwidth(g), vec2(1e-4));
    vec2 dc = 0.5 - abs(fract(g) - 0.5);           // distance to the nearest cord, in cells
    float r = 0.5 * CORD / CELL;
    vec2 cov = vec2(cover(dc.x, r, w.x), cover(dc.y, r, w.y));
    cov = mix(cov, vec2(2.0 * r), clamp(2.0 * w - 1.0, 0.0, 1.0));
    float a = 1.0 - (1.0 - cov.x) * (1.0 - cov.y);
    if (a < 0.01) discard;
    f_colour = vec4(0.95, 0.95, 0.95, 0.9 * a);
}
""".replace("CELL", f"{D.NET_CELL:.4f}").replace("CORD", f"{D.NET_CORD:.4f}")

# The sky: a triangle over the whole screen at the far plane, drawn after the opaque scene
# with the depth test '<=', so only background pixels run it. The view ray is linear in
# screen space, so the vertex shader computes it and the fragment only normalises.
SKY_VS = """
#version 330
uniform mat4 u_inv_viewproj;
out vec3 v_dir;
void main() {
    vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
    vec4 a = u_inv_viewproj * vec4(p, -1.0, 1.0);
    vec4 b = u_inv_viewproj * vec4(p, 1.0, 1.0);
    v_dir = b.xyz / b.w - a.xyz / a.w;
    gl_Position = vec4(p, 1.0, 1.0);
}
"""
SKY_FS = """
#version 330
in vec3 v_dir;
out vec4 f_colour;
void main() {
    float t = clamp(2.5 * v_dir.z / length(v_dir), 0.0, 1.0);
    f_colour = vec4(mix(SKY_HORIZON, SKY_ZENITH, sqrt(t)), 1.0);
}
""".replace("SKY_HORIZON", _vec3(hex_rgb(D.SKY_COLOURS[1]))).replace(
    "SKY_ZENITH", _vec3(hex_rgb(D.SKY_COLOURS[0])))

# Resolve: average the samples of the multisampled image (texelFetch, no filtering: on
# llvmpipe several times cheaper than a blit resolve) into the image that is read back.
RESOLVE_VS = """
#version 330
void main() {
    vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
    gl_Position = vec4(p, 0.0, 1.0);
}
"""


def resolve_fs(samples: int) -> str:
    """Fragment shader that averages ``samples`` samples (0 = a plain texture)."""
    if samples <= 1:
        return """
#version 330
uniform sampler2D u_image;
out vec4 f_colour;
void main() { f_colour = texelFetch(u_image, ivec2(gl_FragCoord.xy), 0); }
"""
    taps = " + ".join(f"texelFetch(u_image, c, {i})" for i in range(samples))
    return f"""
#version 330
uniform sampler2DMS u_image;
out vec4 f_colour;
void main() {{
    ivec2 c = ivec2(gl_FragCoord.xy);
    f_colour = vec4(({taps}).rgb * {1.0 / samples:.6f}, 1.0);
}}
"""


# Colour conversion for the encoder, on the GPU: the image is turned into the planar
# yuv420p (I420) layout that libx264 takes, BT.709 limited range, packed four bytes per RGBA
# texel (an output texture of width/4 x height*3/2). Rows 0..H-1 hold Y; then come U and V,
# two chroma rows per texture row, each chroma sample the mean of a 2x2 pixel block. This
# moves the conversion out of ffmpeg and cuts the read-back from 4 to 1.5 bytes a pixel.
_YUV_COMMON = """
#version 330
uniform sampler2D u_image;     // RGBA, top row first
uniform ivec2 u_size;          // image width, height
out vec4 f_colour;
const vec3 KY = vec3(0.2126, 0.7152, 0.0722);
vec3 px(int x, int y) { return texelFetch(u_image, ivec2(x, y), 0).rgb; }
"""
# Y rows (drawn scissored to rows 0..H-1 of the output)
YUV_Y_FS = _YUV_COMMON + """
float luma(vec3 c) { return (16.0 + 219.0 * dot(c, KY)) / 255.0; }
void main() {
    int x = 4 * int(gl_FragCoord.x), y = int(gl_FragCoord.y);
    f_colour = vec4(luma(px(x, y)), luma(px(x + 1, y)), luma(px(x + 2, y)), luma(px(x + 3, y)));
}
"""
# U and V rows (drawn scissored to rows H..3H/2-1)
YUV_UV_FS = _YUV_COMMON + """
vec3 block(int cx, int cy) {   // mean of the 2x2 pixels under chroma sample (cx, cy)
    int x = 2 * cx, y = 2 * cy;
    return 0.25 * (px(x, y) + px(x + 1, y) + px(x, y + 1) + px(x + 1, y + 1));
}
void main() {
    int i = int(gl_FragCoord.x);
    int q = int(gl_FragCoord.y) - u_size.y;
    int quarter = u_size.y / 4;
    float red = q >= quarter ? 1.0 : 0.0;          // U plane first, then V
    q -= int(red) * quarter;
    int half_row = u_size.x / 8;                   // texels per chroma row
    int cy = 2 * q + (i >= half_row ? 1 : 0);
    int cx = 4 * (i - (i >= half_row ? half_row : 0));
    vec3 c0 = block(cx, cy), c1 = block(cx + 1, cy), c2 = block(cx + 2, cy), c3 = block(cx + 3, cy);
    // Cb = (B - Y) / 1.8556, Cr = (R - Y) / 1.5748, as dot products with the pixel
    vec3 kb = (vec3(0.0, 0.0, 1.0) - KY) / 1.8556;
    vec3 kr = (vec3(1.0, 0.0, 0.0) - KY) / 1.5748;
    vec3 k = mix(kb, kr, red);
    f_colour = (128.0 + 224.0 * vec4(dot(c0, k), dot(c1, k), dot(c2, k), dot(c3, k))) / 255.0;
}
"""


# The shared layer (ground and sky, the same for every condition of a sequence) copied into
# the per-condition pass: its colour on a triangle at the far plane (depth 1, the sky's), then
# again on the ground quad (GROUND_VS, COPY_FS), which gives every sample the ground's exact
# depth; the players are then drawn over it with a correct depth test.
COPY_VS = """
#version 330
void main() {
    vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
    gl_Position = vec4(p, 1.0, 1.0);
}
"""
COPY_FS = """
#version 330
uniform sampler2D u_colour;
out vec4 f_colour;
void main() { f_colour = texelFetch(u_colour, ivec2(gl_FragCoord.xy), 0); }
"""
