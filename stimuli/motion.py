"""Articulated player motion: the data handed from the animation engine to the renderer.

A :class:`Motion` holds exactly the arrays of the ``.npz`` written by ``vrc stimuli animate``
(see :data:`FIELDS`); :meth:`Motion.save` / :meth:`Motion.load` read and write it, and
:meth:`Motion.write_bvh` exports one BVH file per player (Blender: File > Import > Motion
Capture (.bvh); Y up, metres, 20 frames per second).

Coordinates: metres, x and y exactly as in the log, z up. The log's frame is the monitor's
(y points down when seen from above), so a player facing heading ``h`` (degrees, the log's
convention: +90 = +y) has his left at ``(sin h, -cos h)``; drawn as the monitor shows the
field (e.g. the renderer's world (x, -y, z)) the figures are proper humans, left on the left.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from stimuli.errors import StimuliError

FIELDS = ("time", "cycle", "players", "joint_names", "joints", "root", "heading", "head_yaw",
          "ball", "ball_radius", "kicks", "condition", "segment_names", "segment_joints",
          "segment_size", "stamina", "present")
#: Fields a file may lack (written by older versions): their defaults when loaded.
OPTIONAL = ("present",)
REQUIRED_JOINTS = ("pelvis", "head", "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee",
                   "r_ankle", "r_toe")


@dataclass
class Motion:
    """Motion of P players over F frames (frame k at k * 0.05 s).

    ``time`` (F,) s; ``cycle`` (F,) simulation time of each frame (start + k/2); ``players``
    (P,) ids like ``l1``; ``joint_names`` (J,); ``joints`` (F, P, J, 3) world metres;
    ``root`` (F, P, 2) the 2D point the figure stands on; ``heading``/``head_yaw`` (F, P) deg;
    ``ball`` (F, 3); ``ball_radius``; ``kicks`` (K, 4) int rows (contact frame, player index,
    foot 0=left 1=right, log cycle); ``condition``; ``segment_names`` (B,),
    ``segment_joints`` (B, 2) joint indices (box from joint a to joint b), ``segment_size``
    (B, 2) box width (across the body) and depth, m; ``stamina`` (F, P) in [0, 1];
    ``present`` (F, P) bool: the player is on the field (a disconnected player, state 0 in
    the log, is absent: not drawn, and left out of the fidelity figures; files without it
    load as present throughout).
    """

    time: np.ndarray
    cycle: np.ndarray
    players: np.ndarray
    joint_names: np.ndarray
    joints: np.ndarray
    root: np.ndarray
    heading: np.ndarray
    head_yaw: np.ndarray
    ball: np.ndarray
    ball_radius: float
    kicks: np.ndarray
    condition: str
    segment_names: np.ndarray
    segment_joints: np.ndarray
    segment_size: np.ndarray
    stamina: np.ndarray
    present: np.ndarray = None

    def __post_init__(self):
        if self.present is None:
            self.present = np.ones(np.shape(self.root)[:2], bool)

    # -- shape ---------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    @property
    def n_players(self) -> int:
        return int(self.players.shape[0])

    def joint(self, name: str) -> np.ndarray:
        """(F, P, 3) positions of one joint."""
        names = list(self.joint_names)
        if name not in names:
            raise StimuliError(f"motion has no joint {name!r}; it has {', '.join(names)}")
        return self.joints[:, :, names.index(name)]

    def segment_boxes(self):
        """Box frames (centre, axes, half sizes) of every segment, frame and player: see
        :func:`stimuli.animation.body.segment_frames` (neck and head turn with ``head_yaw``)."""
        from stimuli.animation.body import segment_frames
        return segment_frames(self.joints.astype(np.float64), self.heading, self.head_yaw)

    # -- files ---------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write the motion as a compressed ``.npz`` with exactly :data:`FIELDS`."""
        path = Path(path)
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f: np.asarray(getattr(self, f)) for f in FIELDS}
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return path

    @classmethod
    def load(cls, path) -> "Motion":
        """Read a motion ``.npz``; a file that is not one raises :class:`StimuliError`."""
        path = Path(path)
        if not path.is_file():
            raise StimuliError(f"{path}: no such motion file")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [f for f in FIELDS if f not in z.files and f not in OPTIONAL]
                if missing:
                    raise StimuliError(f"{path}: not a motion file: missing {', '.join(missing)}")
                d = {f: z[f] for f in FIELDS if f in z.files}
        except (ValueError, OSError, EOFError) as exc:
            raise StimuliError(f"{path}: cannot read the motion .npz ({exc})") from None
        d["ball_radius"] = float(d["ball_radius"])
        d["condition"] = str(d["condition"])
        m = cls(**d)
        m.validate(path)
        return m

    def validate(self, where="motion") -> None:
        """Check the shapes agree; raises :class:`StimuliError` naming the first problem."""
        f, p = self.time.shape[0], self.players.shape[0]
        j = self.joint_names.shape[0]
        want = {"cycle": (f,), "joints": (f, p, j, 3), "root": (f, p, 2), "heading": (f, p),
                "head_yaw": (f, p), "ball": (f, 3), "stamina": (f, p), "present": (f, p),
                "segment_joints": (self.segment_names.shape[0], 2),
                "segment_size": (self.segment_names.shape[0], 2)}
        for name, shape in want.items():
            got = tuple(np.shape(getattr(self, name)))
            if got != shape:
                raise StimuliError(f"{where}: field {name} has shape {got}, expected {shape}")
        if self.kicks.ndim != 2 or self.kicks.shape[1] != 4:
            raise StimuliError(f"{where}: field kicks has shape {self.kicks.shape}, expected (K, 4)")
        missing = [n for n in REQUIRED_JOINTS if n not in set(self.joint_names.tolist())]
        if missing:
            raise StimuliError(f"{where}: joint_names lacks {', '.join(missing)}")

    # -- BVH -----------------------------------------------------------------------------
    def write_bvh(self, out_dir) -> list[Path]:
        """One ``<player>.bvh`` per player in ``out_dir`` (see :mod:`stimuli.animation.bvh`)."""
        from stimuli.animation.bvh import write_bvh_files
        return write_bvh_files(self, out_dir)


assert tuple(f.name for f in fields(Motion)) == FIELDS
