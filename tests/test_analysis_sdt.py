"""analysis.sdt: hits, false alarms, d' and c with the log-linear correction (Hautus 1995),
against a hand computation on hand-made counts, 0 % and 100 % cells included.

The hand values: H = (hits + 0.5) / (signal + 1), F = (fa + 0.5) / (noise + 1), z from a
normal table (here the standard library's :class:`statistics.NormalDist`, not scipy)."""
from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
import pandas as pd
import pytest

from analysis.errors import AnalysisError
from analysis.sdt import log_linear, mean_ci, sdt_group, sdt_results, sdt_table

# (participant, condition): (hits, signal trials, false alarms, noise trials)
CELLS = {
    ("p1", "corner"): (10, 10, 0, 10),    # 100 % hits, 0 % false alarms
    ("p1", "top"): (0, 10, 10, 10),       # 0 % hits, 100 % false alarms
    ("p2", "corner"): (6, 8, 3, 12),      # unequal numbers of signal and noise trials
    ("p2", "top"): (15, 20, 5, 20),
}
# worked by hand: H, F, z(H), z(F) -> d' = z(H) - z(F), c = -(z(H) + z(F)) / 2
HAND = {
    ("p1", "corner"): (10.5 / 11, 0.5 / 11, 3.381243, 0.0),       # z = +-1.690622
    ("p1", "top"): (0.5 / 11, 10.5 / 11, -3.381243, 0.0),
    ("p2", "corner"): (6.5 / 9, 3.5 / 13, 1.204597, 0.012843),    # z 0.589456, -0.615141
    ("p2", "top"): (15.5 / 21, 5.5 / 21, 1.274968, 0.0),          # z = +-0.637484
}


def _trials(cells=CELLS, seed=0):
    """A tidy yes/no trial table with exactly these counts, rows shuffled."""
    rows = []
    for (p, c), (h, ns, fa, nn) in cells.items():
        rows += [(p, c, True, i < h) for i in range(ns)]
        rows += [(p, c, False, i < fa) for i in range(nn)]
    t = pd.DataFrame(rows, columns=["participant", "condition", "signal", "response"])
    return t.sample(frac=1.0, random_state=seed).reset_index(drop=True)


def test_counts_rates_d_prime_and_c_match_the_hand_computation():
    tab = sdt_table(_trials())
    assert len(tab) == 4
    for row in tab.to_dict("records"):
        key = (row["participant"], row["condition"])
        h, ns, fa, nn = CELLS[key]
        hr, fr, d, c = HAND[key]
        assert (row["n_hits"], row["n_signal"], row["n_false_alarms"], row["n_noise"]) == CELLS[key]
        assert row["hits"] == h / ns and row["false_alarms"] == fa / nn
        assert row["hit_rate_corrected"] == pytest.approx(hr, abs=1e-12)
        assert row["false_alarm_rate_corrected"] == pytest.approx(fr, abs=1e-12)
        assert row["d_prime"] == pytest.approx(d, abs=1e-6)
        assert row["c"] == pytest.approx(c, abs=1e-6)
        assert math.isfinite(row["d_prime"])             # 0 % and 100 % cells too


def test_log_linear_agrees_with_an_independent_normal_quantile():
    z = NormalDist().inv_cdf
    rng = np.random.default_rng(1)
    ns, nn = rng.integers(1, 60, 50), rng.integers(1, 60, 50)
    h, fa = rng.integers(0, ns + 1), rng.integers(0, nn + 1)
    got = log_linear(h, ns, fa, nn)
    for i in range(50):
        zh, zf = z((h[i] + 0.5) / (ns[i] + 1)), z((fa[i] + 0.5) / (nn[i] + 1))
        assert got["d_prime"][i] == pytest.approx(zh - zf, abs=1e-9)
        assert got["c"][i] == pytest.approx(-(zh + zf) / 2, abs=1e-9)


def test_results_structure_and_group_means():
    tab = sdt_table(_trials())
    res = sdt_results(tab)
    assert set(res) == {"p1", "p2"} and set(res["p1"]) == {"corner", "top"}
    cell = res["p2"]["corner"]
    for k in ("hits", "false_alarms", "d_prime", "c"):
        assert isinstance(cell[k], float)
    assert cell["n_signal"] == 8 and isinstance(cell["n_signal"], int)
    grp = sdt_group(tab)
    d = [HAND[("p1", "corner")][2], HAND[("p2", "corner")][2]]
    m = np.mean(d)
    half = 12.706205 * np.std(d, ddof=1) / math.sqrt(2)       # t(0.975, 1 df) from a table
    assert grp["corner"]["d_prime"]["mean"] == pytest.approx(m, abs=1e-6)
    assert grp["corner"]["d_prime"]["ci_low"] == pytest.approx(m - half, abs=1e-4)
    assert grp["corner"]["d_prime"]["ci_high"] == pytest.approx(m + half, abs=1e-4)
    assert grp["corner"]["d_prime"]["n"] == 2
    assert mean_ci([1.0]) == {"mean": 1.0, "ci_low": None, "ci_high": None, "n": 1}


def test_bad_input_gives_one_line():
    t = _trials()
    with pytest.raises(AnalysisError, match="no column 'response'"):
        sdt_table(t.drop(columns="response"))
    bad = t.astype({"response": object})
    bad.loc[3, "response"] = "maybe"
    with pytest.raises(AnalysisError, match="'maybe'"):
        sdt_table(bad)
    only_signal = _trials({("p1", "x"): (3, 5, 0, 0)})
    with pytest.raises(AnalysisError, match="0 noise trials"):
        sdt_table(only_signal)
