"""A replay server: plays a text game log over UDP in rcssserver's monitor protocol.

Monitors connect as they would to rcssserver: ``(dispinit version N)`` to the server's port;
each client gets its own socket (like the server, which answers from a new address), the
parameter records of the log, the current ``(team ...)`` and ``(playmode ...)``, then every
show at the server's pace (one per 100 ms step, divided by ``speed``) in the monitor form
``(show T (pm MODE) (tm L R SL SR) ((b) ...) ...)``, and the log's playmode/team/msg records as
they come. ``(dispbye)`` ends a client. Shows are sent in the log's own entry format (ULG5
logs as monitor version 4, ULG6 as version 5), whatever version the client asked for.

Used by the tests (the viewer's ``--server`` path end to end without rcssserver) and for
demos: ``vrc view --serve-log LOG [--port 6000]``.

Life-cycle mode (``lifecycle=True``; ``vrc view --serve-log LOG --lifecycle``) behaves like a
real server's life: it waits for a monitor; sends shows without players for
``no_players_s`` (the teams have not connected yet); the first show of the log in
``before_kick_off`` for ``pre_kickoff_s`` (the players stand, nobody kicked off); plays the log
from ``start_cycle`` to ``end_cycle``; switches to ``time_over`` and sends the final show for
``final_s``; then quits (closes its sockets: monitors meet silence and ICMP 'port
unreachable'). With ``restart_s`` it starts again on the same port that many seconds later,
knowing no monitor (they must say ``dispinit`` again, as with a restarted rcssserver), for
``games`` games in all.
"""
from __future__ import annotations

import gzip
import re
import socket
import threading
import time
from pathlib import Path

from stimuli.errors import LogError, StimuliError
from stimuli.game import PLAYMODE_INDEX
from stimuli.live import defaults as D

_DISPINIT_RE = re.compile(rb"\(dispinit(?: version (\d+(?:\.\d+)?))?\)")
_TEAM_RE = re.compile(r"\(team \d+ (\S+) (\S+) (\d+) (\d+)")
_PM_RE = re.compile(r"\(playmode \d+ ([a-z_]+)\)")
_HEADER = ("(server_param ", "(player_param ", "(player_type ")


def read_log_lines(path) -> list[str]:
    """The lines of a text log (ULG4/5/6, plain or gzip)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(path, "no such file")
    data = path.read_bytes()
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise LogError(path, f"damaged gzip stream ({exc})") from None
    if data[:4] not in (b"ULG4", b"ULG5", b"ULG6"):
        raise LogError(path, "the replay server plays text logs (ULG4/5/6); this file starts "
                       f"with {data[:8]!r}", line=1)
    return data.decode("utf-8", errors="replace").split("\n")


class ReplayServer:
    """Serve a log to monitor clients over UDP.

    Parameters
    ----------
    log : path of a text game log.
    host, port : where to listen (port 0: any free port; see :attr:`port`).
    speed : playback speed (1.0 = the server's 10 steps per second).
    start_cycle : begin with the first show at or after this cycle.
    loop : start again at the end.
    wait_for_client : hold the clock until the first client connects (tests, demos).
    lifecycle : play a real server's life cycle (see the module docstring), with
        ``no_players_s``, ``pre_kickoff_s``, ``final_s``, ``restart_s`` (None: quit for good),
        ``games``.
    end_cycle : stop after the last show at or before this cycle.
    """

    def __init__(self, log, host: str = "127.0.0.1", port: int = D.MONITOR_PORT, *,
                 speed: float = 1.0, start_cycle: int = 0, loop: bool = False,
                 wait_for_client: bool = True, lifecycle: bool = False,
                 end_cycle: int | None = None, no_players_s: float = 1.0,
                 pre_kickoff_s: float = 2.0, final_s: float = 0.5,
                 restart_s: float | None = None, games: int = 1):
        if speed <= 0:
            raise StimuliError(f"replay speed must be positive, not {speed}")
        for name, v in (("no_players_s", no_players_s), ("pre_kickoff_s", pre_kickoff_s),
                        ("final_s", final_s), ("restart_s", restart_s or 0.0)):
            if v < 0:
                raise StimuliError(f"replay server: {name} must not be negative, not {v}")
        if int(games) < 1:
            raise StimuliError(f"replay server: games must be at least 1, not {games}")
        self.lifecycle, self.end_cycle = bool(lifecycle), end_cycle
        self.no_players_s, self.pre_kickoff_s, self.final_s = no_players_s, pre_kickoff_s, final_s
        self.restart_s, self.games = restart_s, int(games)
        self.phase = "waiting for a monitor"
        self.games_played = 0
        self.path = str(log)
        lines = read_log_lines(log)
        self.header = [line for line in lines[1:60] if line.startswith(_HEADER)]
        self.body = [line for line in lines[1:] if line.startswith(("(show ", "(playmode ",
                                                                    "(team ", "(msg "))]
        self.start_index = 0
        for i, line in enumerate(self.body):
            if line.startswith("(show ") and int(line[6:line.index(" ", 6)]) >= start_cycle:
                self.start_index = i
                break
        self.speed, self.loop, self.wait_for_client = float(speed), loop, wait_for_client
        self.end_index = len(self.body)
        if end_cycle is not None:
            for i in range(len(self.body) - 1, -1, -1):
                line = self.body[i]
                if line.startswith("(show ") and int(line[6:line.index(" ", 6)]) <= end_cycle:
                    self.end_index = i + 1
                    break
        self._bind(host, port)
        self.clients: dict[tuple, socket.socket] = {}
        self.versions: dict[tuple, float] = {}
        self.sent_shows = 0
        self.sent_at: list[tuple[int, float]] = []   # (show index, monotonic send time)
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.team = ("null", "null", 0, 0)
        self.mode = PLAYMODE_INDEX["before_kick_off"]

    def _bind(self, host, port):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, int(port)))
        except OSError as exc:
            raise StimuliError(f"replay server: cannot listen on {host}:{port} ({exc})") from None
        self.sock.settimeout(0.02)
        self.host, self.port = self.sock.getsockname()

    # -- protocol -----------------------------------------------------------------------------
    def _send(self, client, text: str):
        try:
            self.clients[client].sendto(text.encode() + b"\x00", client)
        except OSError:
            pass

    def _accept(self):
        """Handle datagrams on the listening port: dispinit and (dispbye)."""
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (socket.timeout, BlockingIOError):
                return
            except OSError:
                return
            m = _DISPINIT_RE.search(data)
            if m:
                if addr not in self.clients:
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    s.bind((self.host, 0))
                    self.clients[addr] = s
                self.versions[addr] = float(m.group(1) or 1)
                for line in self.header:
                    self._send(addr, line)
                left, right, sl, sr = self.team
                self._send(addr, f"(team 0 {left} {right} {sl} {sr})")
                continue
            if data.startswith(b"(dispbye)"):
                self._drop(addr)

    def _drop(self, addr):
        s = self.clients.pop(addr, None)
        self.versions.pop(addr, None)
        if s is not None:
            s.close()

    def _poll_clients(self):
        """(dispbye) may also come to a client's own socket (real monitors send it there)."""
        for addr, s in list(self.clients.items()):
            s.setblocking(False)
            try:
                data, _ = s.recvfrom(4096)
            except (BlockingIOError, OSError):
                continue
            if data.startswith(b"(dispbye)"):
                self._drop(addr)

    def monitor_show(self, line: str) -> str:
        """A log show line in the monitor form: ``(pm MODE)`` and ``(tm ...)`` added."""
        head = line.index(" ((b)")
        left, right, sl, sr = self.team
        return f"{line[:head]} (pm {self.mode}) (tm {left} {right} {sl} {sr}){line[head:]}"

    # -- running ------------------------------------------------------------------------------
    def run(self, max_seconds: float | None = None, max_shows: int | None = None):
        """Serve until the log ends (or ``stop()``, ``max_seconds``, ``max_shows``)."""
        if self.lifecycle:
            self._run_lifecycle(max_seconds)
            self.finished.set()
            return
        t_end = None if max_seconds is None else time.monotonic() + max_seconds
        dt = D.STEP_S / self.speed
        i = self.start_index
        # play mode and teams in force at the start
        for line in self.body[:i]:
            self._track(line)
        while self.wait_for_client and not self.clients and not self._stop.is_set():
            self._accept()
            if t_end is not None and time.monotonic() > t_end:
                return
        next_t = time.monotonic()
        while not self._stop.is_set():
            if t_end is not None and time.monotonic() > t_end:
                break
            if max_shows is not None and self.sent_shows >= max_shows:
                break
            if i >= self.end_index:
                if not self.loop:
                    break
                i = 0
            line = self.body[i]
            i += 1
            if not line.startswith("(show "):
                self._track(line)
                for c in list(self.clients):
                    self._send(c, line)
                continue
            # pace: one show per step
            while True:
                now = time.monotonic()
                if now >= next_t or self._stop.is_set():
                    break
                self.sock.settimeout(min(0.02, next_t - now))
                self._accept()
            self._accept()
            self._poll_clients()
            msg = self.monitor_show(line)
            t = time.monotonic()
            for c in list(self.clients):
                self._send(c, msg)
            self.sent_at.append((i - 1, t))
            self.sent_shows += 1
            next_t = max(next_t + dt, t - dt)      # never burst to catch up more than a step
        self.finished.set()

    # -- life-cycle mode ----------------------------------------------------------------------
    def _wait(self, until: float, t_end: float | None) -> bool:
        """Serve the listening port until ``until``; False when stopped or out of time."""
        while True:
            now = time.monotonic()
            if self._stop.is_set() or (t_end is not None and now > t_end):
                return False
            if now >= until:
                return True
            self.sock.settimeout(max(0.001, min(0.02, until - now)))
            self._accept()

    def _broadcast(self, text: str):
        for c in list(self.clients):
            self._send(c, text)

    def _phase_shows(self, show, seconds: float, t_end) -> bool:
        """Send ``show()`` once per step for ``seconds``."""
        dt = D.STEP_S / self.speed
        t0 = next_t = time.monotonic()
        while next_t < t0 + seconds - 1e-9:
            if not self._wait(next_t, t_end):
                return False
            self._poll_clients()
            self._broadcast(show())
            self.sent_shows += 1
            next_t += dt
        return True

    def _run_lifecycle(self, max_seconds):
        """Serve ``games`` games, each through the server's phases, until stopped.

        Each game: wait for a monitor, show an empty field ("no players"), the teams before
        the kick-off, the log's play at its pace, the final frame at time over; then quit,
        and after ``restart_s`` (if set) bind again for the next game.

        Parameters
        ----------
        max_seconds
            Stop after this long (None: no limit).
        """
        t_end = None if max_seconds is None else time.monotonic() + max_seconds
        first_show = next(line for line in self.body if line.startswith("(show "))
        while self.games_played < self.games and not self._stop.is_set():
            if not self._until_kickoff(first_show, t_end):
                return
            last = self._play(first_show, t_end)
            if last is None:
                return
            self.phase = "time over"
            cycle = int(last[6:last.index(" ", 6)])
            self.mode = PLAYMODE_INDEX["time_over"]
            self._broadcast(f"(playmode {cycle} time_over)")
            if not self._phase_shows(lambda: self.monitor_show(last), self.final_s, t_end):
                return
            self.games_played += 1
            if not self._quit_and_restart(t_end):
                return

    def _until_kickoff(self, first_show: str, t_end) -> bool:
        """The phases before play: waiting for a monitor, no players, before kick-off.

        Parameters
        ----------
        first_show
            The log's first show line (shown before the kick-off).
        t_end
            The monotonic time to stop at (None: none).

        Returns
        -------
        bool
            False when stopped (or out of time) meanwhile.
        """
        self.phase = "waiting for a monitor"
        self.team, self.mode = ("null", "null", 0, 0), PLAYMODE_INDEX["before_kick_off"]
        while not self.clients:
            if not self._wait(time.monotonic() + 0.05, t_end):
                return False
        self.phase = "no players"
        bko = PLAYMODE_INDEX["before_kick_off"]
        if not self._phase_shows(lambda: f"(show 0 (pm {bko}) (tm null null 0 0) "
                                 "((b) 0 0 0 0))", self.no_players_s, t_end):
            return False
        self.phase = "before kick-off"
        team = next((line for line in self.body if line.startswith("(team ")), None)
        if team is not None:            # the teams have connected: their names, 0 : 0
            self._track(team)
            self.team = self.team[:2] + (0, 0)
        self.mode = bko
        self._broadcast(f"(team 0 {' '.join(str(v) for v in self.team)})")
        self._broadcast("(playmode 0 before_kick_off)")
        return self._phase_shows(lambda: self.monitor_show(first_show), self.pre_kickoff_s, t_end)

    def _play(self, first_show: str, t_end) -> str | None:
        """Send the log's lines from ``start_index`` to ``end_index``, shows at their pace.

        Parameters
        ----------
        first_show
            The log's first show line.
        t_end
            The monotonic time to stop at (None: none).

        Returns
        -------
        str or None
            The last show line sent (``first_show`` if none), None when stopped meanwhile.
        """
        self.phase = "play"
        dt = D.STEP_S / self.speed
        for line in self.body[:self.start_index]:
            self._track(line)
        next_t = time.monotonic()
        last = first_show
        for i in range(self.start_index, self.end_index):
            line = self.body[i]
            if not line.startswith("(show "):
                self._track(line)
                self._broadcast(line)
                continue
            if not self._wait(next_t, t_end):
                return None
            self._poll_clients()
            self._broadcast(self.monitor_show(line))
            self.sent_at.append((i, time.monotonic()))
            self.sent_shows += 1
            last = line
            next_t = max(next_t + dt, time.monotonic() - dt)
        return last

    def _quit_and_restart(self, t_end) -> bool:
        """End the game as the server does (drop the monitors, close the socket); then, with
        ``restart_s``, wait that long and bind the same port again.

        Returns
        -------
        bool
            True when a next game follows.
        """
        self.phase = "quit"
        port = self.port
        for addr in list(self.clients):
            self._drop(addr)
        self.sock.close()
        if self.restart_s is None or self.games_played >= self.games:
            return False
        until = time.monotonic() + self.restart_s
        while time.monotonic() < until:
            if self._stop.is_set() or (t_end is not None and time.monotonic() > t_end):
                return False
            time.sleep(0.02)
        self._bind(self.host, port)
        return True

    def _track(self, line: str):
        m = _PM_RE.match(line)
        if m:
            self.mode = PLAYMODE_INDEX.get(m.group(1), 0)
            return
        m = _TEAM_RE.match(line)
        if m:
            self.team = (m.group(1), m.group(2), int(m.group(3)), int(m.group(4)))

    def start(self, **kw) -> "ReplayServer":
        """Run in a daemon thread."""
        self._thread = threading.Thread(target=self.run, kwargs=kw, daemon=True,
                                        name="replay-server")
        self._thread.start()
        return self

    def request_stop(self):
        """Ask :meth:`run` to return soon (safe from a signal handler)."""
        self._stop.set()

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for addr in list(self.clients):
            self._drop(addr)
        try:
            self.sock.close()
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
