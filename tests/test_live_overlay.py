"""The overlay's layout on its own (stimuli/live/overlay.py): no window, the viewer's fonts;
every state of tests/viewer_states.py at both sizes, and the shortening rules."""
from __future__ import annotations

import numpy as np
import pytest

import viewer_states as vs
from stimuli.live import overlay as O
from stimuli.live.animator import STATE_DTYPE
from stimuli.live.viewer import _font

TOP, BADGE, STATUS = _font(20), _font(15), _font(13)
COLOURS = ((120, 160, 230), (240, 190, 110))


def base_record():
    rec = np.zeros((), STATE_DTYPE)
    rec["step"], rec["cycle"], rec["playmode"] = 10, 2016, 2
    rec["teams"] = [b"HELIOS_A", b"HELIOS_B"]
    rec["score"] = [1, 3]
    rec["present"][:22] = 1
    return rec


@pytest.mark.parametrize("width", [w for w, _ in vs.SIZES])
@pytest.mark.parametrize("name", list(vs.STATES))
def test_each_state_fits(name, width):
    rec = vs.record(base_record(), vs.STATES[name])
    parts, moved = O.top_band(rec, width, TOP, COLOURS)
    badge = O.badge(moved, width, BADGE)
    for strip, font, height in ((parts, TOP, 40), (badge, BADGE, 24)):
        boxes = [b for _, b in O.boxes(strip, font, height)]
        for x0, y0, x1, y1 in boxes:
            assert 0 <= x0 and x1 <= width and 0 <= y0 and y1 <= height, (name, strip)
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                assert a[2] + O.GAP // 2 <= b[0] or b[2] + O.GAP // 2 <= a[0], (name, strip)
    every = " ".join(t for t, _, _ in parts + badge)
    for flag in O.flags(rec):
        assert flag in every, (name, every)
    if rec["step"] >= 0:                 # the play mode: in the band or in the badge
        assert O._clock_items(rec)[2] in every, (name, every)


def test_shorten():
    assert O.shorten(TOP, "HELIOS_A", 500) == "HELIOS_A"
    short = O.shorten(TOP, "W" * 32, 200)
    assert short.endswith(O.ELLIPSIS) and TOP.getlength(short) <= 200
    assert TOP.getlength(short[:-1] + "W" + O.ELLIPSIS) > 200       # the longest that fits
    assert O.shorten(TOP, "WWW", 5) == ""


def test_the_status_line_gives_up_parts_by_rank():
    parts = [(0, "live"), (4, "input 10.0 Hz"), (2, "render 30.0 fps 4x MSAA"),
             (3, "delay 0.35 s"), (1, "seek is not possible on a live game"), (9, "no sound")]
    full = O.status_line(parts, 2000, STATUS)
    assert full == " | ".join(t for _, t in parts)
    room = STATUS.getlength("live | render 30.0 fps 4x MSAA | seek is not possible on a live game")
    line = O.status_line(parts, int(room) + 16 + 5, STATUS)
    assert line == "live | render 30.0 fps 4x MSAA | seek is not possible on a live game"
    # too narrow even for the state and the message: the message is shortened, then the state
    line = O.status_line(parts, 300, STATUS)
    assert line.startswith("live | seek is not") and line.endswith(O.ELLIPSIS)
    assert STATUS.getlength(line) <= 300 - 16
    line = O.status_line([(0, "game over: " + "W" * 60)], 300, STATUS)
    assert line.startswith("game over: W") and STATUS.getlength(line) <= 300 - 16


def test_what_does_not_fit_the_band_goes_to_the_badge():
    rec = vs.record(base_record(), vs.STATES["long names, behind, paused"])
    parts, moved = O.top_band(rec, 1024, TOP, COLOURS)
    texts = [t for t, _, _ in parts]
    assert texts[0] == vs.LONG_NAMES[0] and texts[2] == vs.LONG_NAMES[1]   # whole
    assert texts[3] == "09:59"
    assert moved[:2] == [vs.LONGEST_MODE.replace("_", " "), "cycle 5999"]
    assert moved[2:] == ["PAUSED", "1234.5 s behind the server"]
    # without a picture yet: no clock, cycle or play mode of a game not begun
    rec = vs.record(base_record(), vs.STATES["restart, waiting for players"])
    parts, moved = O.top_band(rec, 1280, TOP, COLOURS)
    assert [t for t, _, _ in parts] == ["HELIOS_A", "0 : 0", "HELIOS_B"] and moved == []
