"""``vservo basin``: a scenario's basin of attraction, simulated, with its estimates."""

from pathlib import Path

from vservo.cli.cluster_options import (
    add_cluster_arguments,
    add_ensemble_argument,
    check_workers,
    interrupted_exit,
)
from vservo.cli.output import print_json
from vservo.diagrams.scenario import load_scenario
from vservo.support.files import check_output_folder, output_folder

__all__ = ["register"]

OVER = ("image", "joints", "velocity", "offset", "pose", "pose-random")


def register(sub) -> None:
    """Add the ``basin`` command."""
    p = sub.add_parser(
        "basin", help="the basin of attraction over initial conditions, simulated on Dask, "
        "with a proved and a sampled estimate",
        description="Run the scenario's loop from a grid (or draws) of starts -- the "
        "marker's initial image (the arm placed there at rest), the joints at rest, the "
        "joint velocities, CH's open-loop miss (image and depth offsets), or the camera's "
        "initial pose of a point-feature scheme (free-camera, arm-eye-in-hand, "
        "arm-eye-to-hand) -- and classify each by its run's health (converged, not "
        "converged, diverged, singular, marker lost, saturated, outside the image, out of "
        "reach; for the pose: local "
        "minimum, points left the image, a point behind the camera, joint limits). "
        "Writes basin.parquet (one row per start; a re-run resumes it), basin.png and "
        "basin.json (area, the largest disc about the target inside the basin, what "
        "bounds it, and for Kelly's loop the certified estimate of the continuous loop "
        "and the sampled estimate of the multirate one).")
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario or a YAML file")
    p.add_argument("--over", required=True, choices=OVER,
                   help="the starts' coordinates: image (u, v px; the arm placed there at "
                        "rest by its own inverse kinematics), joints (qi, qj deg), velocity "
                        "(qdoti, qdotj deg/s), offset (CH: image px, depth m), pose (the "
                        "camera's rotation about its optical axis deg x its distance along "
                        "it m, from the goal; --x -180:180, --y Z*/2:2Z* by default), "
                        "pose-random (--draws N seeded draws about the goal: a rotation's "
                        "angle deg in --x, 0:60 by default, about an axis uniform on the "
                        "sphere through the pattern's centroid, and a translation's length "
                        "m in --y, 0:Z*/4, along a direction uniform on the sphere)")
    p.add_argument("--joints", default=None, metavar="I,J",
                   help="joints, velocity: the two joints the grid varies, numbered from 1 "
                        "(default 1,2); the others start as at robot.q0_deg (and "
                        "robot.qdot0_deg)")
    p.add_argument("--law", choices=("tanh", "linear"), default=None,
                   help="Kelly's law at the scenario's small-error gain K Gamma (default: the "
                        "scenario's law)")
    p.add_argument("--grid", type=int, default=21, metavar="N", help="grid points per "
                   "coordinate (default 21)")
    p.add_argument("--x", default=None, metavar="LO:HI",
                   help="range of the first coordinate (a negative LO as --x=-180:180)")
    p.add_argument("--y", default=None, metavar="LO:HI",
                   help="range of the second coordinate (--y=-60:60)")
    p.add_argument("--draws", type=int, default=0, metavar="N",
                   help="N uniform draws in the ranges instead of the grid")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws")
    p.add_argument("--direction-deg", type=float, default=0.0, metavar="D",
                   help="offset: the image offset's direction from the I axis (deg)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value (repeatable): simulation.basin.* says "
                        "when a start converged")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated time of each start (default: the scenario's)")
    p.add_argument("--sampling", choices=("multirate", "continuous"), default=None)
    p.add_argument("--no-early-stop", action="store_true",
                   help="run every start to its end (by default a Kelly start stops once its "
                        "outcome is decided: held the tolerance for simulation.basin.hold_s, "
                        "inside the certified set of the continuous loop, or the marker lost "
                        "for good; its row says when and why, the same row otherwise)")
    add_ensemble_argument(p)
    p.add_argument("--no-estimates", action="store_true",
                   help="skip the certified and sampled estimates")
    p.add_argument("--solver", choices=("clarabel", "csdp", "scs"), default="clarabel",
                   help="the sum-of-squares solver of the certified estimate")
    p.add_argument("--budget", default=None, metavar="FILE.json",
                   help="offset: a budget.json of `vservo budget`, to set the basin beside "
                        "its open-loop miss")
    add_cluster_arguments(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="folder of the results (default out/<scenario>-basin-<over>): new, "
                        "empty, or holding vservo's earlier results")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_basin)


def _range(text: str | None, option: str, default):
    if text is None:
        return tuple(default)
    try:
        low, high = (float(x) for x in text.split(":"))
    except ValueError:
        raise ValueError(f"{option} '{text}': expected LO:HI (two numbers)") from None
    return (low, high)


def _pair(text: str | None) -> tuple[int, int] | None:
    """``--joints I,J`` as two joint numbers (None when not given); checked by run_basin."""
    if text is None:
        return None
    try:
        first, second = (int(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--joints '{text}': expected I,J (two joint numbers from 1, "
                         "e.g. 1,3)") from None
    return (first, second)


def _basin(args) -> int:
    """Run the basin (its numbers are checked by ``run_basin``, before any start runs)."""
    check_workers(args)
    if args.over != "offset" and (args.budget or args.direction_deg):
        raise ValueError(f"--{'budget' if args.budget else 'direction-deg'} is for --over "
                         f"offset (CH's open-loop miss), not --over {args.over}")
    if args.over == "pose-random" and not args.draws:
        raise ValueError("--over pose-random needs --draws N (the number of random poses)")
    if args.joints is not None and args.over not in ("joints", "velocity"):
        raise ValueError("--joints is for --over joints or velocity (the two joints a grid "
                         f"varies), not --over {args.over}")
    from vservo.analysis.basin.starts import (
        FIRST_TWO,
        BasinSpec,
        default_spec,
        run_basin,
        with_law,
    )
    from vservo.analysis.batch.sweep import form_counts

    joints = _pair(args.joints) or FIRST_TWO
    scenario = load_scenario(args.scenario, args.overrides)
    name = (f"{scenario.name}-basin-{args.over}"
            + (f"-q{joints[0]}q{joints[1]}" if joints != FIRST_TWO else "")
            + (f"-{args.law}" if args.law else ""))
    out = check_output_folder(args.out or Path("out") / name, "--out")
    budget = _read_budget(args.budget) if args.budget else None
    if args.law:
        if scenario.kind != "kelly":
            raise ValueError("--law is Kelly's (a kelly scenario)")
        scenario = with_law(scenario, args.law)
    default = default_spec(scenario, args.over, args.grid, joints)
    spec = BasinSpec(over=args.over, ranges=(_range(args.x, "--x", default.ranges[0]),
                                             _range(args.y, "--y", default.ranges[1])),
                     n=(args.grid, args.grid), draws=args.draws, seed=args.seed,
                     direction_deg=args.direction_deg, joints=joints)
    result = run_basin(scenario, spec, out / "basin.parquet", scenario_ref=args.scenario,
                       sampling=args.sampling, duration=args.duration, workers=args.workers,
                       scheduler=args.scheduler, progress=not args.json,
                       early_stop=not args.no_early_stop, ensemble=not args.no_ensemble)
    from vservo.analysis.basin.report import describe  # matplotlib: once the runs are done

    with output_folder(out, "basin") as written:
        summary = describe(result.rows, scenario, spec, written.folder,
                           estimates=(not args.no_estimates and scenario.kind == "kelly"
                                      and not result.interrupted),
                           solver=args.solver, budget=budget)
        written.complete = not result.interrupted
        names = [n for n in ("basin.png", "basin.json") if (written.folder / n).exists()]
    summary["forms"] = form_counts(result.rows)
    summary["outputs"] = [str(result.path),   # the rows stay where they are resumed
                          *(str(written.final / n) for n in names)]
    if args.json:
        print_json(summary)
    else:
        _print(summary)
    if result.interrupted:
        return interrupted_exit("basin", result, "starts")
    return 0


def _read_budget(path) -> dict:
    import json

    try:
        with open(path) as handle:
            data = json.load(handle)
    except (OSError, ValueError) as e:
        raise ValueError(f"--budget {path}: not a readable budget.json ({e})") from None
    if not isinstance(data, dict) or "statistics" not in data:
        raise ValueError(f"--budget {path}: not a budget.json of `vservo budget`")
    return data


def _print(summary: dict) -> None:
    from vservo.analysis.basin.starts import disc_text

    units = summary["area_units"]
    print(f"{summary['scenario']} over {summary['over']}: {summary['starts']} starts, "
          f"outcomes {summary['outcomes']}")
    print(f"basin area {summary['area']:.4g} {units} ({100 * summary['area_fraction']:.1f} % "
          "of the starts)")
    if summary["over"] != "offset":
        print(disc_text(summary))
    nearest = summary["nearest_failure"]
    if nearest:
        cause = f" ({nearest['cause']})" if nearest["cause"] else ""
        print(f"nearest start that did not converge: {nearest['outcome']}{cause} at "
              f"{nearest['distance']:.4g} {nearest['distance_units']} from the target")
    for name, estimate in summary.get("estimates", {}).items():
        print(f"{name} estimate ({'proved' if estimate.get('proved') else 'not proved'}): "
              f"{estimate.get('summary', estimate.get('note', ''))}")
    print(f"wrote {', '.join(summary['outputs'])}")
