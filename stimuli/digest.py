"""The one SHA-256 helper of :mod:`stimuli`: hashes of files and bytes, as lowercase hex."""
from __future__ import annotations

import hashlib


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
