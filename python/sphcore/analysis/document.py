"""A small document model written out twice: as Markdown beside PNG files, and as one
self-contained HTML page with the figures embedded.

Both start with a table of contents of the level-2 and level-3 headings, each linking to its
heading's anchor; in the HTML a click on a figure shows it full size (a click again closes it)."""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

__all__ = ["BulletList", "Document", "Figure", "Heading", "Paragraph", "Table", "alt_text", "anchor"]


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    text: str  # plain text; `code` spans and **bold** are rendered in both formats


@dataclass(frozen=True)
class BulletList:
    items: Sequence[str]  # inline text, as a Paragraph's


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


Block = Union[Heading, Paragraph, BulletList, Table, Figure]


def anchor(text: str) -> str:
    """The anchor of a heading: lower case, runs of other characters as one hyphen
    ("4. Convergence and consistency" -> "4-convergence-and-consistency")."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def alt_text(caption: str) -> str:
    """A figure's alt text: its caption's first sentence, a leading "Fig. 2." kept with it
    ("Fig. 2. The weight functions W(x, h = 1)", not "Fig")."""
    label = re.match(r"Fig\. \d+\. ", caption)
    start = label.end() if label else 0
    return caption[:start] + caption[start:].split(". ")[0].rstrip(".")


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
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; cursor: zoom-in; }
#zoom { display: none; position: fixed; inset: 0; background: rgba(20, 20, 20, .85); overflow: auto;
        z-index: 10; cursor: zoom-out; text-align: center; }
#zoom.open { display: block; } #zoom img { max-width: none; background: white; margin: 1em; }
nav.toc { background: #f7f7f7; border: 1px solid #ddd; padding: .4em 1.2em; font-size: .92em; }
nav.toc ul { margin: .2em 0; padding-left: 1.2em; } nav.toc li { margin: .1em 0; }
details > summary { cursor: pointer; font-size: .9em; color: #444; margin: .6em 0; }
figcaption, .caption { font-size: 0.9em; color: #444; }
code { background: #f3f3f3; padding: 0 3px; border-radius: 3px; }
"""

_VERDICT_CLASS = {"holds": "holds", "holds partly": "partly", "does not hold": "fails"}

# The full-size view: a click on a figure shows its image at its own size over the page.
_SCRIPT = """
document.addEventListener('click', function (event) {
  var zoom = document.getElementById('zoom');
  if (event.target.matches('figure img')) {
    zoom.querySelector('img').src = event.target.src;
    zoom.classList.add('open');
  } else if (zoom.contains(event.target)) {
    zoom.classList.remove('open');
  }
});
document.addEventListener('keydown', function (event) {
  if (event.key === 'Escape') { document.getElementById('zoom').classList.remove('open'); }
});
"""


@dataclass
class Document:
    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> None:
        self.blocks.extend(blocks)

    def headings(self) -> list[Heading]:
        """The headings of the table of contents (levels 2 and 3)."""
        return [b for b in self.blocks if isinstance(b, Heading) and b.level in (2, 3)]

    def _anchors(self) -> dict[int, str]:
        # One anchor per heading, made unique by a suffix where two headings read alike.
        out: dict[int, str] = {}
        used: set[str] = set()
        for index, block in enumerate(self.blocks):
            if isinstance(block, Heading):
                base = candidate = anchor(block.text)
                n = 2
                while candidate in used:
                    candidate, n = f"{base}-{n}", n + 1
                used.add(candidate)
                out[index] = candidate
        return out

    def markdown(self, relative_to: Path) -> str:
        lines = [f"# {self.title}", ""]
        anchors = self._anchors()
        toc = [(i, b) for i, b in enumerate(self.blocks) if isinstance(b, Heading) and b.level in (2, 3)]
        if toc:
            lines += ["**Contents**", ""]
            lines += [f"{'  ' * (b.level - 2)}- [{b.text}](#{anchors[i]})" for i, b in toc]
            lines.append("")
        for index, block in enumerate(self.blocks):
            if isinstance(block, Heading):
                lines += [f'<a id="{anchors[index]}"></a>', "", f"{'#' * block.level} {block.text}", ""]
            elif isinstance(block, Paragraph):
                lines += [block.text, ""]
            elif isinstance(block, BulletList):
                lines += [f"- {item}" for item in block.items] + [""]
            elif isinstance(block, Table):
                if block.caption:
                    lines += [f"*{block.caption}*", ""]
                lines.append("| " + " | ".join(block.header) + " |")
                lines.append("|" + "|".join("---" for _ in block.header) + "|")
                lines += [
                    "| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in block.rows
                ]
                lines.append("")
            else:
                rel = block.path.relative_to(relative_to).as_posix()
                alt = alt_text(block.caption)  # the caption's first sentence; the whole one follows
                lines += [f"[![{alt}]({rel})]({rel})", "", f"*{block.caption}*", ""]
        return "\n".join(lines)

    def _toc_html(self, anchors: dict[int, str]) -> str:
        items, level = [], 2
        for index, block in enumerate(self.blocks):
            if not (isinstance(block, Heading) and block.level in (2, 3)):
                continue
            if block.level > level:
                items.append("<ul>")
            elif block.level < level:
                items.append("</li></ul></li>")
            elif items:
                items.append("</li>")
            level = block.level
            items.append(f"<li><a href='#{anchors[index]}'>{_inline_html(block.text)}</a>")
        if not items:
            return ""
        items.append("</li>" + ("</ul></li>" if level == 3 else ""))
        return "<nav class='toc'><strong>Contents</strong><ul>" + "".join(items) + "</ul></nav>"

    def html(self) -> str:
        anchors = self._anchors()
        body = [f"<h1>{_inline_html(self.title)}</h1>", self._toc_html(anchors)]
        for index, block in enumerate(self.blocks):
            if isinstance(block, Heading):
                tag = f"h{block.level}"
                body.append(f"<{tag} id='{anchors[index]}'>{_inline_html(block.text)}</{tag}>")
            elif isinstance(block, Paragraph):
                body.append(f"<p>{_inline_html(block.text)}</p>")
            elif isinstance(block, BulletList):
                items = "".join(f"<li>{_inline_html(item)}</li>" for item in block.items)
                body.append(f"<ul>{items}</ul>")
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
                    f"<figure><img alt='{html.escape(alt_text(block.caption))}' "
                    f"src='data:image/png;base64,{data}'>"
                    f"<figcaption>{_inline_html(block.caption)}</figcaption></figure>"
                )
        return (
            "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style></head>\n<body>\n"
            + "\n".join(body)
            + "\n<div id='zoom' title='click or press Escape to close'>"
            + "<img alt='the figure, full size'></div>"
            + f"\n<script>{_SCRIPT}</script>"
            + "\n</body></html>\n"
        )
