"""Every state the live viewer's overlay can be in, as record fields (for the layout tests and
for screenshots of each state).

A state is a dict of fields of :data:`stimuli.live.animator.STATE_DTYPE` laid over a real
record (one drawn from a log, with 22 players). ``python tests/viewer_states.py OUT`` saves a
screenshot of every state at 1280x720 and 1024x576 (it needs an X display or Xvfb).
"""
from __future__ import annotations

import sys
from pathlib import Path

from stimuli.game import PLAYMODE_INDEX
from stimuli.live import connection as C

LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"
SIZES = ((1280, 720), (1024, 576))
#: rcssserver takes team names of up to 15 characters; the record holds 32 bytes.
LONG_NAMES = ("WWWWWWWWWWWWWWW", "MMMMMMMMMMMMMMM")
LONGEST_MODE = max((m for m in PLAYMODE_INDEX if m != "null"), key=len)
DAMAGED = ("skipped damaged message: live feed, line 1: a show message must hold exactly "
           "one show record")[:96]

_LIVE = {"live": 1, "playing": 0, "input_hz": 10.0, "anim_hz": 20.0, "anim_ms": 12.0, "speed": 1.0}
#: a record without a picture, as the animation process publishes it before any frame
_NOPIC = {"step": -1, "cycle": 0, "playmode": 0, "score": [0, 0], "present": 0}
_LOG = {"live": 0, "state": C.LOG, "state_text": b"", "input_hz": 10.0, "anim_hz": 20.0,
        "anim_ms": 9.0, "speed": 1.0}

#: name -> record fields. 'step': -1 is a record without a picture (nothing to draw yet).
STATES = {
    "log": dict(_LOG),
    "log paused": {**_LOG, "paused": 1, "input_hz": 0.0},
    "log x8": {**_LOG, "speed": 8.0, "input_hz": 80.0},
    "log x0.25 paused": {**_LOG, "speed": 0.25, "paused": 1, "input_hz": 0.0},
    "end of the log": {**_LOG, "state_text": b"end of the log", "input_hz": 0.0},
    "connecting": {**_LIVE, **_NOPIC, "teams": [b"", b""], "state": C.CONNECTING,
                   "state_text": b"connecting to 127.0.0.1:6000", "input_hz": 0.0,
                   "anim_hz": 0.0},
    "waiting for players": {**_LIVE, **_NOPIC, "state": C.WAITING,
                            "state_text": b"waiting for players", "anim_hz": 0.0},
    "live": {**_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live"},
    "live paused": {**_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live", "paused": 1},
    "behind the server": {**_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live", "behind_s": 123.4,
                          "input_hz": 190.0},
    "behind the server, paused": {**_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live",
                                  "behind_s": 1234.5, "input_hz": 190.0, "paused": 1},
    "server silent": {**_LIVE, "state": C.SILENT, "state_text": b"server silent for 12 s",
                      "input_hz": 0.0, "anim_hz": 0.0},
    "game over": {**_LIVE, "state": C.GAME_OVER, "playmode": PLAYMODE_INDEX["time_over"],
                  "state_text": b"game over: HELIOS_A 1 : 4 HELIOS_B"},
    "game over, server gone": {
        **_LIVE, "state": C.GAME_OVER, "playmode": PLAYMODE_INDEX["time_over"],
        "input_hz": 0.0, "anim_hz": 0.0,
        "state_text": b"game over: HELIOS_A 1 : 4 HELIOS_B (server silent for 1234 s)"},
    "reconnected": {**_LIVE, "playing": 1, "state": C.RECONNECTED, "state_text": b"reconnected"},
    "restart, waiting for players": {
        **_LIVE, **_NOPIC, "state": C.RECONNECTED, "anim_hz": 0.0,
        "state_text": b"reconnected: a new game - waiting for players"},
    "restart": {**_LIVE, "playing": 1, "state": C.RECONNECTED, "state_text": b"reconnected: a new game"},
    "restart, behind the server, damaged message": {
        **_LIVE, "state": C.RECONNECTED, "behind_s": 65.0, "input_hz": 190.0,
        "state_text": b"reconnected: a new game - waiting for players",
        "message": DAMAGED.encode()},
    "live, seek refused": {**_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live",
                           "message": b"seek is not possible on a live game"},
    # the worst cases: the longest team names, play mode and texts at once
    "long names, behind, paused": {
        **_LIVE, "playing": 1, "state": C.LIVE, "state_text": b"live", "behind_s": 1234.5,
        "paused": 1,
        "teams": [n.encode() for n in LONG_NAMES], "score": [12, 13], "cycle": 5999,
        "playmode": PLAYMODE_INDEX[LONGEST_MODE], "input_hz": 190.0},
    "long names, log x0.25 paused": {
        **_LOG, "speed": 0.25, "paused": 1, "teams": [n.encode() for n in LONG_NAMES],
        "score": [12, 13], "cycle": 5999, "playmode": PLAYMODE_INDEX[LONGEST_MODE]},
    "32-byte names, game over, server gone": {
        **_LIVE, "state": C.GAME_OVER, "playmode": PLAYMODE_INDEX["time_over"],
        "teams": [b"W" * 32, b"M" * 32], "score": [12, 13], "input_hz": 0.0,
        "state_text": (b"game over: " + b"W" * 15 + b" 12 : 13 " + b"M" * 15
                       + b" (server silent for 1234 s)")[:80],
        "message": DAMAGED.encode()},
}
#: States in which the status line may show a delay (the game is live).
LIVE_STATES = {"live", "live paused", "behind the server", "behind the server, paused",
               "reconnected", "restart", "live, seek refused", "long names, behind, paused"}


def record(base, fields: dict):
    """``base`` (a real record) with ``fields`` laid over it."""
    rec = base.copy()
    for k, v in fields.items():
        if k in rec.dtype.names:         # (a field an older record lacks is left out)
            rec[k] = v
    return rec


def show(viewer, rec):
    """Draw ``rec`` in ``viewer`` now (as if the animation process had published it)."""
    seq = viewer.seq + 1
    read = viewer.buffer.read
    viewer.buffer.read = lambda timeout=1.0: (seq, rec.copy())
    try:
        viewer._status_drawn = 0.0            # the status line is redrawn at once
        viewer.draw()
    finally:
        viewer.buffer.read = read


def show_state(viewer, rec, delay: float = 0.35):
    """Draw ``rec`` as the viewer shows it once the state has lasted a while: its steps'
    delays measured (``delay`` s each); the viewer decides whether to show them."""
    show(viewer, rec)
    viewer.delays[:] = [delay] * 50
    viewer.live_delays = [delay] * 50
    show(viewer, rec)


def main(out: Path, logs: Path):
    from stimuli.live.viewer import Viewer
    from stimuli.xdisplay import x_display

    out.mkdir(parents=True, exist_ok=True)
    with x_display(1280, 720):
        for size in SIZES:
            with Viewer({"log": str(logs / LOG11), "start": 2000}, size=size,
                        camera="broadcast", sound=False, notice=lambda m: None,
                        adaptive=False) as v:
                v.run(frames=10, continuous=True)
                base = v.record.copy()
                for name, fields in STATES.items():
                    show_state(v, record(base, fields))
                    slug = name.replace(",", "").replace(" ", "_")
                    v.screenshot(out / f"{size[0]}x{size[1]}_{slug}.png")
                v.show_help = True
                show(v, record(base, STATES["log"]))
                v.screenshot(out / f"{size[0]}x{size[1]}_help.png")


if __name__ == "__main__":
    root = Path(__file__).resolve().parents[1]
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else root.parent / "shared" / "logs")
