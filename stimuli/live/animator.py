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

from stimuli.animation import CONDITIONS, animate, body
from stimuli.animation import defaults as AD
from stimuli.errors import StimuliError
from stimuli.game import N_SLOTS, Game, slot_of
from stimuli.live import defaults as D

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
])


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
        if condition not in CONDITIONS:
            raise StimuliError(f"unknown animation condition {condition!r}; expected one of "
                               f"{', '.join(CONDITIONS)}")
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
        self.game = LiveGame("ULG6" if version >= 5 else "ULG5")
        self.errors = 0
        self.last_error = ""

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
    """

    def __init__(self, source, buffer, condition: str = "both", lookahead: int = D.LOOKAHEAD_STEPS):
        self.source, self.buffer = source, buffer
        self.lookahead = int(lookahead)
        self.anim = Animator(source.game_of, condition)
        self.pending: deque = deque()          # (due time, Frame, arrival time)
        self.kick_seq = 0
        self.in_rate, self.out_rate = _Rate(), _Rate()
        self.published = 0
        self.message = ""
        self.live_paused = False
        self.last_record = None
        self._held_t = 0.0
        if not source.live:
            self.anim.reset(int(source.clock_step()))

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
                self.message = "seek is not possible on a live game"
            else:
                src.seek(src.clock_step() + float(cmd[1]) / D.STEP_S)
                self._restart()
        elif kind == "speed":
            if src.live:
                self.message = "speed is fixed by the server on a live game"
            else:
                src.set_speed(float(cmd[1]))
                self._restart()

    def _restart(self):
        self.pending.clear()
        if self.source.live:
            nxt = self.anim.next_step
            self.anim.reset(nxt if nxt is not None else 0)
        else:
            self.anim.reset(int(self.source.clock_step()))

    # -- one iteration ------------------------------------------------------------------------
    def tick(self, timeout: float = 0.01):
        """Receive/release input, animate what is due, publish due frames."""
        src = self.source
        now = time.monotonic()
        if src.live:
            new = src.receive(timeout)
            now = time.monotonic()
            if new:
                self.in_rate.add(now, new)
            known = src.n_steps
            if self.anim.next_step is None and known:
                self.anim.reset(max(0, known - 1 - self.lookahead))
            if self.anim.next_step is not None and self.anim.next_step > known:
                self.anim.reset(max(0, known - 1 - self.lookahead))   # a new game began
            upto = known - self.lookahead
            if self.anim.next_step is not None and upto > self.anim.next_step:
                frames = self.anim.advance(upto, known)
                # the newest frames first in line: never behind the input (older dropped)
                self._schedule_live(frames, now)
        else:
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
        self._publish_due(now)

    def _schedule_live(self, frames, now):
        g = self.source.game
        for f in frames:
            k = int(np.floor(f.step))
            arrival = float(g.arrival[k]) if k < g.n else now
            half = (f.step - k) > 0.25
            self.pending.append((now + (D.STEP_S / 2 if half else 0.0), f, arrival))
        # more than one step queued: the input ran ahead (burst): keep only the last step
        while len(self.pending) > 2:
            _, f, _ = self.pending.popleft()
            self.kick_seq += f.kicks

    def _publish_due(self, now):
        src = self.source
        if self.live_paused and self.last_record is not None and now - self._held_t > 0.5:
            rec = self.last_record.copy()
            rec["paused"], rec["input_hz"] = True, self.in_rate.hz(now)
            rec["newest_step"] = rec["n_steps"] = src.n_steps
            self.buffer.write(rec)
            self._held_t = now
        latest = None
        while self.pending and self.pending[0][0] <= now:
            due, f, arrival = self.pending.popleft()
            if latest is not None:
                self.kick_seq += latest[0].kicks       # a dropped frame's kick still sounds
            latest = (f, arrival)
        if latest is None:
            return
        if self.live_paused:
            self.kick_seq += latest[0].kicks
            return
        f, arrival = latest
        self.kick_seq += f.kicks
        rec = self.buffer.record()
        cycle, mode, score = src.info(int(np.floor(f.step)))
        names = src.team_names
        rec["step"], rec["cycle"], rec["playmode"] = f.step, cycle, mode
        rec["score"] = score
        rec["teams"] = [(n or "").encode()[:32] for n in names]
        rec["present"], rec["joints"] = f.present, f.joints
        rec["heading"], rec["head_yaw"], rec["stamina"] = f.heading, f.head_yaw, f.stamina
        rec["ball"], rec["ball_radius"] = f.ball, self.anim.radius
        rec["kick_seq"] = self.kick_seq
        rec["arrival"], rec["published"] = arrival, time.monotonic()
        self.out_rate.add(now)
        rec["input_hz"] = self.in_rate.hz(now) if src.live else (
            0.0 if src.paused else src.speed / D.STEP_S)
        rec["anim_hz"] = self.out_rate.hz(now)
        a = self.anim
        rec["anim_ms"] = 1000.0 * a.seconds / max(a.calls, 1)
        rec["newest_step"] = src.n_steps - 1
        rec["n_steps"] = src.n_steps
        rec["paused"] = self.live_paused if src.live else src.paused
        rec["speed"] = 1.0 if src.live else src.speed
        rec["condition"] = CONDITIONS.index(a.condition)
        rec["live"] = src.live
        msg = self.message or (getattr(src, "last_error", "") and
                               f"skipped damaged message: {src.last_error}")
        rec["message"] = msg.encode()[:96]
        self.buffer.write(rec)
        self.last_record = rec
        self.published += 1

    def publish_waiting(self, text: str):
        """A record without players (before the first show), so the viewer can say why."""
        rec = self.buffer.record()
        rec["message"] = text.encode()[:96]
        rec["live"] = self.source.live
        rec["step"] = -1
        self.buffer.write(rec)


def run_pipeline(spec: dict, buffer_name: str, control, stop, ready=None):
    """The viewer's source + animation process (target of ``multiprocessing.Process``).

    ``spec``: {'log': path, 'start': cycle, 'speed': x} or {'server': (host, port),
    'version': N}; plus 'condition'. ``control``: a queue of commands (see
    :meth:`Pipeline.control`); ``stop``: an event; ``ready``: a queue that gets 'ok' or the
    error message of a failed start.
    """
    from stimuli.live.latest import LatestBuffer

    buf = LatestBuffer(STATE_DTYPE, name=buffer_name)
    try:
        if "server" in spec:
            host, port = spec["server"]
            source = ServerSource(host, port, spec.get("version", D.MONITOR_VERSION))
        else:
            source = LogSource(spec["log"], spec.get("start"), spec.get("speed", 1.0))
        pipe = Pipeline(source, buf, spec.get("condition", "both"),
                        spec.get("lookahead", D.LOOKAHEAD_STEPS))
    except StimuliError as exc:
        if ready is not None:
            ready.put(str(exc))
        buf.close()
        return
    if ready is not None:
        ready.put("ok")
    if source.live:
        pipe.publish_waiting(f"waiting for the server at {spec['server'][0]}:{spec['server'][1]}")
    try:
        while not stop.is_set():
            try:
                while True:
                    pipe.control(control.get_nowait())
            except _queue.Empty:
                pass
            except (EOFError, OSError):
                break
            try:
                pipe.tick(0.01)
            except StimuliError as exc:     # e.g. a window without active players: say so
                pipe.message = str(exc)[:96]
                pipe.anim.reset((pipe.anim.next_step or 0) + 1)
    finally:
        if source.live:
            source.close()
        buf.close()
