"""BVH export of a :class:`stimuli.motion.Motion`: one file per player, for Blender & co.

Biovision hierarchy, Y up (log x -> X, z -> Y, y -> Z: the log's y points down on the
monitor, so this maps the monitor's picture onto a right-handed Y-up world and left stays left),
metres, 20 frames per second, Euler channels ``Zrotation Xrotation Yrotation``. The skeleton is
the engine's (:mod:`stimuli.animation.body`) in its standing rest pose; each joint's rotation is
that of the box it carries, taken from the joint positions (long axis joint a -> joint b, width
axis as the renderer's, see :func:`stimuli.animation.body.segment_frames`), so the BVH's
forward kinematics reproduce the motion's joints exactly. :func:`read_bvh` reads such a file
back (hierarchy, frames, and joint positions by forward kinematics).

In Blender: File > Import > Motion Capture (.bvh), forward -Z, up Y (the defaults).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from stimuli.animation import body

# Y-up axes of the physical world: the log's x stays, its z (up) becomes Y, and its y (which
# points down on the monitor, i.e. -y of the physical right-handed frame) becomes Z.
AXES = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
_SEG = {name: i for i, name in enumerate(body.SEGMENT_NAMES.tolist())}

# (BVH joint, parent, rotation source, end site offset or None). The rotation source is a
# segment name, "pelvis" (the hip line) or None (no own rotation).
HIERARCHY = [
    ("pelvis", None, "pelvis", None),
    ("spine", "pelvis", "torso", None),
    ("neck", "spine", "neck", None),
    ("head", "neck", "head", (0.0, 0.0, body.HEAD)),
    ("l_shoulder", "spine", "l_upper_arm", None),
    ("l_elbow", "l_shoulder", "l_forearm", None),
    ("l_wrist", "l_elbow", "l_hand", (0.0, 0.0, -body.HAND)),
    ("r_shoulder", "spine", "r_upper_arm", None),
    ("r_elbow", "r_shoulder", "r_forearm", None),
    ("r_wrist", "r_elbow", "r_hand", (0.0, 0.0, -body.HAND)),
    ("l_hip", "pelvis", "l_thigh", None),
    ("l_knee", "l_hip", "l_shank", None),
    ("l_ankle", "l_knee", "l_foot", None),
    ("l_heel", "l_ankle", None, (0.0, 0.0, 0.0)),
    ("l_toe", "l_ankle", None, (0.0, 0.0, 0.0)),
    ("r_hip", "pelvis", "r_thigh", None),
    ("r_knee", "r_hip", "r_shank", None),
    ("r_ankle", "r_knee", "r_foot", None),
    ("r_heel", "r_ankle", None, (0.0, 0.0, 0.0)),
    ("r_toe", "r_ankle", None, (0.0, 0.0, 0.0)),
]
# BVH joint -> the motion joint at its position
POSITION_OF = {"spine": "pelvis"}


def _rest_offsets():
    rest = body.rest_joints()
    pos = {n: rest[body.J[POSITION_OF.get(n, n)]] for n, *_ in HIERARCHY}
    return {n: (pos[n] - pos[p] if p else pos[n]) for n, p, *_ in HIERARCHY}


def _frames(m):
    """Global rotation matrices (F, P, 3, 3) of every BVH joint, log axes."""
    joints = m.joints.astype(np.float64)
    _, axes, _ = body.segment_frames(joints, m.heading, m.head_yaw)
    rest = body.rest_joints()[None, None]
    _, rest_axes, _ = body.segment_frames(rest, np.zeros((1, 1)), np.zeros((1, 1)))
    rot = {}
    J = body.J
    # the pelvis: hip line left, z up
    left = joints[:, :, J["l_hip"]] - joints[:, :, J["r_hip"]]
    left[..., 2] = 0.0
    left /= np.linalg.norm(left, axis=-1, keepdims=True)
    up = np.zeros_like(left); up[..., 2] = 1.0
    rot["pelvis"] = np.stack([np.cross(left, up), left, up], axis=-1)
    for name, _, src, _ in HIERARCHY:
        if src is None or src == "pelvis":
            continue
        if src == "torso":
            up = joints[:, :, J["neck"]] - joints[:, :, J["pelvis"]]
            up /= np.linalg.norm(up, axis=-1, keepdims=True)
            left = joints[:, :, J["l_shoulder"]] - joints[:, :, J["r_shoulder"]]
            left -= (left * up).sum(-1, keepdims=True) * up
            left /= np.linalg.norm(left, axis=-1, keepdims=True)
            rot[name] = np.stack([np.cross(left, up), left, up], axis=-1)
            continue
        b = _SEG[src]
        rot[name] = axes[:, :, b] @ rest_axes[0, 0, b].T
    eye = np.broadcast_to(np.eye(3), joints.shape[:2] + (3, 3))
    for name, _, src, _ in HIERARCHY:
        rot.setdefault(name, None)
    # joints without an own rotation inherit their parent's (local identity)
    for name, parent, src, _ in HIERARCHY:
        if rot[name] is None:
            rot[name] = rot[parent] if parent else eye
    return rot


def _euler_zxy(mats):
    """(N, 3) Z, X, Y angles in degrees of (N, 3, 3) rotations R = Rz Rx Ry."""
    return Rotation.from_matrix(mats).as_euler("ZXY", degrees=True)


def write_bvh_files(m, out_dir) -> list[Path]:
    """Write ``<player>.bvh`` for every player of motion ``m`` into ``out_dir``.

    Parameters
    ----------
    m : stimuli.motion.Motion
        The motion.
    out_dir : str or Path
        The folder (made if missing).

    Returns
    -------
    list of Path
        The files written, in the order of ``m.players``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    local = _local_rotations(m)
    pelvis = m.joints[:, :, body.J["pelvis"]].astype(np.float64) @ AXES.T     # (F, P, 3)
    children = {n: [c for c, pp, *_ in HIERARCHY if pp == n] for n, *_ in HIERARCHY}
    header = _hierarchy_lines(children)
    order = []

    def walk(n):
        order.append(n)
        for c in children[n]:
            walk(c)
    walk("pelvis")
    paths = []
    for p, pid in enumerate(m.players.tolist()):
        cols = [pelvis[:, p]] + [_euler_zxy(local[n][:, p]) for n in order]
        data = np.concatenate(cols, axis=1)
        lines = header + ["MOTION", f"Frames: {m.n_frames}", f"Frame Time: {0.05:.6f}"]
        lines += [" ".join(f"{v:.5f}" for v in row) for row in data]
        path = out_dir / f"{pid}.bvh"
        path.write_text("\n".join(lines) + "\n")
        paths.append(path)
    return paths


def _local_rotations(m) -> dict:
    """Every joint's rotation relative to its parent, in the file's axes.

    Returns
    -------
    dict
        Joint name -> (F, P, 3, 3).
    """
    rot = _frames(m)
    local = {}
    for n, parent, *_ in HIERARCHY:
        g = rot[n]
        if parent:
            g = np.swapaxes(rot[parent], -1, -2) @ g
        local[n] = AXES @ g @ AXES.T
    return local


def _hierarchy_lines(children: dict) -> list[str]:
    """The HIERARCHY section: the skeleton at rest, the same for every player.

    The root's position comes from its channels alone (importers differ on adding the
    offset), so its offset is zero.

    Parameters
    ----------
    children
        Joint name -> the names of its children, in :data:`HIERARCHY` order.

    Returns
    -------
    list of str
        The lines, from ``HIERARCHY`` to the root's closing brace.
    """
    offsets = _rest_offsets()
    parent = {n: p for n, p, *_ in HIERARCHY}
    end = {n: e for n, _, _, e in HIERARCHY}
    lines = ["HIERARCHY"]

    def emit(n, depth):
        ind = "  " * depth
        o = AXES @ offsets[n] if parent[n] else np.zeros(3)
        lines.append(f"ROOT {n}" if parent[n] is None else f"{ind}JOINT {n}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {o[0]:.6f} {o[1]:.6f} {o[2]:.6f}")
        if parent[n] is None:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition "
                         "Zrotation Xrotation Yrotation")
        else:
            lines.append(f"{ind}  CHANNELS 3 Zrotation Xrotation Yrotation")
        for c in children[n]:
            emit(c, depth + 1)
        if end[n] is not None:
            e = AXES @ np.asarray(end[n])
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit("pelvis", 0)
    return lines


def read_bvh(path):
    """Read a BVH file: (joint names in channel order, parents, offsets (J, 3), frame data
    (F, C), joint positions (F, J, 3) by forward kinematics), all in the file's axes."""
    tokens = Path(path).read_text().split()
    names, parents, offsets, nchan, i = _read_hierarchy(tokens)
    nf = int(tokens[i + 2])
    i += 6                                    # MOTION Frames: N Frame Time: dt
    dt = float(tokens[i - 1])
    total = sum(nchan)
    data = np.array(tokens[i:i + nf * total], float).reshape(nf, total)
    offsets = np.array(offsets)
    return names, parents, offsets, data, _forward_kinematics(parents, offsets, nchan, data), dt


def _read_hierarchy(tokens: list[str]) -> tuple:
    """The skeleton of a BVH file's HIERARCHY section.

    Parameters
    ----------
    tokens
        The file split at white space.

    Returns
    -------
    names, parents, offsets, nchan : list
        Per joint in file order: name, parent index (-1 for the root), offset [x, y, z],
        channel count.
    i : int
        The index of the ``MOTION`` token.
    """
    i = 0
    names, parents, offsets, nchan = [], [], [], []
    stack = []
    ends = []                         # the joint of every End Site
    while tokens[i] != "MOTION":
        t = tokens[i]
        if t in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            i += 2
        elif t == "End":
            ends.append(stack[-1])
            # skip the End Site block: End Site { OFFSET x y z }
            i += 8
        elif t == "{":
            stack.append(len(names) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            offsets.append([float(v) for v in tokens[i + 1:i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(tokens[i + 1])
            nchan.append(n)
            i += 2 + n
        else:
            i += 1
    return names, parents, offsets, nchan, i


def _forward_kinematics(parents: list, offsets: np.ndarray, nchan: list,
                        data: np.ndarray) -> np.ndarray:
    """Joint positions (F, J, 3) from the frames' channels (ZXY Euler angles, degrees).

    Parameters
    ----------
    parents, offsets, nchan
        From :func:`_read_hierarchy` (offsets as an array).
    data
        (F, C) the frames' channel values.
    """
    nf, nj = data.shape[0], len(parents)
    pos = np.zeros((nf, nj, 3))
    glob = np.zeros((nf, nj, 3, 3))
    c = 0
    for j in range(nj):
        if nchan[j] == 6:
            trans = data[:, c:c + 3]
            ang = data[:, c + 3:c + 6]
        else:
            trans = None
            ang = data[:, c:c + 3]
        c += nchan[j]
        r = Rotation.from_euler("ZXY", ang, degrees=True).as_matrix()
        if parents[j] < 0:
            pos[:, j] = trans
            glob[:, j] = r
        else:
            pp = parents[j]
            pos[:, j] = pos[:, pp] + np.einsum("fij,j->fi", glob[:, pp], offsets[j])
            glob[:, j] = glob[:, pp] @ r
    return pos
