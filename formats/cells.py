"""Text cells of the CSV files a spreadsheet may open (trials.csv of the lab and online).

A text cell that begins with ``= + - @``, a tab or CR is a formula in a spreadsheet (OWASP,
"CSV Injection"): it is written with one ``'`` before it and read back without it. Statistics
(``-0.5``) are never escaped, so only the text columns go through :func:`escape_cell`.
"""
from __future__ import annotations

import csv
import io

#: A text cell that begins with one of these is a formula in a spreadsheet; the quote is here
#: so that an escaped cell reads back unambiguously.
FORMULA_START: tuple[str, ...] = ("=", "+", "-", "@", "\t", "\r", "'")


def escape_cell(value) -> str:
    """A text cell as OWASP recommends: one ``'`` before a leading ``= + - @``, tab or CR.

    A cell that already begins with ``'`` gets one more, so :func:`unescape_cell` gives back
    exactly the value. Use it only on text columns: a statistic (``-0.5``) stays a number.
    """
    s = "" if value is None else str(value)
    return "'" + s if s.startswith(FORMULA_START) else s


def unescape_cell(value: str) -> str:
    """The value :func:`escape_cell` escaped; an older, unescaped cell is returned as it is."""
    return value[1:] if value[:1] == "'" and value[1:2] and value[1:2] in FORMULA_START else value


def escape_row(row: dict, text_columns) -> dict:
    """``row`` with the cells of ``text_columns`` escaped (:func:`escape_cell`); others as
    they are."""
    return {k: escape_cell(v) if k in text_columns else v for k, v in row.items()}


def csv_line(values) -> bytes:
    """One CSV row (``csv`` module's quoting, ``\\n`` line end) as UTF-8 bytes."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue().encode("utf-8")


def csv_lines(rows) -> bytes:
    """Many CSV rows with one writer, as :func:`csv_line` writes each."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue().encode("utf-8")
