"""analysis.render_report: the report's blocks written once as Markdown (report.md), and
report.html rendered from that Markdown by markdown-it-py; the page's text is the Markdown's
text, block by block (no character eaten by emphasis, escaping or raw HTML)."""
from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

from PIL import Image

from analysis.load import read_ranks
from analysis.render_report import render_html, render_markdown
from analysis.report import build_blocks, compute, write_report
from vrc.cli import main

TEAMS = "team,rank,goals_for,goals_against\nSopra1,1,34,0\nSopra3,2,14,10\nSopra4,3,3,10\nKrislet,4,0,31\n"


INLINE = {"strong", "em", "code", "a"}      # inside a word; every other tag ends one


class _Text(HTMLParser):
    """The text a reader sees in the page's body (the head's title and style left out)."""

    def __init__(self):
        super().__init__()
        self.parts: list[str] = []
        self.in_head = False
        self.images: list[dict] = []

    def handle_starttag(self, tag, attrs):
        self.in_head |= tag == "head"
        if tag == "img":
            self.images.append(dict(attrs))
        if tag not in INLINE:
            self.parts.append(" ")

    def handle_endtag(self, tag):
        self.in_head &= tag != "head"
        if tag not in INLINE:
            self.parts.append(" ")

    def handle_data(self, data):
        if not self.in_head:
            self.parts.append(data)


def _words(text: str) -> str:
    return " ".join(text.split())


def _page(html: str) -> _Text:
    t = _Text()
    t.feed(html)
    return t


def _blocks_text(blocks: list[tuple]) -> str:
    """What the blocks say, without Markdown's marks (** for bold, ` for code)."""
    def plain(s):
        return str(s).replace("**", "").replace("`", "")
    out = []
    for b in blocks:
        if b[0] == "ul":
            out += [plain(x) for x in b[1]]
        elif b[0] == "table":
            out += [plain(x) for x in b[1]] + [plain(v) for r in b[2] for v in r]
        elif b[0] == "fig":
            out.append(f"{plain(b[2])} (SVG: {b[1][:-4]}.svg)")
        else:
            out.append(plain(b[1]))
    return _words(" ".join(out))


def _png(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.new("RGB", (4, 3), (200, 10, 10)).save(path)


def test_html_text_is_the_markdowns_text_with_awkward_characters(tmp_path):
    _png(tmp_path / "figures" / "f.png")
    blocks = [("h1", "Report <b>not bold</b> & co"),
              ("p", "**Result:** F(3, 21) = 3.28, p < .001; d_z = 0.4, Hedges g_av, 2 * 3, "
                    "[analysis] equivalence_bound, `vrc power`, a_b_c, <script>alert(1)</script>"),
              ("ul", ["sim01 — 47 of 48 trials", "note: C:\\data\\x", "a | b"]),
              ("table", ["effect", "p | q", "ηG²"], [["run × kick", "< .001", ".041"],
                                                    ["a|b", "", "34:00"]]),
              ("fig", "figures/f.png", "Figure 1: mean ± SEM, 95 % CI [1.0, 2.0]")]
    md = render_markdown(blocks)
    html = render_html(md, tmp_path)
    page = _page(html)
    assert _words("".join(page.parts)) == _blocks_text(blocks)
    assert "<script>" not in html and "<b>" not in html          # raw HTML shown as text
    assert "<strong>Result:</strong>" in html and "<code>vrc power</code>" in html
    assert html.count("<table>") == 1 and html.count("<td>") == 6
    (img,) = page.images
    assert img["src"].startswith("data:image/png;base64,") and img["alt"].startswith("Figure 1")
    assert html.rstrip().endswith("</html>")


def test_html_text_of_a_real_report_is_its_markdowns_text(tmp_path):
    (tmp_path / "teams.csv").write_text(TEAMS)
    assert main(["simulate", str(tmp_path / "data"), "-n", "3", "--teams",
                 str(tmp_path / "teams.csv"), "--seed", "7"]) == 0
    results, tables = compute(tmp_path / "data", read_ranks(tmp_path / "teams.csv"))
    out = tmp_path / "out"
    out.mkdir()
    write_report(results, tables, out)         # adds the figures and tables to results
    blocks = build_blocks(results, tables)
    md = (out / "report.md").read_text(encoding="utf-8")
    assert md == render_markdown(blocks)
    page = _page((out / "report.html").read_text(encoding="utf-8"))
    assert _words("".join(page.parts)) == _blocks_text(blocks)
    assert len(page.images) == len(re.findall(r"!\[", md)) == 4
    assert all(i["src"].startswith("data:image/png;base64,") for i in page.images)
