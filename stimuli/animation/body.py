"""The articulated body: 15 box segments of a 1.80 m adult and vectorised forward kinematics.

Frame convention: the engine computes in the physical right-handed frame (z up) in which a
player with heading ``h`` faces ``f = (cos h, sin h, 0)`` and has his left at
``z x f = (-sin h, cos h, 0)``; :func:`stimuli.animation.animate` flips y (and negates angles)
on the way in and out, because the log's frame is the monitor's (y down). In log coordinates a
player's left is therefore ``(sin h, -cos h)`` for the log heading ``h``. Local vectors are
written (front, left, up).

Joints (22): ``pelvis`` (centre between the hip joints), ``neck`` (neck base, top of the torso),
``head`` (base of the head), ``head_top``, per side ``shoulder``, ``elbow``, ``wrist``,
``fingers`` (hand tip), ``hip``, ``knee``, ``ankle``, ``heel`` and ``toe`` (the back and the front
of the foot at the middle of its height). Segments (15) are boxes from one joint to another:
torso (pelvis -> neck), neck, head, upper arms, forearms, hands, thighs, shanks and feet
(heel -> toe). Proportions follow the usual anthropometric fractions of body height (Drillis &
Contini): hip height 0.53 H, shoulder height 0.81 H, thigh 0.245 H, shank 0.24 H, upper arm
0.17 H, forearm 0.15 H, hand 0.10 H, foot 0.145 H.

The pose is given as parameters (pelvis position, yaw angles, leg end-effector targets, arm
angles); legs are solved with closed-form two-bone inverse kinematics (hip, knee, ankle), the
rest by forward kinematics. All functions work on flat arrays of N = frames x players.
"""
from __future__ import annotations

import numpy as np

HEIGHT = 1.80

JOINT_NAMES = (
    "pelvis", "neck", "head", "head_top",
    "l_shoulder", "l_elbow", "l_wrist", "l_fingers",
    "r_shoulder", "r_elbow", "r_wrist", "r_fingers",
    "l_hip", "l_knee", "l_ankle", "l_heel", "l_toe",
    "r_hip", "r_knee", "r_ankle", "r_heel", "r_toe",
)
J = {name: i for i, name in enumerate(JOINT_NAMES)}

# name, joint a, joint b, width (across the body), depth (the third axis: front-back for upright
# segments, vertical for the feet)
SEGMENTS = (
    ("torso", "pelvis", "neck", 0.36, 0.22),
    ("neck", "neck", "head", 0.11, 0.11),
    ("head", "head", "head_top", 0.17, 0.21),
    ("l_upper_arm", "l_shoulder", "l_elbow", 0.10, 0.10),
    ("l_forearm", "l_elbow", "l_wrist", 0.085, 0.085),
    ("l_hand", "l_wrist", "l_fingers", 0.035, 0.09),
    ("r_upper_arm", "r_shoulder", "r_elbow", 0.10, 0.10),
    ("r_forearm", "r_elbow", "r_wrist", 0.085, 0.085),
    ("r_hand", "r_wrist", "r_fingers", 0.035, 0.09),
    ("l_thigh", "l_hip", "l_knee", 0.15, 0.16),
    ("l_shank", "l_knee", "l_ankle", 0.11, 0.12),
    ("l_foot", "l_heel", "l_toe", 0.10, 0.07),
    ("r_thigh", "r_hip", "r_knee", 0.15, 0.16),
    ("r_shank", "r_knee", "r_ankle", 0.11, 0.12),
    ("r_foot", "r_heel", "r_toe", 0.10, 0.07),
)
SEGMENT_NAMES = np.array([s[0] for s in SEGMENTS])
SEGMENT_JOINTS = np.array([[J[s[1]], J[s[2]]] for s in SEGMENTS], dtype=np.int64)
SEGMENT_SIZE = np.array([[s[3], s[4]] for s in SEGMENTS], dtype=np.float64)

# -- dimensions (metres) -----------------------------------------------------------------------
THIGH = 0.44
SHANK = 0.43
ANKLE_HEIGHT = 0.08            # ankle joint above the ground, foot flat
PELVIS_HEIGHT = ANKLE_HEIGHT + SHANK + THIGH   # 0.95: hip joints, legs straight
HIP_HALF_WIDTH = 0.09
TORSO = 0.57                   # pelvis -> neck base (1.52 m standing)
SHOULDER_UP = 0.51             # shoulder joints above the pelvis (1.46 m standing)
SHOULDER_HALF_WIDTH = 0.19
NECK = 0.06                    # neck base -> head base (1.58 m)
HEAD = HEIGHT - PELVIS_HEIGHT - TORSO - NECK   # 0.22: head base -> top
UPPER_ARM = 0.31
FOREARM = 0.27
HAND = 0.18
FOOT_HALF_THICK = 0.035        # heel/toe joints sit at mid-height of the 0.07 m foot box
HEEL = np.array([-0.06, 0.0, FOOT_HALF_THICK - ANKLE_HEIGHT])   # from the ankle, foot frame
TOE = np.array([0.20, 0.0, FOOT_HALF_THICK - ANKLE_HEIGHT])
LEG_REACH = THIGH + SHANK - 1e-4


def rest_joints() -> np.ndarray:
    """(J, 3) joints of the standing rest pose facing +x (feet under the hips, arms hanging)."""
    p = np.zeros((len(JOINT_NAMES), 3))
    p[J["pelvis"]] = (0, 0, PELVIS_HEIGHT)
    p[J["neck"]] = (0, 0, PELVIS_HEIGHT + TORSO)
    p[J["head"]] = (0, 0, PELVIS_HEIGHT + TORSO + NECK)
    p[J["head_top"]] = (0, 0, HEIGHT)
    for side, s in (("l", 1.0), ("r", -1.0)):
        sh = np.array([0, s * SHOULDER_HALF_WIDTH, PELVIS_HEIGHT + SHOULDER_UP])
        p[J[f"{side}_shoulder"]] = sh
        p[J[f"{side}_elbow"]] = sh - (0, 0, UPPER_ARM)
        p[J[f"{side}_wrist"]] = sh - (0, 0, UPPER_ARM + FOREARM)
        p[J[f"{side}_fingers"]] = sh - (0, 0, UPPER_ARM + FOREARM + HAND)
        hip = np.array([0, s * HIP_HALF_WIDTH, PELVIS_HEIGHT])
        p[J[f"{side}_hip"]] = hip
        p[J[f"{side}_knee"]] = hip - (0, 0, THIGH)
        p[J[f"{side}_ankle"]] = hip - (0, 0, THIGH + SHANK)
        p[J[f"{side}_heel"]] = p[J[f"{side}_ankle"]] + HEEL
        p[J[f"{side}_toe"]] = p[J[f"{side}_ankle"]] + TOE
    return p


# -- small vectorised rotation helpers -----------------------------------------------------------
def yaw_pitch(yaw, pitch, v):
    """World vectors of local ``v`` (..., 3) in a frame turned by ``yaw`` about z after tilting by
    ``pitch`` about its left axis (positive pitch tips the front down)."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    x = v[..., 0] * cp + v[..., 2] * sp
    z = -v[..., 0] * sp + v[..., 2] * cp
    y = v[..., 1]
    return np.stack([x * cy - y * sy, x * sy + y * cy, z], axis=-1)


def yaw_pitch_xyz(yaw, pitch, v):
    """:func:`yaw_pitch` for a constant local vector ``v`` (3 floats), as three arrays (x, y, z)
    shaped like ``yaw`` (faster than a trailing axis of 3)."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return _frame_vec(cy, sy, cp, sp, v)


def rot_yaw_pitch(yaw, pitch):
    """(N, 3, 3) matrices of :func:`yaw_pitch` (columns: front, left, up)."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    z0 = np.zeros_like(cy)
    m = np.empty(cy.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = cy * cp, -sy, cy * sp
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = sy * cp, cy, sy * sp
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = -sp, z0, cp
    return m


def _unit(v, eps=1e-9):
    n = np.sqrt((v * v).sum(-1, keepdims=True))
    return v / np.maximum(n, eps), n[..., 0]


def leg_ik(hip, ankle, pole):
    """Closed-form two-bone IK: knee (N, 3) and the reached ankle (N, 3).

    ``pole`` (N, 3) is the direction the knee points to (the foot's forward direction). An
    ankle target out of reach is pulled onto the reachable sphere along the hip-ankle line.
    """
    knee, reached = leg_ik_xyz(tuple(hip.T), tuple(ankle.T), tuple(pole.T))
    return np.stack(knee, -1), np.stack(reached, -1)


def leg_ik_xyz(hip, ankle, pole):
    """:func:`leg_ik` on coordinates given as tuples (x, y, z) of (N,) arrays (faster)."""
    hx, hy, hz = hip
    ux, uy, uz = ankle[0] - hx, ankle[1] - hy, ankle[2] - hz
    d = np.sqrt(ux * ux + uy * uy + uz * uz)
    inv = 1.0 / np.maximum(d, 1e-9)
    ux, uy, uz = ux * inv, uy * inv, uz * inv
    d_c = np.clip(d, 0.12, LEG_REACH)
    reached = (hx + ux * d_c, hy + uy * d_c, hz + uz * d_c)
    px, py, pz = pole
    dot = px * ux + py * uy + pz * uz
    qx, qy, qz = px - dot * ux, py - dot * uy, pz - dot * uz
    qn = np.sqrt(qx * qx + qy * qy + qz * qz)
    # leg pointing along the pole (rare: a very high kick): bend towards up instead
    bad = qn < 1e-4
    if bad.any():
        qx, qy, qz = (np.where(bad, -uz * ux, qx), np.where(bad, -uz * uy, qy),
                      np.where(bad, 1.0 - uz * uz, qz))
        qn = np.sqrt(qx * qx + qy * qy + qz * qz)
    inv = 1.0 / np.maximum(qn, 1e-9)
    cos_a = np.clip((THIGH ** 2 + d_c * d_c - SHANK ** 2) / (2 * THIGH * d_c), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    a, b = THIGH * cos_a, THIGH * sin_a * inv
    knee = (hx + a * ux + b * qx, hy + a * uy + b * qy, hz + a * uz + b * qz)
    return knee, reached


def foot_lowest_offset(pitch):
    """Height of the lowest corner of the foot box below the ankle for a foot ``pitch`` (rad)."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    xs = np.array([HEEL[0], TOE[0]])
    zs = np.array([HEEL[2] - FOOT_HALF_THICK, HEEL[2] + FOOT_HALF_THICK])
    corners = [-x * sp + z * cp for x in xs for z in zs]
    return np.min(np.stack(corners), axis=0)


def _frame_vec(cy, sy, cp, sp, v):
    """Components (x, y, z) of local vector ``v`` (3 floats) under yaw/pitch (cos/sin given)."""
    x = v[0] * cp + v[2] * sp
    z = -v[0] * sp + v[2] * cp
    return x * cy - v[1] * sy, x * sy + v[1] * cy, z


def pose_joints(pose: dict, dtype=np.float64, out=None, flip_y=False) -> np.ndarray:
    """Joints (N, J, 3) of poses given as flat parameter arrays (N = frames x players).

    Keys: ``pelvis`` (N, 3); ``pelvis_yaw``, ``torso_yaw``, ``torso_lean`` (rad); per side
    (``l_``/``r_``): ``ankle`` (N, 3) target, ``foot_yaw``, ``foot_pitch``, ``shoulder_flex``
    (forward swing), ``shoulder_abd`` (away from the body), ``elbow`` (flexion), all radians.
    ``out`` (N, J, 3) receives the joints when given; ``flip_y`` negates y on the way out
    (the engine's physical frame back to the log's). Computed component by component (x, y,
    z as separate arrays) for speed.
    """
    if dtype == np.float32:          # float32 throughout: half the memory traffic (4 um at 50 m)
        pose = {k: np.asarray(v, np.float32) for k, v in pose.items()}
    pelvis = pose["pelvis"]
    n = pelvis.shape[0]
    if out is None:
        out = np.empty((n, len(JOINT_NAMES), 3), dtype=dtype)
    px, py, pz = pelvis[:, 0], pelvis[:, 1], pelvis[:, 2]

    def put(name, x, y, z):
        j = J[name]
        out[:, j, 0], out[:, j, 1], out[:, j, 2] = x, (-y if flip_y else y), z

    put("pelvis", px, py, pz)
    tyaw, lean = pose["torso_yaw"], pose["torso_lean"]
    torso = (np.cos(tyaw), np.sin(tyaw), np.cos(lean), np.sin(lean))
    cy, sy, cp, sp = torso
    # the torso leans forward: the neck sits TORSO along the tilted up axis
    nx, ny = TORSO * sp * cy, TORSO * sp * sy
    neck = (px + nx, py + ny, pz + TORSO * cp)
    put("neck", *neck)
    l4 = 0.4 * lean
    s4, c4 = np.sin(l4), np.cos(l4)
    head = (neck[0] + NECK * s4 * cy, neck[1] + NECK * s4 * sy, neck[2] + NECK * c4)
    put("head", *head)
    put("head_top", head[0], head[1], head[2] + HEAD)           # head kept upright
    pyaw = pose["pelvis_yaw"]
    cpy, spy = np.cos(pyaw), np.sin(pyaw)
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        for name, xyz in _arm_joints(pose, side, sgn, (px, py, pz), torso):
            put(f"{side}_{name}", *xyz)
        hip = (px - sgn * HIP_HALF_WIDTH * spy, py + sgn * HIP_HALF_WIDTH * cpy, pz)
        for name, xyz in _leg_joints(pose, side, hip):
            put(f"{side}_{name}", *xyz)
    return out


def _arm_joints(pose: dict, side: str, sgn: float, pelvis: tuple, torso: tuple) -> list:
    """One arm's joints: shoulder, elbow, wrist, fingers.

    The upper arm in the torso frame hangs along (0, 0, -1), is abducted about the front
    axis and swung about the left one; the forearm adds the elbow's flexion.

    Parameters
    ----------
    pose
        The flat pose arrays (``{side}_shoulder_flex``, ``_shoulder_abd``, ``_elbow``).
    side, sgn
        'l' (+1) or 'r' (-1).
    pelvis
        (x, y, z) arrays of the pelvis.
    torso
        (cos yaw, sin yaw, cos lean, sin lean) of the torso.

    Returns
    -------
    list
        ``(name, (x, y, z))`` per joint, without the side prefix.
    """
    cy, sy, cp, sp = torso
    shx, shy, shz = _frame_vec(cy, sy, cp, sp, (0.0, sgn * SHOULDER_HALF_WIDTH, SHOULDER_UP))
    sh = (pelvis[0] + shx, pelvis[1] + shy, pelvis[2] + shz)
    flex, abd, elb = pose[f"{side}_shoulder_flex"], sgn * pose[f"{side}_shoulder_abd"], pose[f"{side}_elbow"]
    ca, sa = np.cos(abd), np.sin(abd)
    cf, sf = np.cos(flex), np.sin(flex)
    ce, se = np.cos(flex + elb), np.sin(flex + elb)
    ua = _frame_vec(cy, sy, cp, sp, (sf * ca, sa, -cf * ca))
    fa = _frame_vec(cy, sy, cp, sp, (se * ca, sa, -ce * ca))
    el = tuple(sh[i] + UPPER_ARM * ua[i] for i in range(3))
    wr = tuple(el[i] + FOREARM * fa[i] for i in range(3))
    return [("shoulder", sh), ("elbow", el), ("wrist", wr),
            ("fingers", tuple(wr[i] + HAND * fa[i] for i in range(3)))]


def _leg_joints(pose: dict, side: str, hip: tuple) -> list:
    """One leg's joints by inverse kinematics: hip, knee, ankle, heel, toe.

    Parameters
    ----------
    pose
        The flat pose arrays (``{side}_ankle`` target, ``_foot_yaw``, ``_foot_pitch``).
    side
        'l' or 'r'.
    hip
        (x, y, z) arrays of the hip joint.

    Returns
    -------
    list
        ``(name, (x, y, z))`` per joint, without the side prefix.
    """
    fyaw, fpitch = pose[f"{side}_foot_yaw"], pose[f"{side}_foot_pitch"]
    cfy, sfy = np.cos(fyaw), np.sin(fyaw)
    tgt = pose[f"{side}_ankle"]
    knee, ankle = leg_ik_xyz(hip, (tgt[:, 0], tgt[:, 1], tgt[:, 2]),
                             (cfy, sfy, np.zeros_like(cfy)))
    out = [("hip", hip), ("knee", knee), ("ankle", ankle)]
    cfp, sfp = np.cos(fpitch), np.sin(fpitch)
    for name, off in (("heel", HEEL), ("toe", TOE)):
        ox, oy, oz = _frame_vec(cfy, sfy, cfp, sfp, off)
        out.append((name, (ankle[0] + ox, ankle[1] + oy, ankle[2] + oz)))
    return out


# -- segment frames (shared by the BVH export, the fidelity checks and the renderer) -------------
def segment_frames(joints, heading_deg, head_yaw_deg=None):
    """Box frames of the 15 segments: centre (..., B, 3), axes (..., B, 3, 3), half sizes (B, 3).

    ``axes[..., b, :, 0]`` is the long axis (joint a -> joint b), ``[..., 1]`` the width axis:
    perpendicular to the long axis and as close as possible to the player's left-right axis
    given by ``heading_deg`` (by ``head_yaw_deg`` for neck and head when given; for the feet
    the horizontal axis across the foot, so a foot turned away from the body is not rolled),
    ``[..., 2]`` the depth axis (long x width). Half sizes: (length / 2, width / 2, depth / 2).
    """
    a = joints[..., SEGMENT_JOINTS[:, 0], :]
    b = joints[..., SEGMENT_JOINTS[:, 1], :]
    long, length = _unit(b - a)
    # joints and angles in log coordinates: the player's left is (sin h, -cos h)
    h = np.radians(np.asarray(heading_deg, dtype=np.float64))
    left = np.stack([np.sin(h), -np.cos(h), np.zeros_like(h)], -1)[..., None, :]
    left = np.broadcast_to(left, long.shape).copy()
    if head_yaw_deg is not None:
        hy = np.radians(np.asarray(head_yaw_deg, dtype=np.float64))
        hl = np.stack([np.sin(hy), -np.cos(hy), np.zeros_like(hy)], -1)
        for name in ("neck", "head"):
            left[..., int(np.flatnonzero(SEGMENT_NAMES == name)[0]), :] = hl
    # feet: the horizontal axis across the foot (their roll is zero; the foot may point
    # elsewhere than the body while planted or kicking)
    for name in ("l_foot", "r_foot"):
        b_i = int(np.flatnonzero(SEGMENT_NAMES == name)[0])
        lf = long[..., b_i, :]
        across = np.stack([-lf[..., 1], lf[..., 0], np.zeros_like(lf[..., 0])], -1)
        sgn = np.where((across * left[..., b_i, :]).sum(-1, keepdims=True) < 0, -1.0, 1.0)
        left[..., b_i, :] = np.where(np.hypot(lf[..., 0], lf[..., 1])[..., None] > 1e-3,
                                     across * sgn, left[..., b_i, :])
    w = left - (left * long).sum(-1, keepdims=True) * long
    w, wn = _unit(w)
    # a segment along the left-right axis: fall back to the world up axis
    if (wn < 1e-6).any():
        up = np.zeros(3); up[2] = 1.0
        alt = up - (up * long).sum(-1, keepdims=True) * long
        w = np.where((wn < 1e-6)[..., None], _unit(alt)[0], w)
    d = np.cross(long, w)
    axes = np.stack([long, w, d], axis=-1)
    centre = 0.5 * (a + b)
    half = np.zeros(length.shape + (3,))
    half[..., 0] = 0.5 * length
    half[..., 1] = 0.5 * SEGMENT_SIZE[:, 0]
    half[..., 2] = 0.5 * SEGMENT_SIZE[:, 1]
    return centre, axes, half


def box_corners(centre, axes, half):
    """(..., B, 8, 3) corners of the boxes from :func:`segment_frames`."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    scaled = signs[None, :, :] * half[..., None, :]          # (..., B, 8, 3)
    off = np.einsum("...bij,...bkj->...bki", axes, scaled)
    return centre[..., None, :] + off
