"""A report as data -- sections of paragraphs, tables and figures -- and as Markdown.

The stability report is built once as a :class:`Document` and written from it twice:
as Markdown by :func:`to_markdown` and as one HTML page by
:mod:`vservo.analysis.reporting.html`. No text is parsed back, and each format escapes every
piece of text it writes, so a ``|`` in a table cell stays in its cell and a ``*``, ``_``
or ``<`` stays a character (Markdown: a backslash before each character that could start
markup, as CommonMark and GitHub's tables read it; HTML: ``html.escape``).
"""

import dataclasses as dc
import re

__all__ = ["Styled", "code", "emphasis", "strong", "plain", "Paragraph", "Table", "Figure",
           "Section", "Document", "markdown_text", "to_markdown"]

STYLES = ("code", "emphasis", "strong")
"""The styles a piece of text can have."""


@dc.dataclass(frozen=True)
class Styled:
    """A piece of text in one of :data:`STYLES`."""

    text: str
    style: str

    def __post_init__(self):
        if self.style not in STYLES:
            raise ValueError(f"text style must be one of {', '.join(STYLES)}, got {self.style}")


def code(text: str) -> Styled:
    """``text`` as code (a name, a command)."""
    return Styled(str(text), "code")


def emphasis(text: str) -> Styled:
    """``text`` emphasised."""
    return Styled(str(text), "emphasis")


def strong(text: str) -> Styled:
    """``text`` in bold."""
    return Styled(str(text), "strong")


def plain(runs) -> str:
    """The text of a run or a sequence of runs, without its styles."""
    if isinstance(runs, str | Styled):
        runs = (runs,)
    return "".join(run.text if isinstance(run, Styled) else run for run in runs)


@dc.dataclass(frozen=True)
class Paragraph:
    """A paragraph: plain strings and :class:`Styled` pieces, in order."""

    runs: tuple


@dc.dataclass(frozen=True)
class Table:
    """A table: a header row and rows of cells (each a string or a :class:`Styled`)."""

    header: tuple[str, ...]
    rows: tuple[tuple, ...]

    def __post_init__(self):
        bad = next((row for row in self.rows if len(row) != len(self.header)), None)
        if bad is not None:
            raise ValueError(f"table row has {len(bad)} cells, its header {len(self.header)}")


@dc.dataclass(frozen=True)
class Figure:
    """A picture in the report's folder."""

    title: str
    file: str
    """Its file name, relative to the report's folder."""
    natural_size: bool = False
    """Shown at its own size (scrolled if wider than the page), not shrunk to the page:
    for a picture whose text is unreadable when shrunk, such as a block diagram."""


@dc.dataclass(frozen=True)
class Section:
    """A titled section: paragraphs, tables and figures in order."""

    title: str
    blocks: tuple


@dc.dataclass(frozen=True)
class Document:
    """A report: its title (runs) and its sections."""

    title: tuple
    sections: tuple


_SPECIAL = re.compile(r"([\\`*\[\]<>|~#!&$]|(?<![^\W_])_|_(?![^\W_]))")
_LINE_START = re.compile(r"^(\d+)([.)])|^([-+=])")


def markdown_text(text: str, *, line_start: bool = True) -> str:
    """``text`` escaped for Markdown: it reads back as exactly these characters.

    A backslash goes before every character that can open inline markup (emphasis, code,
    links, HTML, entities, strike-through, math, a table's cell border) -- an underscore
    inside a word (``T_c``) opens nothing and is left as it is -- and, with ``line_start``
    (a paragraph), before a first character that would make the line a list item or a
    heading's underline. Line breaks become spaces (one paragraph or cell is one line).
    """
    text = _SPECIAL.sub(r"\\\1", " ".join(str(text).splitlines()))
    if not line_start:
        return text
    return _LINE_START.sub(lambda m: f"{m[1]}\\{m[2]}" if m[1] else f"\\{m[3]}", text)


def _code_span(text: str, in_table: bool) -> str:
    fence = "`" * (max((len(r) for r in re.findall(r"`+", text)), default=0) + 1)
    text = " ".join(text.splitlines())
    if in_table:  # GitHub splits a row at every unescaped |, even inside code
        text = text.replace("|", "\\|")
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _markdown_run(run, in_table: bool = False, first: bool = False) -> str:
    if not isinstance(run, Styled):
        return markdown_text(run, line_start=first and not in_table)
    if run.style == "code":
        return _code_span(run.text, in_table)
    mark = "*" if run.style == "emphasis" else "**"
    return f"{mark}{markdown_text(run.text, line_start=False)}{mark}"


def _markdown_runs(runs) -> str:
    return "".join(_markdown_run(run, first=k == 0) for k, run in enumerate(runs))


def _markdown_block(block) -> str:
    if isinstance(block, Paragraph):
        return _markdown_runs(block.runs)
    if isinstance(block, Table):
        def row(cells):
            return "| " + " | ".join(_markdown_run(c, in_table=True) for c in cells) + " |"
        return "\n".join([row(block.header), "|" + "---|" * len(block.header),
                          *map(row, block.rows)])
    if isinstance(block, Figure):
        title = markdown_text(block.title)
        picture = f"![{title}]({block.file})"
        if block.natural_size:
            picture += f"\n\nFull size: [{markdown_text(block.file)}]({block.file})"
        return picture
    raise TypeError(f"a report section holds paragraphs, tables and figures, not "
                    f"{type(block).__name__}")


def to_markdown(document: Document) -> str:
    """The document as Markdown (CommonMark with GitHub's tables)."""
    parts = [f"# {_markdown_runs(document.title)}"]
    for section in document.sections:
        parts.append(f"## {markdown_text(section.title)}")
        parts.extend(_markdown_block(block) for block in section.blocks)
    return "\n\n".join(parts) + "\n"
