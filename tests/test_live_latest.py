"""The latest-value shared buffer: across real processes, never a torn record, the reader
always gets the newest, the writer never waits."""
from __future__ import annotations

import multiprocessing as mp
import time

import numpy as np
import pytest

from stimuli.live.latest import LatestBuffer

DTYPE = np.dtype([("seq", "i8"), ("payload", "f8", (2000,)), ("tail", "i8")])


def _writer(name, n, done, go):
    buf = LatestBuffer(DTYPE, name=name)
    rec = buf.record()
    go.wait(60)                          # the reader is reading
    t_min = time.monotonic() + 1.0       # write at least n records and for at least 1 s
    i = 0
    while i < n or time.monotonic() < t_min:
        i += 1
        rec["seq"] = i
        rec["payload"] = i
        rec["tail"] = i
        buf.write(rec)
    done.value = i
    buf.close()


def test_reader_never_sees_a_torn_record():
    ctx = mp.get_context("spawn")
    buf = LatestBuffer(DTYPE)
    done, go = ctx.Value("q", 0), ctx.Event()
    n = 20000
    p = ctx.Process(target=_writer, args=(buf.name, n, done, go))
    p.start()
    try:
        seen = []
        t_end = time.monotonic() + 60
        go.set()
        while done.value == 0 and time.monotonic() < t_end:
            seq, rec = buf.read()
            if seq:
                # every field written in one record: all equal, never a mix of two
                assert rec["seq"] == rec["tail"] == rec["payload"][0] == rec["payload"][-1]
                assert (rec["payload"] == rec["seq"]).all()
                assert seq == rec["seq"]          # the counter names the record it guards
                seen.append(int(rec["seq"]))
        n = done.value
        assert n >= 20000
        seq, rec = buf.read()
        assert seq == n and rec["seq"] == n       # the newest, once the writer is done
        assert len(seen) > 10
        assert all(b >= a for a, b in zip(seen, seen[1:]))   # never goes back
        assert max(seen) > 0 and len(set(seen)) < n          # records were dropped, not queued
    finally:
        p.join(timeout=30)
        buf.close()


def test_dict_write_and_empty_buffer():
    buf = LatestBuffer(DTYPE)
    try:
        assert buf.read()[0] == 0
        buf.write({"seq": 7, "tail": 9})
        seq, rec = buf.read()
        assert seq == 1 and rec["seq"] == 7 and rec["tail"] == 9
        other = LatestBuffer(DTYPE, name=buf.name)        # a second handle sees the same
        assert other.read()[1]["tail"] == 9
        other.close()
    finally:
        buf.close()


def test_attach_to_missing_buffer_fails():
    with pytest.raises(FileNotFoundError):
        LatestBuffer(DTYPE, name="vrc_no_such_buffer_here")
