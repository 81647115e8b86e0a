"""Numbers as the report writes them (APA style): p values, statistics bounded by 1, degrees of
freedom, percentages, confidence intervals and the ANOVA's sentence."""
from __future__ import annotations

import numpy as np


def fmt_p(p: float) -> str:
    """APA p: 'p = .041', 'p < .001' (no leading zero)."""
    if p is None or not np.isfinite(p):
        return "p = n/a"
    if p < 0.001:
        return "p < .001"
    s = f"{p:.3f}"
    return "p = " + (s[1:] if s.startswith("0") else s)


def fmt_pval(p: float) -> str:
    """p for a table cell: '.041', '< .001'."""
    s = fmt_p(p)
    return s[4:] if s.startswith("p = ") else s[2:]


def fmt_unit(x: float, digits: int = 2) -> str:
    """A statistic bounded by 1 (r, eta squared, epsilon, proportions): no leading zero."""
    if x is None or not np.isfinite(x):
        return "n/a"
    s = f"{x:.{digits}f}"
    return s.replace("0.", ".", 1) if s.lstrip("-").startswith("0.") else s


def pct(x) -> str:
    """A proportion as a percentage with one decimal ('n/a' if undefined)."""
    return "n/a" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def fmt_df(d: float) -> str:
    """Degrees of freedom: whole numbers without decimals, corrected ones with two."""
    return f"{d:.0f}" if abs(d - round(d)) < 1e-9 else f"{d:.2f}"


def fmt(x, digits: int = 2) -> str:
    """A number with ``digits`` decimals ('n/a' if undefined)."""
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}f}"


def apa_anova(a: dict) -> str:
    """The repeated-measures ANOVA's sentence: F, p, the Greenhouse-Geisser correction, ηG², ηp²."""
    return (f"F({fmt_df(a['ddof1'])}, {fmt_df(a['ddof2'])}) = {a['F']:.2f}, {fmt_p(a['p_unc'])}; "
            f"Greenhouse-Geisser ε = {fmt_unit(a['eps_gg'], 3)}, F({fmt_df(a['ddof1_gg'])}, "
            f"{fmt_df(a['ddof2_gg'])}), {fmt_p(a['p_gg'])}; ηG² = {fmt_unit(a['ges'], 3)}, "
            f"ηp² = {fmt_unit(a['pes'], 3)}")


def fmt_ci(lo, hi) -> str:
    """'0.28-0.41'; with a negative bound '-0.12 to 0.41' (a dash would read as a minus)."""
    return f"{fmt(lo)} to {fmt(hi)}" if lo < 0 or hi < 0 else f"{fmt(lo)}-{fmt(hi)}"


def mean_ci_words(m: dict) -> str:
    """'0.81 (95 % CI 0.40-1.22), N = 2' of a group mean (analysis.sdt.mean_ci)."""
    ci = "" if m["ci_low"] is None else f" (95 % CI {fmt_ci(m['ci_low'], m['ci_high'])})"
    return f"{fmt(m['mean'])}{ci}, N = {m['n']}"
