"""The monitor feed: show parsing through the log reader's parser, the growing live game,
and the UDP monitor client against the replay server on 127.0.0.1 (real sockets)."""
from __future__ import annotations

import gzip
import time

import numpy as np
import pytest

from stimuli.errors import LogError, StimuliError
from stimuli.live.feed import LiveGame, MonitorClient, parse_address, parse_show, split_messages
from stimuli.live.replay import ReplayServer
from stimuli.rcg import read_game

LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"       # ULG6, 22 players
LOG5 = "rcssserver-5v5/g07_Zoner_25-vs-Chaser_9.rcg.gz"              # ULG5


def _show_lines(path):
    return [l for l in gzip.open(path, "rt").read().split("\n") if l.startswith("(show ")]


@pytest.mark.parametrize("name", [LOG11, LOG5])
def test_parse_show_matches_the_log_reader(shared_logs, name):
    path = shared_logs / name
    game = read_game(path, cache=False)
    lines = _show_lines(path)
    for k in (0, 777, len(lines) - 1):
        line = lines[k]
        head = line.index(" ((b)")
        mon = f"{line[:head]} (pm 3) (tm Alpha null 2 5){line[head:]}\x00"
        for text in (line, mon):
            rec = parse_show(text.rstrip("\x00"), "ULG6")
            f = rec["frames"]
            assert f["time"][0] == game.time[k]
            np.testing.assert_array_equal(f["pos"][0], game.pos[k])
            np.testing.assert_array_equal(f["ball"][0], game.ball[k])
            np.testing.assert_array_equal(f["counters"][0], game.counters[k])
            np.testing.assert_array_equal(f["stamina"][0], game.stamina[k])
        assert parse_show(mon.rstrip("\x00"))["pm"] == 3
        assert parse_show(mon.rstrip("\x00"))["tm"] == ("Alpha", None, 2, 5)
        assert parse_show(line)["pm"] == -1 and parse_show(line)["tm"] is None


def test_parse_show_rejects_garbage():
    with pytest.raises(LogError):
        parse_show("(show 12 (pm 3) garbage)")
    with pytest.raises(LogError):
        parse_show("(shove 12)")


def test_live_game_equals_the_log(shared_logs):
    path = shared_logs / LOG11
    game = read_game(path, cache=False)
    live = LiveGame()
    text = gzip.open(path, "rt").read().split("\n")
    n_show = 0
    for line in text[1:]:
        if not line:
            continue
        kind = live.feed(line, arrival=float(n_show))
        n_show += kind == "show"
        if n_show >= 1500:
            break
    assert live.n == 1500
    assert live.team_names == game.team_names
    assert len(live.player_types) == len(game.player_types)
    np.testing.assert_array_equal(live.cycle, game.time[:1500])
    np.testing.assert_array_equal(live.arrays["playmode"][:1500], game.playmode[:1500])
    np.testing.assert_array_equal(live.arrays["score"][:1500], game.score[:1500])
    g = live.game(0, 1500)                       # step-indexed, events by the reader's code
    np.testing.assert_array_equal(g.time, np.arange(1500))
    np.testing.assert_array_equal(g.pos, game.pos[:1500])
    want = game.kicks[game.kicks["frame"] < 1500]
    np.testing.assert_array_equal(g.kicks["frame"], want["frame"])
    np.testing.assert_array_equal(g.kicks["slot"], want["slot"])
    np.testing.assert_array_equal(g.kicks["time"], want["frame"])
    # a slice starts its own counter baseline: the kicks inside it are the log's
    part = live.game(1000, 1500)
    inside = want[want["frame"] > 1000]
    np.testing.assert_array_equal(part.kicks["frame"] + 1000, inside["frame"])
    # the clock going back is a new game
    live.feed(_show_lines(path)[0])
    assert live.n == 1 and live.resets == 1


def test_split_messages_and_addresses():
    assert split_messages(b"(show 1)\x00") == ["(show 1)"]
    assert split_messages(b"(a)\n(b)\x00\x00") == ["(a)", "(b)"]
    assert parse_address("localhost") == ("localhost", 6000)
    assert parse_address("10.0.0.2:6010") == ("10.0.0.2", 6010)
    with pytest.raises(StimuliError):
        parse_address("host:port")
    with pytest.raises(StimuliError):
        parse_address("host:70000")


def _collect(client, live, seconds, shows=None):
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        for t, rec in client.poll(0.05):
            live.feed(rec, t)
        if shows is not None and live.n >= shows:
            break


def test_monitor_client_against_the_replay_server(shared_logs):
    path = shared_logs / LOG11
    game = read_game(path)
    start = 2000
    first = int(np.searchsorted(game.time, start))
    with ReplayServer(path, port=0, speed=4.0, start_cycle=start) as srv:
        srv.start(max_seconds=30)
        client = MonitorClient("127.0.0.1", srv.port, version=5)
        live = LiveGame()
        _collect(client, live, 10.0, shows=40)
        assert live.n >= 40
        # the server answered from its own socket, not the monitor port
        assert client.server is not None and client.server[1] != srv.port
        assert client.handshakes == 1
        assert live.server_param.get("goal_width") == game.server_param["goal_width"]
        assert len(live.player_types) == len(game.player_types)
        assert live.team_names == game.team_names
        n = live.n
        np.testing.assert_array_equal(live.cycle[:n], game.time[first:first + n])
        np.testing.assert_array_equal(live.arrays["pos"][:n], game.pos[first:first + n])
        np.testing.assert_array_equal(live.arrays["playmode"][:n], game.playmode[first:first + n])
        np.testing.assert_array_equal(live.arrays["score"][:n], game.score[first:first + n])
        # paced: 10 steps per second times the speed
        gaps = np.diff(live.arrival[:n])
        assert 0.5 * 0.025 < np.median(gaps) < 2 * 0.025
        client.close()                       # (dispbye): the server forgets the client
        t_end = time.monotonic() + 5
        while srv.clients and time.monotonic() < t_end:
            time.sleep(0.05)
        assert not srv.clients


def test_monitor_client_keepalive_reconnects(shared_logs):
    path = shared_logs / LOG11
    client = MonitorClient("127.0.0.1", 1, keepalive=0.3)   # nothing listens there
    client.poll(0.05)
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end and client.handshakes < 3:
        client.poll(0.05)
    assert client.handshakes >= 3          # handshake again while the server stays silent
    client.close()
    # a server that appears later is found by the keep-alive handshake
    with ReplayServer(path, port=0, speed=4.0, start_cycle=100) as srv:
        client = MonitorClient("127.0.0.1", srv.port, keepalive=0.3)
        srv.start(max_seconds=20)
        live = LiveGame()
        _collect(client, live, 8.0, shows=5)
        assert live.n >= 5
        client.close()


def test_replay_server_rejects_bad_input(tmp_path, shared_logs):
    with pytest.raises(LogError):
        ReplayServer(tmp_path / "missing.rcg", port=0)
    bad = tmp_path / "bad.rcg"
    bad.write_bytes(b"[{\"json\": 1}]")
    with pytest.raises(LogError):
        ReplayServer(bad, port=0)
    with pytest.raises(StimuliError):
        ReplayServer(shared_logs / LOG11, port=0, speed=0)


def test_vrc_view_serve_log(shared_logs):
    """`vrc view --serve-log LOG --port P`: a monitor gets the log's shows over UDP."""
    import os
    import socket
    import subprocess
    import sys

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "vrc", "view", "--serve-log",
                             str(shared_logs / LOG11), "--port", str(port), "--speed", "4",
                             "--start", "500", "--seconds", "30"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ})
    try:
        client = MonitorClient("127.0.0.1", port, keepalive=0.5)
        live = LiveGame()
        _collect(client, live, 20.0, shows=10)
        client.close()
        assert live.n >= 10 and live.cycle[0] >= 500
        assert live.team_names == read_game(shared_logs / LOG11).team_names
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=20)
    assert "serving" in err
