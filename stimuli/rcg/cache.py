"""The reader's cache: a parsed game as one uncompressed .npz, loaded in milliseconds.

Keyed by the log's absolute path, size and modification time plus the reader's format
version, so an edited log or a newer reader never sees a stale entry. Cache problems are never
fatal: a damaged entry is ignored and rewritten.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from formats.files import json_default
from stimuli.game import Game

READER_VERSION = 2  # bump when the Game model or the parsers change what they produce
_META = ["path", "version", "team_names", "server_param", "player_param", "player_types",
         "playmode_changes", "messages", "final_score_logged", "result", "skipped_lines",
         "half_time_frame"]


def cache_dir() -> Path:
    env = os.environ.get("VRC_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "vrc" / "games"


def _key(path: Path) -> str | None:
    try:
        st = path.stat()
    except OSError:
        return None
    ident = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{READER_VERSION}"
    return hashlib.sha256(ident.encode()).hexdigest()[:32]


def load(path: Path) -> Game | None:
    key = _key(path)
    if key is None:
        return None
    file = cache_dir() / f"{key}.npz"
    if not file.exists():
        return None
    try:
        with np.load(file, allow_pickle=False) as z:
            meta = json.loads(str(z["_meta"]))
            arrays = {k: z[k] for k in z.files if k != "_meta"}
        meta["path"] = str(path)      # as this caller named the file, not the first reader
        meta["team_names"] = tuple(meta["team_names"])
        meta["playmode_changes"] = [tuple(x) for x in meta["playmode_changes"]]
        meta["messages"] = [tuple(x) for x in meta["messages"]]
        if meta["final_score_logged"] is not None:
            meta["final_score_logged"] = tuple(meta["final_score_logged"])
        return Game(**meta, **arrays)
    except Exception:  # noqa: BLE001 - any broken cache entry is just a miss
        return None


def store(path: Path, game: Game) -> None:
    key = _key(path)
    if key is None:
        return
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        meta = {k: getattr(game, k) for k in _META}
        arrays = {k: getattr(game, k) for k in game.array_fields()}
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, _meta=np.array(json.dumps(meta, default=json_default)), **arrays)
        os.replace(tmp, folder / f"{key}.npz")     # no fsync: a lost entry is only rebuilt
    except OSError:
        pass  # a read-only or full cache folder only costs speed
