"""``vservo model``: a robot model's parameter table and, at a configuration, its numbers."""

import re

import numpy as np

from vservo.cli.output import print_json, print_table
from vservo.systems.fields import excerpt
from vservo.systems.robots import (
    MODEL_NAMES,
    check_joint_limits,
    list_presets,
    load_parameters,
    make_robot_plant,
    parse_configuration,
)

__all__ = ["register", "model_report", "add_configuration_option"]


def register(sub) -> None:
    """Add the ``model`` command."""
    p = sub.add_parser("model", help="print a robot model's parameters (and, with --q, "
                       "its kinematics and dynamics at a configuration)")
    p.add_argument("name", metavar="NAME", help=f"robot model: {', '.join(MODEL_NAMES)}")
    p.add_argument("--preset", default="", help="parameter set (default: the model's default)")
    add_configuration_option(p, "joint configuration: comma-separated radians or a name "
                             "such as qn")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_model)


def add_configuration_option(parser, help: str) -> None:
    """Add ``--q Q`` to ``parser``, taking a negative first value too (``--q -0.3,0.5``).

    Before Python 3.13, argparse takes a word starting with ``-`` for an option unless
    the whole word is one number, so ``-0.3,0.5`` was refused. Python 3.13's rule is set
    on this parser: while none of its options looks like a negative number (none does),
    a word starting with ``-`` and a digit (or ``-.`` and a digit) is a value.
    """
    parser.add_argument("--q", default=None, metavar="Q", help=help)
    parser._negative_number_matcher = _NEGATIVE_NUMBER


_NEGATIVE_NUMBER = re.compile(r"-\.?\d")
"""argparse's test (Python 3.13) for a word that is a negative number, not an option."""


def model_report(name: str, preset: str = "", q_text: str | None = None) -> dict:
    """Return the model's report: flange and tool position, M(q) and g(q) at ``q_text``.

    The planar arm's tip is its flange; its tool is the marker's centre.
    """
    params = _parameters(name, preset)
    report = {"model": params.model, "preset": params.preset, "q": None,
              "flange_position_m": None, "tool_position_m": None,
              "mass_matrix": None, "gravity_torque": None}
    if q_text is None:
        return report
    q = parse_configuration(q_text, params)
    check_joint_limits(q, params)
    plant = make_robot_plant(params)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    report.update(
        q=q,
        flange_position_m=plant.GetFrameByName(params.flange_frame).CalcPoseInWorld(
            context).translation(),
        tool_position_m=plant.GetFrameByName(params.tool_frame).CalcPoseInWorld(
            context).translation(),
        mass_matrix=plant.CalcMassMatrix(context),
        gravity_torque=-plant.CalcGravityGeneralizedForces(context),
    )
    return report


def _parameters(name: str, preset: str):
    """The parameter set of ``vservo model NAME --preset P``, or one line naming what is wrong."""
    if name not in MODEL_NAMES:
        raise ValueError(f"unknown model {excerpt(name)} (known: {', '.join(MODEL_NAMES)})")
    if preset and preset not in list_presets(name):  # a name, never a path
        raise ValueError(f"--preset: unknown preset {excerpt(preset)} of model '{name}' "
                         f"(known: {', '.join(list_presets(name))})")
    return load_parameters(name, preset or None)


def _model(args) -> int:
    report = model_report(args.name, args.preset, args.q)
    if args.json:
        print_json(report)
        return 0
    params = _parameters(args.name, args.preset)
    print(f"{params.model} / {params.preset}: {params.description}")
    print(f"source: {' '.join(params.source.split())}")
    head, rows = params.table()
    print_table(rows, headers=head)
    if report["q"] is None:
        return 0
    np.set_printoptions(precision=5, suppress=True, linewidth=120)
    print(f"\nq (rad): {report['q']}")
    print(f"flange position in the world (m): {report['flange_position_m']}")
    print(f"tool position in the world (m):   {report['tool_position_m']}")
    print(f"gravity torque g(q) (N m):        {report['gravity_torque']}")
    print("mass matrix M(q):")
    print(report["mass_matrix"])
    return 0
