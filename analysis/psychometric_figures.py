"""The psychometric figure: each participant's data and fitted curve, and the group's thresholds.

One panel per condition: each participant's proportion correct at every stimulus value (the
points' area in proportion to the number of trials there) and his fitted function (the Weibull
of :mod:`analysis.psychometric`, drawn from the fit's threshold, slope, guess and lapse), the
threshold marked; a last panel: every participant's threshold with its 95 % credible interval
per condition, and the group's mean. PNG and SVG, matplotlib's object API (no pyplot).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from analysis.figures import _COLOURS, _save
from analysis.psychometric import WeibullObserver


def psychometric_figure(trials: pd.DataFrame, fits: dict, out_dir: Path,
                        stem: str = "psychometric", x: str = "distance",
                        correct: str = "correct", x_label: str = "|reference - level| (detail)",
                        y_label: str = "proportion correct",
                        participant: str = "participant",
                        condition: str = "condition") -> list[Path]:
    """Write the figure; ``fits`` is ``results.json["psychometric"]`` of the same trials."""
    conds = sorted(trials[condition].astype(str).unique())
    people = sorted(trials[participant].astype(str).unique())
    colour = {p: _COLOURS[i % len(_COLOURS)] for i, p in enumerate(people)}
    fig = Figure(figsize=(4.2 * (len(conds) + 1), 4.0))
    axes = fig.subplots(1, len(conds) + 1, squeeze=False)[0]
    t = trials.assign(**{participant: trials[participant].astype(str),
                         condition: trials[condition].astype(str)})
    xmax = float(t[x].max()) or 1.0
    grid = np.linspace(0.0, xmax, 200)
    for ax, cond in zip(axes, conds):
        for p, g in t[t[condition] == cond].groupby(participant, sort=True):
            pts = g.groupby(x)[correct].agg(["mean", "size"]).reset_index()
            ax.scatter(pts[x], pts["mean"], s=12 + 4 * pts["size"], color=colour[p], alpha=0.45,
                       edgecolors="none")
            f = fits.get(p, {}).get(cond)
            if f and f.get("sigmoid") == "weibull":
                curve = WeibullObserver(f["threshold"], f["slope"], f["lapse"], f["guess"])
                ax.plot(grid, curve.p_correct(grid), color=colour[p], lw=1.5, label=p)
                half = f["guess"] + (1 - f["guess"] - f["lapse"]) / 2
                ax.plot([f["threshold"]], [half], marker="v", color=colour[p], ms=7)
        ax.set_title(f"condition {cond}")
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right", title="participant")
    _thresholds_panel(axes[-1], fits, conds, people, colour, x_label)
    fig.tight_layout()
    return _save(fig, Path(out_dir), stem)


def _thresholds_panel(ax, fits, conds, people, colour, x_label):
    """Each participant's threshold and 95 % interval per condition, the group mean (bar)."""
    width = 0.6
    for i, cond in enumerate(conds):
        th = []
        for j, p in enumerate(people):
            f = fits.get(p, {}).get(cond)
            if not f:
                continue
            xpos = i - width / 2 + width * (j + 0.5) / max(len(people), 1)
            ax.errorbar([xpos], [f["threshold"]], yerr=[[f["threshold"] - f["ci_low"]],
                                                         [f["ci_high"] - f["threshold"]]],
                        fmt="o", color=colour[p], ms=5, capsize=3)
            th.append(f["threshold"])
        if th:
            ax.hlines(np.mean(th), i - width / 2, i + width / 2, color="black", lw=2)
    ax.set_xticks(range(len(conds)), conds)
    ax.set_xlim(-0.6, len(conds) - 0.4)
    ax.set_ylabel(f"threshold ({x_label})")
    ax.set_title("thresholds, 95 % CI (bar: group mean)")
    ax.grid(alpha=0.3, axis="y")
