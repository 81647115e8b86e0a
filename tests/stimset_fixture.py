"""Stimulus sets for the session tests: ONE place, so the builder can be switched here.

:func:`make_stimulus_set` builds a real set with the rendering engineer's builder
(``stimuli.stimset.build_stimulus_set`` on the bundled logs data/logs, 320x180, ``frames`` frames
per clip = 2 x cycles, at least 40) once per test run and copies it where a test wants it
(optionally only the first ``n_sequences`` sequences, with the manifest cut to match). Under
pytest-xdist the workers share the built set: conftest.py names a folder of this run
(:func:`use_shared_cache`); the first worker that needs a set builds it there under a file lock,
the others wait for it and copy it. The cached set is never handed out itself: a test gets its
own copy, which it may change.
:func:`make_synthetic_set` writes a set without the renderer (real H.264 MP4 files of drifting
dots + a manifest.json in the agreed format): the unit tests of experiment.stimset/design use it so
that they test only the session code.

To run the session tests without the renderer, make :func:`make_stimulus_set` return
``make_synthetic_set(out_dir, frames=frames, resolution=resolution, n_sequences=n_sequences)``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from itertools import permutations
from pathlib import Path

import av
import numpy as np
from filelock import FileLock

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


def make_synthetic_set(out_dir: Path | str, *, frames: int = 20,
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


ROOT = Path(__file__).resolve().parents[1]
_BUILT: dict[tuple, Path] = {}
_CACHE: list[Path] = []          # the folder of built sets that this run's processes share


def use_shared_cache(folder: Path | str) -> None:
    """Build sets in ``folder`` (shared by the xdist workers of one run) instead of per process."""
    _CACHE[:] = [Path(folder)]


def _build(dest: Path, cycles: int, resolution: tuple[int, int]) -> None:
    # In a child process: the renderer's OpenGL (EGL) context must not share a process with
    # the PsychoPy windows of the tests (GLX), or those fail to set up.
    code = ("import sys; from pathlib import Path; from stimuli.stimset import build_stimulus_set; "
            "build_stimulus_set(sorted(Path('data/logs').glob('*.rcg.gz')), sys.argv[1], "
            f"cycles={cycles}, resolution={tuple(resolution)!r}, jobs=2, progress=False)")
    res = subprocess.run([sys.executable, "-c", code, str(dest)], cwd=ROOT,
                         capture_output=True, text=True, timeout=900)
    if res.returncode:     # say why: the child's stderr, not only its exit status
        raise RuntimeError(f"building the test stimulus set failed (exit {res.returncode}):"
                           f"\n{res.stderr[-4000:]}")


def built_once(name: str, build) -> Path:
    """The folder ``name`` made by ``build(folder)`` once per test run (by whichever process
    of the run needs it first; the others wait for it): read-only, copy it to change it."""
    if not _CACHE:
        src = Path(tempfile.mkdtemp(prefix="vrc-stimset-")) / name
        build(src)
        return src
    src = _CACHE[0] / name
    _CACHE[0].mkdir(parents=True, exist_ok=True)
    with FileLock(str(_CACHE[0] / f"{name}.lock")):
        if not src.is_dir():          # renamed into place only once complete
            part = _CACHE[0] / f"{name}.part-{os.getpid()}"
            shutil.rmtree(part, ignore_errors=True)
            build(part)
            part.rename(src)
    return src


def _built_set(cycles: int, resolution: tuple[int, int]) -> Path:
    """The folder of the built set: built by this call, or earlier by any process of the run."""
    return built_once(f"set-c{cycles}-{resolution[0]}x{resolution[1]}",
                      lambda dest: _build(dest, cycles, resolution))


def make_stimulus_set(out_dir: Path | str, *, frames: int = 40,
                      resolution: tuple[int, int] = (320, 180), n_sequences: int = 12) -> Path:
    """A real stimulus set from ``vrc stimuli build``'s library function, copied to ``out_dir``."""
    key = (max(frames, 40) // 2, tuple(resolution))
    if key not in _BUILT:
        _BUILT[key] = _built_set(*key)
    out = Path(out_dir)
    shutil.copytree(_BUILT[key], out)
    if n_sequences < 12:
        man = json.loads((out / "manifest.json").read_text())
        keep = [q["sequence_id"] for q in man["sequences"][:n_sequences]]
        man["sequences"] = [q for q in man["sequences"] if q["sequence_id"] in keep]
        man["clips"] = [c for c in man["clips"] if c["sequence_id"] in keep]
        (out / "manifest.json").write_text(json.dumps(man, indent=2))
    return out
