"""formats.observer: the one spec and function of the simulated observer."""
import math

import numpy as np
import pytest

from formats.errors import FormatError
from formats.observer import Weibull, parse_observer


def test_halfway_at_the_threshold_scalar_and_array_agree():
    w = parse_observer("weibull:threshold=0.35,slope=3,lapse=0.02")
    assert w == Weibull(0.35, 3.0, 0.02, 0.5)
    assert w.p(0.35) == pytest.approx(0.5 + (1 - 0.5 - 0.02) / 2, abs=1e-15)
    assert w.p(0.0) == 0.5 and w.p(-1.0) == 0.5
    d = np.linspace(0, 1, 101)
    assert np.allclose(w.p_correct(d), [w.p(x) for x in d], rtol=0, atol=1e-15)
    rate = w.respond(np.full(20000, 0.35), np.random.default_rng(3)).mean()
    assert abs(rate - w.p(0.35)) < 0.02


def test_guess_by_task_and_given():
    assert parse_observer("weibull:threshold=0.2,slope=2", "yesno").guess == 0.0
    assert parse_observer("weibull:threshold=0.2,slope=2,guess=0.1", "yesno").guess == 0.1
    assert parse_observer("weibull:threshold=0.2,slope=2").lapse == 0.0


@pytest.mark.parametrize("spec", ["logistic:threshold=1,slope=1", "weibull:", "weibull:threshold=0,slope=3",
                                  "weibull:threshold=0.3", "weibull:threshold=0.3,slope=3,lapse=0.5",
                                  "weibull:threshold=0.3,slope=x", "weibull:threshold=0.3,slope=3,size=2",
                                  "weibull:threshold=0.3,slope=3,lapse=0.2,guess=0.8"])
def test_refusals_are_one_line_naming_the_spec(spec):
    with pytest.raises(FormatError) as exc:
        parse_observer(spec)
    msg = str(exc.value)
    assert msg.startswith(f"--observer {spec!r}: ") and "\n" not in msg and "expected" in msg


def test_the_session_and_the_analysis_read_one_observer():
    from analysis.errors import AnalysisError
    from analysis.psychometric import parse_observer as analysis_parse
    from experiment.errors import SessionError
    from experiment.procedures import parse_observer as session_parse
    for spec, task in (("weibull:threshold=0.35,slope=3,lapse=0.02", "2ifc"),
                       ("weibull:threshold=0.5,slope=2,lapse=0.01", "yesno")):
        assert analysis_parse(spec, task) == session_parse(spec, task) == parse_observer(spec, task)
    with pytest.raises(AnalysisError):
        analysis_parse("weibull:slope=3")
    with pytest.raises(SessionError):
        session_parse("weibull:slope=3")
    assert math.isfinite(parse_observer("weibull:threshold=1e-3,slope=8").p(1.0))
