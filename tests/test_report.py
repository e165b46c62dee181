"""The stability report says what the analysis found: every claim intact in report.md and
report.html, whatever characters its text holds."""

import json

import pytest
from test_html_report import html_tables, markdown_tables

VERDICTS = {True: "yes", False: "no", None: "n/a"}
"""How the report writes a claim's verdict."""


def claims_table(tables):
    """The table whose header is the claims'."""
    return next(t for t in tables if t[0] == ["claim", "holds", "evidence"])


@pytest.fixture(scope="module")
def kelly_report(tmp_path_factory, vservo):
    """``vservo analyze kelly-static --json --report DIR``: the folder and the printed JSON."""
    out = tmp_path_factory.mktemp("report")
    result = vservo("analyze", "kelly-static", "--json", "--report", out, timeout=900)
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


@pytest.mark.slow
def test_every_claim_reaches_the_page_and_the_markdown_intact(kelly_report):
    out, data = kelly_report
    expected = [[c["claim"], VERDICTS[c["holds"]], c["evidence"]] for c in data["claims"]]
    assert any("|" in cell for row in expected for cell in row), "the case of the issue"
    page = claims_table(html_tables((out / "report.html").read_text(encoding="utf-8")))
    assert page[1:] == expected
    markdown = claims_table(markdown_tables((out / "report.md").read_text(encoding="utf-8")))
    assert markdown[1:] == expected


@pytest.mark.slow
@pytest.mark.browser
def test_the_block_diagram_is_shown_at_its_own_size(kelly_report, browser):
    out, _ = kelly_report
    page = browser.open(out / "report.html")
    assert page.errors == [] and page.requests == []
    drawn, natural, box = page.evaluate(
        "(() => { const i = document.querySelector('.natural-size img');"
        " return [i.getBoundingClientRect().width, i.naturalWidth,"
        " i.parentElement.clientWidth]; })()")
    assert drawn == pytest.approx(natural, abs=1)
    assert natural > box, "the diagram is wider than the page: it scrolls, it is not shrunk"
    assert (out / "diagram.svg").is_file()
