"""The report's two files: its blocks written once as Markdown (report.md), and that Markdown
rendered to a self-contained HTML page (report.html) by markdown-it-py, figures embedded.

A block is a tuple: ``("h1" | "h2" | "h3", text)``, ``("p", text)``, ``("ul", [text, ...])``,
``("table", head, rows)`` or ``("fig", png path relative to the report, caption)``. Text may
hold Markdown's ``**bold**`` and backticks for code.
"""
from __future__ import annotations

import base64
from pathlib import Path

from markdown_it import MarkdownIt

#: the page's style sheet (report.html)
STYLE = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.45}"
         "table{border-collapse:collapse;margin:1em 0;font-size:0.92em}"
         "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left}"
         "th{background:#eef}figure{margin:1.5em 0}img{max-width:100%}"
         "figcaption{font-size:0.9em;color:#333}")
TITLE = "Virtual RoboCup statistics report"


def _table(head: list, rows: list[list]) -> str:
    """A GFM table; a pipe inside a cell is escaped (it would end the cell)."""
    def line(cells):
        return "| " + " | ".join(str(v).replace("|", "\\|") for v in cells) + " |"
    return "\n".join([line(head), "|" + "|".join("---" for _ in head) + "|"]
                     + [line(r) for r in rows])


def _figure(png: str, caption: str) -> str:
    svg = png[:-4] + ".svg"
    return f"![{caption}]({png})\n\n*{caption}* (SVG: [{svg}]({svg}))"


def render_markdown(blocks: list[tuple]) -> str:
    """report.md: the blocks as Markdown, one paragraph, list, table or figure each."""
    out = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append("#" * int(kind[1]) + " " + b[1])
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in b[1]))
        elif kind == "table":
            out.append(_table(b[1], b[2]))
        elif kind == "fig":
            out.append(_figure(b[1], b[2]))
    return "\n\n".join(out) + "\n"


def _markdown_it(out_dir: Path) -> MarkdownIt:
    """CommonMark with tables; raw HTML in the text shown as text (it may come from the data);
    a PNG figure embedded as a data URI, so the page stands alone."""
    md = MarkdownIt("commonmark", {"html": False}).enable("table")

    def image(renderer, tokens, idx, options, env):
        token = tokens[idx]
        src = str(token.attrGet("src") or "")
        path = out_dir / src
        if src.endswith(".png") and path.is_file():
            token.attrSet("src", "data:image/png;base64,"
                          + base64.b64encode(path.read_bytes()).decode("ascii"))
        return renderer.image(tokens, idx, options, env)

    md.add_render_rule("image", image)
    return md


def render_html(markdown: str, out_dir: Path) -> str:
    """report.html: ``markdown`` (report.md) as one page, its figures (in ``out_dir``) embedded."""
    body = _markdown_it(Path(out_dir)).render(markdown)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{TITLE}</title>"
            f"<style>{STYLE}</style></head><body>\n" + body + "</body></html>\n")
