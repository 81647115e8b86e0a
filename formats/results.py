"""results.json of ``vrc analyze``: its format name, version and top-level keys (docs/results.md).

To add a key: the analysis writes it (analysis.report), docs/results.md says what it means;
keys are only ever added (:data:`RESULTS_VERSION` stays 1).
"""
from __future__ import annotations

RESULTS_FILE = "results.json"
RESULTS_FORMAT = "vrc-analysis-results"
RESULTS_VERSION = 1
#: Keys every results.json has, whatever the task.
RESULTS_KEYS: tuple[str, ...] = ("format", "format_version", "created", "software", "inputs")


def is_results(d) -> bool:
    """True for a results.json object of this format (any version 1 file, any extra keys)."""
    return isinstance(d, dict) and d.get("format") == RESULTS_FORMAT \
        and d.get("format_version") == RESULTS_VERSION
