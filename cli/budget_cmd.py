"""``vservo budget``: the error budget of CH's open-loop positioning, cause by cause."""

import sys
from pathlib import Path

from vservo.cli.cluster_options import add_cluster_arguments, check_workers
from vservo.cli.output import print_json
from vservo.diagrams.scenario import load_scenario
from vservo.support.files import check_output_folder, output_folder

__all__ = ["register"]


def register(sub) -> None:
    """Add the ``budget`` command."""
    p = sub.add_parser(
        "budget", help="error budget of CH's open-loop positioning: each cause alone and all, "
        "open and closed loop, over seeded draws",
        description="Run the hybrid sequence with no cause of error, each of the scenario's "
        "causes alone (encoder resolution, the robot as built, pixel noise, silhouette "
        "centroid, lens distortion, ...) and all together, over seeded draws; write the "
        "table (budget.md), the figure (budget.png), budget.json and one Parquet file per "
        "case (a re-run resumes them).")
    p.add_argument("scenario", metavar="SCENARIO", help="a puma-hybrid scenario (built-in or "
                   "a YAML file)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value (repeatable)")
    p.add_argument("--samples", type=int, default=20, metavar="N",
                   help="draws of each case with a random cause (default 20)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws")
    p.add_argument("--camera", choices=("analytic", "rendered"), default="analytic",
                   help="camera of the runs (default analytic: the same lens and silhouette)")
    add_cluster_arguments(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="folder of the results (default out/<scenario>-budget): new, empty, "
                        "or holding vservo's earlier results")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_budget)


def _budget(args) -> int:
    if args.samples < 1:
        raise ValueError("--samples must be at least 1")
    check_workers(args)
    scenario = load_scenario(args.scenario, args.overrides)
    out = check_output_folder(args.out or Path("out") / f"{scenario.name}-budget", "--out")
    from vservo.analysis.budget import budget_table, error_budget, write_budget  # the work's

    budget = error_budget(scenario, out, samples=args.samples, seed=args.seed,
                          camera=args.camera, workers=args.workers, scheduler=args.scheduler,
                          progress=not args.json, scenario_ref=args.scenario)
    with output_folder(out, "budget") as result:
        names = [path.name for path in write_budget(budget, result.folder)]
        result.complete = not budget.interrupted
    written = [result.final / name for name in names]
    if args.json:
        print_json({**budget.as_dict(), "outputs": [str(p) for p in written]})
    else:
        print(budget_table(budget))
        print()
        for line in budget.as_dict()["closing"]:
            print(f"- {line}")
        print(f"\nwrote {', '.join(str(p) for p in written)}")
    if budget.interrupted:
        print(f"vservo: interrupted; the rows so far are in {out}", file=sys.stderr)
        return 130
    return 0
