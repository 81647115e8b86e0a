"""The kick sound: synthesised (no sample files) and played through the system audio.

A kick is a short thump: a low sine whose pitch drops, under a fast exponential decay, plus
a brief filtered noise click for the contact. Played with pyglet's media player when pyglet
finds an audio device (PulseAudio, OpenAL, ...); without one the viewer prints one notice and
stays silent.
"""
from __future__ import annotations

import io
import sys
import wave

import numpy as np

from stimuli.live import defaults as D


def kick_samples(rate: int = D.SOUND_RATE, seconds: float = D.KICK_SOUND_S,
                 level: float = D.KICK_SOUND_LEVEL, seed: int = 7) -> np.ndarray:
    """The kick waveform as float32 in [-1, 1] (mono)."""
    n = int(rate * seconds)
    t = np.arange(n) / rate
    freq = 95.0 + 140.0 * np.exp(-t / 0.015)              # pitch drop: a 'thud'
    phase = 2 * np.pi * np.cumsum(freq) / rate
    body = np.sin(phase) * np.exp(-t / 0.035)
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(n)
    noise = np.convolve(noise, np.ones(6) / 6, mode="same") * np.exp(-t / 0.004)
    x = body + 0.5 * noise
    x *= np.minimum(1.0, t / 0.001)                        # no click at the very start
    return (level * x / np.max(np.abs(x))).astype(np.float32)


def wav_bytes(samples: np.ndarray, rate: int = D.SOUND_RATE) -> bytes:
    """16-bit mono WAV file contents."""
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes((np.clip(samples, -1, 1) * 32767).astype("<i2").tobytes())
    return buf.getvalue()


class KickSound:
    """Plays the kick sound; ``available`` is False (one notice printed) without audio."""

    def __init__(self, enabled: bool = True, notice=None):
        self.available = False
        self.played = 0
        self.reason = ""
        self._source = None
        notice = notice or (lambda msg: print(msg, file=sys.stderr))
        if not enabled:
            self.reason = "sound off"
            return
        try:
            import pyglet.media as media
            from pyglet.media.codecs.wave import WaveDecoder

            driver = media.get_audio_driver()
            if driver is None or type(driver).__name__ == "SilentDriver":
                self.reason = "no audio device"
            else:
                data = wav_bytes(kick_samples())
                self._source = media.load("kick.wav", file=io.BytesIO(data), streaming=False,
                                          decoder=WaveDecoder())
                self.available = True
        except Exception as exc:      # any audio back-end problem: silent, with the reason
            self.reason = f"audio unavailable ({type(exc).__name__}: {exc})"
        if not self.available:
            notice(f"vrc view: kick sound off: {self.reason}")

    def play(self):
        """One kick (overlapping kicks overlap)."""
        if self.available:
            try:
                self._source.play()
                self.played += 1
            except Exception:
                self.available = False
