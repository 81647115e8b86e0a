"""Text game logs ULG4, ULG5 and ULG6: one S-expression per line.

Show lines are validated with one full-line regular expression and their numbers extracted in
chunks with ``findall``, so the heavy lifting happens in C; Python only loops over lines.
Optional fields (pointto arm, ``(fp ...)``, ``(f ...)``, stamina capacity) are matched by tag,
never by position.
"""
from __future__ import annotations

import re
import warnings

import numpy as np

from stimuli.errors import LogError
from stimuli.game import PLAYMODE_INDEX, empty_frames

def _player_pattern(o: str, n: str) -> str:
    """One player entry; ``o`` opens a group ('(' captures, '(?:' only validates), ``n`` is a number."""
    return (
        rf" \(\({o}l|r) {o}\d+)\) {o}\d+) {o}0x[0-9a-fA-F]+|\d+)"
        rf" {n} {n} {n} {n} {n} {n}(?: {n} {n})?"
        rf" \(v {o}[hl]) {n}\)(?: \(fp {n} {n}\))?"
        rf" \(s {n} {n} {n}(?: {n})?\)(?: \(f {o}l|r) {o}\d+)\))?"
        rf" \(c {o}(?:\d+ )*\d+)\)\)"
    )


# Strict numbers for error location; a looser token class for the fast pass (its values are
# checked when converted, so a garbled number still ends in a clean error).
NUM = r"(-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|-?nan|-?inf)"
_LOOSE = r"([-\d.eE+naif]+)"
PLAYER_RE = re.compile(_player_pattern("(", NUM))
FAST_RE = re.compile("(" + _player_pattern("(", _LOOSE) + ")")
SHOW_HEAD_RE = re.compile(r"\(show (\d+) \(\(b\) {n} {n} {n} {n}\)".format(n=NUM))
PLAYMODE_RE = re.compile(r"\(playmode (\d+) ([a-z_]+)\)\s*")
TEAM_RE = re.compile(r"\(team (\d+) (\S+) (\S+) (\d+) (\d+)(?: \d+ \d+)?\)\s*")
MSG_RE = re.compile(r'\(msg (\d+) (\d+) "(.*)"\)\s*')
PARAM_ITEM_RE = re.compile(r"\((\w+) ([^()]*)\)")

# group indices in PLAYER_RE
G_SIDE, G_UNUM, G_TYPE, G_STATE, G_X, G_Y, G_VX, G_VY, G_BODY, G_NECK, G_PX, G_PY, G_VQ, G_VW, \
    G_FPD, G_FPA, G_S1, G_S2, G_S3, G_S4, G_FSIDE, G_FUNUM, G_C = range(23)

CHUNK = 512  # show lines converted to arrays at a time: bounds the memory of the strings


def _value(text: str):
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1]
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def parse_params(line: str) -> dict:
    """``(server_param (name value)...)`` -> dict of typed values."""
    inner = line[line.index(" ") + 1:] if " " in line else ""
    return {k: _value(v) for k, v in PARAM_ITEM_RE.findall(inner)}


def _to_numbers(strings, dtype, path, where):
    """Strings to numbers in one C call; on failure find the bad string for the message."""
    joined = " ".join(strings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = np.fromstring(joined, dtype=dtype, sep=" ") if joined else np.zeros(0, dtype)
    if out.size != len(strings):
        for k, s in enumerate(strings):
            try:
                float(s)
            except ValueError:
                raise LogError(path, f"{s!r} is not a number", line=where(k)) from None
        raise LogError(path, "numbers could not be read", line=where(0))
    return out


def _optional(strings):
    """An optional field's strings, '' (absent) as 'nan'."""
    return ["nan" if not s else s for s in strings]


def _locate_show_error(line: str) -> tuple[int, str]:
    """Column (1-based) and expectation for a show line that failed validation."""
    head = SHOW_HEAD_RE.match(line)
    if not head:
        return 1, "expected '(show TIME ((b) X Y VX VY) ...)'"
    pos = head.end()
    for m in PLAYER_RE.finditer(line, pos):
        if m.start() != pos:
            break
        pos = m.end()
    if line[pos:].strip() == ")":
        return pos + 1, "unexpected end of show line"
    if line[pos:].rstrip() == "":
        return pos + 1, "line ends early (cut): expected a player entry or ')'"
    return pos + 1, ("garbled player entry: expected '((side unum) type state x y vx vy body neck "
                     "[px py] (v h|l width) [(fp d a)] (s ...) [(f side unum)] (c counts))'")


class _ShowChunks:
    """Collects show lines (with the play mode and score in force) and converts them to arrays
    chunk by chunk. A chunk that fails validation is re-read line by line, so an error names
    its line, and ``lenient`` can drop just the damaged lines."""

    def __init__(self, path, version, lenient, last_line):
        self.path = path
        self.ncount = 12 if version == "ULG6" else 11
        self.lenient = lenient
        self.last_line = last_line
        self.skipped = 0
        self.lines: list[str] = []
        self.line_numbers: list[int] = []
        self.modes: list[int] = []
        self.scores: list[tuple] = []
        self.parts: list[dict] = []

    def add(self, line: str, lineno: int, mode: int, score: tuple):
        self.lines.append(line)
        self.line_numbers.append(lineno)
        self.modes.append(mode)
        self.scores.append(score)
        if len(self.lines) >= CHUNK:
            self.flush()

    def flush(self):
        if not self.lines:
            return
        batch = (self.lines, self.line_numbers, self.modes, self.scores)
        self.lines, self.line_numbers, self.modes, self.scores = [], [], [], []
        self._convert_or_split(batch)

    def _convert_or_split(self, batch):
        """Convert ``batch``; where it fails, the lines before the line its error names (in
        one conversion: an earlier bad line is found the same way), that line alone, and the
        lines after it. The first bad line (or, ``lenient``, every bad line) is found in a few
        conversions of the chunk instead of one conversion per line, and its message is that
        of the line alone."""
        while batch[0]:
            try:
                self.parts.append(self._convert(*batch))
                return
            except LogError as exc:
                if len(batch[0]) == 1:
                    if self.lenient:
                        self.skipped += 1
                        return
                    if batch[1][0] == self.last_line:
                        raise LogError(self.path, "the last line is cut (the log is truncated); "
                                       "use --lenient to read everything before it",
                                       line=exc.line) from None
                    raise
                k = batch[1].index(exc.line) if exc.line in batch[1] else 0
            self._convert_or_split(tuple(b[:k] for b in batch))
            self._convert_or_split(tuple(b[k:k + 1] for b in batch))
            batch = tuple(b[k + 1:] for b in batch)

    def _convert(self, lines, numbers, modes, scores) -> dict:
        """One chunk of show lines as frame arrays.

        Parameters
        ----------
        lines, numbers, modes, scores
            The show lines, their line numbers, and the play mode and score in force at each.

        Returns
        -------
        dict
            :func:`stimuli.game.empty_frames` of ``len(lines)``, filled.

        Raises
        ------
        LogError
            A line of the chunk is garbled, naming the first bad line (and column).
        """
        n = len(lines)
        heads = [SHOW_HEAD_RE.match(line) for line in lines]
        for line, head, lineno in zip(lines, heads, numbers):
            if head is None:
                col, what = _locate_show_error(line)
                raise LogError(self.path, what, line=lineno, column=col)
        rows = FAST_RE.findall("\n".join(lines))
        counts = self._check_entries(lines, heads, rows, numbers)
        frame_of_row = np.repeat(np.arange(n), counts)
        where = lambda k: numbers[int(frame_of_row[k % max(len(rows), 1)])] if rows else numbers[0]  # noqa: E731
        part = empty_frames(n)
        part["time"][:] = [int(h.group(1)) for h in heads]
        part["ball"][:] = _to_numbers([x for h in heads for x in h.groups()[1:]], np.float32,
                                      self.path, lambda k: numbers[k // 4]).reshape(n, 4)
        if rows:
            self._fill_players(part, list(zip(*rows))[1:], frame_of_row, where)
        part["playmode"][:] = modes
        part["score"][:] = np.array(scores, np.int16).reshape(n, 2)
        return part

    def _check_entries(self, lines, heads, rows, numbers) -> np.ndarray:
        """Check that the player entries found cover every line; the entries per line.

        Validates without a second regex pass: the matched entries of a line plus its head
        and closing parenthesis must cover the whole line, and there must be as many entries
        as the line opens.

        Parameters
        ----------
        lines, heads, rows, numbers
            The chunk's lines, their head matches, the entries :data:`FAST_RE` found in the
            whole chunk, and the line numbers.

        Returns
        -------
        numpy.ndarray
            (n,) int64 player entries per line.

        Raises
        ------
        LogError
            The first line not covered, with what is wrong there.
        """
        counts = np.array([line.count(" ((") - 1 for line in lines], np.int64)
        lens = np.fromiter(map(len, (r[0] for r in rows)), np.int64, len(rows))
        if len(rows) == int(counts.sum()):
            offsets = np.concatenate([[0], np.cumsum(counts)])
            covered = np.add.reduceat(np.append(lens, 0), offsets[:-1]) * (counts > 0)
            expected = np.array([len(line.rstrip()) - h.end() - 1 for line, h in zip(lines, heads)])
            bad = np.flatnonzero(covered != expected)
        else:
            bad = np.arange(len(lines))
        if bad.size:
            for i in bad:
                col, what = _locate_show_error(lines[i].rstrip())
                if what != "unexpected end of show line" or not lines[i].rstrip().endswith(")"):
                    raise LogError(self.path, what, line=numbers[i], column=col)
            raise LogError(self.path, "garbled show line", line=numbers[int(bad[0])])
        return counts

    def _fill_players(self, part: dict, cols: list, fr: np.ndarray, where) -> None:
        """Write the player entries of a chunk into its frame arrays.

        Parameters
        ----------
        part
            The chunk's frame arrays (filled in place).
        cols
            The entries' fields as columns (the groups of :data:`FAST_RE` after the first,
            indexed by the ``G_*`` constants).
        fr
            The frame of every entry.
        where
            Entry index -> line number, for messages.

        Raises
        ------
        LogError
            A uniform number out of range or a field that is not a number.
        """
        unum = np.array(cols[G_UNUM], np.int64)
        bad = (unum < 1) | (unum > 11)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LogError(self.path, f"player number {unum[i]} out of range; expected 1..11",
                           line=where(i))
        slot = (np.array(cols[G_SIDE]) == "r") * 11 + unum - 1
        m = len(fr)
        part["ptype"][fr, slot] = np.array(cols[G_TYPE], np.int16)
        part["state"][fr, slot] = [int(s, 0) for s in cols[G_STATE]]
        main = _to_numbers(cols[G_X] + cols[G_Y] + cols[G_VX] + cols[G_VY] + cols[G_BODY]
                           + cols[G_NECK] + cols[G_VW] + cols[G_S1] + cols[G_S2] + cols[G_S3],
                           np.float32, self.path, where).reshape(10, m)
        part["pos"][fr, slot] = main[0:2].T
        part["vel"][fr, slot] = main[2:4].T
        part["body"][fr, slot], part["neck"][fr, slot] = main[4], main[5]
        part["view_width"][fr, slot] = main[6]
        part["stamina"][fr, slot, :3] = main[7:10].T
        part["view_quality"][fr, slot] = (np.array(cols[G_VQ]) == "h").astype(np.int8)
        self._fill_optional(part, cols, fr, slot, where)
        part["counters"][fr, slot, :self.ncount] = self._counters(cols[G_C], where)

    def _fill_optional(self, part: dict, cols: list, fr: np.ndarray, slot: np.ndarray,
                       where) -> None:
        """The fields not every version or entry has: pointing arm, focus point, stamina
        capacity, attention target.

        Parameters
        ----------
        part
            The chunk's frame arrays (filled in place where a field is present).
        cols, fr, where
            As for :meth:`_fill_players`.
        slot
            The slot of every entry.
        """
        m = len(fr)
        for a_, b_, key in ((G_PX, G_PY, "point"), (G_FPD, G_FPA, "focus_point")):
            if any(cols[a_]):
                v = _to_numbers(_optional(cols[a_]) + _optional(cols[b_]), np.float32,
                                self.path, where).reshape(2, m)
                part[key][fr, slot] = v.T
        if any(cols[G_S4]):
            part["stamina"][fr, slot, 3] = _to_numbers(_optional(cols[G_S4]), np.float32,
                                                       self.path, where)
        if any(cols[G_FSIDE]):
            has = np.array([bool(s) for s in cols[G_FSIDE]])
            fs = np.array(cols[G_FSIDE])[has]
            fu = np.array([int(u) for u, h in zip(cols[G_FUNUM], has) if h])
            tgt = (fs == "r") * 11 + fu - 1
            part["focus_target"][fr[has], slot[has]] = np.where((fu >= 1) & (fu <= 11), tgt, -1)

    def _counters(self, counts: tuple, where) -> np.ndarray:
        """The command counters of every entry, (m, ncount) int64.

        Parameters
        ----------
        counts
            Each entry's ``(c ...)`` numbers as one space-separated string.
        where
            Entry index -> line number, for messages.

        Raises
        ------
        LogError
            An entry with the wrong number of counters for the version, or one not an integer.
        """
        m, nc = len(counts), self.ncount
        joined = " ".join(counts)
        if joined.count(" ") + 1 != m * nc:
            per = np.fromiter((c.count(" ") + 1 for c in counts), np.int64, m)
            i = int(np.flatnonzero(per != nc)[0])
            raise LogError(self.path, f"player entry has {per[i]} command counters; "
                           f"expected {nc} in this log version", line=where(i))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            counters = np.fromstring(joined, dtype=np.int64, sep=" ")
        if counters.size != m * nc:
            raise LogError(self.path, "command counters could not be read; expected integers",
                           line=where(0))
        return counters.reshape(-1, nc)

    def result(self) -> dict:
        self.flush()
        if not self.parts:
            return empty_frames(0)
        return {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}


def parse_text(lines: list[str], path: str, version: str, *, lenient: bool = False) -> dict:
    """Parse the lines of a ULG4/5/6 text log into the reader's raw dict.

    Parameters
    ----------
    lines : list of str
        The file's lines (the first is the version line).
    path : str
        The file name, for error messages.
    version : str
        'ULG4', 'ULG5' or 'ULG6'.
    lenient : bool
        Skip damaged lines (counted in ``skipped``) instead of raising.

    Returns
    -------
    dict
        The raw dict of :func:`stimuli.rcg.build_game`.
    """
    shows = _ShowChunks(path, version, lenient, _cut_line(lines))
    mode = PLAYMODE_INDEX["before_kick_off"]
    score = (0, 0)
    team_names = [None, None]
    raw = {"version": version, "server_param": {}, "player_param": {}, "player_types": [],
           "playmode_changes": [], "messages": [], "final_score": None, "skipped": 0}
    for i, line in enumerate(lines):
        lineno = i + 1
        if i == 0:
            continue
        if not line.strip():
            continue
        try:
            if line.startswith("(show "):
                shows.add(line, lineno, mode, score)
            elif line.startswith("(playmode "):
                mode = _playmode(line, lineno, path, raw)
            elif line.startswith("(team "):
                team_names, score = _team(line, lineno, path, raw)
            else:
                _other_record(line, lineno, path, raw)
        except LogError:
            if not lenient:
                raise
            raw["skipped"] += 1
    raw["frames"] = shows.result()
    raw["skipped"] += shows.skipped
    raw["team_names"] = tuple(team_names)
    return raw


def _cut_line(lines: list[str]) -> int:
    """The number of the last line if it may be cut by a truncation, else -1.

    The last line counts as cut only if it looks cut: no newline after it, or its brackets
    not closed; a complete line that is malformed is reported as what it is.
    """
    last_line = max((i for i, l in enumerate(lines) if l.strip()), default=0) + 1
    last = lines[last_line - 1] if lines else ""
    if last_line < len(lines) and last.count("(") <= last.count(")"):
        last_line = -1
    return last_line


def _playmode(line: str, lineno: int, path: str, raw: dict) -> int:
    """Read a ``(playmode TIME MODE)`` line into ``raw``; the mode's index.

    A mode this reader does not know (a newer server) gets index 0 (""); its name stays in
    ``raw["playmode_changes"]``.

    Raises
    ------
    LogError
        The line is not a play mode record.
    """
    m = PLAYMODE_RE.fullmatch(line)
    if not m:
        raise LogError(path, "expected '(playmode TIME MODE)'", line=lineno)
    name = m.group(2)
    raw["playmode_changes"].append((int(m.group(1)), name))
    return PLAYMODE_INDEX.get(name, 0)


def _team(line: str, lineno: int, path: str, raw: dict) -> tuple[list, tuple]:
    """Read a ``(team TIME LEFT RIGHT SCORE_L SCORE_R)`` line; the team names and the score.

    Raises
    ------
    LogError
        The line is not a team record.
    """
    m = TEAM_RE.fullmatch(line)
    if not m:
        raise LogError(path, "expected '(team TIME LEFT RIGHT SCORE_L SCORE_R)'", line=lineno)
    team_names = [None if n == "null" else n for n in (m.group(2), m.group(3))]
    score = (int(m.group(4)), int(m.group(5)))
    raw["final_score"] = score
    return team_names, score


def _other_record(line: str, lineno: int, path: str, raw: dict) -> None:
    """Read a message or parameter line into ``raw``.

    Raises
    ------
    LogError
        The line is none of the records of a text log.
    """
    if line.startswith("(msg "):
        m = MSG_RE.fullmatch(line)
        if not m:
            raise LogError(path, "expected '(msg TIME BOARD \"TEXT\")'", line=lineno)
        raw["messages"].append((int(m.group(1)), int(m.group(2)), m.group(3)))
    elif line.startswith("(server_param "):
        raw["server_param"] = parse_params(line)
    elif line.startswith("(player_param "):
        raw["player_param"] = parse_params(line)
    elif line.startswith("(player_type "):
        raw["player_types"].append(parse_params(line))
    else:
        what = ("line is cut or garbled" if line.startswith("(") else
                "expected a '(show ...)', '(playmode ...)', '(team ...)' or '(msg ...)' record")
        raise LogError(path, what, line=lineno, column=1)

