"""``vservo analyze SCENARIO``: the papers' stability claims, checked on the diagrams."""

import sys
from pathlib import Path

from vservo.analysis.analyze import analysis_json, analyze
from vservo.analysis.report import write_report
from vservo.cli.output import print_json, print_table
from vservo.cli.scenario_cmds import add_scenario_arguments
from vservo.diagrams.scenario import load_scenario

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``analyze`` command."""
    p = sub.add_parser("analyze", help="linearise the continuous loop and lift the multirate "
                       "one; check the papers' stability claims")
    add_scenario_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--report", metavar="DIR", default=None,
                   help="write the report to DIR: report.md with its figures (the block "
                        "diagram, eigenvalues, maps) and report.html, the same as one page")
    p.set_defaults(func=_analyze)


def _write_report(result, out: Path) -> list[str]:
    """report.md with its figures and the block diagram, and report.html; their paths."""
    from vservo.analysis.diagram_picture import render_diagram

    out.mkdir(parents=True, exist_ok=True)
    handle = result.setup.build("multirate")
    extra = {}
    try:
        render_diagram(handle.diagram, out / "diagram.svg", max_depth=1)
        extra["Block diagram (the multirate loop analysed)"] = "diagram.svg"
    except RuntimeError as e:  # Graphviz missing: the report says so instead
        extra_note = f"(no block diagram: {e})"
        print(f"vservo: {extra_note}", file=sys.stderr)
    replay = out / "replay.html"
    written = write_report(result, out, extra_figures=extra,
                           replay=replay if replay.is_file() else None)
    return written + ([str(out / "diagram.svg")] if extra else [])


def _analyze(args) -> int:
    scenario = load_scenario(args.scenario, args.overrides)
    result = analyze(scenario)
    data = analysis_json(result)
    written = _write_report(result, Path(args.report)) if args.report else []
    if args.json:
        print_json({**data, "outputs": written})
        return 0
    print(f"{data['scenario']}: T_c = {1e3 * data['periods']['T_c']:g} ms, T_v = "
          f"{1e3 * data['periods']['T_v']:g} ms, {data['sampled']['discretisation']}")
    verdict = {True: "yes", False: "NO", None: "n/a"}
    print_table([[c["claim"], verdict[c["holds"]], c["evidence"]]
                 for c in data["claims"]], headers=("claim", "holds", "evidence"))
    if written:
        print("wrote " + ", ".join(written))
    return 0
