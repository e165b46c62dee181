"""The report as data, written as Markdown and as one HTML page that opens offline: every
text as it is, figures embedded, a wide diagram at its own size."""

import re
from html.parser import HTMLParser

import cv2
import numpy as np
import pytest

from vservo.analysis.reporting.camera_video import analytic_frame, write_camera_video
from vservo.analysis.reporting.document import (
    Document,
    Figure,
    Paragraph,
    Section,
    Table,
    code,
    emphasis,
    markdown_text,
    strong,
    to_markdown,
)
from vservo.analysis.reporting.html import html_report

SVG = ('<svg xmlns="http://www.w3.org/2000/svg" width="120" height="80">'
       '<rect width="120" height="80" fill="#36c"/></svg>')
WIDE_SVG = ('<svg xmlns="http://www.w3.org/2000/svg" width="3000pt" height="300pt">'
            '<rect width="3000" height="300" fill="#c63"/></svg>')
"""A block diagram's shape: far wider than a page (4000 px)."""

HOSTILE = ["|theta~| < 90 deg", "largest |dx/dt| 2.19e-13", "a*b*c and _x_ and __y__",
           "<b>not bold</b> & &amp; entity", "`tick` and ``two``", "[link](x.png) ![i](y)",
           "~~not struck~~ $x$ # not a heading", "- not a list", "1. not a list",
           "back\\slash\\|pipe", "K_v T_c < 2, rho > 1"]
"""Texts that Markdown or HTML would read as markup if they were not escaped."""


class _Tables(HTMLParser):
    """The text of every cell of every table of a page: tables[i][row][cell]."""

    def __init__(self):
        super().__init__()
        self.tables, self._cell = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.tables[-1][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def html_tables(text: str) -> list[list[list[str]]]:
    """Every table of an HTML page as rows of cell texts (entities decoded)."""
    parser = _Tables()
    parser.feed(text)
    return parser.tables


def markdown_row(line: str) -> list[str]:
    """The cells of a Markdown table row as GitHub splits it, unescaped; ``**x**`` is x."""
    cells, cell, chars = [], [], iter(line.strip()[1:-1])
    for char in chars:
        if char == "\\":
            cell.append(next(chars, ""))
        elif char == "|":
            cells.append("".join(cell).strip())
            cell = []
        else:
            cell.append(char)
    cells.append("".join(cell).strip())
    return [c[2:-2] if len(c) > 4 and c.startswith("**") and c.endswith("**") else c
            for c in cells]


def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every table of a Markdown text: rows of cells (the separator row left out)."""
    tables, current = [], None
    for line in text.splitlines():
        if not line.startswith("|"):
            current = None
            continue
        if current is None:
            current = []
            tables.append(current)
        if set(line) - set("|-: "):
            current.append(markdown_row(line))
    return tables


def markdown_unescaped(text: str) -> str:
    """Markdown text with its backslash escapes read back (CommonMark's rule)."""
    return re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", text)


@pytest.fixture
def report_dir(tmp_path):
    (tmp_path / "figures").mkdir()
    cv2.imwrite(str(tmp_path / "eigenvalues.png"), analytic_frame(160, 120, (80.0, 60.0)))
    (tmp_path / "figures" / "map.svg").write_text(SVG)
    (tmp_path / "diagram.svg").write_text(WIDE_SVG)
    times = 0.05 * np.arange(20)
    feature = np.column_stack([60 + 2 * np.arange(20), np.full(20, 50.0)])
    write_camera_video(tmp_path / "camera.webm", times, feature, np.tile([100.0, 60.0], (20, 1)),
                       marker=feature, size=(160, 120))
    (tmp_path / "replay.html").write_text("<html><body>replay</body></html>")
    return tmp_path


def document(*, figures=("eigenvalues.png", "figures/map.svg")) -> Document:
    """A report of every kind of block, its texts the hostile ones."""
    rows = tuple((text, strong("no") if k % 2 else "yes", f"evidence: {text}")
                 for k, text in enumerate(HOSTILE))
    return Document(("Stability of ", code("kelly-static")), (
        Section("Claims", (Paragraph(("The loop is ", emphasis("stable"), " at ", code("K|x"),
                                      ".")),
                           Table(("claim", "holds", "evidence"), rows))),
        Section("Block diagram", (Figure("Block diagram", "diagram.svg", natural_size=True),)),
        Section("Figures", tuple(Figure(f"figure {k}", name) for k, name in enumerate(figures))),
        Section("Text", tuple(Paragraph((text,)) for text in HOSTILE))))


def test_every_cell_reaches_the_page_and_the_markdown_as_it_is(report_dir):
    doc = document()
    expected = [["claim", "holds", "evidence"]] + [
        [text, "no" if k % 2 else "yes", f"evidence: {text}"] for k, text in enumerate(HOSTILE)]
    page = html_report(doc, report_dir)
    assert html_tables(page.read_text(encoding="utf-8")) == [expected]
    assert markdown_tables(to_markdown(doc)) == [expected]


def test_markdown_text_reads_back_as_itself():
    for text in HOSTILE:
        escaped = markdown_text(text)
        assert markdown_unescaped(escaped) == text
        assert not re.search(r"(?<!\\)[|*`<\[~]|(?<!\\)_(?![a-z])", escaped), escaped
    assert markdown_text("- x").startswith("\\-") and markdown_text("12. x") == "12\\. x"
    assert markdown_text("12. x", line_start=False) == "12. x"
    assert markdown_text("T_c and K_v") == "T_c and K_v", "inside a word _ opens nothing"


def test_a_table_row_must_fit_its_header():
    with pytest.raises(ValueError, match="2 cells, its header 3"):
        Table(("claim", "holds", "evidence"), (("a", "b"),))


def test_report_page_embeds_every_figure(report_dir):
    page = html_report(document(), report_dir, video=report_dir / "camera.webm",
                       replay=report_dir / "replay.html")
    assert page == report_dir / "report.html"
    text = page.read_text(encoding="utf-8")
    assert "<title>Stability of kelly-static</title>" in text
    assert "<h1>Stability of <code>kelly-static</code></h1>" in text
    assert "<em>stable</em>" in text and "<code>K|x</code>" in text
    sources = re.findall(r'src="([^"]*)"', text)
    assert [s.split(",")[0] for s in sources] == [
        "data:image/svg+xml;base64", "data:image/png;base64", "data:image/svg+xml;base64",
        "data:video/webm;base64"]
    assert 'href="replay.html"' in text


def test_a_natural_size_figure_scrolls_and_links_to_its_file(report_dir):
    text = html_report(document(), report_dir).read_text(encoding="utf-8")
    box = re.search(r'<div class="natural-size"><img src="data:image/svg\+xml[^>]*>', text)
    assert box is not None
    assert 'href="diagram.svg"' in text
    assert "Full size: [diagram.svg](diagram.svg)" in to_markdown(document())


def test_report_page_names_a_missing_or_remote_figure(report_dir):
    (report_dir / "eigenvalues.png").unlink()
    with pytest.raises(FileNotFoundError, match="eigenvalues.png"):
        html_report(document(), report_dir)
    with pytest.raises(ValueError, match="not a local file"):
        html_report(document(figures=("https://example.invalid/x.png",)), report_dir)


@pytest.mark.browser
def test_report_page_loads_with_its_images_decoded(browser, report_dir, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("published")
    page_path = html_report(document(), report_dir, elsewhere / "index.html",
                            video=report_dir / "camera.webm")
    page = browser.open(page_path)
    assert page.errors == []
    assert page.requests == []
    sizes = page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth])")
    assert sizes == [[True, 4000], [True, 160], [True, 120]]
    page.wait_for("document.querySelector('video').readyState >= 2")
    assert page.evaluate("document.querySelector('video').videoWidth") == 160


@pytest.mark.browser
def test_the_wide_diagram_is_drawn_at_its_own_size_in_a_box_that_scrolls(browser, report_dir):
    page = browser.open(html_report(document(), report_dir))
    drawn, natural, box, scroll = page.evaluate(
        "(() => { const i = document.querySelector('.natural-size img');"
        " const box = i.parentElement;"
        " return [i.getBoundingClientRect().width, i.naturalWidth, box.clientWidth,"
        " box.scrollWidth]; })()")
    assert drawn == pytest.approx(natural, abs=1) and natural == 4000
    assert box < natural and scroll == pytest.approx(natural, abs=2)
