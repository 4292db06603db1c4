"""Number formatting and the document: one structure rendered to Markdown and HTML."""

from __future__ import annotations

import html
import math
import re
from collections.abc import Sequence
from typing import Any


def mrad(x: float) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{1e3 * x:.3g}"


def g3(x: float | None) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{x:.3g}"


def pct(x: float) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{100.0 * x:.1f}"


def ms(h: float | None) -> str:
    return "n/a" if h is None else f"{1e3 * h:.3g} ms"


def _inline_html(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    out = re.sub(r"(?<![*\w])\*([^*]+)\*(?![*\w])", r"<em>\1</em>", out)
    return re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r'<a href="\2">\1</a>', out)


class Doc:
    """A document as a list of blocks, rendered to Markdown and to HTML."""

    def __init__(self) -> None:
        self.blocks: list[tuple[str, Any]] = []
        self.figures: list[str] = []

    def heading(self, level: int, text: str) -> None:
        self.blocks.append(("h", (level, text)))

    def para(self, text: str) -> None:
        self.blocks.append(("p", text))

    def bullets(self, items: Sequence[str]) -> None:
        self.blocks.append(("ul", list(items)))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]]) -> tuple[str, Any]:
        block = ("table", ([str(h) for h in header], [[str(c) for c in r] for r in rows]))
        self.blocks.append(block)
        return block

    def figure(self, path: str, caption: str) -> None:
        self.figures.append(path)
        self.blocks.append(("fig", (path, f"Figure {len(self.figures)}. {caption}")))

    def ref(self, name: str) -> str:
        """"Fig. N" of the figure file ``name`` (as numbered in this document)."""
        return f"Fig. {self.figures.index(f'figures/{name}') + 1}"

    @staticmethod
    def table_markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
        def cells(items: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in items) + " |"

        lines = [cells(header), "|" + "|".join("---" for _ in header) + "|"]
        return "\n".join(lines + [cells(r) for r in rows])

    def markdown(self) -> str:
        parts = []
        for kind, body in self.blocks:
            if kind == "h":
                parts.append("#" * body[0] + " " + body[1])
            elif kind == "p":
                parts.append(body)
            elif kind == "ul":
                parts.append("\n".join(f"* {item}" for item in body))
            elif kind == "table":
                parts.append(self.table_markdown(*body))
            elif kind == "fig":
                parts.append(f"![{body[1]}]({body[0]})\n\n*{body[1]}*")
        return "\n\n".join(parts) + "\n"

    def html(self, title: str) -> str:
        parts = []
        for kind, body in self.blocks:
            if kind == "h":
                parts.append(f"<h{body[0]}>{_inline_html(body[1])}</h{body[0]}>")
            elif kind == "p":
                parts.append(f"<p>{_inline_html(body)}</p>")
            elif kind == "ul":
                parts.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in body) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{_inline_html(h)}</th>" for h in body[0])
                rows = "".join("<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in r) + "</tr>"
                               for r in body[1])
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "fig":
                parts.append(f'<figure><img src="{html.escape(body[0])}" alt="{html.escape(body[1])}">'
                             f"<figcaption>{_inline_html(body[1])}</figcaption></figure>")
        style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em;"
                 "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;"
                 "font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .5em;text-align:left}"
                 "th{background:#eee}img{max-width:100%}figure{margin:1.5em 0}figcaption"
                 "{font-style:italic;font-size:.9em}code{background:#f3f3f3;padding:0 .2em}")
        return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>'
                f"{html.escape(title)}</title><style>{style}</style></head><body>\n"
                + "\n".join(parts) + "\n</body></html>\n")


