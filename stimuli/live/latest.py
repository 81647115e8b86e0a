"""A latest-value buffer in shared memory: one writer, any number of readers, no locks.

The writer publishes whole records; a reader always gets the newest complete record. A
sequence counter (a *seqlock*) makes this lock-free: the writer makes the counter odd, writes
the record, and makes it even again; a reader copies the record between two reads of the
counter and retries if the counter moved or was odd. The writer never waits for a reader
(a slow renderer just misses records: frames are dropped, never delayed) and a reader never
blocks the writer.
"""
from __future__ import annotations

import time
from multiprocessing import shared_memory

import numpy as np

_HEADER = 16  # uint64 sequence counter + padding


class LatestBuffer:
    """Shared newest record of a fixed numpy structured dtype.

    Parameters
    ----------
    dtype : numpy dtype of the record (structured, fixed size).
    name : attach to an existing buffer of this name (``None``: create a new one).
    """

    def __init__(self, dtype, name: str | None = None):
        self.dtype = np.dtype(dtype)
        size = _HEADER + self.dtype.itemsize
        self.owner = name is None
        self.shm = shared_memory.SharedMemory(name=name, create=self.owner, size=size)
        buf = self.shm.buf
        self._seq = np.ndarray((1,), np.uint64, buf, 0)
        self._rec = np.ndarray((1,), self.dtype, buf, _HEADER)
        if self.owner:
            self._seq[0] = 0
        self.retries = 0

    @property
    def name(self) -> str:
        return self.shm.name

    @property
    def sequence(self) -> int:
        """Records published so far (the counter divided by two)."""
        return int(self._seq[0]) // 2

    # -- writer ---------------------------------------------------------------------------
    def write(self, record) -> int:
        """Publish ``record`` (a structured scalar/array of the dtype, or a dict of fields)."""
        s = int(self._seq[0])
        self._seq[0] = s + 1                     # odd: a write is in progress
        if isinstance(record, dict):
            for k, v in record.items():
                self._rec[k][0] = v
        else:
            self._rec[0] = record
        self._seq[0] = s + 2
        return (s + 2) // 2

    def record(self) -> np.ndarray:
        """A zeroed record to fill and :meth:`write`."""
        return np.zeros((), self.dtype)

    # -- reader ---------------------------------------------------------------------------
    def read(self, timeout: float = 1.0):
        """(sequence, copy of the newest record); sequence 0 = nothing published yet.

        Never blocks on the writer: retries only while a write is in progress (a few
        microseconds), for at most ``timeout`` seconds.
        """
        deadline = time.monotonic() + timeout
        while True:
            s1 = int(self._seq[0])
            if not s1 & 1:
                rec = self._rec[0].copy()
                if int(self._seq[0]) == s1:
                    return s1 // 2, rec
            self.retries += 1
            if time.monotonic() > deadline:
                raise TimeoutError("the latest-value buffer stayed busy (writer died mid-write?)")

    def close(self):
        self._seq = self._rec = None
        self.shm.close()
        if self.owner:
            try:
                self.shm.unlink()
            except FileNotFoundError:
                pass
