"""Incremental animation for the live viewer, built on :func:`stimuli.animation.animate`.

The game arrives one step (show) at a time. :class:`Animator` animates the steps in short
windows as they become final and chains the windows seamlessly: each window starts its gait
at the phase the previous window reached (``animate(..., phase0=...)``), and the engine's
pre-roll and post-roll (the look-ahead) cover the seams, so the stitched motion is the one a
single long window would give. The gait's alignment to coming kicks (which needs 0.6 s of
warning) is off here (``align_kicks=False``): live, a kick is known only 0.2-0.3 s ahead.

Live (``--server``): step ``s`` is animated when step ``s + LOOKAHEAD_STEPS`` has arrived
(0.2 s look-ahead: the kick preparation and the smoothing see the future, as in the paper),
and its two 20 Hz frames are published at once and 50 ms later. Whatever arrived is animated
in one call, so the animation never falls behind the input. Log playback: all steps are
known; frames are animated a chunk ahead and published on the playback clock (speed, pause,
seek).

:func:`run_pipeline` is the source + animation process of the viewer: it publishes every
frame into a :class:`stimuli.live.latest.LatestBuffer` (:data:`STATE_DTYPE`).
"""
from __future__ import annotations

import dataclasses
import queue as _queue
import time
from collections import deque

import numpy as np

from formats.options import check_option
from formats.signals import SignalGuard
from stimuli.animation import CONDITIONS, animate, body
from stimuli.animation import defaults as AD
from stimuli.errors import StimuliError
from stimuli.game import N_SLOTS, PLAYMODE_INDEX, Game, slot_of
from stimuli.live import defaults as D

TIME_OVER = PLAYMODE_INDEX["time_over"]
BEFORE_KICK_OFF = PLAYMODE_INDEX["before_kick_off"]

J = len(body.JOINT_NAMES)
STATE_DTYPE = np.dtype([
    ("step", "f8"), ("cycle", "i4"), ("playmode", "i4"), ("score", "i4", (2,)),
    ("teams", "S32", (2,)), ("present", "u1", (N_SLOTS,)),
    ("joints", "f4", (N_SLOTS, J, 3)), ("heading", "f4", (N_SLOTS,)),
    ("head_yaw", "f4", (N_SLOTS,)), ("stamina", "f4", (N_SLOTS,)),
    ("ball", "f4", (3,)), ("ball_radius", "f4"), ("kick_seq", "i8"),
    ("arrival", "f8"), ("published", "f8"),
    ("input_hz", "f8"), ("anim_hz", "f8"), ("anim_ms", "f8"),
    ("newest_step", "i8"), ("n_steps", "i8"), ("paused", "u1"), ("speed", "f4"),
    ("condition", "i4"), ("live", "u1"), ("message", "S96"),
    # the connection state (stimuli.live.connection), goal width, live pacing
    ("state", "i4"), ("state_changes", "i4"), ("state_text", "S80"), ("silent_s", "f4"),
    ("goal_width", "f4"), ("behind_s", "f4"), ("pace", "u1"),
    # 1 while the server sends shows with players (live, or 'reconnected' to a live game)
    ("playing", "u1"),
])
#: Live pacing (see :class:`Pipeline`).
PACES = ("realtime", "server")


def goal_width_of(server_param: dict | None, game=None) -> float:
    """The goal width (m): the game's own (``Game.goal_width``) when it has one, else the
    ``goal_width`` of the server parameters, else rcssserver's default."""
    from stimuli.render import defaults as RD

    own = getattr(game, "goal_width", None)
    if own is not None and np.isfinite(own) and float(own) > 0:
        return float(own)
    try:
        value = float((server_param or {}).get("goal_width", RD.GOAL_WIDTH))
    except (TypeError, ValueError):
        return float(RD.GOAL_WIDTH)
    return value if np.isfinite(value) and value > 0 else float(RD.GOAL_WIDTH)


def step_game(game: Game) -> Game:
    """A copy of a log's game indexed by step (show record) instead of cycle.

    Every show is one 100 ms step of the server, also during stoppages (where the cycle
    stands still while players move); the kicks' times follow.
    """
    kicks = game.kicks.copy()
    kicks["time"] = kicks["frame"]
    steps = np.arange(game.n_frames, dtype=np.int32)
    return dataclasses.replace(game, time=steps, stoppage=np.zeros(game.n_frames, np.int32),
                               kicks=kicks)


@dataclasses.dataclass
class Frame:
    """One animated 20 Hz frame of every slot (absent slots: ``present`` False)."""

    step: float
    present: np.ndarray
    joints: np.ndarray
    heading: np.ndarray
    head_yaw: np.ndarray
    stamina: np.ndarray
    ball: np.ndarray
    kicks: int


class Animator:
    """Animates a growing, step-indexed game window by window.

    Parameters
    ----------
    game_of : callable (lo, hi) -> :class:`Game` indexed by step (steps lo .. hi-1).
    condition : animation detail, one of ``none``, ``run``, ``kick``, ``both``.
    """

    def __init__(self, game_of, condition: str = "both"):
        self.game_of = game_of
        self.set_condition(condition)
        self.next_step: int | None = None
        self.phase: np.ndarray | None = None
        self.calls = 0
        self.passes = 0               # second passes (engines without phase_cycle)
        self._seam_hook = True
        self.steps_done = 0
        self.seconds = 0.0
        self.radius = 0.085

    def set_condition(self, condition: str):
        check_option(condition, CONDITIONS, "unknown animation condition", sep=";",
                     error=StimuliError)
        self.condition = condition
        self.phase = None

    def _animate(self, game, s, n):
        """One window, its gait phase continuing the previous window's.

        The first frames of a window see its edge (smoothing windows cut short), so the
        gait there advances a little differently than in the previous window: the phase is
        handed over at an interior frame, SEAM_CYCLES after the window's first frame, where
        both windows agree (``animate(..., phase0, phase_cycle)``)."""
        c0 = s - AD.PREROLL_CYCLES + D.SEAM_CYCLES
        want = self._phase_at(c0)
        if want is None:
            return animate(game, s, n, self.condition, align_kicks=False)
        if self._seam_hook:
            try:
                return animate(game, s, n, self.condition, phase0=want, phase_cycle=c0,
                               align_kicks=False)
            except TypeError:           # an engine without phase_cycle: two passes
                self._seam_hook = False
        # the phase is linear in phase0: measure the offset at the seam and animate again
        base = self._phase_at(s - AD.PREROLL_CYCLES)
        m = animate(game, s, n, self.condition, phase0=base, align_kicks=False)
        if m.extended_phase is None:
            return m
        slots = np.array([slot_of(p[0], int(p[1:])) for p in m.players], dtype=np.int64)
        delta = np.zeros(N_SLOTS)
        delta[slots] = (want[slots] - m.extended_phase[2 * D.SEAM_CYCLES] + 0.5) % 1.0 - 0.5
        self.passes += 1
        return animate(game, s, n, self.condition, phase0=(base + delta) % 1.0,
                       align_kicks=False)

    def _phase_at(self, cycle: float):
        """The last window's gait phase (22,) at ``cycle`` (None: start afresh)."""
        if self.phase is None:
            return None
        start, full = self.phase
        k = int(round(2 * (cycle - start)))
        if not 0 <= k < len(full):
            return None
        return full[k].copy()

    def reset(self, step: int):
        """Start again at ``step`` (seek, new game): the gait starts afresh."""
        self.next_step = int(step)
        self.phase = None

    def advance(self, upto: int, known: int) -> list[Frame]:
        """Animate the steps ``next_step .. upto-1`` (2 frames each); ``known`` = number of
        steps whose data exist (the look-ahead beyond ``upto`` that the engine may use)."""
        if self.next_step is None:
            self.next_step = 0
        s, n = self.next_step, int(upto) - self.next_step
        if n <= 0:
            return []
        t0 = time.perf_counter()
        lo = max(0, s - D.HISTORY_STEPS)
        hi = min(known, upto + AD.POSTROLL_CYCLES + 1)
        game = self.game_of(lo, hi)
        m = self._animate(game, s, n)
        slots = np.array([slot_of(p[0], int(p[1:])) for p in m.players], dtype=np.int64)
        self.radius = float(m.ball_radius)
        if m.extended_phase is not None:
            full = np.tile((np.arange(N_SLOTS) * 0.618034) % 1.0, (len(m.extended_phase), 1))
            full[:, slots] = m.extended_phase
            self.phase = (m.extended_start, full)
        else:
            self.phase = None
        kick_frames = np.zeros(m.n_frames, np.int64)
        if len(m.kicks):
            np.add.at(kick_frames, m.kicks[:, 0], 1)
        frames = []
        for k in range(m.n_frames):
            present = np.zeros(N_SLOTS, bool)
            present[slots] = True
            jt = np.zeros((N_SLOTS, J, 3), np.float32)
            jt[slots] = m.joints[k]
            hd, hy, st = (np.zeros(N_SLOTS, np.float32) for _ in range(3))
            hd[slots], hy[slots], st[slots] = m.heading[k], m.head_yaw[k], m.stamina[k]
            frames.append(Frame(s + k / 2.0, present, jt, hd, hy, st,
                                np.asarray(m.ball[k], np.float32), int(kick_frames[k])))
        self.next_step = s + n
        self.calls += 1
        self.steps_done += n
        self.seconds += time.perf_counter() - t0
        return frames


# ---------------------------------------------------------------------------------------------
# Sources: what the pipeline animates
# ---------------------------------------------------------------------------------------------
class LogSource:
    """A game log played on a clock (speed, pause, seek); steps 'arrive' as the clock passes."""

    live = False

    def __init__(self, path, start_cycle: int | None = None, speed: float = 1.0):
        from stimuli.rcg import read_game

        game = read_game(path)
        if game.n_frames == 0:
            raise StimuliError(f"{path}: the log has no show frames to play")
        self.log = game
        self.goal_width = goal_width_of(game.server_param, game)
        self.game = step_game(game)
        self.n_steps = game.n_frames
        self.team_names = game.team_names
        start = 0
        if start_cycle is not None:
            start = int(np.searchsorted(game.time, int(start_cycle), side="left"))
            if start >= self.n_steps:
                raise StimuliError(f"{path}: --start {start_cycle} is after the log's last "
                                   f"cycle {game.last_cycle}")
        self.speed = float(speed)
        self.paused = False
        self._anchor(start)

    def _anchor(self, step: float):
        self.s0, self.t0 = float(step), time.monotonic()

    def clock_step(self, now: float | None = None) -> float:
        """The (fractional) step the playback clock stands at."""
        now = time.monotonic() if now is None else now
        if self.paused:
            return self.s0
        return min(self.s0 + (now - self.t0) * self.speed / D.STEP_S, self.n_steps - 1.0)

    def time_of(self, step: float) -> float:
        """Monotonic time at which ``step`` is due (not paused)."""
        return self.t0 + (step - self.s0) * D.STEP_S / self.speed

    def set_speed(self, speed: float):
        self._anchor(self.clock_step())
        self.speed = float(speed)

    def set_paused(self, paused: bool):
        self._anchor(self.clock_step())
        self.paused = bool(paused)

    def seek(self, step: float):
        self._anchor(min(max(0.0, float(step)), self.n_steps - 1.0))

    def game_of(self, lo, hi):
        return self.game

    def info(self, step: int):
        g = self.log
        k = min(max(int(step), 0), self.n_steps - 1)
        return int(g.time[k]), int(g.playmode[k]), tuple(int(v) for v in g.score[k])


class ServerSource:
    """The live monitor feed of a server (rcssserver or the replay server)."""

    live = True

    def __init__(self, host: str, port: int, version: int = D.MONITOR_VERSION):
        from stimuli.live.feed import LiveGame, MonitorClient

        self.client = MonitorClient(host, port, version)
        self.address = f"{host}:{port}"
        self.game = LiveGame("ULG6" if version >= 5 else "ULG5")
        self.errors = 0
        self.last_error = ""
        self.last_error_t = 0.0

    @property
    def goal_width(self) -> float:
        """From the server's ``server_param`` message (the default until it came)."""
        return goal_width_of(self.game.server_param)

    @property
    def n_steps(self) -> int:
        return self.game.n

    @property
    def team_names(self):
        return self.game.team_names

    def receive(self, timeout: float) -> int:
        """Read what arrived; returns the number of new shows."""
        from stimuli.errors import LogError

        new = 0
        for t, rec in self.client.poll(timeout):
            try:
                if self.game.feed(rec, t) == "show":
                    new += 1
            except LogError as exc:      # a damaged datagram: skip it, say so in the status
                self.errors += 1
                self.last_error = str(exc)[:90]
                self.last_error_t = time.monotonic()
        return new

    def game_of(self, lo, hi):
        return self.game.game(lo, hi)

    def info(self, step: int):
        g = self.game
        k = min(max(int(step), 0), g.n - 1)
        return (int(g.arrays["time"][k]), int(g.arrays["playmode"][k]),
                tuple(int(v) for v in g.arrays["score"][k]))

    def close(self):
        self.client.close()


# ---------------------------------------------------------------------------------------------
# The pipeline process
# ---------------------------------------------------------------------------------------------
class _Rate:
    """Events per second over the last few seconds."""

    def __init__(self, window: float = 2.0):
        self.window, self.times = window, deque()

    def add(self, t: float, n: int = 1):
        for _ in range(n):
            self.times.append(t)

    def hz(self, now: float) -> float:
        while self.times and self.times[0] < now - self.window:
            self.times.popleft()
        return len(self.times) / self.window


class Pipeline:
    """Source + animator + publisher (the body of :func:`run_pipeline`; testable in-process).

    Parameters
    ----------
    source : :class:`LogSource` or :class:`ServerSource`.
    buffer : :class:`stimuli.live.latest.LatestBuffer` of :data:`STATE_DTYPE`.
    condition : initial animation detail.
    lookahead : live look-ahead in steps.
    pace : live only: 'realtime' (a server faster than real time, e.g. in synchronous mode,
        is shown at 10 steps per second, buffered ahead) or 'server' (follow the server:
        always the newest step).
    """

    def __init__(self, source, buffer, condition: str = "both", lookahead: int = D.LOOKAHEAD_STEPS,
                 pace: str = "realtime"):
        from stimuli.live.connection import ConnectionState

        check_option(pace, PACES, "--pace", error=StimuliError)
        self.source, self.buffer = source, buffer
        self.lookahead = int(lookahead)
        self.pace = pace
        self.anim = Animator(source.game_of, condition)
        self.pending: deque = deque()          # log: (due time, Frame, arrival); live: (step, ...)
        self.kick_seq = 0
        self.in_rate, self.out_rate = _Rate(), _Rate()
        self.published = 0
        self._message, self._message_t = "", 0.0
        self.live_paused = False
        self.last_record = None
        self._last_write = 0.0
        self.clock = None                      # live: the (fractional) step shown now
        self._clock_t = 0.0
        self.behind_s = 0.0
        self.following = True
        self.last_show_t = 0.0
        self.flushed = False
        self._resets = 0
        self.conn = ConnectionState(getattr(source, "address", "")) if source.live else None
        if not source.live:
            self.anim.reset(int(source.clock_step()))

    # -- messages -----------------------------------------------------------------------------
    @property
    def message(self) -> str:
        """The newest message, until :data:`~stimuli.live.defaults.MESSAGE_S` has passed."""
        if self._message and time.monotonic() - self._message_t > D.MESSAGE_S:
            self._message = ""
        return self._message

    def say(self, text: str):
        self._message, self._message_t = str(text)[:96], time.monotonic()

    # -- control ------------------------------------------------------------------------------
    def control(self, cmd: tuple):
        """Commands from the viewer: ('pause',), ('seek', seconds), ('speed', x),
        ('condition', name)."""
        src = self.source
        kind = cmd[0]
        if kind == "condition":
            self.anim.set_condition(cmd[1])
            self._restart()
        elif kind == "pause":
            if src.live:
                self.live_paused = not self.live_paused
            else:
                src.set_paused(not src.paused)
                self._restart()
        elif kind == "seek":
            if src.live:
                self.say("seek is not possible on a live game")
            else:
                src.seek(src.clock_step() + float(cmd[1]) / D.STEP_S)
                self._restart()
        elif kind == "speed":
            if src.live:
                self.say("speed is fixed by the server on a live game")
            else:
                src.set_speed(float(cmd[1]))
                self._restart()

    def _restart(self):
        self.pending.clear()
        if self.source.live:
            nxt = self.anim.next_step
            if self.clock is not None:
                nxt = int(np.floor(self.clock))
            self.anim.reset(nxt if nxt is not None else 0)
        else:
            self.anim.reset(int(self.source.clock_step()))

    # -- one iteration ------------------------------------------------------------------------
    def tick(self, timeout: float = 0.01):
        """Receive/release input, animate what is due, publish due frames."""
        src = self.source
        now = time.monotonic()
        if src.live:
            self._tick_live(timeout)
            return
        step = src.clock_step(now)
        # keep a chunk animated ahead of the clock
        while (self.anim.next_step is not None and self.anim.next_step < src.n_steps
               and self.anim.next_step < step + D.PLAYBACK_CHUNK / 2 + 1):
            upto = min(src.n_steps, self.anim.next_step + D.PLAYBACK_CHUNK)
            for f in self.anim.advance(upto, src.n_steps):
                due = src.time_of(f.step)
                if src.paused:       # paused: show the frame it stands at, no other
                    due = now if f.step <= src.s0 + 1e-9 else float("inf")
                self.pending.append((due, f, due))
        if timeout > 0:
            time.sleep(min(timeout, 0.005))
        now = time.monotonic()
        self._publish_due(now, now)

    def _tick_live(self, timeout):
        """Live: animate what arrived (keeping the look-ahead, given up at the end of the
        game), and release the frames on the live clock (see :meth:`_advance_clock`)."""
        src = self.source
        new = src.receive(timeout)
        now = time.monotonic()
        g = src.game
        if new:
            self.in_rate.add(now, new)
            self.last_show_t = now
        if g.resets != self._resets:              # the server's clock went back: a new game
            self._resets = g.resets
            self.pending.clear()
            self.clock = None
            self.behind_s = 0.0                   # and its backlog
            self.last_record = None               # the old game's picture goes
            self.anim.reset(max(0, g.n - 1 - self.lookahead))
        known = g.n
        if known:
            ended = (now - self.last_show_t > D.FLUSH_S
                     or int(g.arrays["playmode"][known - 1]) == TIME_OVER)
            self.flushed = ended
            edge = known if ended else known - self.lookahead     # steps that may be shown
            if self.anim.next_step is None or self.anim.next_step > known:
                self.anim.reset(max(0, known - 1 - self.lookahead))
            if edge > self.anim.next_step:
                self._advance_clock(edge, now)
                ahead = edge if self.pace == "server" else min(
                    edge, int(np.floor(self.clock)) + D.PLAYBACK_CHUNK)
                if self.anim.next_step < min(edge, int(np.floor(self.clock)) + 2) or (
                        self.pace == "server"):
                    try:
                        frames = self.anim.advance(ahead, known)
                    except StimuliError as exc:
                        # steps without active players (before the teams connect) are
                        # skipped without a word: the state says 'waiting for players'
                        if any(_players(g, k) for k in range(self.anim.next_step, ahead)):
                            self.say(str(exc))
                        self.anim.reset(ahead)
                        frames = []
                    for f in frames:
                        k = int(np.floor(f.step))
                        self.pending.append((f.step, f, float(g.arrival[k])))
                    if self.following and frames:
                        # following, the frames are due from when they exist: the time the
                        # animation took does not eat into the half-step frame's 50 ms
                        self._clock_t = time.monotonic()
            elif self.clock is not None:
                self._advance_clock(edge, now)
        self._publish_due(self.clock if self.clock is not None else -1.0, now)

    def _advance_clock(self, edge: int, now: float):
        """The live clock: it runs at 10 steps per second, never past the newest frame that
        may be shown (``edge - 0.5``). Following the server (pace 'server', or input at
        the normal rate with at most a burst's backlog), it jumps to the newest step as soon
        as it arrives (lowest delay; a burst's older steps are skipped); with a faster
        server (synchronous mode) under pace 'realtime' it keeps running at 10 steps per
        second and the backlog grows (``behind_s``)."""
        newest = edge - 0.5
        if self.clock is None:
            self.clock = float(self.anim.next_step if self.anim.next_step is not None else 0)
        elif not self.live_paused or self.pace == "server":
            self.clock += (now - self._clock_t) / D.STEP_S
        self._clock_t = now
        behind = (newest - self.clock) * D.STEP_S
        follow = self.pace == "server" or (
            self.in_rate.hz(now) <= D.FAST_INPUT_HZ and behind <= D.BACKLOG_S)
        self.following = follow
        if follow and not self.live_paused:
            self.clock = max(self.clock, edge - 1.0)
        elif behind > D.BACKLOG_S:
            self._skip_idle(edge)
        self.clock = min(self.clock, newest)
        self.behind_s = self._backlog_s(edge)

    def _backlog_s(self, edge: int) -> float:
        """Seconds of game between the step shown and the newest one that may be shown; a
        waiting server's repeated before-kick-off shows (skipped, see :meth:`_skip_idle`)
        do not count."""
        k = int(np.floor(self.clock))
        if edge - 1 - k <= 2 * D.BACKLOG_S / D.STEP_S:
            return max(0.0, (edge - 0.5 - self.clock) * D.STEP_S)
        g = self.source.game
        cyc, mode = g.arrays["time"][k:edge], g.arrays["playmode"][k:edge]
        idle = (mode[1:] == BEFORE_KICK_OFF) & (cyc[1:] == cyc[:-1])
        return float((len(idle) - int(idle.sum())) * D.STEP_S)

    def _skip_idle(self, edge: int):
        """A synchronous server waiting for the kick-off sends its before-kick-off show as
        fast as it can (thousands, all of the same cycle): buffered, that would be minutes of
        standing. Skip such a run to its last second before the newest step."""
        g = self.source.game
        k = int(np.floor(self.clock))
        if k >= edge - 1 or int(g.arrays["playmode"][k]) != BEFORE_KICK_OFF:
            return
        cyc, mode = g.arrays["time"][k:edge], g.arrays["playmode"][k:edge]
        run = np.flatnonzero((cyc != cyc[0]) | (mode != BEFORE_KICK_OFF))
        end = k + (int(run[0]) if len(run) else edge - k)     # first step after the run
        keep = int(round(1.0 / D.STEP_S))
        if end - k > 2 * keep:
            self.clock = float(end - keep)
            self.anim.reset(end - keep)
            while self.pending and self.pending[0][0] < self.clock:
                self.kick_seq += self.pending.popleft()[1].kicks

    def _publish_due(self, due_key: float, now: float):
        """Publish the newest pending frame whose key (log: due time; live: step) has come;
        otherwise re-publish the last record at least every HEARTBEAT_S (state, rates)."""
        latest = None
        while self.pending and self.pending[0][0] <= due_key:
            _, f, arrival = self.pending.popleft()
            if latest is not None:
                self.kick_seq += latest[0].kicks       # a dropped frame's kick still sounds
            latest = (f, arrival)
        if latest is not None and self.live_paused:
            self.kick_seq += latest[0].kicks
            latest = None
        if latest is None:
            if now - self._last_write >= D.HEARTBEAT_S:
                self._heartbeat(now)
            return
        f, arrival = latest
        self.kick_seq += f.kicks
        src = self.source
        rec = self.buffer.record()
        cycle, mode, score = src.info(int(np.floor(f.step)))
        names = src.team_names
        rec["step"], rec["cycle"], rec["playmode"] = f.step, cycle, mode
        rec["score"] = score
        rec["teams"] = [(n or "").encode()[:32] for n in names]
        rec["present"], rec["joints"] = f.present, f.joints
        rec["heading"], rec["head_yaw"], rec["stamina"] = f.heading, f.head_yaw, f.stamina
        rec["ball"], rec["ball_radius"] = f.ball, self.anim.radius
        rec["arrival"] = arrival
        self.out_rate.add(now)
        self.published += 1
        self._write(rec, now)

    def _status(self, rec, now: float):
        """The fields that describe the pipeline, not the frame."""
        src, a = self.source, self.anim
        rec["kick_seq"] = self.kick_seq
        rec["published"] = time.monotonic()
        rec["input_hz"] = self.in_rate.hz(now) if src.live else (
            0.0 if src.paused else src.speed / D.STEP_S)
        rec["anim_hz"] = self.out_rate.hz(now)
        rec["anim_ms"] = 1000.0 * a.seconds / max(a.calls, 1)
        rec["newest_step"] = src.n_steps - 1
        rec["n_steps"] = src.n_steps
        rec["paused"] = self.live_paused if src.live else src.paused
        rec["speed"] = 1.0 if src.live else src.speed
        rec["condition"] = CONDITIONS.index(a.condition)
        rec["live"] = src.live
        rec["goal_width"] = src.goal_width
        rec["behind_s"] = self.behind_s
        rec["pace"] = PACES.index(self.pace)
        if self.conn is not None:
            g = src.game
            k = g.n - 1
            if self.clock is not None and self.behind_s >= 0.5:   # buffered: what is shown
                k = min(k, int(np.floor(self.clock)))
            last_rx = src.client.last_rx
            self.conn.update(now, last_rx=last_rx, players=_players(g, k),
                             playmode=int(g.arrays["playmode"][k]) if k >= 0 else 0,
                             score=tuple(g.arrays["score"][k]) if k >= 0 else (0, 0),
                             teams=g.team_names, resets=g.resets)
            rec["state"], rec["state_changes"] = self.conn.state, self.conn.changes
            rec["playing"] = self.conn.playing
            rec["state_text"] = self.conn.text.encode()[:80]
            rec["silent_s"] = now - last_rx if last_rx > 0 else 0.0
        else:
            from stimuli.live.connection import LOG
            at_end = a.next_step is not None and a.next_step >= src.n_steps and not self.pending
            rec["state"] = LOG
            rec["state_text"] = b"end of the log" if at_end else b""
        msg = self.message or (getattr(src, "last_error_t", 0) > now - D.MESSAGE_S and
                               f"skipped damaged message: {src.last_error}") or ""
        rec["message"] = msg.encode()[:96]

    def _write(self, rec, now):
        self._status(rec, now)
        self.buffer.write(rec)
        self.last_record = rec
        self._last_write = now

    def _heartbeat(self, now: float):
        """The last record again with the current status (a frame-less record before any)."""
        if self.last_record is not None:
            rec = self.last_record.copy()
        else:
            rec = self.buffer.record()
            rec["step"] = -1
            if self.source.live:
                rec["teams"] = [(n or "").encode()[:32] for n in self.source.team_names]
        self._write(rec, now)

    def publish_waiting(self, text: str = ""):
        """A record without players (before the first show), so the viewer can say why."""
        if text:
            self.say(text)
        self._heartbeat(time.monotonic())


def _players(game, k: int) -> int:
    """Active players in step ``k`` of a :class:`~stimuli.live.feed.LiveGame` (0 if none)."""
    if k < 0 or k >= game.n:
        return 0
    return int((game.arrays["state"][k] != 0).sum())


def _watch_signals():
    """In the pipeline process: SIGINT and SIGHUP go to the whole process group (ctrl-c, a
    closed terminal) - the viewer handles them and stops this process; SIGTERM sent to this
    process alone ends it cleanly. Returns the flag list that SIGTERM sets."""
    stop = []
    SignalGuard(("SIGTERM",), on_signal=lambda signum: stop.append(True),
                ignore=("SIGINT", "SIGHUP")).install()     # for the process's lifetime
    return stop


def run_pipeline(spec: dict, buffer_name: str, conn):
    """The viewer's source + animation process (target of ``multiprocessing.Process``).

    ``spec``: {'log': path, 'start': cycle, 'speed': x} or {'server': (host, port),
    'version': N, 'pace': 'realtime'|'server'}; plus 'condition', 'lookahead'. ``conn``: this
    end of a ``multiprocessing.Pipe``: it first sends 'ok' or the error message of a failed
    start, then receives commands (see :meth:`Pipeline.control`) and ``('stop',)``; the
    other end closing (the viewer ended, however) also ends this process. A pipe, not
    queues and events: it holds no named semaphores that a killed process could leak.
    """
    import os

    from stimuli.live.latest import LatestBuffer

    stopped = _watch_signals()
    parent = os.getppid()
    buf = LatestBuffer(STATE_DTYPE, name=buffer_name)
    source = None
    try:
        try:
            if "server" in spec:
                host, port = spec["server"]
                source = ServerSource(host, port, spec.get("version", D.MONITOR_VERSION))
            else:
                source = LogSource(spec["log"], spec.get("start"), spec.get("speed", 1.0))
            pipe = Pipeline(source, buf, spec.get("condition", "both"),
                            spec.get("lookahead", D.LOOKAHEAD_STEPS),
                            spec.get("pace", "realtime"))
        except StimuliError as exc:
            conn.send(str(exc))
            return
        conn.send("ok")
        pipe.publish_waiting()
        while not stopped and os.getppid() == parent:
            try:
                while conn.poll():
                    cmd = conn.recv()
                    if cmd[0] == "stop":
                        return
                    pipe.control(cmd)
            except (EOFError, OSError):
                return
            pipe.tick(0.01)
    except (BrokenPipeError, EOFError):
        pass
    finally:
        if source is not None and source.live:
            source.close()
        buf.close()
        try:
            conn.close()
        except OSError:
            pass
