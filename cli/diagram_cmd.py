"""``vservo diagram SCENARIO``: the scenario's block diagram as a picture (Graphviz)."""

from vservo.cli.scenario_cmds import add_scenario_arguments
from vservo.support.files import output_file

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``diagram`` command."""
    p = sub.add_parser("diagram", help="draw a scenario's block diagram (SVG or PNG)")
    add_scenario_arguments(p)
    p.add_argument("--camera", choices=("rendered", "analytic"), default=None,
                   help="rendered camera and feature extractor, or analytic projection")
    p.add_argument("--sampling", choices=("multirate", "continuous"), default=None,
                   help="the real multi-rate loop, or its continuous idealisation")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the picture to write: FILE.svg or FILE.png")
    p.set_defaults(func=_diagram)


def _diagram(args) -> int:
    from vservo.analysis.reporting.diagram_picture import FORMATS, render_diagram
    from vservo.analysis.schemes import scheme_for
    from vservo.diagrams.scenario import load_scenario

    picture = {"suffixes": tuple(f".{f}" for f in FORMATS),
               "kind": f"the diagram is a picture ({', '.join(FORMATS)})"}
    with output_file(args.out, "diagram", "--out", **picture) as partial:
        scenario = load_scenario(args.scenario, args.overrides)
        handle = scheme_for(scenario).picture(scenario, camera=args.camera,
                                              sampling=args.sampling)
        render_diagram(handle.diagram, partial, max_depth=1)
    print(f"wrote {args.out}")
    return 0
