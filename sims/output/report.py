"""Report documents: one description of a document, rendered as Markdown or as HTML.

A :class:`Document` is a sequence of blocks (:class:`Heading`,
:class:`Paragraph`, :class:`BulletList`, :class:`Table`, :class:`Image`).
:func:`to_markdown` and :func:`to_html` render the same blocks, so a report
written in both formats holds the same text and numbers by construction.  The
HTML page is self-contained: inline CSS, every image a ``data:image/png;base64``
URI, nothing loaded from elsewhere.

Text in a block may use three inline forms, written as in Markdown: a code
span in single backquotes, ``**strong**`` and ``[text](target)``.  Markdown gets the text as
written (``|`` escaped inside table cells); HTML gets it escaped, with the
three forms turned into ``<code>``, ``<strong>`` and ``<a href>``.

Used by ``formctl simulate`` (``summary.md``, :mod:`sims.output.outputs`) and by
``formctl compare`` (``report.md`` and ``report.html``, :mod:`sims.compare`).

Examples
--------
>>> doc = Document(
...     [
...         Heading("Run summary: hover"),
...         BulletList(["exit status: **completed**"]),
...         Table(["vehicle", "max tilt [deg]"], [["`leader`", fixed(1.234)]]),
...     ]
... )
>>> print(to_markdown(doc))
# Run summary: hover
<BLANKLINE>
- exit status: **completed**
<BLANKLINE>
| vehicle | max tilt [deg] |
|---|---|
| `leader` | 1.23 |
<BLANKLINE>
>>> "<td><code>leader</code></td><td>1.23</td>" in to_html(doc)
True
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = [
    "MISSING",
    "Block",
    "BulletList",
    "Document",
    "Heading",
    "Image",
    "Paragraph",
    "Table",
    "fixed",
    "to_html",
    "to_markdown",
]

#: Printed for a value that is undefined (JSON null, a run without samples).
MISSING = "n/a"


def fixed(x: float | None, digits: int = 2) -> str:
    """``x`` with ``digits`` decimals, or ``"n/a"`` for None.

    Parameters
    ----------
    x : float or None
        The number.
    digits : int, default 2
        Decimals.

    Returns
    -------
    str

    Examples
    --------
    >>> fixed(3.14159), fixed(2.0, 1), fixed(None)
    ('3.14', '2.0', 'n/a')
    """
    return MISSING if x is None else f"{x:.{digits}f}"


# --------------------------------------------------------------------------- blocks
def _strings(name: str, values: Sequence[str]) -> tuple[str, ...]:
    if isinstance(values, str) or not isinstance(values, Sequence):
        raise TypeError(f"{name} must be a sequence of strings, got {type(values).__name__}")
    bad = [v for v in values if not isinstance(v, str)]
    if bad:
        raise TypeError(f"{name} must hold strings only, got {type(bad[0]).__name__}")
    return tuple(values)


@dataclass(frozen=True)
class Heading:
    """A section heading.

    Parameters
    ----------
    text : str
        The heading.
    level : int, default 1
        1 (the document's title) to 6.

    Raises
    ------
    ValueError
        If ``level`` is not an integer in 1..6.
    """

    text: str
    level: int = 1

    def __post_init__(self) -> None:
        if (
            isinstance(self.level, bool)
            or not isinstance(self.level, int)
            or not 1 <= self.level <= 6
        ):
            raise ValueError(f"level must be an integer in 1..6, got {self.level!r}")


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of text.

    Parameters
    ----------
    text : str
        The text (inline forms allowed: ``code``, links).
    """

    text: str


@dataclass(frozen=True)
class BulletList:
    """An unordered list, one string per item.

    Parameters
    ----------
    items : sequence of str
        The items, in order (inline forms allowed).

    Raises
    ------
    TypeError
        If an item is not a string.
    """

    items: Sequence[str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "items", _strings("items", self.items))


@dataclass(frozen=True)
class Table:
    """A table: one header row and rows of the same length, every cell a string.

    Parameters
    ----------
    head : sequence of str
        The column headers.
    rows : sequence of sequences of str
        The rows, each with one cell per column.

    Raises
    ------
    TypeError
        If a cell is not a string.
    ValueError
        If a row does not have one cell per column.
    """

    head: Sequence[str]
    rows: Sequence[Sequence[str]]

    def __post_init__(self) -> None:
        head = _strings("head", self.head)
        rows = tuple(_strings(f"rows[{i}]", row) for i, row in enumerate(self.rows))
        for i, row in enumerate(rows):
            if len(row) != len(head):
                raise ValueError(
                    f"rows[{i}] must have {len(head)} cells (one per column), got {len(row)}"
                )
        object.__setattr__(self, "head", head)
        object.__setattr__(self, "rows", rows)


@dataclass(frozen=True)
class Image:
    """A PNG figure: ``file`` beside the Markdown (a relative link), ``png`` embedded in HTML.

    Parameters
    ----------
    file : str
        Path of the PNG relative to the Markdown file.
    alt : str
        Its caption / alternative text.
    png : bytes
        The PNG itself, the same bytes as the file, for the HTML data URI.
    """

    file: str
    alt: str
    png: bytes = field(repr=False)


Block = Heading | Paragraph | BulletList | Table | Image


@dataclass(frozen=True)
class Document:
    """A document: its blocks in reading order.

    Parameters
    ----------
    blocks : sequence of Heading, Paragraph, BulletList, Table or Image
        The content, in reading order.
    title : str, optional
        The HTML page's title; the first level-1 heading by default.

    Raises
    ------
    TypeError
        If a block is of another type.
    """

    blocks: Sequence[Block]
    title: str | None = None

    def __post_init__(self) -> None:
        blocks = tuple(self.blocks)
        kinds = (Heading, Paragraph, BulletList, Table, Image)
        for i, b in enumerate(blocks):
            if not isinstance(b, kinds):
                raise TypeError(
                    f"blocks[{i}] must be a Heading, Paragraph, BulletList, Table or Image, "
                    f"got {type(b).__name__}"
                )
        object.__setattr__(self, "blocks", blocks)

    @property
    def page_title(self) -> str:
        """:attr:`title`, else the first level-1 heading, else ``"Report"``."""
        if self.title is not None:
            return self.title
        first = (b.text for b in self.blocks if isinstance(b, Heading) and b.level == 1)
        return next(first, "Report")


# --------------------------------------------------------------------------- Markdown
def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def _md_block(b: Block) -> list[str]:
    if isinstance(b, Heading):
        return ["#" * b.level + " " + b.text]
    if isinstance(b, Paragraph):
        return [b.text]
    if isinstance(b, BulletList):
        return [f"- {item}" for item in b.items]
    if isinstance(b, Table):
        return [
            "| " + " | ".join(_md_cell(h) for h in b.head) + " |",
            "|" + "---|" * len(b.head),
            *("| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows),
        ]
    return [f"![{b.alt}]({b.file})"]


def to_markdown(document: Document) -> str:
    """``document`` as Markdown: blocks separated by a blank line, images as relative links.

    Parameters
    ----------
    document : Document
        The report.

    Returns
    -------
    str
        The Markdown text, ending in a newline.
    """
    return "\n\n".join("\n".join(_md_block(b)) for b in document.blocks) + "\n"


# --------------------------------------------------------------------------- HTML
_INLINE = re.compile(
    r"`(?P<code>[^`]+)`"
    r"|\*\*(?P<strong>.+?)\*\*"
    r"|\[(?P<text>[^\]]+)\]\((?P<href>[^)\s]+)\)"
)
_CSS = """
body { font-family: sans-serif; max-width: 1150px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; }
th { background: #eee; } td:first-child, th:first-child { text-align: left; }
code { background: #f3f3f3; padding: 0 0.2em; }
img { max-width: 100%; border: 1px solid #ddd; }
"""


def _inline(text: str) -> str:
    """``text`` escaped for HTML, with code spans, ``**strong**`` and links as elements."""
    out, at = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[at : m.start()], quote=False))
        if m["code"] is not None:
            out.append(f"<code>{html.escape(m['code'], quote=False)}</code>")
        elif m["strong"] is not None:
            out.append(f"<strong>{_inline(m['strong'])}</strong>")
        else:
            out.append(f'<a href="{html.escape(m["href"])}">{_inline(m["text"])}</a>')
        at = m.end()
    out.append(html.escape(text[at:], quote=False))
    return "".join(out)


def _html_block(b: Block) -> str:
    if isinstance(b, Heading):
        return f"<h{b.level}>{_inline(b.text)}</h{b.level}>"
    if isinstance(b, Paragraph):
        return f"<p>{_inline(b.text)}</p>"
    if isinstance(b, BulletList):
        return "<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>"
    if isinstance(b, Table):
        head = "".join(f"<th>{_inline(h)}</th>" for h in b.head)
        rows = "".join(
            "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>" for row in b.rows
        )
        return f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"
    data = base64.b64encode(b.png).decode("ascii")
    return f'<p><img alt="{html.escape(b.alt)}" src="data:image/png;base64,{data}"></p>'


def to_html(document: Document) -> str:
    """``document`` as one self-contained HTML page (inline CSS, images as data URIs).

    Parameters
    ----------
    document : Document
        The report.

    Returns
    -------
    str
        The page.
    """
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(document.page_title)}</title>\n<style>{_CSS}</style>\n</head>\n"
        "<body>\n" + "\n".join(_html_block(b) for b in document.blocks) + "\n</body>\n</html>\n"
    )
