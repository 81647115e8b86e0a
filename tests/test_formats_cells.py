"""formats.cells: the text cells of trials.csv, escaped against spreadsheet formulas (OWASP)."""
import csv
import io

from formats.cells import FORMULA_START, csv_line, csv_lines, escape_cell, escape_row, unescape_cell


def test_escape_and_unescape_give_back_every_value():
    for v in ("=1+2", "+x", "-x", "@x", "\tx", "'x", "''", "plain", "", "'a"):
        assert unescape_cell(escape_cell(v)) == v, v
    assert unescape_cell("'abc") == "'abc" and unescape_cell("x=1") == "x=1"   # older files
    for start in FORMULA_START:
        assert escape_cell(start + "x") == "'" + start + "x"
    assert escape_cell(None) == "" and escape_cell(3) == "3" and escape_cell("a=b") == "a=b"


def test_escape_row_touches_only_the_text_columns():
    row = {"team_a": "-Kris", "rt_choice_s": "-0.5", "session": "=1", "n": 2}
    assert escape_row(row, {"team_a", "session"}) == {"team_a": "'-Kris", "rt_choice_s": "-0.5",
                                                      "session": "'=1", "n": 2}


def test_csv_lines_read_back_with_the_csv_module():
    values = ["a,b", 'say "hi"', "line\nbreak", "", 1.5, None]
    line = csv_line(values)
    assert line.endswith(b"\n") and line.count(b"\r") == 0
    assert next(csv.reader(io.StringIO(line.decode()))) == ["a,b", 'say "hi"', "line\nbreak",
                                                             "", "1.5", ""]
    rows = [["x", "é"], ["1", "2"]]
    assert csv_lines(rows) == csv_line(rows[0]) + csv_line(rows[1])
    assert csv_lines(rows).decode("utf-8") == "x,é\n1,2\n"
