"""Is this computer ready for data collection? Play clips exactly as the session does and say.

:func:`check_display` opens the session's window (same size, screen, refresh measurement and
pacing), shows the ready screen and plays N clips of a stimulus set with the frame-locked player
(from the verified bytes, like a trial), and measures per clip: frames shown, flips per frame,
late flips, the longest flip interval, decode time per frame and the process's CPU share.
:func:`verdict` turns the figures into "ready" or a list of reasons. No participant data is
written. `vrc session check-display` is the command.
"""
from __future__ import annotations

import resource
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from experiment import defaults
from experiment.player import Refresh, flips_per_frame, summarize


@dataclass
class ClipCheck:
    """Figures of one clip played once."""

    file: str
    fps: float
    frames_expected: int
    frames_shown: int
    flips: int
    flips_per_frame: dict[int, int]     # {flips: number of frames shown that long}
    frames_late: int
    max_flip_interval_ms: float
    decode_ms_per_frame: float
    duration_s: float
    nominal_s: float
    cpu_share: float                    # process CPU time / wall time while playing


@dataclass
class DisplayCheck:
    refresh: Refresh
    window: list[int]
    fullscreen: bool
    renderer: str | None
    policy: str
    clips: list[ClipCheck] = field(default_factory=list)
    ready: bool = False
    reasons: list[str] = field(default_factory=list)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def verdict(refresh: Refresh, clips: list[ClipCheck]) -> tuple[bool, list[str]]:
    """(ready for data collection, the reasons it is not) from a check's figures."""
    why = []
    period_ms = 1000.0 / refresh.hz
    if refresh.paced:
        why.append(f"no vsync: {refresh.reason}; on the lab computer the display must pace the "
                   f"flips (run on the local screen, full screen, with vsync on in the graphics "
                   f"driver; not Xvfb or a remote desktop)")
    if not clips:
        why.append("no clip was played")
    for c in clips:
        if c.frames_shown < c.frames_expected:
            why.append(f"{c.file}: {c.frames_shown} of {c.frames_expected} frames shown")
    late = sum(c.frames_late for c in clips)
    if late:
        dec = max(c.decode_ms_per_frame for c in clips)
        why.append(f"{late} late flip(s) in {sum(c.frames_late > 0 for c in clips)} of "
                   f"{len(clips)} clip(s): frames were not decoded in time (decoding takes up to "
                   f"{dec:.1f} ms per frame; a frame lasts {1000.0 / clips[0].fps:.0f} ms); close "
                   f"other programs or use a faster computer")
    worst = max((c.max_flip_interval_ms for c in clips), default=0.0)
    if clips and worst > 1.5 * period_ms:
        why.append(f"longest flip interval {worst:.1f} ms is more than 1.5 refresh periods "
                   f"({period_ms:.1f} ms): refreshes were missed (a busy or slow computer, or a "
                   f"compositor)")
    return not why, why


def check_display(stimuli: Path | str, *, clips: int = 4, fullscreen: bool = False,
                  window_size: tuple[int, int] = defaults.WINDOW_SIZE, screen: int = 0,
                  refresh_hz: float = defaults.REFRESH_HZ,
                  late_policy: str = defaults.LATE_POLICY, log=print) -> DisplayCheck:
    """Play ``clips`` clips of the set as the session does; return the figures and the verdict."""
    from experiment.errors import SessionError
    from experiment.session import SessionConfig
    from experiment.stimset import load_stimulus_set
    if clips < 1:
        raise SessionError(f"--clips must be 1 or more, got {clips}")
    log(f"checking the stimulus set {stimuli} (sha256 of every clip) ...")
    sset = load_stimulus_set(stimuli)
    cfg = SessionConfig(stimuli=Path(stimuli), participant="CHECK", fullscreen=fullscreen,
                        window_size=window_size, screen=screen, refresh_hz=refresh_hz,
                        late_policy=late_policy)
    win, scr, refresh = _open_check_window(cfg, sset)
    from experiment.responders import HumanResponder
    from experiment.screens import Abort, Display, load_texts
    out = DisplayCheck(refresh=refresh, window=scr["size"], fullscreen=fullscreen,
                       renderer=scr.get("renderer"), policy=late_policy)
    display = None
    try:
        display = Display(win, load_texts(defaults.LANG), HumanResponder(), sset.colours,
                          refresh=refresh, late_policy=late_policy)
        for clip in sset.clips[:clips]:
            out.clips.append(_check_clip(display, clip, refresh))
            log(format_clip(out.clips[-1]))
    except Abort:
        log("stopped with Esc")
    finally:
        if display is not None:
            display.unload_clip()
        display = None
        win.close()
    out.ready, out.reasons = verdict(refresh, out.clips)
    return out


def _open_check_window(cfg, sset):
    """The session's window (experiment.session._open_window); failing, one line."""
    from experiment.errors import SessionError
    from experiment.session import _open_window
    try:
        return _open_window(cfg, sset)
    except SessionError:           # e.g. a refresh rate below twice the clip rate: one line
        raise
    except Exception as exc:       # noqa: BLE001 - no display, no OpenGL: one line too
        raise SessionError(f"cannot open the PsychoPy window ({type(exc).__name__}: {exc}); on a "
                           f"machine without a screen use Xvfb") from None


def _check_clip(display, clip, refresh) -> ClipCheck:
    """Play one clip as a trial does (loaded, the ready screen, played); its figures."""
    from experiment.stimset import read_clip
    display.load_clip(read_clip(clip), fps=clip.fps, frames=clip.frames, name=clip.file)
    display.ready(None)
    c0, w0 = _cpu(), time.perf_counter()
    flips = display.play_clip(None, 0)
    cpu = (_cpu() - c0) / max(time.perf_counter() - w0, 1e-9)
    st = summarize(flips, display.last_player)
    check = ClipCheck(
        file=clip.file, fps=clip.fps, frames_expected=clip.frames,
        frames_shown=st.frames_shown, flips=st.flips, flips_per_frame=_flip_runs(flips),
        frames_late=st.frames_late, max_flip_interval_ms=st.max_flip_interval_ms,
        decode_ms_per_frame=st.decode_ms_per_frame, duration_s=st.duration_s,
        nominal_s=sum(flips_per_frame(i, refresh.hz, clip.fps)
                      for i in range(clip.frames)) / refresh.hz,
        cpu_share=cpu)
    display.unload_clip()
    return check


def _flip_runs(flips) -> dict[int, int]:
    """Flips per frame -> how many frames had that many (late flips not counted)."""
    runs = Counter()
    n = 0
    for i, f in enumerate(flips):
        n += not f.late
        if i + 1 == len(flips) or flips[i + 1].frame != f.frame:
            runs[n] += 1
            n = 0
    return dict(runs)


def format_clip(c: ClipCheck) -> str:
    per = ", ".join(f"{n} flips x {k}" for n, k in sorted(c.flips_per_frame.items()))
    return (f"  {c.file}: {c.frames_shown}/{c.frames_expected} frames, {c.flips} flips "
            f"({per}), late {c.frames_late}, longest flip {c.max_flip_interval_ms:.1f} ms, "
            f"decode {c.decode_ms_per_frame:.2f} ms/frame, {c.duration_s:.3f} s "
            f"(schedule {c.nominal_s:.3f} s), CPU {100 * c.cpu_share:.0f} %")


def format_report(dc: DisplayCheck) -> list[str]:
    """The summary lines printed by `vrc session check-display`."""
    r = dc.refresh
    measured = "unstable" if r.measured_hz is None else f"{r.measured_hz:.2f} Hz"
    lines = [f"window {dc.window[0]}x{dc.window[1]} {'full screen' if dc.fullscreen else 'windowed'}"
             f", renderer {dc.renderer or 'unknown'}",
             f"refresh rate: measured {measured}; schedule at {r.hz:g} Hz, flips paced by "
             f"{'the player (no vsync)' if r.paced else 'vsync'}; late policy {dc.policy}"]
    if dc.clips:
        per = Counter()
        for c in dc.clips:
            per.update(c.flips_per_frame)
        lines += [
            "flips per frame: " + ", ".join(f"{n} ({k} frames)" for n, k in sorted(per.items())),
            f"frames shown: {sum(c.frames_shown for c in dc.clips)} of "
            f"{sum(c.frames_expected for c in dc.clips)} in {len(dc.clips)} clip(s)",
            f"late flips: {sum(c.frames_late for c in dc.clips)}",
            f"longest flip interval: {max(c.max_flip_interval_ms for c in dc.clips):.1f} ms "
            f"(refresh period {1000.0 / r.hz:.1f} ms)",
            f"decode time: {max(c.decode_ms_per_frame for c in dc.clips):.2f} ms per frame "
            f"(worst clip's mean)"]
    if dc.ready:
        lines.append("verdict: READY for data collection (every frame on schedule, vsync paced)")
    else:
        lines.append("verdict: NOT READY for data collection:")
        lines += [f"  - {w}" for w in dc.reasons]
    return lines
