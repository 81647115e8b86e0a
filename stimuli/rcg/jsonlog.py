"""The JSON game log of rcssserver 19 (``game_log_version=-1``): a JSON array, one object a line.

Objects: ``{"version"}``, ``{"timestamp"}``, ``{"server_param"}``, ``{"player_param"}``,
``{"player_type"}`` x 18, then ``{"playmode"}``, ``{"team"}``, ``{"msg"}`` and ``{"show"}``
records with named fields (``stime`` is the stoppage step where the clock stands still).
"""
from __future__ import annotations

import json

import numpy as np

from stimuli.errors import LogError
from stimuli.game import COUNTER_NAMES, PLAYMODE_INDEX, empty_frames

_CHUNK = 500  # frames converted at a time: bounds the memory of Python lists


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
            obj = json.loads(rec)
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
    raw = {"version": "JSON", "server_param": {}, "player_param": {}, "player_types": [],
           "playmode_changes": [], "messages": [], "final_score": None, "skipped": 0}
    team_names = [None, None]
    mode = PLAYMODE_INDEX["before_kick_off"]
    score = (0, 0)
    shows = []
    modes, scores, numbers = [], [], []
    for lineno, obj in _records(lines, path, lenient):
        (kind, val), = obj.items()
        try:
            if kind == "show":
                shows.append(val)
                modes.append(mode)
                scores.append(score)
                numbers.append(lineno)
            elif kind == "playmode":
                name = val["mode"]
                mode = PLAYMODE_INDEX.get(name, 0)
                raw["playmode_changes"].append((int(val["time"]), name))
            elif kind == "team":
                names = [val["l"].get("name"), val["r"].get("name")]
                team_names = [None if n in (None, "null", "") else n for n in names]
                score = (int(val["l"].get("score", 0)), int(val["r"].get("score", 0)))
                raw["final_score"] = score
            elif kind == "msg":
                raw["messages"].append((int(val["time"]), int(val.get("board", 0)), str(val["message"])))
            elif kind == "server_param":
                raw["server_param"] = dict(val)
            elif kind == "player_param":
                raw["player_param"] = dict(val)
            elif kind == "player_type":
                raw["player_types"].append(dict(val))
            elif kind == "_skipped":
                raw["skipped"] += val
            elif kind in ("version", "timestamp"):
                raw[kind if kind != "version" else "server_version"] = val
            else:
                raise KeyError(f"unknown record kind {kind!r}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            if lenient:
                raw["skipped"] += 1
                continue
            raise LogError(path, f"bad {kind!r} record: {exc}", line=lineno) from None
    n = len(shows)
    f = empty_frames(n)
    f["playmode"][:] = modes if n else 0
    if n:
        f["score"][:] = np.array(scores, np.int16)
    nan = float("nan")
    keys = ["x", "y", "vx", "vy", "body", "neck", "vw", "stamina", "effort", "recovery", "capacity",
            "px", "py", "fdist", "fdir"]
    keep = np.ones(n, bool)
    for c0 in range(0, n, _CHUNK):
        # rows of numbers per (frame, player) for a chunk of frames, converted in one go
        idx, slots, ints, nums = [], [], [], []
        for i in range(c0, min(n, c0 + _CHUNK)):
            lineno = numbers[i]
            try:
                show = json.loads(shows[i])
                if not isinstance(show, dict) or not isinstance(show.get("show"), dict):
                    raise ValueError("expected {\"show\": {...}}")
                show = show["show"]
            except (ValueError, RecursionError) as exc:
                if lenient:
                    keep[i] = False
                    raw["skipped"] += 1
                    continue
                raise LogError(path, f"garbled JSON show record ({getattr(exc, 'msg', exc)})",
                               line=lineno, column=getattr(exc, "colno", None)) from None
            n_before = len(idx)
            try:
                f["time"][i] = int(show["time"])
                b = show["ball"]
                f["ball"][i] = (b["x"], b["y"], b.get("vx", nan), b.get("vy", nan))
                for p in show["players"]:
                    unum = int(p["unum"])
                    side = p["side"]
                    if not 1 <= unum <= 11 or side not in ("l", "r"):
                        raise ValueError(f"player {side} {unum}: expected side l|r and number 1..11")
                    vq = p.get("vq")
                    fside, fu = p.get("fside"), int(p.get("fnum", p.get("funum", 0)) or 0)
                    idx.append(i)
                    slots.append((0 if side == "l" else 11) + unum - 1)
                    ints.append([int(p.get("type", 0)), int(p.get("state", 0)),
                                 1 if vq == "h" else 0 if vq == "l" else -1,
                                 ((0 if fside == "l" else 11) + fu - 1) if fside and 1 <= fu <= 11 else -1]
                                + [int(p.get(k, -1)) for k in COUNTER_NAMES])
                    nums.append([float(p.get(k, nan)) for k in keys])
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                if lenient:
                    keep[i] = False
                    raw["skipped"] += 1
                    del idx[n_before:], slots[n_before:], ints[n_before:], nums[n_before:]
                    continue
                raise LogError(path, f"bad show record: {exc}; expected time, ball {{x, y, vx, vy}} "
                               "and players [{side, unum, x, y, ...}]", line=lineno) from None
        if not idx:
            continue
        fr, sl = np.array(idx), np.array(slots)
        iv = np.array(ints, np.int64)
        nv = np.array(nums, np.float32)
        f["ptype"][fr, sl], f["state"][fr, sl] = iv[:, 0], iv[:, 1]
        f["view_quality"][fr, sl], f["focus_target"][fr, sl] = iv[:, 2], iv[:, 3]
        f["counters"][fr, sl] = iv[:, 4:]
        f["pos"][fr, sl], f["vel"][fr, sl] = nv[:, 0:2], nv[:, 2:4]
        f["body"][fr, sl], f["neck"][fr, sl], f["view_width"][fr, sl] = nv[:, 4], nv[:, 5], nv[:, 6]
        f["stamina"][fr, sl] = nv[:, 7:11]
        f["point"][fr, sl], f["focus_point"][fr, sl] = nv[:, 11:13], nv[:, 13:15]
    if not keep.all():
        f = {k: v[keep] for k, v in f.items()}
    raw["frames"] = f
    raw["team_names"] = tuple(team_names)
    return raw
