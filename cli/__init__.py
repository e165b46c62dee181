"""The ``vservo`` command line: one module per command, wired in :mod:`vservo.cli.main`.

The modules (import them by name, e.g. ``from vservo.cli.analyze_cmd import ...``).
"""

__all__ = [
    "analyze_cmd",
    "basin_cmd",
    "budget_cmd",
    "calibrate_cmd",
    "cluster_options",
    "diagram_cmd",
    "features_cmd",
    "main",
    "model_cmd",
    "output",
    "run_cmd",
    "scenario_cmds",
    "snapshot_cmd",
    "sweep_cmd",
]
