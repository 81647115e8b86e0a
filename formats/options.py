"""The one "expected one of ..." check of a setting, a key or a cell."""
from __future__ import annotations

from formats.errors import FormatError


def option_problem(value, allowed, what: str, *, sep: str = ":") -> str | None:
    """``"{what} {value!r}{sep} expected one of A, B, C"`` if ``value`` is not in ``allowed``,
    else None (for checks that collect their problems or raise their own error)."""
    if value in allowed:
        return None
    return f"{what} {value!r}{sep} expected one of {', '.join(map(str, allowed))}"


def check_option(value, allowed, what: str, *, where=None, sep: str = ":",
                 error: type[Exception] = FormatError):
    """``value`` if it is one of ``allowed``, else ``error`` with the one-line message of
    :func:`option_problem`, after ``"{where}: "`` when given.

    Parameters
    ----------
    value
        The setting as given.
    allowed : collection
        The accepted values, listed in the message in their order.
    what : str
        What the value is, as the message names it (``"antialias"``, ``"--pace"``).
    where : str or path-like, optional
        The file and place (``"study.toml [render]"``).
    sep : str
        What follows the value (``":"``, ``";"``, ``","``): the wording each message had.
    error : type
        The exception raised: the caller's package error (the CLI prints it as one line).
    """
    problem = option_problem(value, allowed, what, sep=sep)
    if problem is None:
        return value
    raise error(problem if where is None else f"{where}: {problem}")
