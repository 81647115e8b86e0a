"""The report of a 2ifc or yes/no study (:mod:`analysis.tasks`' results): the sample, signal
detection, psychometric fits, staircases and QUEST+, a section per analysis the task has, and
their plain-language sentences (docs/results.md)."""
from __future__ import annotations

from analysis.apa import fmt, fmt_ci, mean_ci_words, pct
from analysis.presentation import presentation_blocks


def task_blocks(res: dict) -> list[tuple]:
    """The report of a 2ifc / yesno study: sample, signal detection, psychometric fits,
    staircases and QUEST+; a section per analysis the task has."""
    kind = res["task"]["kind"]
    proc = (res.get("procedure") or {}).get("kind", "")
    name = {"2ifc": "two-interval forced choice (2IFC)", "yesno": "yes/no detection"}[kind]
    B: list[tuple] = [("h1", f"Virtual RoboCup: {name} of animation detail — statistics report"),
                      ("p", f"Created {res['created']} from {res['inputs']['data_dir']}. Task "
                            f"{kind}, procedure {proc or 'none'} on the axis "
                            f"{_axis(res)[0]} (reference {_axis(res)[1]:g}).")]
    lines = [f"{res['n_participants']} participant(s) with {res['n_main_trials']} main trials; "
             f"{res['n_practice_trials_dropped']} practice trials dropped."]
    lines += [f"Excluded from every analysis: {p} — {why}."
              for p, why in res["participants_excluded"].items()]
    lines += ["Note: " + n for n in res["notes"] if not n.startswith("excluded on request")]
    B += [("h2", "Sample and data checks"), ("ul", lines)]
    if res.get("presentation"):
        B.extend(presentation_blocks(res["presentation"]))
    if res.get("sdt"):
        B.extend(_sdt_blocks(res))
    if res.get("psychometric"):
        B.extend(_psychometric_blocks(res))
        from analysis.tasks import recovery_blocks
        B.extend(recovery_blocks(res))
    if res.get("staircase"):
        B.extend(_staircase_blocks(res))
    if res.get("quest_plus"):
        B.extend(_quest_plus_blocks(res))
    B += [("h2", "Software"), ("p", ", ".join(f"{k} {v}" for k, v in res["software"].items()))]
    return B


def threshold_sentence(res: dict, participant: str, condition: str) -> str:
    """The plain-language sentence of one psychometric fit (docs/results.md)."""
    f = res["psychometric"][participant][condition]
    axis, ref = _axis(res)
    level = ref - f["threshold"] if axis == "detail" or ref >= f["threshold"] else None
    what = ("told the reduced clip from the reference in about 75 % of the trials"
            if res["task"]["kind"] == "2ifc" else
            "called a clip 'reduced' halfway between the false-alarm rate and 1 − lapse")
    at = f" (a clip at {axis} {fmt(level)} against the reference {ref:g})" if level is not None \
        else ""
    return (f"{participant}, condition {condition}: the {axis} threshold was "
            f"{_in_units(res, f['threshold'], f['ci_low'], f['ci_high'])} below the reference: "
            f"at that reduction{at} the observer {what} (slope {fmt(f['slope'])}, lapse "
            f"{fmt(f['lapse'], 3)}, {f['n_trials']} trials).")


def sdt_sentence(res: dict, participant: str, condition: str) -> str:
    """The plain-language sentence of one participant's signal detection."""
    s = res["sdt"][participant][condition]
    bias = ("no bias" if abs(s["c"]) < 0.1 else "a bias towards 'complete'" if s["c"] > 0
            else "a bias towards 'reduced'")
    return (f"{participant}, condition {condition}: {s['n_hits']} of {s['n_signal']} reduced "
            f"clips called reduced (hits {pct(s['hits'])} %), {s['n_false_alarms']} of "
            f"{s['n_noise']} complete clips called reduced (false alarms "
            f"{pct(s['false_alarms'])} %): d′ = {fmt(s['d_prime'])}, c = {fmt(s['c'])} "
            f"({bias}).")


def _axis(res: dict) -> tuple[str, float]:
    """(axis, reference level) of the study."""
    axis = (res.get("procedure") or {}).get("axis", "detail")
    return axis, float(res["task"].get("reference", 1.0))


def distance_label(res: dict) -> str:
    """The psychometric figure's x axis: the distance from the reference, in the axis' units."""
    axis, ref = _axis(res)
    return f"reference − level ({axis}, reference {ref:g})"


def _in_units(res: dict, value: float, lo=None, hi=None) -> str:
    """'0.34 (95 % CI 0.28-0.41) of full animation' / '5.2 (95 % CI ...) frames per second'."""
    axis, _ = _axis(res)
    ci = "" if lo is None or hi is None else f" (95 % CI {fmt_ci(lo, hi)})"
    unit = "of full animation" if axis == "detail" else "frames per second"
    return f"{fmt(value)}{ci} {unit}"


def _sdt_blocks(res: dict) -> list[tuple]:
    head = ["participant", "condition", "hits", "false alarms", "d′", "c"]
    rows = [[p, c, f"{s['n_hits']}/{s['n_signal']}", f"{s['n_false_alarms']}/{s['n_noise']}",
             fmt(s["d_prime"]), fmt(s["c"])] for p, cells in res["sdt"].items()
            for c, s in cells.items()]
    group = [f"Condition {c}: mean d′ = {mean_ci_words(g['d_prime'])}; mean c = "
             f"{mean_ci_words(g['c'])}; hits {pct(g['hits']['mean'])} %, false alarms "
             f"{pct(g['false_alarms']['mean'])} %." for c, g in res["sdt_group"].items()]
    return [("h2", "Signal detection: did the observers see the reduced detail?"),
            ("p", "A reduced clip (any level below the reference) is a signal trial, the answer "
                  "'reduced' a yes. d′ = z(H) − z(F) and c = −(z(H) + z(F)) / 2 with the "
                  "log-linear correction (Hautus, 1995); d′ = 0 means the observer could not "
                  "tell, c > 0 a tendency to answer 'complete'."),
            ("ul", [sdt_sentence(res, p, c) for p, cells in res["sdt"].items() for c in cells]),
            ("table", head, rows), ("h3", "Group"), ("ul", group)]


def _psychometric_blocks(res: dict) -> list[tuple]:
    fits = res["psychometric"]
    head = ["participant", "condition", "threshold", "95 % CI", "slope", "lapse", "trials"]
    rows = [[p, c, fmt(f["threshold"]), fmt_ci(f["ci_low"], f["ci_high"]),
             fmt(f["slope"]), fmt(f["lapse"], 3), str(f["n_trials"])]
            for p, cells in fits.items() for c, f in cells.items()]
    axis, _ = _axis(res)
    group = [f"Condition {c}: the mean {axis} threshold was "
             f"{_in_units(res, g['mean'], g['ci_low'], g['ci_high'])} below the reference, "
             f"over N = {g['n']} participant(s)." for c, g in res["psychometric_group"].items()]
    B = [("h2", "Psychometric functions: how much detail must there be?"),
         ("p", "psignifit 4 fits of each participant's answers against the distance from the "
               "reference; the threshold is where the function is halfway between the guess "
               "rate and 1 − lapse (about 75 % correct in 2IFC), with its 95 % credible "
               "interval."),
         ("ul", [threshold_sentence(res, p, c) for p, cells in fits.items() for c in cells]),
         ("table", head, rows), ("h3", "Group"), ("ul", group)]
    for path in res.get("figures", {}).get("psychometric", [])[:1]:
        B.append(("fig", path, "Each participant's proportions (area ∝ trials) and fitted "
                               "function; right: the thresholds with 95 % CIs, bar = mean"))
    return B


def _staircase_blocks(res: dict) -> list[tuple]:
    lines = []
    for p, stairs in res["staircase"].items():
        for sid, s in stairs.items():
            mean = "no reversal yet" if s["reversal_mean"] is None else \
                f"the mean of the last {s['n_used']} of {s['n_reversals']} reversals was " \
                f"{_in_units(res, s['reversal_mean'])} below the reference"
            rec = "" if s["estimate_recorded"] is None else \
                f"; the session's running estimate {fmt(s['estimate_recorded'])}"
            lines.append(f"{p}, staircase {sid} ({s['n_trials']} trials): {mean}{rec}.")
    return [("h2", "Staircases"), ("p", "Reversals of each staircase's sequence of distances "
                                        "from the reference, from the rows."), ("ul", lines)]


def _quest_plus_blocks(res: dict) -> list[tuple]:
    lines = [f"{p}, condition {q['condition']}: the QUEST+ posterior estimate after "
             f"{q['n_trials']} trials was "
             + ("n/a" if q["estimate"] is None else _in_units(res, q["estimate"]))
             + " below the reference." for p, cells in res["quest_plus"].items()
             for q in cells.values()]
    return [("h2", "QUEST+"), ("p", "The posterior mean at psignifit's threshold, as the "
                                    "session wrote it on the last trial's row (estimate)."),
            ("ul", lines)]
