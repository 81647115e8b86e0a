"""Inject keyboard and mouse events into a real PsychoPy window (for the simulated participant).

The events go through the pyglet window's own event dispatch (``dispatch_event``), i.e. into the
very handlers PsychoPy installed on the window (``on_key_press``, ``on_text``, ``on_mouse_press``,
...); the pointer is moved with ``set_mouse_position`` (an X pointer warp) and its position
set where pyglet's motion handler keeps it. So ``event.getKeys``,
``event.Mouse``, ``visual.Slider`` and ``visual.TextBox2`` see exactly what a participant's key
presses and clicks would give them; nothing in the session code knows it is simulated.
"""
from __future__ import annotations

import importlib

import pyglet

_KEY_NAMES = {"space": "SPACE", "return": "RETURN", "escape": "ESCAPE", "left": "LEFT",
              "right": "RIGHT", "up": "UP", "down": "DOWN"}


def _mouse():
    # pyglet.window is a lazy proxy that does not expose submodules it has not imported yet
    return importlib.import_module("pyglet.window.mouse")


def _handle(win):
    return win.winHandle


def key(win, name: str) -> None:
    """Press and release one key, by PsychoPy's key name ('a', 'space', 'return', 'left', ...)."""
    sym = getattr(pyglet.window.key, _KEY_NAMES.get(name, name.upper()))
    h = _handle(win)
    h.dispatch_event("on_key_press", sym, 0)
    h.dispatch_event("on_key_release", sym, 0)


def text(win, chars: str) -> None:
    """Typed characters (what pyglet's ``on_text`` delivers to an editable TextBox2)."""
    h = _handle(win)
    for ch in chars:
        h.dispatch_event("on_text", ch)


def to_pixels(win, pos) -> tuple[int, int]:
    """Window position in 'height' units (centre origin) -> pyglet pixels (bottom-left origin)."""
    w, hgt = win.size
    return int(round(pos[0] * hgt + w / 2)), int(round(pos[1] * hgt + hgt / 2))


def move(win, pos) -> tuple[int, int]:
    """Move the pointer to ``pos`` ('height' units); returns the pixel position."""
    x, y = to_pixels(win, pos)
    h = _handle(win)
    dx, dy = x - getattr(h, "_mouse_x", 0), y - getattr(h, "_mouse_y", 0)
    try:
        h.set_mouse_position(x, y)      # the real pointer (an X warp): later X motion events agree
    except Exception:  # some platforms refuse pointer warps; the handlers below still see it
        pass
    # pyglet updates these when the X server reports the warp; set them now so the next frame
    # already sees the new position (PsychoPy's Mouse.getPos reads them).
    h._mouse_x, h._mouse_y = x, y
    h._mouse_in_window = True
    h.dispatch_event("on_mouse_motion", x, y, dx, dy)
    return x, y


def press(win, button: str = "left") -> None:
    h = _handle(win)
    b = getattr(_mouse(), button.upper())
    h.dispatch_event("on_mouse_press", h._mouse_x, h._mouse_y, b, 0)


def release(win, button: str = "left") -> None:
    h = _handle(win)
    b = getattr(_mouse(), button.upper())
    h.dispatch_event("on_mouse_release", h._mouse_x, h._mouse_y, b, 0)
