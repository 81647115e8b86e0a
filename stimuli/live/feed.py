"""The server's monitor feed: a UDP monitor client and the game that grows from its messages.

rcssserver's monitor protocol (versions 3-5): the client sends ``(dispinit version N)`` to the
server's monitor port (6000); the server answers from its own address with the parameter
records (``server_param``, ``player_param``, ``player_type``), then streams one
``(show T (pm MODE) (tm L R SL SR) ((b) ...) ((l 1) ...) ...)`` per simulation step plus
``(playmode ...)``, ``(team ...)`` and ``(msg ...)`` records, each datagram one
NUL-terminated S-expression. The player entries are those of the text logs (version 4 = ULG5,
version 5 = ULG6), so every show is read by the log reader's parser
(:func:`stimuli.rcg.text.parse_text`); only the ``(pm ...)`` and ``(tm ...)`` fields that the
monitor adds to a show are taken off first.

The live game is indexed by *step* (one show per 100 ms simulation step), not by the log's
cycle: during stoppages the server keeps sending shows with the same cycle while players
move, and the viewer shows them moving in real time. The cycle stays in ``cycle``.
"""
from __future__ import annotations

import re
import socket
import time

import numpy as np

from stimuli.errors import LogError, StimuliError
from stimuli.game import PLAYMODE_INDEX, PLAYMODES, Game, empty_frames
from stimuli.live import defaults as D
from stimuli.rcg import build_game
from stimuli.rcg.text import MSG_RE, PLAYMODE_RE, TEAM_RE, parse_params, parse_text

SOURCE = "<monitor>"
# the monitor's extra show fields: (pm MODE) and (tm LEFT RIGHT SL SR [penalties])
_SHOW_EXTRA_RE = re.compile(r"\(show (\d+)( \(pm (\d+)\))?( \(tm (\S+) (\S+) (\d+) (\d+)"
                            r"(?: \d+ \d+ \d+ \d+)?\))? ")


def _version_of(line: str, hint: str) -> str:
    if " (fp " in line:
        return "ULG6"
    return hint if hint in ("ULG5", "ULG6") else "ULG5"


def parse_show(line: str, version: str = "ULG6") -> dict:
    """One show record (log or monitor form) -> the reader's frames dict of one frame, plus
    ``'pm'`` (play mode index or -1) and ``'tm'`` ((left, right, score_l, score_r) or None).

    Raises :class:`stimuli.errors.LogError` for a show that is not well formed.
    """
    m = _SHOW_EXTRA_RE.match(line)
    if m is None:
        raise LogError(SOURCE, "expected '(show TIME [(pm MODE)] [(tm ...)] ((b) ...) ...)'",
                       line=1, column=1)
    pm = int(m.group(3)) if m.group(3) else -1
    tm = None
    if m.group(4):
        names = [None if n == "null" else n for n in (m.group(5), m.group(6))]
        tm = (names[0], names[1], int(m.group(7)), int(m.group(8)))
    plain = f"(show {m.group(1)} " + line[m.end():]
    version = _version_of(plain, version)
    try:
        raw = parse_text([version, plain.rstrip("\x00 \r\n")], SOURCE, version)
    except LogError:
        other = "ULG5" if version == "ULG6" else "ULG6"   # a server of the other version
        raw = parse_text([other, plain.rstrip("\x00 \r\n")], SOURCE, other)
    frames = raw["frames"]
    if frames["time"].shape[0] != 1:
        raise LogError(SOURCE, "a show message must hold exactly one show record", line=1)
    return {"frames": frames, "pm": pm, "tm": tm}


def split_messages(data: bytes) -> list[str]:
    """A datagram -> its records (NUL-terminated S-expressions; newlines also split)."""
    text = data.decode("utf-8", errors="replace")
    out = []
    for part in text.replace("\x00", "\n").split("\n"):
        part = part.strip()
        if part:
            out.append(part)
    return out


class LiveGame:
    """The game as it arrives: growing per-step arrays in the reader's layout.

    ``step`` k is the k-th show received since the start (or the last reset); arrays hold the
    step's ``cycle`` (the server's time), play mode, score and everything the log reader
    reads; ``arrival[k]`` the monotonic clock when it arrived.
    """

    def __init__(self, version: str = "ULG6", capacity: int = 2048):
        self.version = version
        self.server_param: dict = {}
        self.player_param: dict = {}
        self.player_types: list = []
        self.team_names = (None, None)
        self.score = (0, 0)
        self.mode = PLAYMODE_INDEX["before_kick_off"]
        self.messages: list = []
        self.resets = 0
        self._cap = 0
        self.n = 0
        self.arrays: dict[str, np.ndarray] = {}
        self.arrival = np.zeros(0)
        self._grow(capacity)

    def _grow(self, cap: int):
        new = empty_frames(cap)
        for k, v in self.arrays.items():
            new[k][:self.n] = v[:self.n]
        arr = np.zeros(cap)
        arr[:self.n] = self.arrival[:self.n]
        self.arrays, self.arrival, self._cap = new, arr, cap

    def reset(self):
        """A new game (the server's clock went back): forget the steps."""
        self.n = 0
        self.resets += 1

    @property
    def cycle(self) -> np.ndarray:
        return self.arrays["time"][:self.n]

    # -- input ------------------------------------------------------------------------------
    def feed(self, text: str, arrival: float | None = None) -> str:
        """Take one record; returns its kind ('show', 'playmode', 'team', 'msg', 'param', '')."""
        arrival = time.monotonic() if arrival is None else arrival
        if text.startswith("(show "):
            rec = parse_show(text, self.version)
            self._add_show(rec, arrival)
            return "show"
        if text.startswith("(playmode "):
            m = PLAYMODE_RE.fullmatch(text)
            if m:
                self.mode = PLAYMODE_INDEX.get(m.group(2), 0)
            return "playmode"
        if text.startswith("(team "):
            m = TEAM_RE.fullmatch(text)
            if m:
                self.team_names = tuple(None if n == "null" else n for n in m.group(2, 3))
                self.score = (int(m.group(4)), int(m.group(5)))
            return "team"
        if text.startswith("(msg "):
            m = MSG_RE.fullmatch(text)
            if m:
                self.messages.append((int(m.group(1)), int(m.group(2)), m.group(3)))
            return "msg"
        if text.startswith("(server_param "):
            self.server_param = parse_params(text)
            return "param"
        if text.startswith("(player_param "):
            self.player_param = parse_params(text)
            return "param"
        if text.startswith("(player_type "):
            self.player_types.append(parse_params(text))
            return "param"
        return ""

    def _add_show(self, rec: dict, arrival: float):
        f = rec["frames"]
        t = int(f["time"][0])
        if self.n and t < int(self.arrays["time"][self.n - 1]):
            self.reset()
        if rec["pm"] >= 0:
            self.mode = rec["pm"] if rec["pm"] < len(PLAYMODES) else 0
        if rec["tm"] is not None:
            left, right, sl, sr = rec["tm"]
            self.team_names, self.score = (left, right), (sl, sr)
        if self.n >= self._cap:
            self._grow(2 * self._cap)
        k = self.n
        for key, v in f.items():
            self.arrays[key][k] = v[0]
        self.arrays["playmode"][k] = self.mode
        self.arrays["score"][k] = self.score
        self.arrival[k] = arrival
        self.n += 1

    # -- output -----------------------------------------------------------------------------
    def game(self, lo: int = 0, hi: int | None = None) -> Game:
        """Steps ``lo .. hi-1`` as a :class:`Game` whose ``time`` is the step index (events
        derived by the log reader's code, so kicks are found exactly as in a log)."""
        hi = self.n if hi is None else min(int(hi), self.n)
        lo = max(0, min(int(lo), hi))
        frames = {k: v[lo:hi].copy() for k, v in self.arrays.items()}
        frames["time"] = np.arange(lo, hi, dtype=np.int32)
        raw = {"version": self.version, "frames": frames, "team_names": self.team_names,
               "server_param": self.server_param, "player_param": self.player_param,
               "player_types": self.player_types, "messages": [], "final_score": None}
        return build_game(raw, SOURCE)


class MonitorClient:
    """A UDP monitor client of rcssserver (or of :class:`stimuli.live.replay.ReplayServer`).

    Parameters
    ----------
    host, port : the server's monitor address (port 6000 by default).
    version : monitor protocol version asked for in ``(dispinit version N)``.
    keepalive : seconds without a datagram after which the handshake is sent again.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = D.MONITOR_PORT,
                 version: int = D.MONITOR_VERSION, keepalive: float = D.KEEPALIVE_S):
        try:
            self.addr = (socket.gethostbyname(host), int(port))
        except (socket.gaierror, ValueError) as exc:
            raise StimuliError(f"server {host}:{port}: cannot resolve the host ({exc})") from None
        self.version = int(version)
        self.keepalive = float(keepalive)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("0.0.0.0" if self.addr[0] != "127.0.0.1" else "127.0.0.1", 0))
        self.sock.setblocking(False)
        self.server = None            # the address the server answers from
        self.last_rx = 0.0
        self.last_init = 0.0
        self.datagrams = 0
        self.handshakes = 0

    def handshake(self):
        """Send ``(dispinit version N)`` to the server's monitor port."""
        msg = f"(dispinit version {self.version})\x00".encode()
        self.sock.sendto(msg, self.addr)
        self.last_init = time.monotonic()
        self.handshakes += 1

    def poll(self, timeout: float = 0.0) -> list[tuple[float, str]]:
        """Records received within ``timeout`` seconds: [(arrival time, text)], oldest first.
        Sends the handshake first when due (start, keep-alive)."""
        import select

        now = time.monotonic()
        quiet = now - max(self.last_rx, self.last_init)
        if self.handshakes == 0 or quiet > self.keepalive:
            self.handshake()
        out = []
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        while ready:
            try:
                data, addr = self.sock.recvfrom(D.RECV_BYTES)
            except BlockingIOError:
                break
            except ConnectionRefusedError:    # ICMP port unreachable: no server (yet)
                break
            t = time.monotonic()
            self.server, self.last_rx = addr, t
            self.datagrams += 1
            out.extend((t, rec) for rec in split_messages(data))
        return out

    def close(self):
        """Say goodbye (``(dispbye)``) and close the socket."""
        try:
            if self.server is not None:
                self.sock.sendto(b"(dispbye)\x00", self.server)
        except OSError:
            pass
        self.sock.close()


def parse_address(text: str, default_port: int = D.MONITOR_PORT) -> tuple[str, int]:
    """'HOST[:PORT]' -> (host, port)."""
    text = str(text).strip()
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        p = int(port) if port else int(default_port)
    except ValueError:
        raise StimuliError(f"--server {text!r}: expected HOST[:PORT], e.g. localhost:6000") from None
    if not 0 < p < 65536:
        raise StimuliError(f"--server {text!r}: port {p} is not between 1 and 65535")
    return host or "127.0.0.1", p
