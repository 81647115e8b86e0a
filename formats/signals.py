"""The one guard for SIGINT, SIGTERM and SIGHUP: a clean stop, never inside a write.

:class:`SignalGuard` installs one handler for the stop signals (in the main thread only; a
guard made elsewhere leaves signals alone) and restores the previous handlers afterwards. It
remembers the first signal (:attr:`SignalGuard.signum`, :attr:`SignalGuard.signal_name`) and
either calls ``on_signal(signum)`` (a loop that ends itself: the viewer, the replay server) or
raises ``interrupt`` (the session: ``KeyboardInterrupt``), at most once. Inside ``with
guard.held():`` (a trial's rows going to disk) that interrupt waits until the block ends;
after :meth:`SignalGuard.ending`, signals are ignored so a repeated Ctrl+C or ``kill`` cannot
cut the saving short.
"""
from __future__ import annotations

import contextlib
import signal
import threading

#: The signals that mean "stop": Ctrl+C, ``kill``, a closed terminal.
STOP_SIGNALS: tuple[str, ...] = ("SIGINT", "SIGTERM", "SIGHUP")


def _sig(s) -> signal.Signals:
    return getattr(signal, s) if isinstance(s, str) else signal.Signals(s)


class SignalGuard:
    """Stop signals turned into a clean stop.

    Parameters
    ----------
    signals : sequence of str or int
        The signals handled (default :data:`STOP_SIGNALS`).
    interrupt : exception class or instance, optional
        Raised (once) from the handler, or at the end of :meth:`held` if the signal came inside.
    on_signal : callable, optional
        Called with the signal number on every handled signal (before ``interrupt``); it may
        raise to interrupt the code that runs.
    ignore : sequence of str or int
        Signals ignored while the guard is installed (a child process whose parent handles them).
    """

    def __init__(self, signals=STOP_SIGNALS, *, interrupt=None, on_signal=None, ignore=()):
        self.signals = tuple(_sig(s) for s in signals)
        self.ignored = tuple(_sig(s) for s in ignore)
        self.interrupt = interrupt
        self.on_signal = on_signal
        self.signum: int | None = None         # the first signal handled
        self._old: dict = {}
        self._depth = 0
        self._pending = False
        self._ended = False

    @property
    def signal_name(self) -> str | None:
        """The first signal's name (``SIGTERM``), None if none came."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def install(self) -> bool:
        """Install the handler; False (nothing changed) outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for sig in self.ignored:
            self._old.setdefault(sig, signal.signal(sig, signal.SIG_IGN))
        for sig in self.signals:
            self._old.setdefault(sig, signal.signal(sig, self._handle))
        return True

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, old in self._old.items():
            try:
                signal.signal(sig, old)
            except (TypeError, ValueError):    # None: a handler not installed from Python
                pass
        self._old.clear()

    def ending(self) -> None:
        """From here on (a run's ending), signals are ignored."""
        self._ended = True

    def _handle(self, signum, frame):
        if self._ended:
            return
        if self.signum is None:
            self.signum = int(signum)
        if self.on_signal is not None:
            self.on_signal(int(signum))
        if self.interrupt is None:
            return
        if self._depth:
            self._pending = True
            return
        self._ended = True
        raise self.interrupt

    @contextlib.contextmanager
    def held(self):
        """A block that a signal never cuts: its ``interrupt`` is raised when the block ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if not self._depth and self._pending and not self._ended:
                self._pending = False
                self._ended = True
                raise self.interrupt

    def __enter__(self):
        self.install()
        return self

    def __exit__(self, *exc) -> None:
        self.restore()
