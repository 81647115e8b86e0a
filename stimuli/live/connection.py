"""The live feed's connection state: what the overlay says about the server, and when.

States (:data:`NAMES`): ``connecting`` (nothing heard from the server yet), ``waiting for
players`` (the server talks, but no show with an active player has come), ``live``,
``server silent`` (nothing for :data:`~stimuli.live.defaults.SILENT_S` seconds or more; the
text counts the seconds), ``game over`` (the play mode went to ``time_over``; the text holds
the final score), ``reconnected`` (the server talks again after a silence, or a new game began:
shown for :data:`~stimuli.live.defaults.RECONNECTED_S` seconds). Each state's text is
recomputed from its cause at every update, so a message goes as soon as its cause is gone.
"""
from __future__ import annotations

import re

from stimuli.game import PLAYMODE_INDEX
from stimuli.live import defaults as D

CONNECTING, WAITING, LIVE, SILENT, GAME_OVER, RECONNECTED, LOG = range(7)
NAMES = ("connecting", "waiting for players", "live", "server silent", "game over",
         "reconnected", "log")
TIME_OVER = PLAYMODE_INDEX["time_over"]
_SECONDS = re.compile(r"\b\d+ s\b")


class ConnectionState:
    """The state machine of a monitor connection (pure: every input is an argument).

    Parameters
    ----------
    address : 'host:port' for the texts.
    silent_s : silence (s) after which the server counts as silent.
    reconnected_s : how long 'reconnected' is shown.
    """

    def __init__(self, address: str, silent_s: float = D.SILENT_S,
                 reconnected_s: float = D.RECONNECTED_S):
        self.address = address
        self.silent_s, self.reconnected_s = float(silent_s), float(reconnected_s)
        self.state, self.text = CONNECTING, f"connecting to {address}"
        self.changes = 0
        self.playing = False
        self._resets = 0
        self._was_live = False
        self._silent = False
        self._reconnected_t = None
        self._reconnected_text = ""

    def update(self, now: float, *, last_rx: float, players: int, playmode: int,
               score=(0, 0), teams=(None, None), resets: int = 0) -> bool:
        """Recompute the state; True when it changed (not merely its text).

        ``last_rx``: monotonic time of the last datagram (0: none yet); ``players``: active
        players in the newest show (0 also before any show); ``playmode``, ``score``,
        ``teams``: of the newest show; ``resets``: new games seen so far.
        """
        old = self.state
        silent = last_rx > 0 and now - last_rx >= self.silent_s
        if resets != self._resets:
            self._resets = resets
            if self._was_live:
                self._reconnected_t, self._reconnected_text = now, "reconnected: a new game"
        elif self._silent and not silent and last_rx > 0:
            self._reconnected_t, self._reconnected_text = now, "reconnected"
        self._silent = silent
        if last_rx <= 0:
            state, text = CONNECTING, f"connecting to {self.address}"
        elif silent:
            quiet = f"server silent for {now - last_rx:.0f} s"
            if old == GAME_OVER or (old == SILENT and self.text.startswith("game over")):
                state, text = GAME_OVER, f"{self._final(score, teams)} ({quiet})"
            else:
                state, text = SILENT, quiet
        else:
            if playmode == TIME_OVER and players:
                state, text = GAME_OVER, self._final(score, teams)
            elif not players:
                state, text = WAITING, "waiting for players"
            else:
                state, text = LIVE, "live"
        # shows with players come: 'live', also while it says 'reconnected'
        self.playing = state == LIVE
        if (state in (LIVE, WAITING) and self._reconnected_t is not None
                and now - self._reconnected_t < self.reconnected_s):
            state = RECONNECTED
            text = self._reconnected_text + ("" if text == "live" else f" - {text}")
        if state in (LIVE, GAME_OVER):
            self._was_live = True
        self.state, self.text = state, text
        if state != old:
            self.changes += 1
            return True
        return False

    @staticmethod
    def _final(score, teams) -> str:
        left, right = (t or "?" for t in teams)
        return f"game over: {left} {int(score[0])} : {int(score[1])} {right}"


def headline(text: str) -> str:
    """A state's text without its counting seconds (``server silent for N s``): what is
    printed once in the terminal, as the overlay words it."""
    return _SECONDS.sub("N s", text)
