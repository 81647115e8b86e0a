"""Participant IDs that can name a data folder on every lab computer (lab and online)."""
from __future__ import annotations

import os
from pathlib import Path

#: Names Windows reserves for devices, in any case and also with an extension (``nul.txt``):
#: a folder of that name cannot be made there (Microsoft, "Naming Files, Paths, and Namespaces").
RESERVED_NAMES: frozenset[str] = frozenset(
    {"CON", "PRN", "AUX", "NUL"} | {f"{d}{i}" for d in ("COM", "LPT") for i in range(10)})


def reserved_name_problem(participant: str) -> str | None:
    """Why ``participant`` is a name Windows reserves for a device (``CON``, ``nul.txt``,
    ``COM1``, ...), in one line; None if it is not."""
    if participant.split(".", 1)[0].rstrip(" ").upper() not in RESERVED_NAMES:
        return None
    return (f"participant {participant!r}: a name Windows reserves for a device (CON, PRN, "
            f"AUX, NUL, COM0-COM9, LPT0-LPT9, in any case); its data folder could not be "
            f"copied to a Windows computer. Choose another participant ID")


def case_twin(data_dir: Path | str, participant: str) -> str | None:
    """The name of another folder in ``data_dir`` that differs from ``participant`` only in
    case (``con`` beside ``CON``: one folder on the case-insensitive file systems of macOS and
    Windows), or None."""
    folder = Path(data_dir)
    try:
        names = [e.name for e in os.scandir(folder)] if folder.is_dir() else []
    except OSError:
        names = []
    key = participant.casefold()
    return next((n for n in sorted(names) if n != participant and n.casefold() == key), None)


def participant_id_problem(data_dir: Path | str, participant: str) -> str | None:
    """Why ``participant`` cannot name a new folder in ``data_dir``, in one line; None if it can.

    Checks what the ID's syntax (lab or online) does not: a Windows reserved name
    (:func:`reserved_name_problem`), and another folder in ``data_dir`` whose name differs only
    in case (:func:`case_twin`). The lab session calls it; the online server calls both parts.
    """
    problem = reserved_name_problem(participant)
    if problem:
        return problem
    name = case_twin(data_dir, participant)
    if name is not None:
        return (f"participant {participant!r}: {Path(data_dir) / name} already exists; IDs that "
                f"differ only in case are one folder on macOS and Windows. Use "
                f"--participant {name} for that participant, or choose another ID")
    return None
