"""``vservo analyze SCENARIO``: the papers' stability claims, checked on the diagrams."""

import sys
from pathlib import Path

from vservo.cli.output import print_json, print_table
from vservo.cli.scenario_cmds import add_scenario_arguments
from vservo.diagrams.scenario import load_scenario
from vservo.support.files import check_output_folder, output_folder

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``analyze`` command."""
    p = sub.add_parser("analyze", help="linearise the continuous loop and lift the multirate "
                       "one; check the papers' stability claims")
    add_scenario_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--report", metavar="DIR", default=None,
                   help="write the report to DIR: report.md with its figures (the block "
                        "diagram, eigenvalues, maps) and report.html, the same as one page; "
                        "DIR is new, empty, or holds vservo's earlier results")
    p.add_argument("--basin", type=int, default=None, metavar="N",
                   help="with --report (Kelly): add the basin of attraction over the image "
                        "plane on an N x N grid, its proved and sampled estimates and the "
                        "tanh/linear comparison (2 N^2 simulated starts on a local cluster)")
    p.set_defaults(func=_analyze)


def _write_report(result, folder: Path, out: Path, basin: int | None = None) -> list[str]:
    """report.md with its figures and the block diagram, and report.html, into ``folder``.

    ``folder`` becomes (is moved to) ``out``: a run's replay already in ``out`` is linked
    from the page. Returns the names written.
    """
    from vservo.analysis.reporting.diagram_picture import render_diagram
    from vservo.analysis.reporting.report import write_report

    handle = result.setup.build("multirate")
    extra = {}
    try:
        render_diagram(handle.diagram, folder / "diagram.svg", max_depth=1)
        extra["Block diagram (the multirate loop analysed)"] = "diagram.svg"
    except RuntimeError as e:  # Graphviz missing: the report says so instead
        extra_note = f"(no block diagram: {e})"
        print(f"vservo: {extra_note}", file=sys.stderr)
    replay = folder / "replay.html" if (out / "replay.html").is_file() else None
    more, names = [], []
    if basin:
        from vservo.analysis.basin.report import basin_section

        section, names = basin_section(result.setup.scenario, folder, out, basin)
        more.append(section)
    written = write_report(result, folder, extra_figures=extra, replay=replay, more=more)
    return [Path(p).name for p in written] + (["diagram.svg"] if extra else []) + names


def _analyze(args) -> int:
    if args.basin is not None and (not args.report or args.basin < 2):
        raise ValueError("--basin N needs --report and N >= 2")
    out = check_output_folder(args.report, "--report") if args.report else None
    scenario = load_scenario(args.scenario, args.overrides)
    if args.basin is not None and scenario.kind != "kelly":
        raise ValueError(f"--basin is of Kelly's loop (a kelly scenario), not of "
                         f"'{scenario.kind}'")
    from vservo.analysis.analyze import analysis_json, analyze  # the work's modules

    result = analyze(scenario)
    data = analysis_json(result)
    written = []
    if out is not None:
        with output_folder(out, "analyze") as report:
            names = _write_report(result, report.folder, out, args.basin)
            report.complete = True
        written = [str(report.final / name) for name in names]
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
