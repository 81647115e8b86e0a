"""The one error of the formats package: a file that does not hold what it should."""
from __future__ import annotations


class FormatError(ValueError):
    """Bad content in a file that passes between the parts, as one line.

    Parameters
    ----------
    message : str
        What is wrong and what was expected (one line).
    where : str or path-like, optional
        The file and the place (``"trials.csv:12"``, ``"manifest.json: clips[3].sha256"``).
        When given, the message reads ``"{where}: {message}"``.
    """

    def __init__(self, message: str, where=None):
        self.where = None if where is None else str(where)
        self.detail = message
        super().__init__(message if where is None else f"{where}: {message}")
