"""Completeness of each participant's data: who enters the repeated-measures ANOVA, and why not.

A repeated-measures ANOVA needs every participant in every cell; a participant with missing
trials would also weigh the cells unequally. Such participants are listed with the missing trials
and left out of the ANOVA (never silently: the report and results.json name them).
"""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from analysis import defaults


@dataclass
class Completeness:
    """Result of :func:`check_completeness`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per participant: ``participant``, ``n_trials``, ``n_expected``, ``missing_trials``
        (list of "sequence/condition"), ``missing_cells`` (conditions without any trial),
        ``complete`` (bool).
    expected : list of tuple
        The (sequence_id, condition) pairs every participant should have.
    expected_source : str
        Where the expected design came from (the manifest, or the union of all participants).
    """

    table: pd.DataFrame
    expected: list[tuple[str, str]]
    expected_source: str

    @property
    def complete(self) -> list[str]:
        return self.table.loc[self.table["complete"], "participant"].tolist()

    @property
    def incomplete(self) -> dict[str, str]:
        """participant -> human-readable reason."""
        out = {}
        for r in self.table[~self.table["complete"]].itertuples():
            parts = [f"{r.n_trials} of {r.n_expected} main trials"]
            if r.missing_cells:
                parts.append("no trial in condition(s) " + ", ".join(r.missing_cells))
            if r.missing_trials:
                shown = ", ".join(r.missing_trials[:8]) + (" ..." if len(r.missing_trials) > 8 else "")
                parts.append("missing " + shown)
            out[r.participant] = "; ".join(parts)
        return out


def check_completeness(trials: pd.DataFrame, sequences: list[str] | None = None,
                       participants: list[str] | None = None) -> Completeness:
    """Compare every participant's main trials with the full design.

    Parameters
    ----------
    trials : pandas.DataFrame
        Main trials (from :func:`analysis.load.load_trials`).
    sequences : list of str, optional
        The design's sequence IDs (from the stimulus set). Without it the design is every sequence
        that any participant saw, crossed with the study's conditions (the categories of the
        ``condition`` column; the paper's four for a plain column).
    participants : list of str, optional
        Every participant to report on, also those without any main trial.
    """
    if sequences:
        seqs, source = sorted(set(map(str, sequences))), "the stimulus set's manifest"
    else:
        seqs, source = sorted(trials["sequence_id"].unique()), "the sequences seen in the data"
    # the design's conditions: the categories load_trials gave (the study's), else the paper's
    cat = getattr(trials["condition"], "cat", None)
    conds = [str(c) for c in cat.categories] if cat is not None else list(defaults.CONDITIONS)
    expected = [(s, c) for s in seqs for c in conds]
    rows = []
    ids = sorted(set(trials["participant"]) | set(participants or []))
    groups = {pid: g for pid, g in trials.groupby("participant", sort=True)}
    for pid in ids:
        g = groups.get(pid, trials.iloc[:0])
        have = set(zip(g["sequence_id"], g["condition"].astype(str)))
        missing = [f"{s}/{c}" for s, c in expected if (s, c) not in have]
        cells = [c for c in conds if not (g["condition"].astype(str) == c).any()]
        rows.append({"participant": pid, "n_trials": len(g), "n_expected": len(expected),
                     "missing_trials": missing, "missing_cells": cells,
                     "complete": not missing and not cells})
    return Completeness(pd.DataFrame(rows), expected, source)
