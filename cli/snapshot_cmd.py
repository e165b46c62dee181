"""``vservo snapshot SCENARIO``: the camera's view at a configuration, feature marked."""

import cv2

from vservo.cli.model_cmd import add_configuration_option
from vservo.cli.output import print_json
from vservo.cli.scenario_cmds import add_scenario_arguments
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.snapshot import annotate, take_snapshot
from vservo.support.files import output_file
from vservo.systems.robots import check_joint_limits, parse_configuration

__all__ = ["register"]

SNAPSHOT_FILE = {"suffixes": (".png",), "kind": "the snapshot is a PNG file"}
"""What the snapshot's file is (:func:`vservo.support.files.check_output_file`)."""


def register(sub) -> None:
    """Add the ``snapshot`` command."""
    p = sub.add_parser("snapshot", help="render the scenario's camera view, mark the "
                       "detected feature (green cross) and the analytic projection (red "
                       "circle), save a PNG")
    add_scenario_arguments(p)
    add_configuration_option(p, "configuration: comma-separated radians or a name "
                             "(default: the scenario's initial one)")
    p.add_argument("--out", required=True, metavar="FILE.png", help="PNG file to write")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_snapshot)


def _snapshot(args) -> int:
    with output_file(args.out, "snapshot", "--out", **SNAPSHOT_FILE) as partial:
        setup = resolve(load_scenario(args.scenario, args.overrides))
        if args.q is None:
            q = setup.q0
        else:
            q = parse_configuration(args.q, setup.params)
            check_joint_limits(q, setup.params)
        snap = take_snapshot(setup, q)
        if not cv2.imwrite(str(partial), annotate(snap)):
            raise OSError(f"--out {args.out}: OpenCV could not write the image")
    detected = None if snap.detected is None else snap.detected.tolist()
    if args.json:
        print_json({"feature_detected_px": detected,
                    "feature_analytic_px": snap.analytic.tolist(),
                    "visible": snap.detected is not None})
    else:
        print(f"wrote {args.out}: detected {detected}, analytic "
              f"{snap.analytic.round(3).tolist()}")
    return 0
