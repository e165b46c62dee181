"""``vservo run SCENARIO``: simulate a scenario, write its log and figures, summarise it."""

import sys
from pathlib import Path

import numpy as np

from vservo.analysis.run_figures import save_kelly_figures
from vservo.analysis.run_summary import kelly_summary
from vservo.cli.output import print_json, print_table, to_plain
from vservo.cli.scenario_cmds import add_scenario_arguments
from vservo.diagrams.files import atomic_output
from vservo.diagrams.kelly import RunKelly
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scenario_types import KellyScenario
from vservo.diagrams.scene import robot_parameters

__all__ = ["register", "add_run_arguments", "scenario_for_run"]


def add_run_arguments(p) -> None:
    """Add the options every ``run`` shares."""
    add_scenario_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated time (default: the scenario's)")
    p.add_argument("--camera", choices=("rendered", "analytic"), default=None,
                   help="rendered camera and feature extractor, or analytic projection")
    p.add_argument("--sampling", choices=("multirate", "continuous"), default=None,
                   help="the real multi-rate loop, or its continuous idealisation")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: out/SCENARIO/)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")


def register(sub) -> None:
    """Add the ``run`` command."""
    p = sub.add_parser("run", help="simulate a scenario; write log.npz and figures")
    add_run_arguments(p)
    p.set_defaults(func=_run)


def scenario_for_run(args):
    """The scenario with the command line's --set, --camera, --sampling and --duration."""
    overrides = list(args.overrides)
    if args.camera:
        overrides.append(f"simulation.camera={args.camera}")
    if args.sampling:
        overrides.append(f"simulation.sampling={args.sampling}")
    if args.duration is not None:
        if not args.duration >= 0:
            raise ValueError(f"--duration must be >= 0 s, got {args.duration}")
        overrides.append(f"simulation.duration={args.duration}")
    return load_scenario(args.scenario, overrides)


def _run(args) -> int:
    scenario = scenario_for_run(args)
    if not isinstance(scenario, KellyScenario):
        raise ValueError(f"`vservo run` does not know scenarios of kind '{scenario.kind}' yet")
    out = Path(args.out or Path("out") / scenario.name)
    log = RunKelly(scenario, progress=not (args.json or args.quiet))
    params = robot_parameters(scenario)
    summary = {"scenario": scenario.name, **kelly_summary(log, params.torque_limits)}
    with atomic_output(out / "log.npz") as handle:
        np.savez(handle, **{k: v for k, v in log.signals.items()})
    outputs = [str(out / "log.npz")]
    outputs += save_kelly_figures(log, out, width=scenario.camera.width,
                                  height=scenario.camera.height,
                                  torque_limits=params.torque_limits)
    summary["outputs"] = outputs
    summary["stop_reason"] = log.stop_reason
    return _report(summary, args, log)


def _report(summary: dict, args, log) -> int:
    """Print the summary; exit 0 when complete, 130 when interrupted, 1 when diverged."""
    if args.json:
        print_json(summary)
    elif not args.quiet:
        rows = [[k, v if not isinstance(v, list | tuple | np.ndarray)
                 else ", ".join(f"{x:.4g}" for x in np.ravel(v))]
                for k, v in to_plain(summary).items() if k != "outputs"]
        print_table(rows, headers=("", summary["scenario"]))
        print("wrote " + ", ".join(summary["outputs"]))
    if log.completed:
        return 0
    interrupted = log.stop_reason.startswith("interrupted")
    print(f"vservo: {'' if interrupted else 'error: '}run {log.stop_reason}; "
          f"wrote what it had to {Path(summary['outputs'][0]).parent}", file=sys.stderr)
    return 130 if interrupted else 1
