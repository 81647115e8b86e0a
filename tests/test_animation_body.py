"""The body model: 15 boxes of a 1.80 m adult, forward kinematics and closed-form leg IK."""
from __future__ import annotations

import numpy as np

from stimuli.animation import body


def test_fifteen_segments_of_a_180_m_adult():
    rest = body.rest_joints()
    assert len(body.SEGMENTS) == 15
    assert rest[body.J["head_top"], 2] == np.float64(1.80)
    z = {n: rest[body.J[n], 2] for n in body.JOINT_NAMES}
    # anthropometric fractions of the height H (Drillis & Contini), within 3 % of H
    for name, frac in (("pelvis", 0.53), ("neck", 0.84), ("l_shoulder", 0.81), ("l_knee", 0.285),
                       ("l_wrist", 0.485), ("l_fingers", 0.38)):
        assert abs(z[name] / 1.80 - frac) < 0.03, name
    seg = dict((s[0], (s[1], s[2])) for s in body.SEGMENTS)
    assert seg["torso"] == ("pelvis", "neck")
    assert seg["l_thigh"] == ("l_hip", "l_knee") and seg["r_foot"] == ("r_heel", "r_toe")
    # every box is longer than it is wide except the hands/feet/neck: plausible human boxes
    length = np.linalg.norm(rest[body.SEGMENT_JOINTS[:, 1]] - rest[body.SEGMENT_JOINTS[:, 0]], axis=1)
    assert (length > 0.05).all()
    assert (body.SEGMENT_SIZE > 0.03).all() and (body.SEGMENT_SIZE < 0.4).all()
    # standing: soles on the ground
    c, a, h = body.segment_frames(rest[None, None], np.zeros((1, 1)))
    corners = body.box_corners(c, a, h)[0, 0]
    feet = [int(np.flatnonzero(body.SEGMENT_NAMES == n)[0]) for n in ("l_foot", "r_foot")]
    assert abs(corners[feet, :, 2].min()) < 1e-9


def _random_pose(rng, n):
    pose = {"pelvis": np.c_[rng.uniform(-50, 50, n), rng.uniform(-30, 30, n), rng.uniform(0.85, 0.95, n)],
            "pelvis_yaw": rng.uniform(-np.pi, np.pi, n), "torso_lean": rng.uniform(-0.2, 0.3, n)}
    pose["torso_yaw"] = pose["pelvis_yaw"] + rng.uniform(-0.2, 0.2, n)
    for s in "lr":
        pose[f"{s}_ankle"] = pose["pelvis"] + np.c_[rng.uniform(-0.6, 0.6, (n, 2)), -rng.uniform(0.3, 0.85, n)]
        pose[f"{s}_foot_yaw"] = pose["pelvis_yaw"] + rng.uniform(-0.5, 0.5, n)
        pose[f"{s}_foot_pitch"] = rng.uniform(-0.3, 1.0, n)
        pose[f"{s}_shoulder_flex"] = rng.uniform(-0.8, 0.8, n)
        pose[f"{s}_shoulder_abd"] = rng.uniform(0, 0.6, n)
        pose[f"{s}_elbow"] = rng.uniform(0, 1.8, n)
    return pose


def test_forward_kinematics_keeps_every_bone_length():
    rng = np.random.default_rng(1)
    joints = body.pose_joints(_random_pose(rng, 500))
    rest = body.rest_joints()
    for a, b in body.SEGMENT_JOINTS:
        want = np.linalg.norm(rest[b] - rest[a])
        got = np.linalg.norm(joints[:, b] - joints[:, a], axis=1)
        assert np.allclose(got, want, atol=1e-9)
    # the ankle and its foot points are rigid too
    for s in "lr":
        for end in ("heel", "toe"):
            d = np.linalg.norm(joints[:, body.J[f"{s}_{end}"]] - joints[:, body.J[f"{s}_ankle"]], axis=1)
            ref = np.linalg.norm(rest[body.J[f"{s}_{end}"]] - rest[body.J[f"{s}_ankle"]])
            assert np.allclose(d, ref)


def test_leg_ik_reaches_targets_and_bends_the_knee_forwards():
    rng = np.random.default_rng(2)
    n = 1000
    hip = rng.uniform(-1, 1, (n, 3))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    dist = rng.uniform(0.15, body.LEG_REACH, n)
    target = hip + direction * dist[:, None]
    pole = np.c_[np.ones(n), np.zeros(n), np.zeros(n)]
    knee, ankle = body.leg_ik(hip, target, pole)
    assert np.allclose(ankle, target, atol=1e-9)
    assert np.allclose(np.linalg.norm(knee - hip, axis=1), body.THIGH)
    assert np.allclose(np.linalg.norm(ankle - knee, axis=1), body.SHANK)
    # the knee lies on the pole's side of the hip-ankle line
    u = direction
    p = pole - (pole * u).sum(1, keepdims=True) * u
    side = ((knee - hip) * p).sum(1)
    ok = np.linalg.norm(p, axis=1) > 0.1
    assert (side[ok] > -1e-9).all()
    # out of reach: the leg points at the target, fully stretched
    far = hip + direction * 2.0
    knee, ankle = body.leg_ik(hip, far, pole)
    assert np.allclose(np.linalg.norm(ankle - hip, axis=1), body.LEG_REACH)
    assert np.allclose((ankle - hip) / body.LEG_REACH, direction, atol=1e-6)


def test_segment_frames_are_orthonormal_and_width_follows_the_heading():
    rng = np.random.default_rng(3)
    joints = body.pose_joints(_random_pose(rng, 200))
    heading = np.degrees(rng.uniform(-np.pi, np.pi, 200))
    centre, axes, half = body.segment_frames(joints, heading)
    gram = np.einsum("nbji,nbjk->nbik", axes, axes)
    assert np.allclose(gram, np.eye(3), atol=1e-9)
    # the torso's width axis is the heading's left (it stands nearly upright)
    # (in log coordinates a player's left is (sin h, -cos h): the log's y points down)
    left = np.c_[np.sin(np.radians(heading)), -np.cos(np.radians(heading)), np.zeros(200)]
    torso = int(np.flatnonzero(body.SEGMENT_NAMES == "torso")[0])
    assert ((axes[:, torso, :, 1] * left).sum(1) > 0.9).all()
    # feet are never rolled: their width axis is horizontal
    for name in ("l_foot", "r_foot"):
        b = int(np.flatnonzero(body.SEGMENT_NAMES == name)[0])
        assert np.allclose(axes[:, b, 2, 1], 0.0, atol=1e-9)
    assert np.allclose(half[..., 0], np.linalg.norm(
        joints[:, body.SEGMENT_JOINTS[:, 1]] - joints[:, body.SEGMENT_JOINTS[:, 0]], axis=-1) / 2)
