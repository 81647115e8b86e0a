"""formats.files: hashes, the durable atomic writer, append-and-sync, the orjson JSON writer."""
import errno
import hashlib
import json
import math
import os

import numpy as np
import pytest

from formats.files import (append_synced, dumps_json, json_default, sha256_bytes, sha256_chunks,
                           sha256_file, to_json_types, write_atomic, write_json)


def test_hashes_agree_with_hashlib(tmp_path):
    data = os.urandom(3 << 20) + b"tail"                   # more than one read block
    p = tmp_path / "clip.mp4"
    p.write_bytes(data)
    want = hashlib.sha256(data).hexdigest()
    assert sha256_file(p) == sha256_bytes(data) == want
    assert sha256_chunks([data[:7], data[7:1000], data[1000:]]) == want
    assert sha256_chunks([]) == hashlib.sha256(b"").hexdigest()


def _count_fsyncs(monkeypatch):
    synced = []
    real = os.fsync

    def fsync(fd):
        synced.append(os.path.realpath(f"/proc/self/fd/{fd}"))
        real(fd)
    monkeypatch.setattr(os, "fsync", fsync)
    return synced


def test_write_atomic_replaces_and_syncs_file_and_folder(tmp_path, monkeypatch):
    p = tmp_path / "session.json"
    p.write_text("old")
    synced = _count_fsyncs(monkeypatch)
    write_atomic(p, "néw")
    assert p.read_bytes() == "néw".encode() and not (tmp_path / "session.json.tmp").exists()
    # the temporary file is synced before the rename, then the folder after it
    assert synced == [str(tmp_path / "session.json.tmp"), str(tmp_path)]
    synced.clear()
    write_atomic(p, b"bytes", sync_folder=False)
    assert p.read_bytes() == b"bytes" and synced == [str(tmp_path / "session.json.tmp")]


def _full_disk(monkeypatch, room):
    real = os.write
    left = [room]

    def write(fd, data):
        if left[0] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = real(fd, bytes(data)[:left[0]])
        left[0] -= n
        return n
    monkeypatch.setattr(os, "write", write)


def test_write_atomic_on_a_full_disk_leaves_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "manifest.json"
    write_atomic(p, b"old version\n")
    _full_disk(monkeypatch, room=4)
    with pytest.raises(OSError) as exc:
        write_atomic(p, b"the new version\n")
    assert exc.value.errno == errno.ENOSPC
    monkeypatch.undo()
    assert p.read_bytes() == b"old version\n" and sorted(os.listdir(tmp_path)) == ["manifest.json"]


def test_append_synced_appends_syncs_and_cuts_back_a_failed_row(tmp_path, monkeypatch):
    p = tmp_path / "trials.csv"
    append_synced(p, b"a,b\n")
    synced = _count_fsyncs(monkeypatch)
    append_synced(p, b"1,2\n")
    assert p.read_bytes() == b"a,b\n1,2\n" and synced == [str(p)]
    _full_disk(monkeypatch, room=3)
    with pytest.raises(OSError):
        append_synced(p, b"3,4,5,6\n")                    # 3 bytes get through, then ENOSPC
    monkeypatch.undo()
    assert p.read_bytes() == b"a,b\n1,2\n"               # never half a row


def test_dumps_json_numpy_nan_and_layout():
    obj = {"i": np.int64(3), "f": np.float64(0.5), "b": np.bool_(True), "nan": float("nan"),
           "inf": np.float64("inf"), "arr": np.array([1.5, np.nan]), "t": (1, 2), 4: "key",
           "é": "ü", "empty": {}}
    out = dumps_json(obj)
    assert out.endswith(b"}\n") and b'\n  "i": 3,\n' in out and "é".encode() in out
    assert json.loads(out) == {"i": 3, "f": 0.5, "b": True, "nan": None, "inf": None,
                               "arr": [1.5, None], "t": [1, 2], "4": "key", "é": "ü", "empty": {}}
    # the indented layout the standard library writes (today's readers see the same text)
    plain = {"a": [1, {"b": "c"}], "e": [], "n": None, "x": 0.25}
    assert dumps_json(plain) == (json.dumps(plain, indent=2, ensure_ascii=False) + "\n").encode()
    assert dumps_json(plain, indent=False) == json.dumps(plain, separators=(",", ":")).encode()
    with pytest.raises(TypeError):
        dumps_json({"x": object()})
    assert json.loads(dumps_json({"x": {1, 2} and frozenset()}, default=str)) == {"x": "frozenset()"}


def test_to_json_types_is_what_the_file_reads_back(tmp_path):
    obj = {"p": np.float32(0.25), "n": [np.int32(-2), float("nan")], "k": {np.int64(1): True}}
    clean = to_json_types(obj)
    assert clean == {"p": 0.25, "n": [-2, None], "k": {"1": True}}
    assert type(clean["n"][0]) is int and clean["n"][1] is None
    write_json(tmp_path / "results.json", obj)
    assert json.loads((tmp_path / "results.json").read_text()) == clean


def test_json_default_for_the_standard_encoder():
    text = json.dumps({"a": np.arange(3), "b": np.float64("nan"), "c": np.int16(7)},
                      default=json_default)
    back = json.loads(text)
    assert back["a"] == [0, 1, 2] and math.isnan(back["b"]) and back["c"] == 7
    with pytest.raises(TypeError):
        json_default(object())
