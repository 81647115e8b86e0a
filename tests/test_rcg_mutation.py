"""Mutated real logs: every case ends in a clean LogError or a valid game, never another error."""
from __future__ import annotations

import gzip
import random
import subprocess
import sys

import numpy as np
import pytest

from stimuli.errors import LogError
from stimuli.game import N_SLOTS
from stimuli.rcg import read_game


def _check_valid(g):
    F = g.n_frames
    assert g.pos.shape == (F, N_SLOTS, 2) and g.state.shape == (F, N_SLOTS)
    assert g.counters.shape == (F, N_SLOTS, 12) and g.ball.shape == (F, 4)
    if F > 1:
        assert (np.diff(g.time.astype(np.int64)) >= 0).all()
    assert (g.kicks["frame"] < max(F, 1)).all()


def _mutate(lines: list[bytes], rng: random.Random) -> tuple[str, bytes]:
    kind = rng.choice(["truncate", "flip", "drop", "duplicate", "header", "swap", "cut_line", "insert_junk"])
    data = b"\n".join(lines)
    if kind == "truncate":
        return kind, data[: rng.randrange(len(data))]
    if kind == "flip":
        b = bytearray(data)
        for _ in range(rng.randint(1, 5)):
            i = rng.randrange(len(b))
            b[i] = rng.randrange(256)
        return kind, bytes(b)
    if kind == "drop":
        out = list(lines)
        for _ in range(rng.randint(1, 20)):
            del out[rng.randrange(len(out))]
        return kind, b"\n".join(out)
    if kind == "duplicate":
        out = list(lines)
        for _ in range(rng.randint(1, 20)):
            i = rng.randrange(len(out))
            out.insert(i, out[i])
        return kind, b"\n".join(out)
    if kind == "header":
        return kind, rng.choice([b"ULG7", b"ULG", b"XYZ5", b"", b"ULG5 extra", b"\x00\x01"]) + b"\n" + b"\n".join(lines[1:])
    if kind == "swap":
        out = list(lines)
        i = rng.randrange(1, len(out) - 1)
        j = rng.randrange(1, len(out) - 1)
        out[i], out[j] = out[j], out[i]
        return kind, b"\n".join(out)
    if kind == "cut_line":
        out = list(lines)
        i = rng.randrange(len(out))
        out[i] = out[i][: rng.randrange(len(out[i]) + 1)]
        return kind, b"\n".join(out)
    out = list(lines)
    out.insert(rng.randrange(len(out)), rng.choice([b"garbage", b"(show x)", b"((b) 1 2)", b"(team 1 a)", b"{}"]))
    return kind, b"\n".join(out)


def _sample_logs(shared_logs, tmp_path):
    # small real logs: a 7-vs-7 ULG5 game, an 11-vs-11 ULG6 game cut at 200 show lines, and the
    # head of the JSON log closed again
    ulg5 = gzip.decompress((next((shared_logs / "renilson-robocup2d").glob("*.rcg.gz"))).read_bytes()).split(b"\n")
    ulg6 = gzip.decompress((next((shared_logs / "lcabriq99-modosdejuego").glob("*.rcg.gz"))).read_bytes()).split(b"\n")[:230]
    js = gzip.decompress((next((shared_logs / "rcssserver-5v5").glob("g09_*.rcg.gz"))).read_bytes()).split(b"\n")[:260]
    js[-1] = js[-1].rstrip(b",")
    js.append(b"]")
    return {"ulg5": ulg5, "ulg6": ulg6, "json": js}


def test_mutations_end_cleanly(shared_logs, tmp_path):
    rng = random.Random(20261212)
    logs = _sample_logs(shared_logs, tmp_path)
    outcomes = {"error": 0, "valid": 0, "lenient_valid": 0}
    for i in range(240):
        name = ["ulg5", "ulg6", "json"][i % 3]
        kind, data = _mutate(logs[name], rng)
        gz = rng.random() < 0.3
        p = tmp_path / (f"m{i}_{name}_{kind}.rcg" + (".gz" if gz else ""))
        p.write_bytes(gzip.compress(data, compresslevel=1) if gz else data)
        try:
            g = read_game(p, cache=False)
            _check_valid(g)
            outcomes["valid"] += 1
        except LogError as exc:
            msg = str(exc)
            assert msg.startswith(str(p)) and "\n" not in msg, msg
            outcomes["error"] += 1
            try:
                g = read_game(p, lenient=True, cache=False)
                _check_valid(g)
                outcomes["lenient_valid"] += 1
            except LogError:
                pass
    # both outcomes happen: the test really exercises damaged and harmless mutations
    assert outcomes["error"] > 40 and outcomes["valid"] > 40, outcomes
    assert outcomes["lenient_valid"] > 10, outcomes


def test_damaged_gzip(shared_logs, tmp_path):
    raw = (next((shared_logs / "renilson-robocup2d").glob("*.rcg.gz"))).read_bytes()
    cut = tmp_path / "cut.rcg.gz"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(LogError, match="gzip stream is cut short"):
        read_game(cut, cache=False)
    bad = bytearray(raw)
    for i in range(200, 260):
        bad[i] ^= 0x5A
    dmg = tmp_path / "damaged.rcg.gz"
    dmg.write_bytes(bytes(bad))
    with pytest.raises(LogError, match="damaged gzip stream"):
        read_game(dmg, cache=False)


def test_garbled_line_names_line_and_lenient_counts(shared_logs, tmp_path):
    lines = gzip.decompress((next((shared_logs / "renilson-robocup2d").glob("*.rcg.gz"))).read_bytes()).split(b"\n")
    shows = [i for i, l in enumerate(lines) if l.startswith(b"(show ")]
    k = shows[100]
    lines[k] = lines[k].replace(b"(v h", b"(v ?", 1)
    p = tmp_path / "garbled.rcg"
    p.write_bytes(b"\n".join(lines))
    with pytest.raises(LogError, match=rf"garbled.rcg:{k + 1}:\d+: garbled player entry"):
        read_game(p, cache=False)
    g = read_game(p, lenient=True, cache=False)
    assert g.skipped_lines == 1 and g.n_frames == len(shows) - 1
    # the command line says it cleanly, and --lenient reports the count
    r = subprocess.run([sys.executable, "-m", "vrc", "logs", "info", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().startswith("vrc: error:") and f":{k + 1}:" in r.stderr
    r = subprocess.run([sys.executable, "-m", "vrc", "logs", "info", "--lenient", str(p)], capture_output=True, text=True)
    assert r.returncode == 0 and "skipped 1 damaged line" in r.stdout


def test_truncated_log_reads_and_cut_last_line_is_reported(shared_logs, tmp_path):
    lines = gzip.decompress((next((shared_logs / "renilson-robocup2d").glob("*.rcg.gz"))).read_bytes()).split(b"\n")
    whole = tmp_path / "short.rcg"
    whole.write_bytes(b"\n".join(lines[:300]) + b"\n")  # cut at a line boundary: a valid, shorter game
    g = read_game(whole, cache=False)
    assert g.n_frames > 0
    cut = tmp_path / "cut.rcg"
    cut.write_bytes(b"\n".join(lines[:300])[:-40])
    with pytest.raises(LogError, match="last line is cut"):
        read_game(cut, cache=False)
    assert read_game(cut, lenient=True, cache=False).skipped_lines == 1
