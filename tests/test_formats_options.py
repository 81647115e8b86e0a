"""formats.options: the one "expected one of ..." check, with each caller's wording."""
import pytest

from formats.errors import FormatError
from formats.options import check_option, option_problem


def test_an_allowed_value_is_returned():
    assert check_option("msaa4", ("msaa4", "none"), "antialias") == "msaa4"
    assert check_option("rgba", {"rgba": 4, "rgb24": 3}, "pixel format") == "rgba"
    assert option_problem(2, (1, 2), "n") is None


def test_the_message_is_one_line_with_the_callers_wording():
    with pytest.raises(FormatError) as exc:
        check_option("fast", ("realtime", "asap"), "--pace")
    assert str(exc.value) == "--pace 'fast': expected one of realtime, asap"
    with pytest.raises(FormatError, match=r"^study\.toml \[render\]: preset 'x': expected one of "
                                          r"fast, slow$"):
        check_option("x", ("fast", "slow"), "preset", where="study.toml [render]")
    assert option_problem("walk", ("none", "run"), "unknown animation condition", sep=";") == \
        "unknown animation condition 'walk'; expected one of none, run"
    assert option_problem("Z", ("A", "B"), "'choice' is", sep=",") == \
        "'choice' is 'Z', expected one of A, B"
    assert option_problem("k", ("a",), "[task] unknown key", sep=" in [task];") == \
        "[task] unknown key 'k' in [task]; expected one of a"
    assert option_problem(0.3, (0.25, 0.5), "level") == "level 0.3: expected one of 0.25, 0.5"


def test_the_callers_error_class():
    class StimuliError(Exception):
        pass
    with pytest.raises(StimuliError, match="^camera 'x': expected one of tv, top$"):
        check_option("x", ("tv", "top"), "camera", error=StimuliError)
    assert issubclass(FormatError, ValueError)
    assert str(FormatError("expected a number", where="trials.csv:12")) == \
        "trials.csv:12: expected a number"
