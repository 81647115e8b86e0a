"""The viewer's overlay laid out: which texts go where in the top band, the badge under it and
the status line (pure: texts, fonts and widths in, ``[(text, x, rgb)]`` out; no GL).

Nothing overlaps and nothing runs past the window's edge, at any width: the top band holds the
left team's name, the score (centred), the right team's name and the game clock with cycle and
play mode; what does not fit there (the play mode, the cycle) moves to the badge under the band
at the right, which also holds the flags (``PAUSED``, the speed, ``12.3 s behind the server``).
A name too long for its room is shortened with an ellipsis. The status line's parts are given
up by rank when the line is too long; the last ones are shortened with an ellipsis.
"""
from __future__ import annotations

from stimuli.game import PLAYMODES

#: Margin at the window's edges and the gap between texts (px).
MARGIN, GAP = 14, 24
#: Between the items of the clock text and of the badge.
SEP = "   "
STATUS_SEP = " | "
ELLIPSIS = "\u2026"
WHITE = (240, 240, 240)


def shorten(font, text: str, width: float) -> str:
    """``text``, or its longest start that fits ``width`` px with an ellipsis ('' if none)."""
    if font.getlength(text) <= width:
        return text
    lo, hi = 0, len(text)
    while lo < hi:                       # the longest prefix that fits with the ellipsis
        mid = (lo + hi + 1) // 2
        if font.getlength(text[:mid].rstrip() + ELLIPSIS) <= width:
            lo = mid
        else:
            hi = mid - 1
    return text[:lo].rstrip() + ELLIPSIS if lo else ""


def flags(rec) -> list[str]:
    """PAUSED, the playback speed (logs) and the backlog behind a fast server (live)."""
    out = []
    if rec["paused"]:
        out.append("PAUSED")
    if not rec["live"] and abs(float(rec["speed"]) - 1.0) > 1e-3:
        out.append(f"x{float(rec['speed']):g}")
    if rec["live"] and float(rec["behind_s"]) >= 0.5:
        out.append(f"{float(rec['behind_s']):.1f} s behind the server")
    return out


def _clock_items(rec) -> tuple[str, str, str]:
    """Game clock, cycle and play mode of the record ('' without a picture)."""
    if rec["step"] < 0:                  # nothing shown yet: the fields are not a game's
        return "", "", ""
    cyc = int(rec["cycle"])
    mins, secs = divmod(cyc // 10, 60)
    k = int(rec["playmode"])
    mode = PLAYMODES[k] if 0 <= k < len(PLAYMODES) else "?"
    return f"{mins:02d}:{secs:02d}", str(cyc), mode.replace("_", " ")


def top_band(rec, width: int, font, colours) -> tuple[list, list[str]]:
    """The top band's texts ``[(text, x, rgb)]`` and what goes to the badge under it.

    ``colours``: the (left, right) team colours.
    """
    names = [t.decode(errors="replace") for t in rec["teams"]]
    clock, cycle, mode = _clock_items(rec)
    if rec["step"] < 0 and not any(names):
        return [], flags(rec)
    names = [n or "?" for n in names]
    score = f"{int(rec['score'][0])} : {int(rec['score'][1])}"
    sw = font.getlength(score)
    x_score = (width - sw) / 2
    left = shorten(font, names[0], x_score - GAP - MARGIN)
    x_right = x_score + sw + GAP
    room = width - MARGIN - x_right                 # for the right name and the clock
    name_w = font.getlength(names[1])
    # the clock's text, longest first; what is left out goes to the badge
    long_cycle = f"cycle {cycle}" if cycle else ""
    tries = [([clock, long_cycle, mode], []), ([clock, cycle, mode], []),
             ([clock, mode], [long_cycle]), ([clock], [mode, long_cycle])]
    for items, moved in tries:
        info = SEP.join(i for i in items if i)
        if name_w + (GAP + font.getlength(info) if info else 0) <= room:
            break
    right = shorten(font, names[1], room - (GAP + font.getlength(info) if info else 0))
    parts = [(left, MARGIN, colours[0]), (score, x_score, WHITE), (right, x_right, colours[1])]
    if info:
        parts.append((info, width - MARGIN - font.getlength(info), WHITE))
    badge = [m for m in moved if m] + flags(rec)
    return [(t, int(round(x)), rgb) for t, x, rgb in parts if t], badge


def badge(items: list[str], width: int, font, rgb=WHITE) -> list:
    """The badge's text, right-aligned; the first items are shortened if it is too long."""
    if not items:
        return []
    text = SEP.join(items)
    room = width - 2 * MARGIN
    if font.getlength(text) > room:
        text = shorten(font, text, room)
    return [(text, int(width - MARGIN - font.getlength(text)), rgb)] if text else []


def status_line(parts: list[tuple[int, str]], width: int, font, x: int = 8) -> str:
    """The status line from ``[(rank, text)]`` in their order: while it is too long, the parts
    of the highest rank go; those of rank 0 and 1 (the state, a message) stay and are
    shortened with an ellipsis instead."""
    parts = [p for p in parts if p[1]]
    room = width - 2 * x

    def line(ps):
        return STATUS_SEP.join(t for _, t in ps)

    while len(parts) > 1 and font.getlength(line(parts)) > room:
        worst = max(r for r, _ in parts)
        if worst <= 1:
            break
        parts = [p for p in parts if p[0] != worst]
    if len(parts) > 1 and font.getlength(line(parts)) > room:
        head = line(parts[:-1]) + STATUS_SEP
        rest = room - font.getlength(head)
        tail = shorten(font, parts[-1][1], rest) if rest >= font.getlength("MMMMMM") else ""
        return head + tail if tail else shorten(font, line(parts[:-1]), room)
    return shorten(font, line(parts), room)


def boxes(parts, font, height: int) -> list[tuple[str, tuple[float, float, float, float]]]:
    """Each text's ink box (x0, y0, x1, y1) in its strip, as :class:`TextStrip` draws it
    (anchor left-middle at ``(x, height // 2)``)."""
    out = []
    for text, x, _ in parts:
        l, t, r, b = font.getbbox(text, anchor="lm")
        out.append((text, (x + l, height // 2 + t, x + r, height // 2 + b)))
    return out
