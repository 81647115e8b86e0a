"""Figures of the report, each written as PNG and SVG.

Uses matplotlib's object API with the Agg canvas (no pyplot, no GUI backend, no global state), so
it runs headless and beside other code that uses matplotlib.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis import defaults

_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f"]


def _save(fig: Figure, out_dir: Path, stem: str) -> list[Path]:
    FigureCanvasAgg(fig)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "svg"):
        p = out_dir / f"{stem}.{ext}"
        fig.savefig(p, dpi=150, bbox_inches="tight", metadata={"Date": None} if ext == "svg" else None)
        paths.append(p)
    return paths


def _level_labels() -> list[str]:
    return [f"{i + 1}\n{defaults.CONDITION_LABELS[c]}" for i, c in enumerate(defaults.CONDITIONS)]


def figure6(summary: dict, means: pd.DataFrame, out_dir: Path, stem: str = "figure6") -> list[Path]:
    """The paper's Figure 6: mean skill grade per animation level, error bars = SEM over
    observers; each observer's own means as grey lines behind."""
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.add_subplot()
    x = np.arange(len(defaults.CONDITIONS))
    m = [summary[c]["mean"] for c in defaults.CONDITIONS]
    e = [summary[c]["sem"] for c in defaults.CONDITIONS]
    for pid, g in means.groupby("participant"):
        g = g.set_index("condition").reindex(list(defaults.CONDITIONS))
        ax.plot(x, g["mean_grade"].to_numpy(), color="0.8", lw=0.8, zorder=1)
    # Points, not bars: the axis does not start at 0, and a bar's length would mislead.
    ax.errorbar(x, m, yerr=e, fmt="o-", color="#1f4e79", ecolor="black", ms=8, capsize=6, lw=1.5,
                zorder=3, label="mean ± SEM")
    ax.set_xticks(x, _level_labels())
    ax.set_ylabel("mean skill grade (0-12), ± SEM")
    ax.set_xlabel("degree of character animation")
    n = summary[defaults.CONDITIONS[0]]["n"]
    ax.set_title(f"Skill ratings by animation level (N = {n})")
    lo = min(min(m) - 2 * max(e), means["mean_grade"].min()) if len(means) else 0
    hi = max(max(m) + 2 * max(e), means["mean_grade"].max()) if len(means) else 12
    ax.set_ylim(max(defaults.GRADE_MIN, np.floor(lo - 0.5)), min(defaults.GRADE_MAX, np.ceil(hi + 0.5)))
    ax.grid(axis="y", color="0.9", zorder=0)
    ax.plot([], [], color="0.8", lw=0.8, label="individual observers")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_dir, stem)


def team_condition_figure(table: pd.DataFrame, out_dir: Path, stem: str = "grades_by_team") -> list[Path]:
    """Mean grade per team and animation level (± SEM over observers), one line per team."""
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    x = np.arange(len(defaults.CONDITIONS))
    teams = table.drop_duplicates("team").sort_values("rank")
    for j, r in enumerate(teams.itertuples()):
        g = table[table["team"] == r.team].set_index("condition").reindex(list(defaults.CONDITIONS))
        off = (j - (len(teams) - 1) / 2) * 0.04
        ax.errorbar(x + off, g["mean"].to_numpy(), yerr=g["sem"].to_numpy(), marker="o", capsize=3,
                    color=_COLOURS[j % len(_COLOURS)], label=f"{r.team} (rank {r.rank})")
    ax.set_xticks(x, _level_labels())
    ax.set_ylabel("mean grade (0-12), ± SEM")
    ax.set_title("Grades per team and animation level")
    ax.set_ylim(defaults.GRADE_MIN, defaults.GRADE_MAX)
    ax.grid(axis="y", color="0.9")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_dir, stem)


def skill_figure(long: pd.DataFrame, corr: dict, out_dir: Path, stem: str = "grade_vs_skill") -> list[Path]:
    """Every grade against its team's objective skill (jittered), with the mean per team."""
    fig = Figure(figsize=(5.6, 4.2))
    ax = fig.add_subplot()
    rng = np.random.default_rng(0)   # fixed jitter: the figure is reproducible
    x = long["skill"].to_numpy(float)
    y = long["grade"].to_numpy(float)
    ax.scatter(x + rng.uniform(-0.15, 0.15, len(x)), y + rng.uniform(-0.2, 0.2, len(y)),
               s=6, alpha=0.3, color="#1f77b4", lw=0)
    g = long.groupby(["skill", "rank", "team"])["grade"].mean().reset_index()
    ax.plot(g["skill"], g["grade"], "ks-", ms=6, label="mean per team")
    ax.set_xticks(g["skill"], [f"{t}\n(rank {r})" for t, r in zip(g["team"], g["rank"])])
    ax.set_xlabel("team (objective skill: better to the right)")
    ax.set_ylabel("grade (0-12)")
    r = corr.get("r")
    rtxt = f"{r:.2f}" if r is not None and np.isfinite(r) else "n/a"
    ax.set_title(f"Grades vs objective skill: r = {rtxt} (n = {corr['n']} grades)")
    ax.set_ylim(defaults.GRADE_MIN - 0.5, defaults.GRADE_MAX + 0.5)
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, out_dir, stem)


def power_figure(curve: pd.DataFrame, target: float, out_dir: Path, stem: str = "power") -> list[Path]:
    """Power of the ANOVA against the number of observers."""
    fig = Figure(figsize=(6.0, 4.0))
    ax = fig.add_subplot()
    ax.plot(curve["n"], curve["power"], "o-", ms=3, label="simulated, uncorrected F")
    ax.plot(curve["n"], curve["power_gg"], "s-", ms=3, label="simulated, Greenhouse-Geisser")
    ax.plot(curve["n"], curve["analytic"], "k--", lw=1, label="analytic (non-central F)")
    ax.axhline(target, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("number of observers N")
    ax.set_ylabel(f"power (alpha = {defaults.ALPHA})")
    eff = curve["effect"].iloc[0]
    ax.set_title(f"Power of the animation-level ANOVA (both - none = {eff:.2f} grade points)")
    ax.set_ylim(0, 1.02)
    ax.grid(color="0.92")
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, out_dir, stem)
