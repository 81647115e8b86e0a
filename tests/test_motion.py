"""The Motion file: exactly the agreed .npz fields, a faithful round trip, BVH that reproduces it."""
from __future__ import annotations

import numpy as np
import pytest

from stimuli.animation import animate, body
from stimuli.animation.bvh import AXES, POSITION_OF, read_bvh
from stimuli.errors import StimuliError
from stimuli.motion import FIELDS, REQUIRED_JOINTS, Motion
from stimuli.rcg import read_game


@pytest.fixture(scope="module")
def motion(data_logs):
    return animate(read_game(data_logs / "g01_Chaser_6-vs-Zoner_32.rcg.gz"), 1000, 60, "both")


def test_fields_and_shapes(motion):
    m = motion
    f, p = 120, m.n_players
    assert m.time.shape == (f,) and np.allclose(m.time, np.arange(f) * 0.05)
    assert np.allclose(m.cycle, 1000 + np.arange(f) / 2)
    assert m.joints.shape == (f, p, len(m.joint_names), 3)
    assert set(REQUIRED_JOINTS) <= set(m.joint_names.tolist())
    assert m.segment_names.shape == (15,) and m.segment_joints.shape == (15, 2)
    assert m.segment_size.shape == (15, 2) and m.stamina.shape == (f, p)
    assert ((m.stamina >= 0) & (m.stamina <= 1)).all()
    assert list(m.players) == ["l1", "l2", "l3", "l4", "l5", "r1", "r2", "r3", "r4", "r5"]
    assert m.kicks.dtype.kind == "i" and m.kicks.shape[1] == 4
    assert (np.abs(m.heading) <= 180).all() and (np.abs(m.head_yaw) <= 180).all()


def test_save_load_round_trip(motion, tmp_path):
    path = motion.save(tmp_path / "sub" / "m.npz")
    with np.load(path) as z:
        assert sorted(z.files) == sorted(FIELDS)
    back = Motion.load(path)
    for f in FIELDS:
        a, b = getattr(motion, f), getattr(back, f)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f
        else:
            assert a == b, f


def test_bad_motion_files_are_user_errors(motion, tmp_path):
    with pytest.raises(StimuliError, match="no such motion file"):
        Motion.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(StimuliError, match="missing"):
        Motion.load(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(StimuliError, match="cannot read"):
        Motion.load(tmp_path / "junk.npz")
    arrays = {f: np.asarray(getattr(motion, f)) for f in FIELDS}
    arrays["root"] = arrays["root"][:, :3]
    np.savez(tmp_path / "shape.npz", **arrays)
    with pytest.raises(StimuliError, match="root has shape"):
        Motion.load(tmp_path / "shape.npz")


def test_bvh_reproduces_the_joints(motion, tmp_path):
    paths = motion.write_bvh(tmp_path / "bvh")
    assert [p.stem for p in paths] == motion.players.tolist()
    for p in (0, 7):
        names, parents, offsets, data, pos, dt = read_bvh(paths[p])
        assert dt == 0.05 and data.shape[0] == motion.n_frames and len(names) == 20
        for j, n in enumerate(names):
            want = motion.joints[:, p, body.J[POSITION_OF.get(n, n)]].astype(np.float64) @ AXES.T
            assert np.abs(pos[:, j] - want).max() < 1e-3, n
        # Y is up in the file: the head is above the pelvis
        assert (pos[:, names.index("head"), 1] > pos[:, names.index("pelvis"), 1]).all()


def test_left_is_left_as_the_monitor_shows_it(motion):
    # the log's y points down on the monitor: a player facing h has his left at (sin h, -cos h)
    h = np.radians(motion.heading)
    left = np.stack([np.sin(h), -np.cos(h)], -1)
    for a, b in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder")):
        d = motion.joint(a)[..., :2] - motion.joint(b)[..., :2]
        assert ((d * left).sum(-1) > 0.1).mean() > 0.99


def test_files_without_presence_load_as_present(motion, tmp_path):
    """Motion files of older versions lack ``present``: every player counts as on the field."""
    arrays = {f: np.asarray(getattr(motion, f)) for f in FIELDS if f != "present"}
    np.savez(tmp_path / "old.npz", **arrays)
    back = Motion.load(tmp_path / "old.npz")
    assert back.present.shape == back.root.shape[:2] and back.present.all()
    arrays["present"] = np.ones((3, 2), bool)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(StimuliError, match="present has shape"):
        Motion.load(tmp_path / "bad.npz")
