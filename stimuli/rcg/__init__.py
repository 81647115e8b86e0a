"""Read rcssserver game logs of every version into one :class:`stimuli.game.Game`.

>>> from stimuli.rcg import read_game
>>> game = read_game("data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz")   # doctest: +SKIP
>>> game.team_names, game.final_score, game.n_frames                 # doctest: +SKIP
(('Chaser', 'Zoner'), (6, 32), 8049)

Supported: text ULG4, ULG5, ULG6; the JSON log of rcssserver 19; binary versions 2 and 3
(``ULG`` + byte 2 or 3); each plain or gzip-compressed. Bad input raises
:class:`stimuli.errors.LogError` naming the file, the line (or byte offset) and what was expected.
"""
from __future__ import annotations

import gzip
import zlib
from pathlib import Path

import numpy as np

from stimuli.errors import LogError
from stimuli.events import derive_events
from stimuli.game import Game, stoppage_index
from stimuli.rcg import cache as _cache

__all__ = ["read_game", "read_games", "detect_version", "build_game", "LogError"]

TEXT_VERSIONS = {b"ULG4": "ULG4", b"ULG5": "ULG5", b"ULG6": "ULG6"}


def _load_bytes(path: Path) -> bytes:
    if not path.exists():
        raise LogError(path, "no such file")
    if path.is_dir():
        raise LogError(path, "is a directory; expected a game log file (.rcg or .rcg.gz)")
    head = _head(path)
    if head is not None and not detect_version(head):
        return head       # not a log: the parser names what it starts with; nothing more read
    data = path.read_bytes()
    if data[:2] == b"\x1f\x8b":
        try:
            return gzip.decompress(data)
        except EOFError:
            raise LogError(path, "the gzip stream is cut short (the file is truncated); "
                           "expected a complete .gz file") from None
        except (OSError, zlib.error) as exc:
            raise LogError(path, f"damaged gzip stream ({exc}); expected a valid .gz file") from None
    return data


_HEAD = 4096


def _head(path: Path) -> bytes | None:
    """The first bytes of the log (decompressed if gzip): enough to tell a log from other input,
    so that a device such as /dev/zero or a large non-log file is never read to its end."""
    with open(path, "rb") as fh:
        raw = fh.read(_HEAD)
    if raw[:2] != b"\x1f\x8b":
        return raw
    try:
        return zlib.decompressobj(wbits=31).decompress(raw, _HEAD)
    except zlib.error:
        return None       # damaged at once: the full read reports the gzip error


def detect_version(data: bytes) -> str:
    """'ULG4'/'ULG5'/'ULG6', 'JSON', 'ULG2'/'ULG3' or '' (not a game log)."""
    head = data[:4]
    if head in TEXT_VERSIONS and data[4:5] in (b"\n", b"\r", b""):
        return TEXT_VERSIONS[head]
    if head[:3] == b"ULG" and head[3:4] in (b"\x02", b"\x03"):
        return f"ULG{head[3]}"
    if data.lstrip()[:1] == b"[":
        return "JSON"
    return ""


def _parse(data: bytes, path: str, lenient: bool) -> dict:
    version = detect_version(data)
    if not version:
        shown = data[:8]
        if data[:3] == b"ULG":
            raise LogError(path, f"unknown log version {shown[:5]!r}; expected ULG2..ULG6 or JSON", line=1)
        raise LogError(path, f"not an rcssserver game log (starts with {shown!r}); expected a "
                       "first line 'ULG4', 'ULG5' or 'ULG6', a JSON array, or binary 'ULG' + 2|3", line=1)
    if version in ("ULG2", "ULG3"):
        from stimuli.rcg.binary import parse_binary
        return parse_binary(data, path, lenient=lenient)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        if not lenient:
            raise LogError(path, f"byte 0x{data[exc.start]:02x} is not text; expected a UTF-8 "
                           "text log", line=line, column=col) from None
        text = data.decode("utf-8", errors="replace")
    del data  # halves the peak memory of a large log
    lines = text.split("\n")
    del text
    if version == "JSON":
        from stimuli.rcg.jsonlog import parse_json
        return parse_json(lines, path, lenient=lenient)
    from stimuli.rcg.text import parse_text
    return parse_text(lines, path, version, lenient=lenient)


def _check_frames(frames: dict, path: str):
    t = frames["time"]
    if t.size > 1:
        back = np.flatnonzero(np.diff(t.astype(np.int64)) < 0)
        if back.size:
            i = int(back[0]) + 1
            raise LogError(path, f"show record {i + 1} goes back in time ({t[i - 1]} -> {t[i]}); "
                           "expected non-decreasing cycles (lines dropped or duplicated out of order?)")


def _estimate_velocities(f: dict) -> None:
    """Formats without velocities (binary v2): the next cycle's position minus this one's, which
    is what the server's velocity means (x[t+1] = x[t] + v[t]); zero across stoppages and gaps."""
    t = f["time"].astype(np.int64)
    if t.size < 2:
        return
    step = np.zeros(t.size, bool)
    step[:-1] = t[1:] == t[:-1] + 1
    for pos_key, vel_key, sl in (("ball", "ball", slice(2, 4)), ("pos", "vel", None)):
        vel = f[vel_key][:, sl] if sl is not None else f[vel_key]
        if not np.isnan(vel).all():
            continue
        pos = f[pos_key][:, 0:2] if sl is not None else f[pos_key]
        est = np.zeros_like(pos)
        est[:-1] = pos[1:] - pos[:-1]
        est[~step] = 0.0
        if sl is not None:
            f[vel_key][:, sl] = est
        else:
            f[vel_key][:] = est


def build_game(raw: dict, path: str) -> Game:
    """A :class:`Game` from a parser's raw dict, with stoppage index and events derived."""
    f = raw["frames"]
    _check_frames(f, path)
    _estimate_velocities(f)
    messages = raw.get("messages", [])
    result = next((m[2] for m in messages if m[2].startswith("(result")), None)
    game = Game(path=path, version=raw["version"], team_names=tuple(raw.get("team_names", (None, None))),
                stoppage=stoppage_index(f["time"]), server_param=raw.get("server_param", {}),
                player_param=raw.get("player_param", {}), player_types=raw.get("player_types", []),
                playmode_changes=raw.get("playmode_changes", []), messages=messages,
                final_score_logged=raw.get("final_score"), result=result,
                skipped_lines=int(raw.get("skipped", 0)), **f)
    return derive_events(game)


def read_game(path, *, lenient: bool = False, cache: bool = True) -> Game:
    """Read one game log.

    Parameters
    ----------
    path : str or Path
        A ``.rcg`` or ``.rcg.gz`` file of any supported version.
    lenient : bool
        Skip damaged lines in the middle of the log (counted in ``game.skipped_lines``)
        instead of stopping at the first one.
    cache : bool
        Re-use (and write) the reader's cache, keyed by the file's path, size and time stamp
        (folder ``$VRC_CACHE_DIR`` or ``~/.cache/vrc/games``).
    """
    path = Path(path)
    if cache and not lenient:
        hit = _cache.load(path)
        if hit is not None:
            return hit
    game = build_game(_parse(_load_bytes(path), str(path), lenient), str(path))
    if cache and not lenient:
        _cache.store(path, game)
    return game


def read_games(paths, *, lenient: bool = False, cache: bool = True, progress: bool = True) -> list[Game]:
    """Read several logs in order, with a progress bar on a terminal."""
    from tqdm import tqdm

    paths = [Path(p) for p in paths]
    bar = tqdm(paths, desc="reading logs", unit="log", disable=None if progress else True, leave=False)
    return [read_game(p, lenient=lenient, cache=cache) for p in bar]
