"""The JSON game log of rcssserver 19 (``game_log_version=-1``): a JSON array, one object a line.

Objects: ``{"version"}``, ``{"timestamp"}``, ``{"server_param"}``, ``{"player_param"}``,
``{"player_type"}`` x 18, then ``{"playmode"}``, ``{"team"}``, ``{"msg"}`` and ``{"show"}``
records with named fields (``stime`` is the stoppage step where the clock stands still).
"""
from __future__ import annotations

import json
import operator

import numpy as np
import orjson

from stimuli.errors import LogError
from stimuli.game import COUNTER_NAMES, PLAYMODE_INDEX, empty_frames

_CHUNK = 500  # frames converted at a time: bounds the memory of Python lists
_BASE_KEYS = ["side", "unum", "type", "state", "x", "y", "vx", "vy", "body", "neck", "vq", "vw",
              "stamina", "effort", "recovery", "capacity"] + COUNTER_NAMES
_N_BASE = len(_BASE_KEYS)
_GET = operator.itemgetter(*_BASE_KEYS)
_DEFAULTS = {"type": 0, "state": 0, "vx": float("nan"), "vy": float("nan"), "body": float("nan"),
             "neck": float("nan"), "vq": "", "vw": float("nan"), "stamina": float("nan"),
             "effort": float("nan"), "recovery": float("nan"), "capacity": float("nan")}


def _loads(text: str):
    """One JSON value: orjson (several times faster), and the standard library for what orjson
    refuses, so that the accepted input (NaN, huge integers) and the error messages (line,
    column, what was expected) are the standard library's."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        return json.loads(text)


def _get_slow(p: dict) -> tuple:
    """A player record missing some fields (older servers): defaults for the absent ones."""
    if "side" not in p or "unum" not in p or "x" not in p or "y" not in p:
        raise KeyError("side, unum, x and y")
    return tuple(p.get(k, _DEFAULTS.get(k, -1)) for k in _BASE_KEYS)


def _records(lines: list[str], path: str, lenient: bool):
    """Yield (line number, object) for every record line of the array."""
    body = [(i + 1, l.strip()) for i, l in enumerate(lines) if l.strip()]
    if not body or body[0][1] != "[":
        raise LogError(path, "expected '[' opening the JSON log array", line=1)
    closed = body[-1][1] == "]"
    if not closed and not lenient:
        raise LogError(path, "the JSON array is not closed with ']' (the log is truncated); "
                       "use --lenient to read everything before the cut", line=body[-1][0])
    end = len(body) - 1 if closed else len(body)
    skipped = 0
    for k in range(1, end):
        lineno, line = body[k]
        rec = line[:-1] if line.endswith(",") else line
        if rec.startswith('{"show":'):
            yield lineno, {"show": rec}  # parsed later, a chunk at a time (memory)
            continue
        try:
            obj = _loads(rec)
            if not isinstance(obj, dict) or len(obj) != 1:
                raise ValueError("record is not an object with one key")
        except (ValueError, RecursionError) as exc:
            if lenient:
                skipped += 1
                continue
            col = getattr(exc, "colno", None)
            raise LogError(path, f"garbled JSON record ({exc.__class__.__name__}: "
                           f"{getattr(exc, 'msg', exc)}); expected one {{\"kind\": {{...}}}} object a line",
                           line=lineno, column=col) from None
        yield lineno, obj
    if skipped:
        yield None, {"_skipped": skipped}


def parse_json(lines: list[str], path: str, *, lenient: bool = False) -> dict:
    """Read the JSON game log of rcssserver 19.

    Parameters
    ----------
    lines : list of str
        The file's lines.
    path : str
        The file name, for error messages.
    lenient : bool
        Skip damaged records (counted in ``skipped``) instead of raising.

    Returns
    -------
    dict
        The raw dict of :func:`stimuli.rcg.build_game`: ``version`` 'JSON', ``frames``,
        ``team_names``, the parameters, play mode changes, messages, ``final_score``,
        ``skipped`` (and ``server_version``, ``timestamp`` when logged).

    Raises
    ------
    LogError
        A garbled or unexpected record, naming the line.
    """
    raw, team_names, shows = _read_records(lines, path, lenient)
    texts, modes, scores, numbers = shows
    n = len(texts)
    f = empty_frames(n)
    f["playmode"][:] = modes if n else 0
    if n:
        f["score"][:] = np.array(scores, np.int16)
    keep = np.ones(n, bool)
    for c0 in range(0, n, _CHUNK):
        c1 = min(n, c0 + _CHUNK)
        idx, rows, extras = _read_show_chunk(f, texts, numbers, c0, c1, keep, raw, path, lenient)
        if not rows:
            continue
        where = f"the show records of lines {numbers[c0]}..{numbers[c1 - 1]}"
        fr, sl = _fill_players(f, idx, rows, path, where)
        _fill_extras(f, extras, fr, sl)
    if not keep.all():
        f = {k: v[keep] for k, v in f.items()}
    raw["frames"] = f
    raw["team_names"] = tuple(team_names)
    return raw


def _read_records(lines: list[str], path: str, lenient: bool) -> tuple[dict, list, tuple]:
    """Read every record but the shows, and set the shows aside with the state they see.

    Parameters
    ----------
    lines, path, lenient
        As for :func:`parse_json`.

    Returns
    -------
    raw : dict
        The parse result without ``frames`` and ``team_names``.
    team_names : list
        [left, right] from the last team record (None where unnamed).
    shows : tuple of lists
        The show records' text, the play mode and the score in force at each, and their
        line numbers.
    """
    raw = {"version": "JSON", "server_param": {}, "player_param": {}, "player_types": [],
           "playmode_changes": [], "messages": [], "final_score": None, "skipped": 0}
    state = {"team_names": [None, None], "mode": PLAYMODE_INDEX["before_kick_off"],
             "score": (0, 0)}
    texts, modes, scores, numbers = [], [], [], []
    for lineno, obj in _records(lines, path, lenient):
        (kind, val), = obj.items()
        if kind == "show":
            texts.append(val)
            modes.append(state["mode"])
            scores.append(state["score"])
            numbers.append(lineno)
            continue
        try:
            _apply_record(raw, state, kind, val)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            if lenient:
                raw["skipped"] += 1
                continue
            raise LogError(path, f"bad {kind!r} record: {exc}", line=lineno) from None
    return raw, state["team_names"], (texts, modes, scores, numbers)


def _apply_record(raw: dict, state: dict, kind: str, val) -> None:
    """Take one record other than a show into ``raw`` (or into the running ``state``).

    Parameters
    ----------
    raw
        The parse result being built.
    state
        The running ``mode`` and ``score`` (they hold for the shows that follow) and
        ``team_names``.
    kind, val
        The record's one key and its value.

    Raises
    ------
    KeyError, TypeError, ValueError, AttributeError
        A field is missing or of the wrong type, or the kind is unknown.
    """
    if kind == "playmode":
        name = val["mode"]
        state["mode"] = PLAYMODE_INDEX.get(name, 0)
        raw["playmode_changes"].append((int(val["time"]), name))
    elif kind == "team":
        names = [val["l"].get("name"), val["r"].get("name")]
        state["team_names"] = [None if n in (None, "null", "") else n for n in names]
        state["score"] = (int(val["l"].get("score", 0)), int(val["r"].get("score", 0)))
        raw["final_score"] = state["score"]
    elif kind == "msg":
        raw["messages"].append((int(val["time"]), int(val.get("board", 0)), str(val["message"])))
    elif kind in ("server_param", "player_param"):
        raw[kind] = dict(val)
    elif kind == "player_type":
        raw["player_types"].append(dict(val))
    elif kind == "_skipped":
        raw["skipped"] += val
    elif kind in ("version", "timestamp"):
        raw[kind if kind != "version" else "server_version"] = val
    else:
        raise KeyError(f"unknown record kind {kind!r}")


def _load_show(text: str) -> dict:
    """The ``show`` object of one show record's text.

    Raises
    ------
    ValueError, RecursionError
        Not JSON, or not ``{"show": {...}}``.
    """
    show = _loads(text)
    if not isinstance(show, dict) or not isinstance(show.get("show"), dict):
        raise ValueError("expected {\"show\": {...}}")
    return show["show"]


def _read_show_chunk(f: dict, texts: list, numbers: list, c0: int, c1: int, keep: np.ndarray,
                raw: dict, path: str, lenient: bool) -> tuple[list, list, list]:
    """Parse shows ``c0 .. c1 - 1``: time and ball into ``f``, the players as tuples.

    One tuple per (frame, player), taken from the dicts by itemgetter in C, converted to
    arrays a chunk at a time (:func:`_fill_players`): this bounds the memory of the lists.

    Parameters
    ----------
    f
        The frame arrays (``time`` and ``ball`` filled in place).
    texts, numbers
        The show records' text and line numbers.
    c0, c1
        The chunk.
    keep
        (F,) bool; a damaged show is marked False (lenient).
    raw
        The parse result (``skipped`` counts the damaged shows).
    path, lenient
        As for :func:`parse_json`.

    Returns
    -------
    idx : list of int
        The frame of every player row.
    rows : list of tuple
        The :data:`_BASE_KEYS` of every player.
    extras : list
        ``(row index, player dict)`` of the players with optional fields.
    """
    nan = float("nan")
    idx, rows, extras = [], [], []
    for i in range(c0, c1):
        lineno = numbers[i]
        try:
            show = _load_show(texts[i])
        except (ValueError, RecursionError) as exc:
            if lenient:
                keep[i] = False
                raw["skipped"] += 1
                continue
            raise LogError(path, f"garbled JSON show record ({getattr(exc, 'msg', exc)})",
                           line=lineno, column=getattr(exc, "colno", None)) from None
        n_before = len(rows)
        try:
            f["time"][i] = int(show["time"])
            b = show["ball"]
            f["ball"][i] = (b["x"], b["y"], b.get("vx", nan), b.get("vy", nan))
            _player_rows(show["players"], i, idx, rows, extras)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            if lenient:
                keep[i] = False
                raw["skipped"] += 1
                del rows[n_before:]
                extras = [e for e in extras if e[0] < n_before]
                continue
            raise LogError(path, f"bad show record: {exc}; expected time, ball {{x, y, vx, vy}} "
                           "and players [{side, unum, x, y, ...}]", line=lineno) from None
    return idx, rows, extras


def _player_rows(players: list, i: int, idx: list, rows: list, extras: list) -> None:
    """Append one show's players: their frame to ``idx``, their :data:`_BASE_KEYS` tuple to
    ``rows`` and, for those with optional fields, ``(row index, player)`` to ``extras``.

    Raises
    ------
    KeyError, TypeError, AttributeError
        A player record is not a dict with side, unum, x and y (``rows`` may then hold some
        of this show's players: the caller drops them).
    """
    for p in players:
        try:
            rows.append(_GET(p))
        except KeyError:
            rows.append(_get_slow(p))
        if len(p) > _N_BASE:
            extras.append((len(rows) - 1, p))
    idx.extend([i] * len(players))


def _fill_players(f: dict, idx: list, rows: list, path: str,
                  where: str) -> tuple[np.ndarray, np.ndarray]:
    """Write one chunk's player rows into the frame arrays.

    Parameters
    ----------
    f
        The frame arrays (filled in place).
    idx, rows
        From :func:`_read_show_chunk`.
    path
        The file name, for the message.
    where
        The chunk's lines, for the message.

    Returns
    -------
    fr, sl : numpy.ndarray
        The frame and the slot of every row.

    Raises
    ------
    LogError
        A player's side or number is impossible, or a field has the wrong type.
    """
    try:
        cols = list(zip(*rows))
        side = np.array(cols[0])
        unum = np.array(cols[1], np.int64)
        bad = ~np.isin(side, ["l", "r"]) | (unum < 1) | (unum > 11)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"player {side[k]} {unum[k]}: expected side l|r and number 1..11")
        fr = np.array(idx)
        sl = (side == "r") * 11 + unum - 1
        f["ptype"][fr, sl] = np.array(cols[2], np.int16)
        f["state"][fr, sl] = np.array(cols[3], np.int64)
        num = np.array(cols[4:10] + cols[11:16], np.float32)
        f["pos"][fr, sl], f["vel"][fr, sl] = num[0:2].T, num[2:4].T
        f["body"][fr, sl], f["neck"][fr, sl] = num[4], num[5]
        f["view_width"][fr, sl] = num[6]
        f["stamina"][fr, sl] = num[7:11].T
        vq = np.array(cols[10])
        f["view_quality"][fr, sl] = np.where(vq == "h", 1, np.where(vq == "l", 0, -1))
        f["counters"][fr, sl] = np.array(cols[16:], np.int64).T
    except (TypeError, ValueError) as exc:
        raise LogError(path, f"bad player record in {where}: {exc}") from None
    return fr, sl


def _fill_extras(f: dict, extras: list, fr: np.ndarray, sl: np.ndarray) -> None:
    """The optional fields of the players that have them: pointing arm, focus point,
    attention target.

    Parameters
    ----------
    f
        The frame arrays (filled in place).
    extras
        ``(row index, player dict)`` from :func:`_read_show_chunk`.
    fr, sl
        The frame and slot of every row (:func:`_fill_players`).
    """
    nan = float("nan")
    for k, p in extras:
        fi, si = fr[k], sl[k]
        if "px" in p:
            f["point"][fi, si] = (p["px"], p.get("py", nan))
        if "fdist" in p:
            f["focus_point"][fi, si] = (p["fdist"], p.get("fdir", nan))
        fu = int(p.get("fnum", 0) or 0)
        if p.get("fside") in ("l", "r") and 1 <= fu <= 11:
            f["focus_target"][fi, si] = (0 if p["fside"] == "l" else 11) + fu - 1

