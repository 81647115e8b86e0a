"""The kick sound: synthesised, a valid WAV; without an audio device one notice, silence."""
from __future__ import annotations

import io
import wave

import numpy as np

from stimuli.live.sound import KickSound, kick_samples, wav_bytes


def test_kick_is_a_short_decaying_thump():
    x = kick_samples(rate=44100, seconds=0.12)
    assert x.dtype == np.float32 and x.shape == (int(44100 * 0.12),)
    assert 0.5 < np.abs(x).max() <= 1.0
    q = len(x) // 4
    energy = [float(np.mean(x[i * q:(i + 1) * q] ** 2)) for i in range(4)]
    assert energy[0] > 5 * energy[3]                       # decays
    spec = np.abs(np.fft.rfft(x))
    freqs = np.fft.rfftfreq(len(x), 1 / 44100)
    assert 60 < freqs[np.argmax(spec)] < 400               # a low thump
    np.testing.assert_array_equal(kick_samples(), kick_samples())   # no randomness between calls


def test_wav_bytes_read_back():
    x = kick_samples()
    with wave.open(io.BytesIO(wav_bytes(x)), "rb") as w:
        assert w.getnchannels() == 1 and w.getsampwidth() == 2 and w.getframerate() == 44100
        y = np.frombuffer(w.readframes(w.getnframes()), "<i2") / 32767
    np.testing.assert_allclose(y, x, atol=1e-4)


def test_without_audio_device_one_notice():
    notices = []
    s = KickSound(True, notice=notices.append)
    if s.available:          # a machine with sound: playing must work
        s.play()
        assert s.played == 1
    else:
        assert len(notices) == 1 and "kick sound off" in notices[0]
        s.play()
        s.play()
        assert s.played == 0 and len(notices) == 1
    off = KickSound(False, notice=notices.append)
    assert not off.available and off.reason == "sound off"
