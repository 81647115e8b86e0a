"""The binary rcg reader (versions 2 and 3) on the two real binary logs in ../shared/logs.

Truth comes from outside the parser: the server's file names (teams and final score), the
README (6000 cycles, 5 players a side) and the server's text command logs (.rcl.gz) of the same
games (referee goal lines, kick and move commands).
"""
from __future__ import annotations

import gzip
import random
import re
from pathlib import Path

import numpy as np
import pytest

from stimuli.errors import LogError
from stimuli.game import KICK, PLAYMODES, STATE_BITS, empty_frames, slot_of
from stimuli.rcg.binary import SHOW_SIZES, parse_binary

NAME_RE = re.compile(r"^g\d+_(\w+?)_(\d+)-vs-(\w+?)_(\d+)\.rcg\.gz$")
FILES = {"ULG3": "g01_Chaser_8-vs-Zoner_28.rcg.gz", "ULG2": "g02_Zoner_1-vs-Passer_36.rcg.gz"}
FIELD_X, FIELD_Y = 52.5 + 5, 34 + 5    # pitch half sizes plus the server's 5 m margin


class Log:
    """One binary log: the raw bytes, what the parser made of it, and its .rcl."""

    def __init__(self, path: Path):
        self.path = path
        self.data = gzip.decompress(path.read_bytes())
        self.raw = parse_binary(self.data, str(path))
        left, sl, right, sr = NAME_RE.match(path.name).groups()
        self.teams, self.score = (left, right), (int(sl), int(sr))
        rcl = path.with_name(path.name.replace(".rcg.", ".rcl."))
        self.rcl = gzip.decompress(rcl.read_bytes()).decode()

    def side_of(self, team: str) -> str:
        return "l" if team == self.teams[0] else "r"


@pytest.fixture(scope="module", params=sorted(FILES))
def log(request, shared_logs) -> Log:
    return Log(shared_logs / "rcssserver-binary" / FILES[request.param])


@pytest.fixture(scope="module")
def logs(shared_logs) -> dict:
    return {v: Log(shared_logs / "rcssserver-binary" / f) for v, f in FILES.items()}


# -- the real logs --------------------------------------------------------------------------

def test_version_teams_score_and_frames(log):
    raw = log.raw
    assert raw["version"] == ("ULG3" if log.data[3] == 3 else "ULG2")
    assert raw["team_names"] == log.teams
    assert raw["final_score"] == log.score
    assert raw["skipped"] == 0
    f = raw["frames"]
    ref = empty_frames(len(f["time"]))
    assert set(f) == set(ref)
    for k in ref:
        assert f[k].shape == ref[k].shape and f[k].dtype == ref[k].dtype, k
    assert tuple(f["score"][-1]) == log.score
    # the score only ever goes up, one goal at a time
    d = np.diff(f["score"].astype(int), axis=0)
    assert d.min() == 0 and d.max() == 1
    # the result message the server writes at the end names the same game as the file name
    assert raw["result"] is not None and raw["result"].endswith(log.path.name[4:-7] + ")")


def test_lenient_reads_an_intact_log_the_same(log):
    raw = parse_binary(log.data, str(log.path), lenient=True)
    assert raw["skipped"] == 0
    for k, v in log.raw["frames"].items():
        assert np.array_equal(v, raw["frames"][k], equal_nan=v.dtype.kind == "f"), k
    assert raw["playmode_changes"] == log.raw["playmode_changes"]


def test_time_range_with_half_time_gap(log):
    t = log.raw["frames"]["time"].astype(int)
    assert t[0] == 1 and t[-1] == 6000
    assert (np.diff(t) >= 0).all()
    # every cycle is there except 3000: the log jumps from 2999 to 3001
    assert set(t.tolist()) == set(range(1, 6001)) - {3000}
    # several show records per cycle during stoppages
    assert len(t) > 6000


def test_goals_match_referee(log):
    f = log.raw["frames"]
    goals = re.findall(r"^\d+,\d+\t\(referee goal_([lr])_\d+\)", log.rcl, re.M)
    assert (goals.count("l"), goals.count("r")) == log.score
    scored = np.diff(f["score"].astype(int), axis=0).sum(axis=0)
    assert tuple(scored + f["score"][0]) == log.score
    # the play mode turns to goal_l / goal_r once per goal
    changes = [m for _, m in log.raw["playmode_changes"]]
    assert (changes.count("goal_l"), changes.count("goal_r")) == log.score
    assert changes[-1] == "time_over"


def test_ten_active_players_in_the_field(log):
    f = log.raw["frames"]
    active = (f["state"] != 0).any(axis=0)
    expected = np.zeros(22, bool)
    expected[[slot_of(s, u) for s in "lr" for u in range(1, 6)]] = True
    assert (active == expected).all()
    a = f["state"] != 0
    pos = f["pos"][a]
    assert np.isfinite(pos).all()
    assert np.abs(pos[:, 0]).max() <= FIELD_X and np.abs(pos[:, 1]).max() <= FIELD_Y
    assert np.abs(f["ball"][:, 0]).max() <= FIELD_X and np.abs(f["ball"][:, 1]).max() <= FIELD_Y
    body = f["body"][a]
    assert np.isfinite(body).all() and np.abs(body).max() <= 180.0 + 1e-3
    assert set(np.unique(f["playmode"])) <= set(range(1, len(PLAYMODES)))


def test_positions_after_move_commands(log):
    """After a (move x y) the player stands at (x, y), mirrored for the right team: the next
    show record has him there up to one step of residual movement."""
    f = log.raw["frames"]
    t = f["time"]
    first = {}
    for i, ti in enumerate(t.tolist()):
        first.setdefault(ti, i)
    moves = re.findall(r"^(\d+),(\d+)\tRecv (\w+?)_(\d+): \(move ([-\d.]+) ([-\d.]+)\)",
                       log.rcl, re.M)
    errors = []
    for T, S, team, unum, x, y in moves:
        T, S = int(T), int(S)
        if T not in first:        # before the first show (cycle 0)
            continue
        j = first[T] + S + 1      # the show after the stoppage step S of cycle T
        side = log.side_of(team)
        target = np.array([float(x), float(y)]) * (1 if side == "l" else -1)
        errors.append(np.hypot(*(f["pos"][j, slot_of(side, int(unum))] - target)))
    assert len(errors) > 300
    assert max(errors) < 1.0 and np.median(errors) < 0.5


def test_kick_commands_and_kick_flags(log):
    """Every executed (kick ...) of the .rcl sets the kick bit of one show record (a kick in
    cycle 2999 would show in the unlogged cycle 3000)."""
    f = log.raw["frames"]
    kicked = (f["state"] & STATE_BITS["kick"]) != 0
    for side, slots in (("l", slice(0, 11)), ("r", slice(11, 22))):
        cmds = [T for T, team in re.findall(r"^(\d+),\d+\tRecv (\w+?)_\d+: \(kick ", log.rcl, re.M)
                if log.side_of(team) == side]
        missed = sum(1 for T in cmds if int(T) == 2999)
        assert kicked[:, slots].sum() == len(cmds) - missed


def test_v3_counters_stamina_velocity(logs):
    f = logs["ULG3"].raw["frames"]
    a = f["state"] != 0
    # the kick counter counts the kicks that reached the ball: kick bit without kick-fault bit
    good = ((f["state"] & STATE_BITS["kick"]) != 0) & ((f["state"] & STATE_BITS["kick_fault"]) == 0)
    assert (f["counters"][-1, :, KICK] == good.sum(axis=0)).all()
    assert good.sum() > 500
    c = f["counters"][..., :8].astype(int)
    assert (np.diff(c, axis=0) >= 0).all() and (c >= 0).all()
    assert (f["counters"][..., 8:] == -1).all()
    n_types = len(logs["ULG3"].raw["player_types"])
    assert (f["ptype"][a] >= 0).all() and (f["ptype"][a] < n_types).all()
    assert set(np.unique(f["view_quality"][a])) <= {0, 1}
    st = f["stamina"][a]
    sp = logs["ULG3"].raw["server_param"]
    assert (st[:, 0] >= 0).all() and (st[:, 0] <= sp["stamina_max"] + 1).all()
    assert (st[:, 1:3] > 0).all() and (st[:, 1:3] <= 1.0 + 1e-4).all()
    assert np.isnan(st[:, 3]).all()
    assert np.abs(f["neck"][a]).max() <= sp["maxneckang"] + 1e-3
    # the ball's logged velocity is its last move times the ball decay (same units as pos)
    b = f["ball"]
    step = np.diff(f["time"]) == 1
    play = np.array([PLAYMODES[m] == "play_on" for m in f["playmode"][1:]])
    sel = step & play
    predicted = (b[1:, :2] - b[:-1, :2])[sel] * sp["ball_decay"]
    resid = np.abs(b[1:, 2:][sel] - predicted)
    assert np.median(resid) < 0.02


def test_v3_parameters(logs):
    raw = logs["ULG3"].raw
    sp, pp, pt = raw["server_param"], raw["player_param"], raw["player_types"]
    assert sp["half_time"] == 300 and sp["goal_width"] == pytest.approx(14.02, abs=1e-3)
    assert pp["player_types"] == len(pt) == 18
    assert [p["id"] for p in pt] == list(range(18))
    # type 0 is the default player of the server parameters
    for k in ("player_size", "player_decay", "inertia_moment", "kickable_margin"):
        assert pt[0][k] == pytest.approx(sp[k], abs=1e-3), k


def test_v2_has_no_velocity_stamina_counters(logs):
    raw = logs["ULG2"].raw
    f = raw["frames"]
    assert np.isnan(f["ball"][:, 2:]).all() and np.isnan(f["vel"]).all()
    assert np.isnan(f["neck"]).all() and np.isnan(f["stamina"]).all()
    assert (f["counters"] == -1).all() and (f["view_quality"] == -1).all()
    assert raw["server_param"] == {} and raw["player_types"] == []
    # v2 positions are 1/16 m
    a = f["state"] != 0
    assert np.allclose(f["pos"][a] * 16, np.round(f["pos"][a] * 16))


def test_header_only(logs):
    for v, lg in logs.items():
        head = lg.data[:4]
        raw = parse_binary(head, "head")
        assert raw["version"] == v and len(raw["frames"]["time"]) == 0
        assert raw["team_names"] == (None, None) and raw["final_score"] is None
    # v3 header with its parameter records, no show yet
    lg = logs["ULG3"]
    # header, PARAM_MODE (2 + 396), PPARAM_MODE (2 + 132), 18 x PT_MODE (2 + 88), then PM_MODE
    end_of_params = 4 + 398 + 134 + 18 * 90
    assert lg.data[end_of_params:end_of_params + 2] == b"\x00\x05"
    raw = parse_binary(lg.data[:end_of_params], "params")
    assert len(raw["player_types"]) == 18 and len(raw["frames"]["time"]) == 0


# -- damaged logs ---------------------------------------------------------------------------

def _show_offsets(data: bytes, version: int) -> list[int]:
    """Starts of the first show records, by a walk over the record heads written here from
    the format's payload sizes (independent of the parser's walk)."""
    sizes = {1: SHOW_SIZES[version], 5: 1, 6: 36, 7: 88, 8: 396, 9: 132}
    out, p = [], 4
    while p < len(data) and len(out) < 60:
        mode = int.from_bytes(data[p:p + 2], "big")
        if mode == 1:
            out.append(p)
        p += 2 + (4 + int.from_bytes(data[p + 4:p + 6], "big") if mode == 2 else sizes[mode])
    return out


@pytest.mark.parametrize("cut", [5, 300, -1, -2, -700])
def test_truncated(logs, cut):
    for v, lg in logs.items():
        data = lg.data[:cut]
        with pytest.raises(LogError, match=r"record at byte \d+: the file ends .* truncated"):
            parse_binary(data, "cut")
        raw = parse_binary(data, "cut", lenient=True)
        assert raw["skipped"] == 1
        n = len(raw["frames"]["time"])
        if cut > 0:                     # inside the header
            assert n == 0
            continue
        # the log ends with the server's (result ...) message record after the last show
        tail = 2 + 4 + len(lg.raw["result"].encode())
        assert lg.data[-tail:-tail + 2] == b"\x00\x02"
        size = SHOW_SIZES[lg.data[3]] + 2
        lost = 0 if -cut <= tail else -(-(-cut - tail) // size)
        assert n == len(lg.raw["frames"]["time"]) - lost
        assert raw["result"] is None


def test_wrong_header():
    for head in (b"", b"UL", b"ULG", b"ULG\x04", b"XLG\x03", b"ULG4\n"):
        with pytest.raises(LogError, match="not a binary rcssserver game log"):
            parse_binary(head + bytes(100), "h")


def test_unknown_mode_in_the_middle(logs):
    for v, lg in logs.items():
        p = _show_offsets(lg.data, lg.data[3])[20]
        data = lg.data[:p] + b"\x00\x4d" + bytes(range(37)) + lg.data[p:]
        with pytest.raises(LogError, match=rf"record at byte {p}: unknown record mode 77"):
            parse_binary(data, "bad")
        raw = parse_binary(data, "bad", lenient=True)
        assert raw["skipped"] == 1
        assert len(raw["frames"]["time"]) == len(lg.raw["frames"]["time"])
        assert raw["final_score"] == lg.score


def test_misaligned_bytes_dropped(logs):
    """Bytes cut out of the middle of a show record: the next record head is misread; strict
    mode names it, lenient mode resumes at the next show record."""
    for v, lg in logs.items():
        p = _show_offsets(lg.data, lg.data[3])[30]
        data = lg.data[:p + 100] + lg.data[p + 1000:]
        with pytest.raises(LogError, match=r"byte \d+"):
            parse_binary(data, "bad")
        raw = parse_binary(data, "bad", lenient=True)
        assert raw["skipped"] >= 1
        lost = len(lg.raw["frames"]["time"]) - len(raw["frames"]["time"])
        assert 1 <= lost <= 3
        assert raw["final_score"] == lg.score and raw["team_names"] == lg.teams


def test_time_going_back(logs):
    """Two show records of different cycles swapped: strict mode names the record, lenient
    mode drops one of them."""
    for v, lg in logs.items():
        version = lg.data[3]
        size = SHOW_SIZES[version] + 2
        t_at = 2 + SHOW_SIZES[version] - (4 if version == 3 else 2)   # the int16 time field
        offs = _show_offsets(lg.data, version)
        p = next(o for o in offs[5:]
                 if lg.data[o + t_at:o + t_at + 2] != lg.data[o + size + t_at:o + size + t_at + 2])
        a, b = lg.data[p:p + size], lg.data[p + size:p + 2 * size]
        data = lg.data[:p] + b + a + lg.data[p + 2 * size:]
        with pytest.raises(LogError, match=rf"show record at byte {p + size}: time \d+ comes"):
            parse_binary(data, "swap")
        raw = parse_binary(data, "swap", lenient=True)
        assert raw["skipped"] == 1
        assert len(raw["frames"]["time"]) == len(lg.raw["frames"]["time"]) - 1
        assert (np.diff(raw["frames"]["time"].astype(int)) >= 0).all()


def test_impossible_position(logs):
    for v, lg in logs.items():
        version = lg.data[3]
        p = _show_offsets(lg.data, version)[10] + 2
        data = bytearray(lg.data)
        if version == 3:        # player l1 x (int32 at payload offset 16 + 4)
            data[p + 20:p + 24] = (3000 * 65536).to_bytes(4, "big")
        else:                   # player l1 x (int16 at payload offset 38 + 12 + 8)
            data[p + 58:p + 60] = (3000 * 16).to_bytes(2, "big")
        with pytest.raises(LogError, match=rf"byte {p - 2} .*player l1 position"):
            parse_binary(bytes(data), "pos")
        raw = parse_binary(bytes(data), "pos", lenient=True)
        assert raw["skipped"] == 1
        assert len(raw["frames"]["time"]) == len(lg.raw["frames"]["time"]) - 1


def _mutate(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    b = bytearray(data)
    kind = rng.choice(["truncate", "flip", "flip50", "drop", "duplicate", "insert", "zero",
                       "header"])
    p = rng.randrange(4, len(b))
    n = rng.randrange(1, 4000)
    if kind == "truncate":
        del b[p:]
    elif kind == "flip":
        b[p] ^= 1 << rng.randrange(8)
    elif kind == "flip50":
        for _ in range(50):
            b[rng.randrange(4, len(b))] = rng.randrange(256)
    elif kind == "drop":
        del b[p:p + n]
    elif kind == "duplicate":
        b[p:p] = b[p:p + n]
    elif kind == "insert":
        b[p:p] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60)))
    elif kind == "zero":
        b[p:p + n] = bytes(len(b[p:p + n]))
    else:
        b[rng.randrange(4)] = rng.randrange(256)
    return kind, bytes(b)


def test_mutations_end_in_error_or_valid_game(logs):
    rng = random.Random(20261212)
    outcomes = {}
    for v, lg in logs.items():
        for _ in range(25):
            kind, data = _mutate(lg.data, rng)
            for lenient in (False, True):
                try:
                    raw = parse_binary(data, "m.rcg", lenient=lenient)
                except LogError as exc:
                    assert str(exc).startswith("m.rcg: ")
                    outcomes[kind, lenient, "error"] = outcomes.get((kind, lenient, "error"), 0) + 1
                    continue
                outcomes[kind, lenient, "ok"] = outcomes.get((kind, lenient, "ok"), 0) + 1
                f = raw["frames"]
                assert (np.diff(f["time"].astype(int)) >= 0).all()
                assert np.nanmax(np.abs(f["pos"][..., 0]), initial=0) <= 80
                assert np.nanmax(np.abs(f["ball"][:, :2]), initial=0) <= 80
                assert f["playmode"].max(initial=0) < len(PLAYMODES)
                assert raw["team_names"] in (lg.teams, (None, None))
                if not lenient:
                    assert raw["skipped"] == 0
    # lenient mode reads every damaged body (only a broken header stops it)
    assert not any(k[1] and k[2] == "error" and k[0] != "header" for k in outcomes), outcomes
