"""The stability report says what the analysis found: every claim intact in report.md and
report.html, whatever characters its text holds."""

import html
import json
import math
import re

import pytest
from matplotlib.colors import TwoSlopeNorm
from test_api import proportional_law
from test_html_report import html_tables, markdown_tables, markdown_unescaped

from vservo.analysis.analyze import analysis_json, analyze
from vservo.analysis.reporting.figures import gain_latency_figure, gain_period_figure
from vservo.analysis.reporting.maps import report_maps
from vservo.analysis.reporting.report import period_limit_texts, write_report
from vservo.diagrams.scenario import load_scenario

KELLY_ONLY = ("eq. 14", "eq. 15", "J(q) qdot", "K Gamma", "(Kelly)", "Kelly's outer law",
              "theta~")
"""What the report says of Kelly's own law (and camera model) only."""
LIMITED = "limited by T_c"

VERDICTS = {True: "yes", False: "no", None: "n/a"}
"""How the report writes a claim's verdict."""


def table(tables, *header):
    """The table with this header."""
    return next(t for t in tables if t[0] == list(header))


def claims_table(tables):
    """The table whose header is the claims'."""
    return table(tables, "claim", "holds", "evidence")


def page_text(path) -> str:
    """The words of an HTML page (tags dropped, entities decoded)."""
    return html.unescape(re.sub(r"<[^>]+>", " ", path.read_text(encoding="utf-8")))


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


@pytest.mark.slow
def test_the_period_table_says_which_limits_the_control_period_sets(kelly_report):
    out, data = kelly_report
    rows = table(markdown_tables((out / "report.md").read_text(encoding="utf-8")),
                 "T_v (ms)", "largest stable gain")[1:]
    assert float(rows[0][0]) == pytest.approx(1e3 * data["periods"]["T_c"])
    at_T_c = float(rows[0][1].split()[0])
    assert LIMITED not in rows[0][1]
    for _, text in rows[1:]:
        value = float(text.split()[0])
        assert (LIMITED in text) == (value == pytest.approx(at_T_c, rel=2e-3)), text
    assert any(LIMITED in text for _, text in rows[1:]), "the issue's 701.7 at 15 ms"
    assert "Kelly's outer law" in (out / "report.md").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def user_report(tmp_path_factory):
    """The report of a user's law (tests/test_api.py's), written to a str path."""
    a = analyze(load_scenario("kelly-static"), outer_loop=proportional_law, differences=False)
    out = tmp_path_factory.mktemp("user")
    return a, out, write_report(a, str(out))


@pytest.mark.slow
def test_a_users_law_is_reported_as_that_law(user_report):
    a, out, written = user_report
    assert written[-2:] == [str(out / "report.md"), str(out / "report.html")]
    for text in (markdown_unescaped((out / "report.md").read_text(encoding="utf-8")),
                 page_text(out / "report.html")):
        assert not [kelly for kelly in KELLY_ONLY if kelly in text]
        assert "the outer law 'proportional_law'" in text
    margins = next(c for c in analysis_json(a)["claims"] if c["claim"].startswith("loop broken"))
    assert margins["evidence"].endswith("(the outer law 'proportional_law')")


@pytest.mark.slow
def test_a_limit_says_whether_the_search_bound_or_the_control_period_set_it(user_report):
    a = user_report[0]
    bound = f"> {a.gain_search_bound:g} x (search bound)"
    at_T_c = " (T_v = T_c: an image every control period)"
    assert period_limit_texts(a, [30.0, 30.0 * (1 + 1e-3), 12.0, math.inf]) == [
        "30 x" + at_T_c, f"30.03 x ({LIMITED}: as with an image every control period)", "12 x",
        bound]
    assert period_limit_texts(a, [math.inf, 48.0]) == [bound + at_T_c, "48 x"]
    assert a.gain_text(math.inf) == bound


@pytest.mark.slow
def test_the_stability_maps_are_coloured_about_rho_one(user_report):
    a = user_report[0]
    maps = report_maps(a)
    for figure in (gain_period_figure(a, maps), gain_latency_figure(a, maps)):
        norm = figure.axes[0].collections[0].norm
        assert isinstance(norm, TwoSlopeNorm) and norm.vcenter == 1.0
