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

#: Axis words for the features a study's conditions vary (analysis.stats.FEATURE_ORDER).
_FACTOR_WORDS = {"run": "running animation (run)", "kick": "kicking animation (kick)",
                 "camera": "camera", "fps": "clip frame rate (fps)", "view_span": "view span (m)"}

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


_PAPER_SCALE = (float(defaults.GRADE_MIN), float(defaults.GRADE_MAX))


def _scale_words(grades) -> str:
    """'0-12': the grade scale, for axis labels."""
    return f"{grades[0]:g}-{grades[1]:g}"


def _level_labels(conditions=None, labels=None) -> list[str]:
    """Tick labels 'i\nlabel' of the conditions (the paper's by default)."""
    conditions = list(conditions or defaults.CONDITIONS)
    labels = labels or {}
    return [f"{i + 1}\n{labels.get(c) or defaults.CONDITION_LABELS.get(c, c)}" for i, c in enumerate(conditions)]


def figure6(summary: dict, means: pd.DataFrame, out_dir: Path, stem: str = "figure6",
            labels: dict | None = None, grades=_PAPER_SCALE) -> list[Path]:
    """The paper's Figure 6: mean skill grade per animation level, error bars = SEM over
    observers; each observer's own means as grey lines behind.

    The conditions are those of ``summary`` (in its order: any number of them); ``labels`` gives
    their tick labels (default: the paper's labels, else the condition's name); ``grades`` is
    the study's grade scale (lowest, highest), which bounds the y axis.
    """
    conds = list(summary)
    fig = Figure(figsize=(max(6.0, 1.5 * len(conds)), 4.2))
    ax = fig.add_subplot()
    x = np.arange(len(conds))
    m = [summary[c]["mean"] for c in conds]
    e = [summary[c]["sem"] for c in conds]
    for pid, g in means.groupby("participant", observed=True):
        g = g.assign(condition=g["condition"].astype(str)).set_index("condition").reindex(conds)
        ax.plot(x, g["mean_grade"].to_numpy(), color="0.8", lw=0.8, zorder=1)
    # Points, not bars: the axis does not start at 0, and a bar's length would mislead.
    ax.errorbar(x, m, yerr=e, fmt="o-", color="#1f4e79", ecolor="black", ms=8, capsize=6, lw=1.5,
                zorder=3, label="mean ± SEM")
    ax.set_xticks(x, _level_labels(conds, labels))
    ax.set_ylabel(f"mean skill grade ({_scale_words(grades)}), ± SEM")
    paper = set(conds) <= set(defaults.CONDITIONS)
    ax.set_xlabel("degree of character animation" if paper else "condition")
    n = summary[conds[0]]["n"]
    ax.set_title(f"Skill ratings by {'animation level' if paper else 'condition'} (N = {n})")
    lo = min(min(m) - 2 * max(e), means["mean_grade"].min()) if len(means) else grades[0]
    hi = max(max(m) + 2 * max(e), means["mean_grade"].max()) if len(means) else grades[1]
    ax.set_ylim(max(grades[0], np.floor(lo - 0.5)), min(grades[1], np.ceil(hi + 0.5)))
    ax.grid(axis="y", color="0.9", zorder=0)
    ax.plot([], [], color="0.8", lw=0.8, label="individual observers")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_dir, stem)


def team_condition_figure(table: pd.DataFrame, out_dir: Path, stem: str = "grades_by_team",
                          labels: dict | None = None, grades=_PAPER_SCALE) -> list[Path]:
    """Mean grade per team and animation level (± SEM over observers), one line per team.

    The conditions are the categories of ``table["condition"]`` (the design's, in order); the
    y axis spans the study's grade scale ``grades`` (lowest, highest)."""
    cond = table["condition"]
    conds = ([str(c) for c in cond.cat.categories] if isinstance(cond.dtype, pd.CategoricalDtype)
             else list(dict.fromkeys(cond.astype(str))))
    fig = Figure(figsize=(max(6.4, 1.5 * len(conds)), 4.2))
    ax = fig.add_subplot()
    x = np.arange(len(conds))
    teams = table.drop_duplicates("team").sort_values("rank")
    for j, r in enumerate(teams.itertuples()):
        g = table[table["team"] == r.team]
        g = g.assign(condition=g["condition"].astype(str)).set_index("condition").reindex(conds)
        off = (j - (len(teams) - 1) / 2) * 0.04
        ax.errorbar(x + off, g["mean"].to_numpy(), yerr=g["sem"].to_numpy(), marker="o", capsize=3,
                    color=_COLOURS[j % len(_COLOURS)], label=f"{r.team} (rank {r.rank})")
    ax.set_xticks(x, _level_labels(conds, labels))
    ax.set_ylabel(f"mean grade ({_scale_words(grades)}), ± SEM")
    ax.set_title("Grades per team and " + ("animation level" if set(conds) <= set(defaults.CONDITIONS)
                                           else "condition"))
    ax.set_ylim(*grades)
    ax.grid(axis="y", color="0.9")
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_dir, stem)


def skill_figure(long: pd.DataFrame, corr: dict, out_dir: Path, stem: str = "grade_vs_skill",
                 grades=_PAPER_SCALE) -> list[Path]:
    """Every grade against its team's objective skill (jittered), with the mean per team; the
    y axis spans the study's grade scale ``grades`` (lowest, highest)."""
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
    ax.set_ylabel(f"grade ({_scale_words(grades)})")
    r = corr.get("r")
    rtxt = f"{r:.2f}" if r is not None and np.isfinite(r) else "n/a"
    ax.set_title(f"Grades vs objective skill: r = {rtxt} (n = {corr['n']} grades)")
    ax.set_ylim(grades[0] - 0.5, grades[1] + 0.5)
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


def interaction_figure(design: dict, summary: dict, means: pd.DataFrame, out_dir: Path,
                       stem: str = "interaction") -> list[Path]:
    """Interaction plot of a crossed design: mean grade (± SEM over observers) against the first
    factor's levels, one line per level of the second factor; with three or more factors one
    panel per combination of the others.

    Parameters
    ----------
    design : dict
        results.json's ``factorial_design`` (``factors``: factor -> levels, ``cells``: condition ->
        {factor: level}).
    summary : dict
        condition -> ``mean``, ``sem`` (results.json's ``condition_summary``).
    means : pandas.DataFrame
        The ANOVA's tidy data (``participant, condition, mean_grade``), for the observers' lines.
    """
    factors = list(design["factors"])
    x_f, line_f, rest = factors[0], factors[1], factors[2:]
    xl, ll = design["factors"][x_f], design["factors"][line_f]
    panels = [()]
    for f in rest:
        panels = [p + (lv,) for p in panels for lv in design["factors"][f]]
    fig = Figure(figsize=(4.2 * len(panels) + 0.8, 4.2))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    cell_of = {tuple(lv[f] for f in factors): c for c, lv in design["cells"].items()}
    w = means.assign(condition=means["condition"].astype(str)).pivot(
        index="participant", columns="condition", values="mean_grade")
    x = np.arange(len(xl))
    lo, hi = np.inf, -np.inf
    for ax, panel in zip(axes, panels):
        for j, lv in enumerate(ll):
            cells = [cell_of[(a, lv) + panel] for a in xl]
            m = np.array([summary[c]["mean"] for c in cells], dtype=float)
            e = np.array([summary[c]["sem"] or 0.0 for c in cells], dtype=float)
            off = (j - (len(ll) - 1) / 2) * 0.06
            col = _COLOURS[j % len(_COLOURS)]
            for pid in w.index:   # each observer, faint, in the line's colour
                ax.plot(x + off, w.loc[pid, cells].to_numpy(float), color=col, alpha=0.15, lw=0.7)
            ax.errorbar(x + off, m, yerr=e, fmt="o-", color=col, ms=7, capsize=5, lw=1.8,
                        label=f"{line_f} {lv}")
            lo, hi = min(lo, np.nanmin(m - e)), max(hi, np.nanmax(m + e))
        ax.set_xticks(x, xl)
        ax.set_xlim(-0.5, len(xl) - 0.5)
        ax.set_xlabel(_FACTOR_WORDS.get(x_f, x_f))
        ax.grid(axis="y", color="0.9")
        if panel:
            ax.set_title(", ".join(f"{f} {v}" for f, v in zip(rest, panel)), fontsize=10)
        ax.legend(fontsize=8, loc="best")
    axes[0].set_ylabel("mean skill grade, ± SEM")
    wlo, whi = np.nanmin(w.to_numpy(float)), np.nanmax(w.to_numpy(float))
    axes[0].set_ylim(np.floor(min(lo, wlo) - 0.3), np.ceil(max(hi, whi) + 0.3))
    n = summary[next(iter(summary))]["n"]
    fig.suptitle(f"Interaction: {' x '.join(factors)} (N = {n}; faint lines: observers)", fontsize=11)
    return _save(fig, out_dir, stem)
