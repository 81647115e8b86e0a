"""Hashing and writing the files that pass between the parts, defined once.

- :func:`sha256_file`, :func:`sha256_bytes`, :func:`sha256_chunks`: lowercase hex SHA-256.
- :func:`write_atomic`: a temporary file beside the target, fsync, rename, fsync of the folder,
  so a reader (or a power cut) sees the old file or the new one, never half of one.
- :func:`append_synced`: one append, fsync-ed before it returns; cut back on failure.
- :func:`dumps_json` / :func:`write_json` / :func:`to_json_types`: JSON through orjson,
  numpy scalars and arrays as numbers and lists, NaN and infinities as ``null``.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import orjson


# --- hashes ---------------------------------------------------------------------------------
def sha256_file(path) -> str:
    """SHA-256 of a file's bytes, read in blocks (memory stays flat)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def sha256_bytes(data: bytes) -> str:
    """SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_chunks(chunks) -> str:
    """SHA-256 of the concatenation of an iterable of byte strings."""
    h = hashlib.sha256()
    for c in chunks:
        h.update(c)
    return h.hexdigest()


# --- durable writes -------------------------------------------------------------------------
def fsync_dir(folder) -> None:
    """fsync a folder, so that a rename or a new file in it survives a power cut."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def write_atomic(path, data: bytes | str, *, sync_folder: bool = True) -> None:
    """Write ``data`` (bytes, or text as UTF-8) to ``path`` atomically and durably.

    Through ``<name>.tmp`` beside ``path``: write, fsync, rename over ``path``, then fsync of
    the folder (``sync_folder=False`` skips that last fsync where the caller can rebuild an
    older file after a power cut; the file is complete either way). On failure the temporary
    file is removed, ``path`` is unchanged and the ``OSError`` propagates.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = path.with_name(path.name + ".tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o666)
        try:
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    if sync_folder:
        fsync_dir(path.parent)


def append_synced(path, data: bytes) -> None:
    """Append ``data`` with one write, then fsync: on disk before this returns.

    If the write fails (a full disk), the file is cut back to its old length, so it never ends
    in half a row; the ``OSError`` propagates.
    """
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        size = os.fstat(fd).st_size
        try:
            _write_all(fd, data)
            os.fsync(fd)
        except OSError:
            try:
                os.ftruncate(fd, size)
                os.fsync(fd)
            except OSError:
                pass
            raise
    finally:
        os.close(fd)


# --- JSON -----------------------------------------------------------------------------------
def json_default(o):
    """``default=`` for :func:`json.dumps`: numpy scalars and arrays as Python values (for the
    files kept on the standard library's encoder, whose bytes older readers compare)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def _str_keys(obj):
    """``obj`` with the dict keys orjson cannot write (numpy scalars, tuples) as ``str(key)``."""
    if isinstance(obj, dict):
        return {(k if isinstance(k, (str, int, float, bool)) or k is None else str(k)):
                _str_keys(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_str_keys(v) for v in obj]
    return obj


def dumps_json(obj, *, indent: bool = True, default=None) -> bytes:
    """``obj`` as UTF-8 JSON (orjson), indented by 2 and ending in a newline by default.

    numpy scalars and arrays become numbers and lists, dict keys strings, tuples lists, NaN and
    infinities ``null``; ``default`` (e.g. ``str``) converts anything else, else TypeError.
    ``indent=False``: one line, no newline.
    """
    option = _OPTIONS | (orjson.OPT_INDENT_2 | orjson.OPT_APPEND_NEWLINE if indent else 0)
    try:
        return orjson.dumps(obj, default=default, option=option)
    except orjson.JSONEncodeError as exc:
        if "Dict key" not in str(exc):
            raise
        return orjson.dumps(_str_keys(obj), default=default, option=option)


def write_json(path, obj, *, default=None, sync_folder: bool = True) -> None:
    """:func:`dumps_json` written with :func:`write_atomic`."""
    write_atomic(path, dumps_json(obj, default=default), sync_folder=sync_folder)


def to_json_types(obj, *, default=None):
    """``obj`` as the plain Python values its JSON reads back as (numpy to Python, NaN and
    infinities to None, keys to strings, tuples to lists)."""
    return orjson.loads(dumps_json(obj, indent=False, default=default))
