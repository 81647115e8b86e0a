"""The replay server's life-cycle mode and what the live pipeline makes of a server's whole
life (real UDP on 127.0.0.1, no window): the connection states in order, the last shows of
a game drawn, reconnecting after a restart, and the two live paces."""
from __future__ import annotations

import time

import numpy as np
import pytest

from stimuli.errors import StimuliError
from stimuli.game import PLAYMODE_INDEX
from stimuli.live import connection as C
from stimuli.live.animator import STATE_DTYPE, Pipeline, ServerSource
from stimuli.live.latest import LatestBuffer
from stimuli.live.replay import ReplayServer
from stimuli.rcg import read_game

LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"
PLAYMODE_TIME_OVER = PLAYMODE_INDEX["time_over"]


def _watch(pipe, buf, seconds, until=None):
    """Tick the pipeline; the records (one per new sequence number)."""
    recs, last = [], 0
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        pipe.tick(0.01)
        seq, rec = buf.read()
        if seq != last:
            last = seq
            recs.append((time.monotonic(), rec))
            if until is not None and until(rec):
                break
    return recs


def test_a_servers_life_cycle(shared_logs):
    """wait for a monitor -> no players -> before kick-off -> play -> time over -> quit ->
    silence -> restart -> the same again; the viewer's states follow, the last shows are
    drawn, the old messages go."""
    path = shared_logs / LOG11
    game = read_game(path)
    last_cycle = 3010
    srv = ReplayServer(path, port=0, lifecycle=True, start_cycle=2990, end_cycle=last_cycle,
                       no_players_s=0.6, pre_kickoff_s=0.6, final_s=0.3, restart_s=1.6, games=2)
    assert srv.phase == "waiting for a monitor"
    buf = LatestBuffer(STATE_DTYPE)
    with srv:
        srv.start(max_seconds=40)
        src = ServerSource("127.0.0.1", srv.port)
        src.client.keepalive = 0.5                  # find the restarted server quickly
        pipe = Pipeline(src, buf, "both")
        pipe.conn.reconnected_s = 1.0                 # (3 s by default; the games are short)
        pipe.publish_waiting()                      # as the viewer's process does first
        try:
            recs = [(time.monotonic(), buf.read()[1])]
            recs += _watch(pipe, buf, 30, until=lambda r: src.game.resets >= 1 and
                          r["state"] == C.GAME_OVER)
            recs += _watch(pipe, buf, 1.0)
        finally:
            src.close()
            buf.close()
    assert srv.games_played == 2
    states = [C.NAMES[r["state"]] for _, r in recs]
    changes = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    want = ["connecting", "waiting for players", "live", "game over", "reconnected",
            "live", "game over"]
    it = iter(changes)
    assert all(w in it for w in want), changes           # in this order
    texts = [r["state_text"].decode() for _, r in recs]
    assert "game over: HELIOS_A 1 : 4 HELIOS_B" in texts
    assert any(t.startswith("game over: HELIOS_A 1 : 4 HELIOS_B (server silent for") for t in texts)
    assert "reconnected: a new game - waiting for players" in texts
    # before kick-off: the players stand (cycle 0), then the game from 2990 on
    shown = [(int(r["cycle"]), int(r["playmode"])) for _, r in recs if r["step"] >= 0]
    assert (0, 1) in shown                                 # before_kick_off, drawn
    # the last shows of each game are drawn: the last cycle appears in both games
    i_reset = next(i for i, (_, r) in enumerate(recs) if "a new game" in r["state_text"].decode())
    for part in (recs[:i_reset], recs[i_reset:]):
        cycles = [int(r["cycle"]) for _, r in part if r["step"] >= 0]
        assert max(cycles) == last_cycle
    # the record of the new game's first moments holds no picture of the old game
    assert recs[i_reset][1]["step"] < 0 or recs[i_reset][1]["cycle"] < 2990
    # the players stood where the log has them at the last cycle
    k = int(np.searchsorted(game.time, last_cycle))
    end = [r for _, r in recs if r["cycle"] == last_cycle and r["step"] == int(r["step"])][-1]
    pel = end["joints"][end["present"].astype(bool), 0, :2]
    assert np.abs(pel - game.pos[k][end["present"].astype(bool)]).max() < 0.8
    assert recs[-1][1]["message"] == b""


@pytest.mark.parametrize("pace", ["realtime", "server"])
def test_pace_with_a_server_faster_than_real_time(shared_logs, pace):
    """A synchronous-mode server (here 5x real time): 'realtime' shows every step at 10 per
    second and says how far behind the view is; 'server' follows the newest step."""
    path = shared_logs / LOG11
    buf = LatestBuffer(STATE_DTYPE)
    with ReplayServer(path, port=0, speed=5.0, start_cycle=3000) as srv:
        srv.start(max_seconds=30)
        src = ServerSource("127.0.0.1", srv.port)
        pipe = Pipeline(src, buf, "none", pace=pace)       # 'none': cheap animation
        try:
            recs = _watch(pipe, buf, 4.0)
        finally:
            src.close()
            buf.close()
    live = [(t, r) for t, r in recs if r["step"] >= 0]
    t0 = live[0][0]
    late = [(t - t0, float(r["step"]), float(r["newest_step"]), float(r["behind_s"]))
            for t, r in live if t - t0 > 1.0]
    (ta, sa, _, _), (tb, sb, nb, bb) = late[0], late[-1]
    rate = (sb - sa) / (tb - ta)                           # steps shown per second
    if pace == "realtime":
        assert 7.0 < rate < 13.0, rate
        assert bb > 1.0 and abs(bb - (nb - sb) * 0.1) < 0.6
        steps = sorted({s for _, s, _, _ in late})
        assert max(np.diff(steps)) <= 1.0                  # no step skipped
    else:
        assert rate > 20.0, rate                            # the server's pace (50/s)
        assert nb - sb <= 8 and bb < 0.5


def test_lifecycle_rejects_bad_settings(shared_logs):
    with pytest.raises(StimuliError):
        ReplayServer(shared_logs / LOG11, port=0, lifecycle=True, games=0)
    with pytest.raises(StimuliError):
        ReplayServer(shared_logs / LOG11, port=0, lifecycle=True, restart_s=-1)


def test_vrc_view_serve_log_lifecycle(shared_logs):
    """`vrc view --serve-log LOG --lifecycle --end C`: no players first, then the log's teams,
    and the server quits by itself after the game (status 0)."""
    import os
    import socket
    import subprocess
    import sys

    from stimuli.live.feed import LiveGame, MonitorClient

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "vrc", "view", "--serve-log",
                             str(shared_logs / LOG11), "--port", str(port), "--lifecycle",
                             "--start", "500", "--end", "520", "--no-players", "0.5",
                             "--pre-kickoff", "0.5", "--seconds", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ})
    try:
        client = MonitorClient("127.0.0.1", port, keepalive=0.5)
        live = LiveGame()
        t_end = time.monotonic() + 40
        while time.monotonic() < t_end and proc.poll() is None:
            for t, rec in client.poll(0.05):
                live.feed(rec, t)
        client.close()
    finally:
        if proc.poll() is None:
            proc.terminate()
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    players = (live.arrays["state"][:live.n] != 0).sum(axis=1)
    assert players[0] == 0 and players.max() == 22          # no players, then the teams
    assert live.cycle[-1] == 520 and live.mode == PLAYMODE_TIME_OVER
    assert live.team_names == read_game(shared_logs / LOG11).team_names


def test_a_fast_servers_wait_for_kick_off_is_skipped(shared_logs):
    """A synchronous server waiting for the kick-off floods its before-kick-off show (here
    1.5 s at 20x: 30 s of standing); buffered at 10 steps/s it would hold the view for that
    long: the view skips it to its last second and is at the game soon after it starts."""
    buf = LatestBuffer(STATE_DTYPE)
    srv = ReplayServer(shared_logs / LOG11, port=0, lifecycle=True, speed=20.0,
                       start_cycle=3000, end_cycle=3400, no_players_s=0.2, pre_kickoff_s=1.5)
    with srv:
        srv.start(max_seconds=30)
        src = ServerSource("127.0.0.1", srv.port)
        pipe = Pipeline(src, buf, "none")
        try:
            t_end = time.monotonic() + 15
            while time.monotonic() < t_end and srv.phase != "play":
                pipe.tick(0.01)
            t_play = time.monotonic()
            recs = _watch(pipe, buf, 6.0, until=lambda r: r["cycle"] >= 3000)
        finally:
            src.close()
            buf.close()
    t_game, rec = recs[-1]
    assert rec["cycle"] >= 3000 and t_game - t_play < 4.0
    # the backlog is the game (400 cycles = 40 s at most), not the 30 s of waiting shows
    assert 0.0 < float(rec["behind_s"]) < 41.5


def test_a_restart_while_behind_ends_the_backlog(shared_logs):
    """A fast server (5x) stopped in the middle of its game, the view seconds behind it, and
    a new server on its port: the new game's records say nothing of the old backlog, and
    'playing' (the overlay's delay) is off until the new game's players come."""
    buf = LatestBuffer(STATE_DTYPE)
    first = ReplayServer(shared_logs / LOG11, port=0, speed=5.0, start_cycle=3000)
    port = first.port
    second = None
    src = ServerSource("127.0.0.1", port)
    src.client.keepalive = 0.5                      # find the new server quickly
    pipe = Pipeline(src, buf, "none")
    try:
        first.start(max_seconds=30)
        recs = _watch(pipe, buf, 20, until=lambda r: r["behind_s"] > 2.0)
        assert recs[-1][1]["behind_s"] > 2.0 and recs[-1][1]["playing"]
        first.stop()
        second = ReplayServer(shared_logs / LOG11, port=port, lifecycle=True, start_cycle=3000,
                              end_cycle=3020, no_players_s=1.0, pre_kickoff_s=0.5)
        second.start(max_seconds=30)
        recs = _watch(pipe, buf, 20, until=lambda r: b"a new game" in r["state_text"]
                      and r["present"].any())
    finally:
        first.stop()
        if second is not None:
            second.stop()
        src.close()
        buf.close()
    new = [r for _, r in recs if b"a new game" in r["state_text"]]
    assert new and any(b"waiting for players" in r["state_text"] for r in new)
    for r in new:
        assert float(r["behind_s"]) < 0.5, (r["state_text"], float(r["behind_s"]))
        if b"waiting for players" in r["state_text"]:
            assert not r["playing"]
