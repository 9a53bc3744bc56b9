"""A small document model written out twice: as Markdown beside PNG files, and as one
self-contained HTML page with the figures embedded."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence, Union

__all__ = ["Document", "Figure", "Heading", "Paragraph", "Table"]


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    text: str  # plain text; `code` spans and **bold** are rendered in both formats


@dataclass(frozen=True)
class Table:
    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    caption: str = ""
    collapsed: bool = False  # in the HTML, folded under its caption until clicked


@dataclass(frozen=True)
class Figure:
    path: Path  # a PNG written beside the report
    caption: str


Block = Union[Heading, Paragraph, Table, Figure]


def _inline_html(text: str) -> str:
    out = []
    for i, part in enumerate(html.escape(text).split("`")):
        if i % 2:
            out.append(f"<code>{part}</code>")
        else:
            pieces = part.split("**")
            out.append("".join(f"<strong>{p}</strong>" if j % 2 else p for j, p in enumerate(pieces)))
    return "".join(out)


_STYLE = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; color: #1a1a1a; line-height: 1.45; }
h1 { border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #bbb; padding-bottom: .15em; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.86em; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
tr:nth-child(even) td { background: #fafafa; }
td.holds { background: #e3f4e1 !important; } td.partly { background: #fdf3d6 !important; }
td.fails { background: #f9dede !important; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption, .caption { font-size: 0.9em; color: #444; }
code { background: #f3f3f3; padding: 0 3px; border-radius: 3px; }
details > summary { cursor: pointer; font-size: .9em; color: #444; margin: .6em 0; }
"""

_VERDICT_CLASS = {"holds": "holds", "holds partly": "partly", "does not hold": "fails"}


@dataclass
class Document:
    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> None:
        self.blocks.extend(blocks)

    def markdown(self, relative_to: Path) -> str:
        lines = [f"# {self.title}", ""]
        for block in self.blocks:
            if isinstance(block, Heading):
                lines += [f"{'#' * block.level} {block.text}", ""]
            elif isinstance(block, Paragraph):
                lines += [block.text, ""]
            elif isinstance(block, Table):
                if block.caption:
                    lines += [f"*{block.caption}*", ""]
                lines.append("| " + " | ".join(block.header) + " |")
                lines.append("|" + "|".join("---" for _ in block.header) + "|")
                lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in block.rows]
                lines.append("")
            else:
                rel = block.path.relative_to(relative_to).as_posix()
                lines += [f"![{block.caption}]({rel})", "", f"*{block.caption}*", ""]
        return "\n".join(lines)

    def html(self) -> str:
        body = [f"<h1>{_inline_html(self.title)}</h1>"]
        for block in self.blocks:
            if isinstance(block, Heading):
                body.append(f"<h{block.level}>{_inline_html(block.text)}</h{block.level}>")
            elif isinstance(block, Paragraph):
                body.append(f"<p>{_inline_html(block.text)}</p>")
            elif isinstance(block, Table):
                summary = _inline_html(block.caption or "table") + " (click to show)"
                cells = [f"<details><summary>{summary}</summary><table>" if block.collapsed else "<table>"]
                if block.caption and not block.collapsed:
                    cells.append(f"<caption class='caption'>{_inline_html(block.caption)}</caption>")
                cells.append("<tr>" + "".join(f"<th>{_inline_html(h)}</th>" for h in block.header) + "</tr>")
                for row in block.rows:
                    tds = []
                    for c in row:
                        css = _VERDICT_CLASS.get(str(c))
                        attr = f" class='{css}'" if css else ""
                        tds.append(f"<td{attr}>{_inline_html(str(c))}</td>")
                    cells.append("<tr>" + "".join(tds) + "</tr>")
                cells.append("</table></details>" if block.collapsed else "</table>")
                body.append("\n".join(cells))
            else:
                data = base64.b64encode(block.path.read_bytes()).decode("ascii")
                body.append(
                    f"<figure><img alt='{html.escape(block.caption)}' src='data:image/png;base64,{data}'>"
                    f"<figcaption>{_inline_html(block.caption)}</figcaption></figure>"
                )
        return (
            "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style></head>\n<body>\n"
            + "\n".join(body)
            + "\n</body></html>\n"
        )
