"""The connection state machine on its own: every state, its text, and that a message goes
when its cause is gone."""
from __future__ import annotations

from stimuli.game import PLAYMODE_INDEX
from stimuli.live import connection as C

PLAY, BKO, OVER = (PLAYMODE_INDEX[m] for m in ("play_on", "before_kick_off", "time_over"))
TEAMS = ("Alpha", "Beta")


def test_a_whole_life():
    s = C.ConnectionState("127.0.0.1:6000", silent_s=1.0, reconnected_s=3.0)
    seen = []

    def up(t, **kw):
        kw = {"last_rx": t, "players": 22, "playmode": PLAY, "score": (1, 2), "teams": TEAMS,
              "resets": 0, **kw}
        if s.update(t, **kw):
            seen.append(s.state)
        return s.text

    assert up(0.0, last_rx=0.0) == "connecting to 127.0.0.1:6000" and s.state == C.CONNECTING
    assert up(1.0, players=0, playmode=BKO) == "waiting for players"
    assert up(1.1, players=0, playmode=BKO) == "waiting for players"   # no change, no event
    assert up(2.0, playmode=BKO) == "live"                # the message went with its cause
    assert up(3.0) == "live"
    assert up(5.5, last_rx=3.0) == "server silent for 2 s"
    assert up(7.5, last_rx=3.0) == "server silent for 4 s"   # the count goes on, same state
    assert up(8.0) == "reconnected" and s.state == C.RECONNECTED
    assert up(10.9) == "reconnected"
    assert up(11.1) == "live"                              # shown 3 s, then gone
    assert up(12.0, playmode=OVER) == "game over: Alpha 1 : 2 Beta"
    assert up(14.0, last_rx=12.0, playmode=OVER) == \
        "game over: Alpha 1 : 2 Beta (server silent for 2 s)"
    assert s.state == C.GAME_OVER
    # the server restarts: a new game (its clock went back), no players yet
    assert up(20.0, players=0, playmode=BKO, resets=1, score=(0, 0)) == \
        "reconnected: a new game - waiting for players"
    assert up(21.0, playmode=BKO, resets=1, score=(0, 0)) == "reconnected: a new game"
    assert up(23.5, resets=1, score=(0, 0)) == "live"
    assert [C.NAMES[x] for x in seen] == [
        "waiting for players", "live", "server silent", "reconnected", "live", "game over",
        "reconnected", "live"]
    assert s.changes == len(seen)


def test_silence_before_any_game_and_unknown_teams():
    s = C.ConnectionState("h:1")
    s.update(1.0, last_rx=0.5, players=0, playmode=BKO)
    assert s.state == C.WAITING
    s.update(5.0, last_rx=0.5, players=0, playmode=BKO)
    assert s.state == C.SILENT and s.text == "server silent for 4 s"
    s.update(6.0, last_rx=6.0, players=2, playmode=OVER, score=(3, 0), teams=(None, None))
    assert s.state == C.GAME_OVER and s.text == "game over: ? 3 : 0 ?"
