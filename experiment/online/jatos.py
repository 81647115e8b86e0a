"""`vrc online import`: JATOS results -> the same participant folders as `vrc online serve`.

On JATOS (``vrc online build --jatos``) the page sends every post with
``jatos.appendResultData`` as one JSON line ``{"kind": ..., "body": ...}``. JATOS exports
them as text (one component result after another) or as a results archive (.zip with a
``data.txt`` per component result). Each line goes through the same
:class:`~experiment.online.records.DataSink` as a post to the server, in its order, so the
files are identical, the lab's trial order is checked the same way and nothing is overwritten
(a line already imported is confirmed again, as a resent post is).

Secrets: on JATOS no server answers the page, so the page makes its session's secret itself
(``crypto.getRandomValues``, 256 bits, kept in localStorage) and puts it in every line; the
first session line of a participant makes it the owner's (only its sha256 is stored), and a
line with another secret (the same ID in a second browser) is set aside, counted and named,
as the server refuses it with 403. Lines without a secret (exports of older sites) are
imported as before: JATOS's own study links then decide who may write.
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

from experiment.errors import SessionError
from experiment.online.records import DataSink, PostError


def _texts(path: Path):
    """(name, text) of every result data text in a .txt or a JATOS results .zip."""
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            for name in sorted(z.namelist()):
                if name.endswith(".txt"):
                    yield f"{path}:{name}", z.read(name).decode("utf-8", errors="replace")
    else:
        yield str(path), path.read_text(encoding="utf-8", errors="replace")


def import_results(results: Path | str, site: Path | str, data_dir: Path | str,
                   log=print) -> dict:
    """Import every result line; returns counts. SessionError names the file and line of a
    line that is not a post of the page, or that the data sink refuses."""
    results = Path(results)
    if not results.is_file():
        raise SessionError(f"{results}: not found (expected JATOS result data: .txt or .zip)")
    sink = DataSink(site, data_dir, log=lambda m: None, client_secrets=True)
    counts = {"lines": 0, "stored": 0, "again": 0, "other_browser": 0}
    for name, text in _texts(results):
        for i, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                kind, body = rec["kind"], rec["body"]
            except (json.JSONDecodeError, KeyError, TypeError):
                raise SessionError(f"{name}, line {i}: not a post of the page (expected "
                                   f'{{"kind": ..., "body": {{...}}}})') from None
            try:
                answer = sink.handle(kind, body)
            except PostError as exc:
                if exc.status == 403:          # the same ID in another browser: set aside
                    counts["other_browser"] += 1
                    log(f"{name}, line {i}: set aside ({exc.message})")
                    continue
                raise SessionError(f"{name}, line {i}: refused ({exc.message})") from None
            counts["lines"] += 1
            counts["again" if answer.get("duplicate") else "stored"] += 1
    log(f"imported {counts['lines']} result lines from {results} into {data_dir} "
        f"({counts['again']} already there"
        + (f", {counts['other_browser']} from another browser set aside)" if counts["other_browser"]
           else ")"))
    return counts
