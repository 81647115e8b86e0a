"""The streaming H.264 encoder, probing, and the synthesised kick sound (real files)."""
from __future__ import annotations

import hashlib
import wave

import numpy as np
import pytest

from stimuli.errors import StimuliError
from stimuli.video import (VideoWriter, frame_at, kick_sample, kick_track, mux_audio, probe,
                           sha256_file, write_wav)

W, H = 320, 180


def _frames(n, fmt="rgba"):
    """Moving gradients (deterministic), as bytes in the given layout."""
    yy, xx = np.mgrid[0:H, 0:W]
    for k in range(n):
        r = (xx * 255 // W + 3 * k) % 256
        g = (yy * 255 // H) % 256
        b = np.full_like(r, (40 + 5 * k) % 256)
        img = np.stack([r, g, b], -1).astype(np.uint8)
        if fmt == "rgba":
            yield np.concatenate([img, np.full((H, W, 1), 255, np.uint8)], -1).tobytes()
        elif fmt == "rgb24":
            yield img.tobytes()
        else:                                                     # I420, grey levels
            y = np.full((H, W), 16 + (k * 5) % 200, np.uint8)
            yield y.tobytes() + np.full(W * H // 2, 128, np.uint8).tobytes()


@pytest.mark.parametrize("fmt", ["rgba", "rgb24", "yuv420p"])
def test_writer_makes_h264_yuv420p_faststart_without_audio(tmp_path, fmt):
    path = tmp_path / "clip.mp4"
    frames = list(_frames(40, fmt))
    with VideoWriter(path, W, H, pix_fmt=fmt) as vw:
        for f in frames:
            vw.write(f)
    info = probe(path)
    assert info["frames"] == 40 and info["fps"] == 20.0
    assert (info["width"], info["height"]) == (W, H)
    assert abs(info["duration_s"] - 2.0) < 1e-6
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p" and not info["audio"]
    assert vw.frames_sha256 == hashlib.sha256(b"".join(frames)).hexdigest()
    data = path.read_bytes()
    assert 0 <= data.find(b"moov") < data.find(b"mdat")          # +faststart: index first
    # the same frames give the same file
    path2 = tmp_path / "again.mp4"
    with VideoWriter(path2, W, H, pix_fmt=fmt) as vw2:
        for f in frames:
            vw2.write(f)
    assert sha256_file(path) == sha256_file(path2)


def test_decoded_frames_match_the_input(tmp_path):
    path = tmp_path / "clip.mp4"
    frames = list(_frames(10, "rgb24"))
    with VideoWriter(path, W, H, pix_fmt="rgb24", crf=12) as vw:
        for f in frames:
            vw.write(f)
    got = frame_at(path, 5).astype(int)
    want = np.frombuffer(frames[5], np.uint8).reshape(H, W, 3).astype(int)
    assert np.abs(got - want).mean() < 4
    with pytest.raises(StimuliError, match="has no frame 99"):
        frame_at(path, 99)


def test_i420_frames_reach_the_encoder_unconverted(tmp_path):
    # the renderer's I420 is BT.709 already: a pitch green must come back as it went in (an
    # untagged input was taken for BT.601 and converted: Y off by about 6 levels, U/V more)
    import av
    yy = np.mgrid[0:H, 0:W][0]
    y = (60 + yy * 100 // H).astype(np.uint8)
    uv = np.concatenate([np.full(W * H // 4, 100, np.uint8), np.full(W * H // 4, 90, np.uint8)])
    frame = y.tobytes() + uv.tobytes()
    path = tmp_path / "green.mp4"
    with VideoWriter(path, W, H, pix_fmt="yuv420p", crf=12) as vw:
        for _ in range(5):
            vw.write(frame)
    with av.open(str(path)) as box:
        got = next(box.decode(video=0)).to_ndarray(format="yuv420p").ravel().astype(int)
    want = np.frombuffer(frame, np.uint8).astype(int)
    assert np.abs(got[:W * H] - want[:W * H]).mean() < 1.0                 # Y
    assert np.abs(got[W * H:] - want[W * H:]).mean() < 1.0                 # U, V


def test_writer_errors(tmp_path):
    with pytest.raises(StimuliError, match="even"):
        VideoWriter(tmp_path / "x.mp4", 321, 180)
    with pytest.raises(StimuliError, match="pixel format"):
        VideoWriter(tmp_path / "x.mp4", 320, 180, pix_fmt="bgr48")
    vw = VideoWriter(tmp_path / "x.mp4", W, H)
    with pytest.raises(StimuliError, match="expected 230400"):
        vw.write(b"\0" * 10)
    vw.abort()
    assert not (tmp_path / "x.mp4").exists()


def test_full_disk_is_a_clean_error():
    # /dev/full fails every write with ENOSPC, like a full disk
    vw = VideoWriter("/dev/full", W, H)
    with pytest.raises(StimuliError, match="video encoding failed"):
        for f in _frames(40):
            vw.write(f)
        vw.close()


def test_probe_of_a_non_video(tmp_path):
    p = tmp_path / "not.mp4"
    p.write_bytes(b"hello")
    with pytest.raises(StimuliError, match="not a readable video"):
        probe(p)


def test_kick_sound_is_synthesised_at_the_kick_times(tmp_path):
    s = kick_sample()
    assert np.abs(s).max() == pytest.approx(1.0) and len(s) > 1000
    assert np.array_equal(s, kick_sample())                    # deterministic
    track = kick_track([0.5, 1.25], 2.0)
    assert track.dtype == np.int16 and len(track) == 88200
    env = np.abs(track.astype(float))
    assert env[:int(0.5 * 44100)].max() == 0                   # silent before the first kick
    assert env[int(0.5 * 44100):int(0.56 * 44100)].max() > 10000
    assert env[int(0.8 * 44100):int(1.25 * 44100)].max() == 0
    assert env[int(1.25 * 44100):int(1.31 * 44100)].max() > 10000
    wav = tmp_path / "k.wav"
    write_wav(wav, track)
    with wave.open(str(wav)) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()) == \
            (1, 2, 44100, 88200)
    video = tmp_path / "v.mp4"
    with VideoWriter(video, W, H) as vw:
        for f in _frames(40):
            vw.write(f)
    out = tmp_path / "v_sound.mp4"
    mux_audio(video, wav, out)
    info = probe(out)
    assert info["audio"] and info["frames"] == 40
    assert not probe(video)["audio"]
