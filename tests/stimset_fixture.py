"""A tiny stimulus set for the session tests: real H.264 MP4 clips and a manifest.json in the
agreed format of ``stimuli.build`` (/tmp/apis.md), so the session code meets what it will meet.

This is the ONE place the session tests get a stimulus set from. To switch to the real builder,
replace the body of :func:`make_stimulus_set` by::

    from stimuli.build import build_stimulus_set
    build_stimulus_set(sorted(DATA_LOGS.glob("*.rcg.gz")), out_dir, cycles=frames // 2,
                       resolution=resolution, jobs=1, progress=False)
    return Path(out_dir)

(the real set has 12 sequences x 4 conditions = 48 clips, like the default below; tests that
ask for ``n_sequences`` < 12 would then take the first sequences of the real set instead).
"""
from __future__ import annotations

import hashlib
import json
from datetime import datetime, timezone
from itertools import permutations
from pathlib import Path

import av
import numpy as np

TEAMS = ("Sopra1", "Sopra3", "Sopra4", "Krislet")   # rank 1..4, as in the paper's Table 1
CONDITIONS = ("none", "run", "kick", "both")
COLOURS = {"A": "#1f5fd0", "B": "#d02a1f"}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _write_clip(path: Path, frames: int, size: tuple[int, int], seed: int) -> str:
    """An MP4 with ten blue and ten red dots drifting over green grass; returns frames' sha256."""
    w, h = size
    rng = np.random.default_rng(seed)
    start = rng.uniform([0, 0], [w - 8, h - 8], size=(10, 2))
    vel = rng.normal(0, 2.0, size=(10, 2))
    fh = hashlib.sha256()
    with av.open(str(path), "w") as out:
        st = out.add_stream("libx264", rate=20)
        st.width, st.height, st.pix_fmt = w, h, "yuv420p"
        st.options = {"preset": "ultrafast"}
        for k in range(frames):
            img = np.empty((h, w, 3), np.uint8)
            img[:] = (40, 120, 40)
            pos = np.clip(start + k * vel, 0, [w - 8, h - 8]).astype(int)
            for i, (x, y) in enumerate(pos):
                img[y:y + 8, x:x + 8] = (30, 90, 210) if i < 5 else (210, 40, 30)
            fh.update(img.tobytes())
            for pkt in st.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)
    return fh.hexdigest()


def make_stimulus_set(out_dir: Path | str, *, frames: int = 20,
                      resolution: tuple[int, int] = (320, 180), n_sequences: int = 12) -> Path:
    """``n_sequences`` (12 = every ordered pair of 4 teams) x 4 conditions, ``frames`` frames each.

    Fewer sequences make smaller sets for quick tests (the real builder always makes 12).
    """
    out = Path(out_dir)
    (out / "videos").mkdir(parents=True, exist_ok=True)
    rank = {t: i + 1 for i, t in enumerate(TEAMS)}
    teams = [{"team": t, "rank": rank[t], "games": 3, "wins": 3 - i, "draws": 0, "losses": i,
              "goals_for": 10 - 3 * i, "goals_against": 2 * i, "points": 3 * (3 - i)}
             for i, t in enumerate(TEAMS)]
    sequences, clips = [], []
    pairs = list(permutations(TEAMS, 2))[:n_sequences]
    for n, (att, dfd) in enumerate(pairs, start=1):
        sid = f"s{n:02d}"
        sequences.append({"sequence_id": sid, "log": f"g{(n - 1) // 2 + 1:02d}.rcg.gz",
                          "start_cycle": 100 * n, "end_cycle": 100 * n + frames // 2,
                          "attacker": att, "defender": dfd, "attacker_side": "l",
                          "attacker_rank": rank[att], "defender_rank": rank[dfd],
                          "ends_in_goal": n % 2 == 0, "goal_cycle": 100 * n + 5 if n % 2 == 0 else -1,
                          "ball_progress_m": 20.0 + n})
        for c, cond in enumerate(CONDITIONS):
            rel = f"videos/{sid}_{cond}.mp4"
            fsha = _write_clip(out / rel, frames, resolution, seed=10 * n + c)
            clips.append({"file": rel, "sequence_id": sid, "condition": cond, "frames": frames,
                          "fps": 20, "width": resolution[0], "height": resolution[1],
                          "duration_s": frames / 20, "sha256": _sha(out / rel),
                          "frames_sha256": fsha})
    manifest = {"format": "vrc-stimulus-set", "format_version": 1,
                "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "software": {"av": av.__version__, "numpy": np.__version__},
                "settings": {"cycles": frames // 2, "fps": 20, "width": resolution[0],
                             "height": resolution[1], "camera": {"mode": "corner"},
                             "colours": COLOURS, "conditions": list(CONDITIONS)},
                "teams": teams, "sequences": sequences, "clips": clips}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    with open(out / "teams.csv", "w") as fh:
        fh.write("team,rank,goals_for,goals_against\n")
        for t in teams:
            fh.write(f"{t['team']},{t['rank']},{t['goals_for']},{t['goals_against']}\n")
    return out
