"""Binary game logs of rcssserver, versions 2 and 3 (the older tournament archives).

A file is ``b"ULG"`` + one version byte (2 or 3), then a sequence of records. Every record is a
big-endian 16-bit *mode* followed by a payload whose layout is a C struct as the server wrote it
with ``sizeof`` on a common (x86) machine, i.e. with natural alignment padding, all integers in
network byte order:

====  ============  ============================================================
mode  name          payload
====  ============  ============================================================
0     NO_INFO       nothing
1     SHOW_MODE     v2: ``showinfo_t`` (316 bytes), v3: ``short_showinfo_t2`` (1428)
2     MSG_MODE      board (int16), length (int16), ``length`` bytes of text
3     DRAW_MODE     ``drawinfo_t`` (74 bytes; drawings, ignored)
4     BLANK_MODE    nothing
5     PM_MODE       play mode (one byte: the index of rcssserver's PlayMode enum)
6     TEAM_MODE     two ``team_t`` (name[16], score int16)
7     PT_MODE       ``player_type_t`` (88 bytes)
8     PARAM_MODE    ``server_params_t`` (396 bytes)
9     PPARAM_MODE   ``player_params_t`` (132 bytes)
====  ============  ============================================================

Version 2 shows carry the play mode, both teams and 23 ``pos_t`` entries (the ball, then the
22 players, left 1..11 then right 1..11): positions are int16 in 1/16 m (SHOWINFO_SCALE),
the body angle is in whole degrees, and there is nothing else (no velocities, types, neck,
stamina or counters). Version 3 shows carry ball and players as int32 fixed point
(SHOWINFO_SCALE2 = 65536): positions, velocities, body/neck angle and view width in radians,
stamina/effort/recovery, and eight command counters; the play mode and the score come in
separate PM_MODE / TEAM_MODE records written when they change.

What goes into the game model: v2 ``ptype`` stays 0, its velocities, neck, view mode,
stamina and counters stay absent (NaN / -1); v3 fills the counters kick, dash, turn, catch,
move, turn_neck, change_view and say (tackle and later stay -1) and stamina, effort, recovery
(capacity NaN). Play mode changes and scores get the time of the show record that follows them
(as in the text logs); messages the time of the show before them.

The record walk is a short Python loop over record heads (a few thousand per game) that also
checks a few bytes of every show (view quality, player type, uniform numbers...) with byte
slices, so a damaged or misaligned stretch is found where it starts; the show payloads are then
read in contiguous runs with :func:`numpy.frombuffer` and structured big-endian dtypes, so no
Python code runs per field or per player.
"""
from __future__ import annotations

import bisect

import numpy as np

from stimuli.errors import LogError
from stimuli.game import (CATCH, CHANGE_VIEW, DASH, KICK, MOVE, N_SLOTS, PLAYMODES, SAY, TURN,
                          TURN_NECK, empty_frames, slot_name)

SHOWINFO_SCALE = 16.0       # v2: int16 positions in 1/16 m
SHOWINFO_SCALE2 = 65536.0   # v3: int32 fixed point for every real value

NO_INFO, SHOW_MODE, MSG_MODE, DRAW_MODE, BLANK_MODE, PM_MODE, TEAM_MODE, PT_MODE, PARAM_MODE, \
    PPARAM_MODE = range(10)
MODE_NAMES = ["NO_INFO", "SHOW_MODE", "MSG_MODE", "DRAW_MODE", "BLANK_MODE", "PM_MODE",
              "TEAM_MODE", "PT_MODE", "PARAM_MODE", "PPARAM_MODE"]
BOARD_NAMES = {1: "MSG_BOARD", 2: "LOG_BOARD"}


def _cstruct(fields) -> np.dtype:
    """A dtype laid out like the C struct (natural alignment), e.g. an int16 before an int32
    gets two padding bytes, as the server's ``write(&s, sizeof s)`` put them in the file."""
    return np.dtype(fields, align=True)


# -- record layouts (rcssserver types.h) --------------------------------------------------
TEAM_T = _cstruct([("name", "S16"), ("score", ">i2")])
POS_T = _cstruct([("enable", ">u2"), ("side", ">i2"), ("unum", ">i2"), ("angle", ">i2"),
                  ("x", ">i2"), ("y", ">i2")])
SHOWINFO_T = _cstruct([("pmode", "u1"), ("team", TEAM_T, (2,)), ("pos", POS_T, (23,)),
                       ("time", ">u2")])
BALL_T = _cstruct([("x", ">i4"), ("y", ">i4"), ("vx", ">i4"), ("vy", ">i4")])
# the eight counters in the file's order: kick dash turn say turn_neck catch move change_view
PLAYER_T = _cstruct([("mode", ">u2"), ("type", ">i2"), ("x", ">i4"), ("y", ">i4"),
                     ("vx", ">i4"), ("vy", ">i4"), ("body", ">i4"), ("neck", ">i4"),
                     ("view_width", ">i4"), ("view_quality", ">i2"), ("stamina", ">i4"),
                     ("effort", ">i4"), ("recovery", ">i4"), ("counts", ">u2", (8,))])
SHORT_SHOWINFO_T2 = _cstruct([("ball", BALL_T), ("pos", PLAYER_T, (N_SLOTS,)),
                              ("time", ">u2")])
# where each file counter goes in the game model's counter axis (COUNTER_NAMES order)
COUNTER_SLOTS = [KICK, DASH, TURN, SAY, TURN_NECK, CATCH, MOVE, CHANGE_VIEW]

# Parameter structs: (name as in the text logs, kind). Kinds: "f" int32 / 65536, "i" int32 as
# is, "h" int16, "-" spare (kept for the layout, not reported).
_PLAYER_TYPE_FIELDS = [("id", "h")] + [(n, "f") for n in (
    "player_speed_max", "stamina_inc_max", "player_decay", "inertia_moment", "dash_power_rate",
    "player_size", "kickable_margin", "kick_rand", "extra_stamina", "effort_max", "effort_min",
    # spares 1..3, used by rcssserver >= 14 (zero or junk in logs of older servers)
    "kick_power_rate", "foul_detect_probability", "catchable_area_l_stretch")] + \
    [(f"spare{i}", "-") for i in range(4, 11)]

_PLAYER_PARAM_FIELDS = [("player_types", "h"), ("subs_max", "h"), ("pt_max", "h")] + [
    (n, "f") for n in (
        "player_speed_max_delta_min", "player_speed_max_delta_max",
        "stamina_inc_max_delta_factor", "player_decay_delta_min", "player_decay_delta_max",
        "inertia_moment_delta_factor", "dash_power_rate_delta_min", "dash_power_rate_delta_max",
        "player_size_delta_factor", "kickable_margin_delta_min", "kickable_margin_delta_max",
        "kick_rand_delta_factor", "extra_stamina_delta_min", "extra_stamina_delta_max",
        "effort_max_delta_factor", "effort_min_delta_factor")] + [("random_seed", "i")] + [
    (n, "f") for n in (
        "new_dash_power_rate_delta_min", "new_dash_power_rate_delta_max",
        "new_stamina_inc_max_delta_factor",
        # former spares 5..9 (rcssserver >= 14)
        "kick_power_rate_delta_min", "kick_power_rate_delta_max",
        "foul_detect_probability_delta_factor", "catchable_area_l_stretch_min",
        "catchable_area_l_stretch_max")] + [("spare10", "-"),
                                             ("allow_mult_default_type", "h")] + \
    [(f"spareshort{i}", "-") for i in range(2, 11)]


def _f(*names):
    return [(n, "f") for n in names]


def _h(*names):
    return [(n, "h") for n in names]


_SERVER_PARAM_FIELDS = (
    _f("goal_width", "inertia_moment", "player_size", "player_decay", "player_rand",
       "player_weight", "player_speed_max", "player_accel_max", "stamina_max",
       "stamina_inc_max", "recover_init", "recover_dec_thr", "recover_min", "recover_dec",
       "effort_init", "effort_dec_thr", "effort_min", "effort_dec", "effort_inc_thr",
       "effort_inc", "kick_rand")
    + _h("team_actuator_noise")
    + _f("prand_factor_l", "prand_factor_r", "kick_rand_factor_l", "kick_rand_factor_r",
         "ball_size", "ball_decay", "ball_rand", "ball_weight", "ball_speed_max",
         "ball_accel_max", "dash_power_rate", "kick_power_rate", "kickable_margin",
         "control_radius", "control_radius_width", "maxpower", "minpower", "maxmoment",
         "minmoment", "maxneckmoment", "minneckmoment", "maxneckang", "minneckang",
         "visible_angle", "visible_distance", "wind_dir", "wind_force", "wind_ang", "wind_rand",
         "kickable_area", "catchable_area_l", "catchable_area_w", "catch_probability")
    + _h("goalie_max_moves")
    + _f("ckick_margin", "offside_active_area_size")
    + _h("wind_none", "wind_random", "say_coach_cnt_max", "say_coach_msg_size",
         "clang_win_size", "clang_define_win", "clang_meta_win", "clang_advice_win",
         "clang_info_win", "clang_mess_delay", "clang_mess_per_cycle", "half_time",
         "simulator_step", "send_step", "recv_step", "sense_body_step", "lcm_step",
         "say_msg_size", "hear_max", "hear_inc", "hear_decay", "catch_ban_cycle",
         "slow_down_factor", "use_offside", "forbid_kick_off_offside")
    + _f("offside_kick_margin", "audio_cut_dist", "quantize_step", "quantize_step_l")
    + [(f"qstep{i}", "-") for i in range(7)]   # unused direction/team quantize steps (-1)
    + _h("coach", "coach_w_referee", "old_coach_hear", "send_vi_step")
    # the ten "spare" longs and shorts as rcssserver >= 9 fills them
    + _f("slowness_on_top_for_left_team", "slowness_on_top_for_right_team", "keepaway_length",
         "keepaway_width", "ball_stuck_area", "max_tackle_power", "max_back_tackle_power",
         "tackle_dist", "tackle_back_dist", "tackle_width")
    + _h("start_goal_l", "start_goal_r", "fullstate_l", "fullstate_r", "drop_ball_time",
         "synch_mode", "synch_offset", "synch_micro_sleep", "point_to_ban", "point_to_duration")
)

_KIND_DTYPE = {"f": ">i4", "i": ">i4", "h": ">i2", "-": None}


def _param_dtype(fields) -> np.dtype:
    out = []
    for name, kind in fields:
        # a spare keeps the width of its neighbours (spare longs/shorts are named by group)
        dt = _KIND_DTYPE[kind] or (">i2" if "short" in name else ">i4")
        out.append((name, dt))
    return _cstruct(out)


PLAYER_TYPE_T = _param_dtype(_PLAYER_TYPE_FIELDS)
PLAYER_PARAMS_T = _param_dtype(_PLAYER_PARAM_FIELDS)
SERVER_PARAMS_T = _param_dtype(_SERVER_PARAM_FIELDS)
DRAWINFO_SIZE = 2 + 4 * 2 + 64   # mode + the largest union member (a line: 4 int16 + colour)

# payload sizes of the fixed-size records (SHOW depends on the version, MSG on its length)
FIXED_SIZES = {NO_INFO: 0, DRAW_MODE: DRAWINFO_SIZE, BLANK_MODE: 0, PM_MODE: 1,
               TEAM_MODE: 2 * TEAM_T.itemsize, PT_MODE: PLAYER_TYPE_T.itemsize,
               PARAM_MODE: SERVER_PARAMS_T.itemsize, PPARAM_MODE: PLAYER_PARAMS_T.itemsize}
SHOW_SIZES = {2: SHOWINFO_T.itemsize, 3: SHORT_SHOWINFO_T2.itemsize}


def _cstr(raw: bytes) -> str:
    """A C string: up to the first NUL (the server copies names with junk after it)."""
    return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def _params(record: np.void, fields) -> dict:
    out = {}
    for name, kind in fields:
        if kind == "-":
            continue
        v = int(record[name])
        out[name] = v / SHOWINFO_SCALE2 if kind == "f" else v
    return out


def _teams(record: np.ndarray) -> tuple:
    names = tuple(_cstr(bytes(record["name"][k])) or None for k in range(2))
    return names, (int(record["score"][0]), int(record["score"][1]))


def _team_problem(record: np.ndarray) -> str:
    """Why a TEAM_MODE record cannot be real ('' if it can): a name with control bytes
    before its NUL, or a negative score."""
    for k in range(2):
        name = bytes(record["name"][k]).split(b"\0", 1)[0]
        if any(c < 0x20 or c == 0x7F for c in name):
            return f"team name {name!r} has control bytes; expected a printable name"
        if record["score"][k] < 0:
            return f"score {int(record['score'][k])}; expected 0 or more"
    return ""


class _Scan:
    """Offsets of the records of one file, in order (the result of the record walk)."""

    def __init__(self):
        self.shows: list[int] = []          # payload offsets of SHOW records
        self.others: list[tuple] = []       # (frame index that follows, mode, payload offset, size)
        self.skipped = 0


# -- structural checks of a show payload (cheap byte slices, run for every record) -------
_Z22 = bytes(N_SLOTS)
_PLAYER_UNUMS = bytes(list(range(1, 12)) * 2)
_V3_POS = SHORT_SHOWINFO_T2.fields["pos"][1]
_V3_VQ = _V3_POS + PLAYER_T.fields["view_quality"][1]
_V3_TYPE = _V3_POS + PLAYER_T.fields["type"][1]
_V3_END = _V3_POS + PLAYER_T.itemsize * N_SLOTS
_V2_UNUM = SHOWINFO_T.fields["pos"][1] + POS_T.itemsize + POS_T.fields["unum"][1]
_V2_END = _V2_UNUM + POS_T.itemsize * N_SLOTS
# (offset in the payload, what is wrong, allowed second byte): the first byte must be 0
_V3_CHECKS = [
    (_V3_VQ, "view quality is not 0 or 1", b"\x00\x01"),
    (_V3_TYPE, "player type is not 0..63", bytes(range(64))),   # 18 types in rcssserver 19
    (_V3_POS + PLAYER_T.fields["view_width"][1], "view width is not 0..3.9 rad",
     bytes(range(4))),
    (_V3_POS + PLAYER_T.fields["effort"][1], "effort is not 0..1.9", b"\x00\x01"),
    (_V3_POS + PLAYER_T.fields["recovery"][1], "recovery is not 0..1.9", b"\x00\x01"),
]


def _v3_show_problem(data: bytes, o: int) -> str:
    """'' if the payload at ``o`` looks like a ``short_showinfo_t2``: for every player the view
    quality is 0 or 1, the player type a small id, the view width 0..3.9 rad and effort and
    recovery 0..1.9 (absent players too). A misread or misaligned record fails here."""
    e, w = o + _V3_END, PLAYER_T.itemsize
    for field, top, allowed in _V3_CHECKS:
        st = o + field
        if data[st:e:w] != _Z22 or data[st + 1:e:w].translate(None, allowed):
            return f"a player's {top}"
    return ""


def _v2_show_problem(data: bytes, o: int) -> str:
    """'' if the payload at ``o`` looks like a ``showinfo_t``: a known play mode and the
    players' uniform numbers 1..11, 1..11 in slot order."""
    if data[o] >= len(PLAYMODES):
        return f"play mode {data[o]} is not 0..{len(PLAYMODES) - 1}"
    st, e = o + _V2_UNUM, o + _V2_END
    if data[st:e:POS_T.itemsize] != _Z22 or data[st + 1:e:POS_T.itemsize] != _PLAYER_UNUMS:
        return "the players' uniform numbers are not 1..11, 1..11"
    return ""


def _resync(data: bytes, start: int, show_size: int, show_problem) -> int:
    """The next offset at or after ``start`` where a complete, plausible show record begins;
    -1 if there is none."""
    n = len(data)
    p = data.find(b"\x00\x01", start)
    while 0 <= p and p + 2 + show_size <= n:
        if not show_problem(data, p + 2):
            return p
        p = data.find(b"\x00\x01", p + 1)
    return -1


def _scan(data: bytes, version: int, path: str, lenient: bool) -> _Scan:
    """Walk the records: their modes, sizes and offsets. Every record is checked for what
    can be checked cheaply; in lenient mode a damaged one makes the walk resume at the next
    plausible show record."""
    n = len(data)
    show_size = SHOW_SIZES[version]
    show_problem = _v2_show_problem if version == 2 else _v3_show_problem
    sc = _Scan()
    shows, others = sc.shows, sc.others
    off = 4
    while off < n:
        mode, size, what, problem = _record_head(data, off, show_size)
        end = off + 2 + size
        if not problem and end > n:
            if not lenient:
                raise LogError(path, f"record at byte {off}: the file ends after {n - off} "
                               f"byte(s); expected {what} (the log is truncated)")
            sc.skipped += 1
            break
        if not problem:
            problem = _payload_problem(data, off, mode, show_problem)
        if problem:
            if not lenient:
                raise LogError(path, f"record at byte {off}: {problem}")
            sc.skipped += 1
            off = _resync(data, off + 1, show_size, show_problem)
            if off < 0:
                break
            continue
        if mode == SHOW_MODE:
            shows.append(off + 2)
        elif mode not in (NO_INFO, BLANK_MODE, DRAW_MODE):
            others.append((len(shows), mode, off + 2, size))
        off = end
    return sc


def _record_head(data: bytes, off: int, show_size: int) -> tuple[int, int, str, str]:
    """The mode and payload size of the record at ``off``, read from its first bytes.

    Parameters
    ----------
    data
        The whole file.
    off
        Where the record (its 2-byte mode) begins.
    show_size
        The payload size of a SHOW record in this version.

    Returns
    -------
    mode : int
        The record mode (-1 when the file ends before it).
    size : int
        The payload size in bytes (0 when unknown).
    what : str
        The record, for a message ("a SHOW_MODE record of 1234 bytes").
    problem : str
        '' or what is wrong with the mode or the message header.
    """
    n = len(data)
    problem = ""
    if off + 2 > n:
        return -1, 0, "a record mode (2 bytes)", problem
    mode = (data[off] << 8) | data[off + 1]
    if mode == SHOW_MODE:
        size = show_size
    elif mode == MSG_MODE:
        size = 4
        if off + 6 <= n:
            board = (data[off + 2] << 8) | data[off + 3]
            length = (data[off + 4] << 8) | data[off + 5]
            size += length
            if board not in BOARD_NAMES or length > 2048:
                problem = (f"MSG_MODE board {board}, length {length}; expected board "
                           "1 or 2 and a length of 0..2048")
    elif mode in FIXED_SIZES:
        size = FIXED_SIZES[mode]
    else:
        size = 0
        problem = f"unknown record mode {mode}; expected 0..9 ({', '.join(MODE_NAMES)})"
    what = (f"a {MODE_NAMES[mode]} record of {2 + size} bytes"
            if 0 <= mode < len(MODE_NAMES) else "a record")
    return mode, size, what, problem


def _payload_problem(data: bytes, off: int, mode: int, show_problem) -> str:
    """'' or what is wrong with the payload of a complete SHOW or PM record at ``off``.

    Parameters
    ----------
    data
        The whole file.
    off
        Where the record (its 2-byte mode) begins.
    mode
        Its mode.
    show_problem
        :func:`_v2_show_problem` or :func:`_v3_show_problem`.

    Returns
    -------
    str
        The problem, for the message; '' for other records.
    """
    if mode == SHOW_MODE:
        problem = show_problem(data, off + 2)
        return f"SHOW_MODE record is damaged: {problem}" if problem else ""
    if mode == PM_MODE and data[off + 2] >= len(PLAYMODES):
        return f"play mode {data[off + 2]}; expected 0..{len(PLAYMODES) - 1}"
    return ""


def _read_shows(data: bytes, offsets: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """All show payloads as one structured array, read in contiguous runs."""
    if offsets.size == 0:
        return np.zeros(0, dtype)
    size = dtype.itemsize + 2    # payload + the next record's mode
    breaks = np.flatnonzero(np.diff(offsets) != size) + 1
    starts = np.concatenate(([0], breaks))
    stops = np.concatenate((breaks, [offsets.size]))
    # records are separated by the 2-byte mode: view each run with a stride of payload + 2
    out = np.empty(offsets.size, dtype)
    run_dtype = np.dtype({"names": ["r"], "formats": [dtype], "offsets": [0], "itemsize": size})
    for a, b in zip(starts.tolist(), stops.tolist()):
        count = b - a
        # the last record of a run may end at the end of the file: read it on its own
        if int(offsets[b - 1]) + size > len(data):
            if count > 1:
                out[a:b - 1] = np.frombuffer(data, run_dtype, count=count - 1,
                                             offset=int(offsets[a]))["r"]
            out[b - 1] = np.frombuffer(data, dtype, count=1, offset=int(offsets[b - 1]))[0]
        else:
            out[a:b] = np.frombuffer(data, run_dtype, count=count, offset=int(offsets[a]))["r"]
    return out


def _longest_nondecreasing(t: list) -> np.ndarray:
    """Mask of one longest non-decreasing subsequence of ``t`` (patience sorting)."""
    n = len(t)
    tails: list = []        # tails[k]: smallest last value of a run of length k + 1
    tails_at: list = []     # ... and the index where it is
    prev = [-1] * n
    for i, v in enumerate(t):
        k = bisect.bisect_right(tails, v)
        if k == len(tails):
            tails.append(v)
            tails_at.append(i)
        else:
            tails[k] = v
            tails_at[k] = i
        prev[i] = tails_at[k - 1] if k else -1
    keep = np.zeros(n, bool)
    i = tails_at[-1] if tails_at else -1
    while i >= 0:
        keep[i] = True
        i = prev[i]
    return keep


def _check_times(time: np.ndarray, offsets: np.ndarray, path: str, lenient: bool):
    """Frames to keep: show times never go back. Strict: the first step back is an error.
    Lenient: keep the longest run of frames whose times never go back, which drops damaged
    times and duplicated or misread stretches."""
    t = time.astype(np.int64)
    back = np.flatnonzero(np.diff(t) < 0)
    if not back.size:
        return np.ones(time.size, bool)
    if lenient:
        return _longest_nondecreasing(t.tolist())
    i = int(back[0]) + 1
    raise LogError(path, f"show record at byte {int(offsets[i]) - 2}: time {t[i]} comes "
                   f"after time {t[i - 1]} (record at byte {int(offsets[i - 1]) - 2}); "
                   "expected non-decreasing cycles (damaged record?)")


def _fill_v2(rec: np.ndarray, frames: dict, offsets: np.ndarray, path: str, lenient: bool):
    """Fill ``frames`` from v2 show records; returns the frames to drop (lenient only)."""
    frames["time"][:] = rec["time"]
    frames["playmode"][:] = rec["pmode"]      # checked to be < len(PLAYMODES) by the walk
    frames["score"][:] = rec["team"]["score"]
    pos = rec["pos"]
    frames["ball"][:, 0] = pos[:, 0]["x"] / np.float32(SHOWINFO_SCALE)
    frames["ball"][:, 1] = pos[:, 0]["y"] / np.float32(SHOWINFO_SCALE)
    p = pos[:, 1:]
    # the server writes the players in slot order; a mismatch means a damaged record
    side = p["side"]
    unum = p["unum"]
    expect_side = np.where(np.arange(N_SLOTS) < 11, 1, -1)
    expect_unum = np.arange(N_SLOTS) % 11 + 1
    wrong = (p["enable"] != 0) & ((side != expect_side) | (unum != expect_unum))
    bad_frames = np.flatnonzero(wrong.any(axis=1))
    if bad_frames.size and not lenient:
        i = int(bad_frames[0])
        k = int(np.flatnonzero(wrong[i])[0])
        raise LogError(path, f"show record at byte {int(offsets[i]) - 2}: player entry {k + 1} "
                       f"is side {side[i, k]} number {unum[i, k]}; expected side "
                       f"{expect_side[k]} number {expect_unum[k]} (damaged record?)")
    frames["state"][:] = p["enable"]
    frames["pos"][..., 0] = p["x"] / np.float32(SHOWINFO_SCALE)
    frames["pos"][..., 1] = p["y"] / np.float32(SHOWINFO_SCALE)
    frames["body"][:] = p["angle"]
    return bad_frames


def _fill_v3(rec: np.ndarray, frames: dict):
    """Fill ``frames`` from v3 show records (fixed point / 65536, radians to degrees)."""
    s2 = np.float32(SHOWINFO_SCALE2)
    deg = np.float32(180.0 / np.pi) / s2
    frames["time"][:] = rec["time"]
    b = rec["ball"]
    for j, k in enumerate(("x", "y", "vx", "vy")):
        frames["ball"][:, j] = b[k] / s2
    p = rec["pos"]
    frames["state"][:] = p["mode"]
    frames["ptype"][:] = p["type"]
    frames["pos"][..., 0] = p["x"] / s2
    frames["pos"][..., 1] = p["y"] / s2
    frames["vel"][..., 0] = p["vx"] / s2
    frames["vel"][..., 1] = p["vy"] / s2
    frames["body"][:] = p["body"] * deg
    frames["neck"][:] = p["neck"] * deg
    frames["view_width"][:] = p["view_width"] * deg
    frames["view_quality"][:] = np.clip(p["view_quality"], -1, 1)
    frames["stamina"][..., 0] = p["stamina"] / s2
    frames["stamina"][..., 1] = p["effort"] / s2
    frames["stamina"][..., 2] = p["recovery"] / s2
    frames["counters"][..., COUNTER_SLOTS] = p["counts"]


# Generous limits of what rcssserver can write (the pitch is 105 x 68 m plus a 5 m margin; the
# fastest object, the ball, moves about 3 m per cycle). A value outside is a damaged record.
LIMITS = {
    "ball_xy": 80.0, "ball_v": 20.0, "pos_x": 80.0, "pos_y": 60.0, "vel": 20.0,
    "body": 360.0, "neck": 180.0, "view_width": 360.0, "stamina": 1e6, "effort": 100.0,
}


def _implausible(frames: dict) -> tuple[np.ndarray, list]:
    """(F,) mask of frames with a value no server writes, and for each such frame a phrase
    naming the first bad value."""
    F = frames["time"].shape[0]
    active = frames["state"] != 0
    checks = []   # (mask (F,) or (F, S), label, values)

    def over(values, limit):
        with np.errstate(invalid="ignore"):
            return np.abs(values) > limit    # NaN (absent in the format) is never over

    b = frames["ball"]
    checks.append((over(b[:, 0], LIMITS["ball_xy"]) | over(b[:, 1], LIMITS["ball_xy"]),
                   "ball position", b[:, :2], "±%g m" % LIMITS["ball_xy"]))
    checks.append((over(b[:, 2], LIMITS["ball_v"]) | over(b[:, 3], LIMITS["ball_v"]),
                   "ball velocity", b[:, 2:], "±%g m/cycle" % LIMITS["ball_v"]))
    pos = frames["pos"]
    checks.append((over(pos[..., 0], LIMITS["pos_x"]) | over(pos[..., 1], LIMITS["pos_y"]),
                   "position", pos, "±%g m, ±%g m" % (LIMITS["pos_x"], LIMITS["pos_y"])))
    vel = frames["vel"]
    checks.append((active & (over(vel[..., 0], LIMITS["vel"]) | over(vel[..., 1], LIMITS["vel"])),
                   "velocity", vel, "±%g m/cycle" % LIMITS["vel"]))
    for key in ("body", "neck", "view_width"):
        checks.append((active & over(frames[key], LIMITS[key]), key, frames[key],
                       "±%g°" % LIMITS[key]))
    st = frames["stamina"]
    with np.errstate(invalid="ignore"):
        bad_st = ((st[..., 0] < 0) | (st[..., 0] > LIMITS["stamina"])
                  | over(st[..., 1], LIMITS["effort"]) | over(st[..., 2], LIMITS["effort"]))
    checks.append((active & bad_st, "stamina/effort/recovery", st[..., :3],
                   "0..%g, effort and recovery ±%g" % (LIMITS["stamina"], LIMITS["effort"])))
    bad = np.zeros(F, bool)
    for mask, *_ in checks:
        bad |= mask if mask.ndim == 1 else mask.any(axis=1)
    notes = []
    for i in np.flatnonzero(bad)[:1].tolist():   # only the first is ever reported
        for mask, label, values, limit in checks:
            if mask.ndim == 1 and mask[i]:
                notes.append(f"{label} {np.round(values[i], 3).tolist()}; expected within {limit}")
                break
            if mask.ndim == 2 and mask[i].any():
                k = int(np.flatnonzero(mask[i])[0])
                value = np.round(values[i, k], 3).tolist()
                notes.append(f"player {slot_name(k)} {label} {value}; expected within {limit}")
                break
    return bad, notes


def parse_binary(data: bytes, path: str, *, lenient: bool = False) -> dict:
    """Read a binary rcssserver game log (version 2 or 3).

    Parameters
    ----------
    data : bytes
        The whole (decompressed) file, starting with ``b"ULG"`` and the version byte.
    path : str
        The file name, for error messages.
    lenient : bool
        Instead of raising :class:`~stimuli.errors.LogError` at the first damage: drop a
        truncated final record, skip a damaged or misaligned stretch (resuming at the next
        plausible show record), drop show records with impossible values, and of the rest
        keep the longest run whose times never go back. Each record or frame dropped counts
        one in ``skipped``.

    Returns
    -------
    dict
        ``version`` ('ULG2'/'ULG3'), ``frames`` (the arrays of
        :func:`stimuli.game.empty_frames`, filled with what the format has), ``team_names``,
        ``server_param``, ``player_param``, ``player_types``, ``playmode_changes``
        ([(time, name)]), ``messages`` ([(time, board, text)]), ``final_score`` ((l, r) or
        None), ``result`` (the ``(result ...)`` message or None) and ``skipped``.

    Raises
    ------
    LogError
        Not a binary log, a truncated record, an unknown record mode, a record whose fields
        cannot be real (play mode, message board/length, team name, view quality, player
        type, uniform numbers, positions far off the pitch, ...) or a show whose time goes
        back; the message names the byte offset of the record.
    """
    if not isinstance(data, (bytes, bytearray)):
        data = bytes(data)
    version = _binary_version(data, path)
    sc = _scan(data, version, path, lenient)
    dtype = SHOWINFO_T if version == 2 else SHORT_SHOWINFO_T2
    offsets = np.asarray(sc.shows, dtype=np.int64)
    rec = _read_shows(data, offsets, dtype)
    frames = empty_frames(rec.shape[0])
    keep = _frames_to_keep(rec, frames, offsets, version, path, lenient)
    skipped = sc.skipped + int((~keep).sum())
    if not keep.all():
        frames, rec, sc.others = _drop_frames(keep, frames, rec, sc.others)
    meta, pm_marks, score_marks, damaged_teams = _read_others(data, sc.others, frames["time"],
                                                              path, lenient)
    skipped += damaged_teams
    if version == 3:
        _hold_marks(frames, pm_marks, score_marks)
    elif rec.shape[0]:
        _v2_teams_and_modes(rec, frames, meta)
    result = next((m[2] for m in reversed(meta["messages"]) if m[2].startswith("(result")), None)
    return {"version": f"ULG{version}", "frames": frames, **meta, "result": result,
            "skipped": skipped}


def _binary_version(data: bytes, path: str) -> int:
    """The version byte (2 or 3) of a binary log.

    Parameters
    ----------
    data
        The whole (decompressed) file.
    path
        The file name, for the message.

    Returns
    -------
    int
        2 or 3.

    Raises
    ------
    LogError
        The data does not start with ``b"ULG"`` and the byte 2 or 3.
    """
    if len(data) < 4 or data[:3] != b"ULG" or data[3] not in (2, 3):
        raise LogError(path, f"not a binary rcssserver game log (starts with {bytes(data[:4])!r}); "
                       "expected b'ULG' followed by the byte 2 or 3")
    return data[3]


def _frames_to_keep(rec: np.ndarray, frames: dict, offsets: np.ndarray, version: int,
                    path: str, lenient: bool) -> np.ndarray:
    """Fill ``frames`` from the show records and tell which frames are sound.

    Parameters
    ----------
    rec
        The show payloads (:func:`_read_shows`).
    frames
        :func:`stimuli.game.empty_frames` of ``len(rec)``; filled in place.
    offsets
        The payload offset of every show record (for messages).
    version
        2 or 3.
    path, lenient
        As for :func:`parse_binary`.

    Returns
    -------
    numpy.ndarray of bool
        (F,) False for the frames dropped in lenient mode: misread (v2), with impossible
        values, or outside the longest run whose times never go back.

    Raises
    ------
    LogError
        Not lenient, and a frame has impossible values or goes back in time.
    """
    F = rec.shape[0]
    bad = np.zeros(F, bool)
    if version == 2:
        bad[_fill_v2(rec, frames, offsets, path, lenient)] = True
    else:
        _fill_v3(rec, frames)
    implausible, notes = _implausible(frames)
    if implausible.any() and not lenient:
        i = int(np.flatnonzero(implausible)[0])
        raise LogError(path, f"show record at byte {int(offsets[i]) - 2} (time "
                       f"{frames['time'][i]}): {notes[0]} (damaged record?)")
    keep = ~(bad | implausible)
    # lenient: of the frames left, keep the longest stretch whose times never go back
    kept = np.flatnonzero(keep)
    keep[kept[~_check_times(frames["time"][kept], offsets[kept], path, lenient)]] = False
    return keep


def _drop_frames(keep: np.ndarray, frames: dict, rec: np.ndarray,
                 others: list) -> tuple[dict, np.ndarray, list]:
    """Keep only the frames marked in ``keep``; renumber the other records' frame indices.

    Parameters
    ----------
    keep
        (F,) bool, from :func:`_frames_to_keep`.
    frames, rec
        The frame arrays and the show payloads.
    others
        ``(frame index that follows, mode, offset, size)`` per non-show record.

    Returns
    -------
    tuple
        The kept frames, payloads and the renumbered records.
    """
    new_index = np.concatenate(([0], np.cumsum(keep)))
    others = [(int(new_index[i]), m, o, s) for i, m, o, s in others]
    return {k: v[keep] for k, v in frames.items()}, rec[keep], others


def _read_others(data: bytes, others: list, times: np.ndarray, path: str,
                 lenient: bool) -> tuple[dict, list, list, int]:
    """Read the records other than shows: messages, play modes, teams, parameters.

    Parameters
    ----------
    data
        The whole file.
    others
        ``(frame index that follows, mode, payload offset, size)`` per record (:class:`_Scan`).
    times
        The cycle of every frame kept.
    path, lenient
        As for :func:`parse_binary`.

    Returns
    -------
    meta : dict
        ``team_names``, ``server_param``, ``player_param``, ``player_types``,
        ``playmode_changes``, ``messages``, ``final_score`` as :func:`parse_binary` has them.
    pm_marks, score_marks : list
        ``(frame index, play mode)`` and ``(frame index, score)`` of every PM and TEAM record.
    skipped : int
        Damaged TEAM records skipped (lenient).

    Raises
    ------
    LogError
        Not lenient, and a TEAM record cannot be real.
    """
    F = times.size
    meta = {"team_names": (None, None), "server_param": {}, "player_param": {},
            "player_types": [], "playmode_changes": [], "messages": [], "final_score": None}
    # v3: play mode and score hold from their record until the next one
    pm_marks: list[tuple[int, int]] = []
    score_marks: list[tuple[int, tuple]] = []
    skipped = 0
    for i, mode, off, size in others:
        if i and mode in (PARAM_MODE, PPARAM_MODE, PT_MODE):
            continue    # the server writes parameters only in the header; later ones are misread
        if mode == MSG_MODE:
            board = (data[off] << 8) | data[off + 1]
            text = _cstr(data[off + 4:off + size])
            # messages: the cycle of the last show written
            meta["messages"].append((int(times[i - 1]) if i > 0 else 0, board, text))
        elif mode == PM_MODE:
            pm = data[off]      # checked to be < len(PLAYMODES) by the walk
            pm_marks.append((i, pm))
            # PM/TEAM records are written just before the show of their cycle
            after = int(times[i]) if i < F else (int(times[-1]) if F else 0)
            meta["playmode_changes"].append((after, PLAYMODES[pm]))
        elif mode == TEAM_MODE:
            teams = _read_team(data, off, path, lenient)
            skipped += teams is None
            if teams is not None:
                meta["team_names"], meta["final_score"] = teams
                score_marks.append((i, meta["final_score"]))
        elif mode in (PARAM_MODE, PPARAM_MODE, PT_MODE):
            _read_params(data, mode, off, meta)
    return meta, pm_marks, score_marks, skipped


def _read_team(data: bytes, off: int, path: str, lenient: bool) -> tuple | None:
    """The team names and score of the TEAM record at payload offset ``off``.

    Returns
    -------
    tuple or None
        ``(names, score)`` as :func:`_teams` gives them; None for a damaged record (lenient).

    Raises
    ------
    LogError
        Not lenient, and the record cannot be real.
    """
    t = np.frombuffer(data, TEAM_T, count=2, offset=off)
    problem = _team_problem(t)
    if not problem:
        return _teams(t)
    if not lenient:
        raise LogError(path, f"record at byte {off - 2}: TEAM_MODE {problem}")
    return None


def _read_params(data: bytes, mode: int, off: int, meta: dict) -> None:
    """Read a PARAM, PPARAM or PT record at payload offset ``off`` into ``meta``.

    Parameters
    ----------
    data
        The whole file.
    mode
        PARAM_MODE (server parameters), PPARAM_MODE (player parameters) or PT_MODE (one
        player type, appended).
    off
        The payload offset.
    meta
        :func:`_read_others`' dict: ``server_param``, ``player_param`` or ``player_types``.
    """
    if mode == PARAM_MODE:
        meta["server_param"] = _params(np.frombuffer(data, SERVER_PARAMS_T, 1, off)[0],
                                       _SERVER_PARAM_FIELDS)
    elif mode == PPARAM_MODE:
        meta["player_param"] = _params(np.frombuffer(data, PLAYER_PARAMS_T, 1, off)[0],
                                       _PLAYER_PARAM_FIELDS)
    else:
        meta["player_types"].append(_params(np.frombuffer(data, PLAYER_TYPE_T, 1, off)[0],
                                            _PLAYER_TYPE_FIELDS))


def _v2_teams_and_modes(rec: np.ndarray, frames: dict, meta: dict) -> None:
    """v2: every show has the play mode and both teams; the changes are derived from the frames.

    Parameters
    ----------
    rec
        The show payloads kept (at least one).
    frames
        The frame arrays (``playmode`` and ``time`` filled).
    meta
        :func:`_read_others`' dict: ``team_names``, ``final_score`` and ``playmode_changes``
        are set from the last show and the frames.
    """
    meta["team_names"], meta["final_score"] = _teams(rec[-1]["team"])
    pm = frames["playmode"]
    times = frames["time"]
    change = np.flatnonzero(np.concatenate(([True], pm[1:] != pm[:-1])))
    meta["playmode_changes"] = [(int(times[i]), PLAYMODES[int(pm[i])]) for i in change.tolist()]


def _hold_marks(frames: dict, pm_marks: list, score_marks: list) -> None:
    """v3: each play mode and score holds from its record's frame until the next record's.

    Parameters
    ----------
    frames
        The frame arrays; ``playmode`` and ``score`` are filled in place (frames before any
        mark keep 0).
    pm_marks, score_marks
        From :func:`_read_others`.
    """
    F = frames["time"].size
    for marks, key in ((pm_marks, "playmode"), (score_marks, "score")):
        for (i, value), nxt in zip(marks, [m[0] for m in marks[1:]] + [F]):
            frames[key][i:nxt] = value

