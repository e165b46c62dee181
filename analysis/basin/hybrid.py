"""CH's hybrid loop: its basin over the open-loop miss, beside what the error budget predicts.

CH close the loop only after an open-loop move (CH eq. 15) has put the tool near the
projection ray; what the move leaves is the loop's initial condition. A start of this
basin is the tool at rest, with its orientation held, at the point the controller's
calibration and kinematic model place at the image offset ``offset_px`` from (I*, J*)
(along ``direction_deg`` from the I axis) and ``depth_m`` beyond d_I*: the open-loop
move with that miss. The hybrid loop alone (the diagram ``vservo analyze`` linearises,
without noise or encoder counts: a miss is what they cause) runs from there, holding the
target, for ``simulation.duration``; the start converges when the true image error and the
measured depth error are within ``simulation.basin.tolerance_px`` and ``tolerance_m`` from
``settle_s`` on. A chunk of starts runs as one ensemble (:func:`hybrid_staged`: each
start's run is its loop alone, in the ensemble form), each start's row the one it gives
by itself.

:func:`budget_margin` sets the basin beside ``vservo budget``'s open-loop miss: how many
times the largest miss the budget predicts fits inside the basin.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.math import RotationMatrix

from vservo.analysis.basin.outcome import not_run, ran_row
from vservo.analysis.basin.region import CONVERGED
from vservo.analysis.batch.worker import Staged
from vservo.analysis.stability import setup
from vservo.diagrams.ensemble import EnsembleRun
from vservo.diagrams.puma_hybrid import hybrid_loop_of
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import ScenarioError, check_scenario
from vservo.diagrams.scenario_types import MarkerNotInViewError
from vservo.systems.open_loop import ch_open_loop_point
from vservo.systems.tool_ik import UnreachableError, tool_ik

__all__ = ["hybrid_start", "hybrid_staged", "hybrid_placement", "budget_margin"]

SAMPLING = "multirate"
"""The sampling of the basin's loop (the analytic camera's), whatever the scenario's."""

_LOOPS: dict = {}
"""Per worker process: the analysed loop of the last scenario, its setup and (once a
start ran by itself) its diagram, built once."""


def _loop(scenario) -> dict:
    """The analysed loop of ``scenario``: ``setup``, and ``handle`` (None until built)."""
    key = repr(scenario)   # its fields' reprs, as resolve keeps a set-up
    if key not in _LOOPS:
        _LOOPS.clear()
        _LOOPS[key] = {"setup": setup(scenario), "handle": None}
    return _LOOPS[key]


def _handle(loop: dict):
    """The loop's diagram (the one ``vservo analyze`` linearises), built once."""
    if loop["handle"] is None:
        loop["handle"] = loop["setup"].build(SAMPLING)
    return loop["handle"]


def hybrid_placement(s, offset_px: float, depth_m: float, direction_deg: float) -> np.ndarray:
    """Joint positions (rad) of a start: the open-loop move with this miss, orientation held.

    Raises
    ------
    ValueError
        When the tool cannot reach that point with its orientation.

    """
    hybrid = s.scenario.hybrid
    angle = math.radians(direction_deg)
    I = hybrid.target_px[0] + offset_px * math.cos(angle)
    J = hybrid.target_px[1] + offset_px * math.sin(angle)
    point = ch_open_loop_point(I, J, hybrid.distance_m + depth_m, s.task.camera)  # CH eq. 15
    resolved = resolve(s.scenario)
    model, frame = resolved.controller_model, resolved.tool_frame
    try:
        return tool_ik(model, frame, point, RotationMatrix(s.task.rotation), s.equilibrium.q)
    except UnreachableError as e:
        raise ValueError(str(e)) from None


def hybrid_start(scenario, values: dict, direction_deg: float = 0.0) -> dict:
    """Run one start of CH's hybrid loop by itself; its row (outcome, cause, how it ran)."""
    staged = hybrid_staged(scenario, values, direction_deg)
    return staged.row if staged.start is None else staged.alone()


def hybrid_staged(scenario, values: dict, direction_deg: float = 0.0) -> Staged:
    """A start of CH's hybrid loop ready to run, or its row without a run.

    A start out of the tool's reach is ``unreachable``, one where the camera does not see
    the marker ``outside_image`` (as a Kelly start's, not run).

    Its run (the :class:`Staged`'s ``start``) is the start's loop alone as an ensemble
    runs it (an :class:`~vservo.diagrams.ensemble.EnsembleRun`, the analytic camera,
    simulated for ``simulation.duration``); by itself, it runs on the loop's diagram
    (built once per process).
    """
    loop = _loop(scenario)
    s = loop["setup"]
    try:
        q = hybrid_placement(s, values["offset_px"], values["depth_m"], direction_deg)
    except ValueError as e:
        return Staged(row=not_run("unreachable", e))
    robot = dc.replace(s.scenario.robot, q0_deg=[float(x) for x in np.degrees(q)],
                       qdot0_deg=[])
    try:
        start = check_scenario(dc.replace(s.scenario, robot=robot)).scenario
    except ScenarioError as e:   # the camera does not see the marker there: no run
        if not isinstance(e.reason, MarkerNotInViewError):
            raise
        return Staged(row=not_run("outside_image", e))
    duration = scenario.simulation.duration
    run = EnsembleRun(*hybrid_loop_of(start, s.task, camera="analytic", sampling=SAMPLING,
                                      phases=False), duration)

    def alone() -> dict:
        handle = _handle(loop)
        handle.scenario = start       # the cached diagram, started from this start's q(0)
        return ran_row(simulate(handle, duration), start, handle.form_note)

    return Staged(row={}, start=run, finish=lambda handle, log, note: ran_row(log, start, note),
                  alone=alone)


def budget_margin(rows: list[dict], budget: dict) -> dict:
    """The basin beside ``vservo budget``'s open-loop miss (its ``budget.json``).

    The margin is the smallest image offset of a start at the scenario's depth (the
    depth offset nearest 0) that did not converge, over the largest 95th percentile of
    the open-loop miss among the budget's cases.
    """
    depths = sorted({float(r["depth_m"]) for r in rows}, key=abs)
    level = [r for r in rows if float(r["depth_m"]) == depths[0]]
    failed = [abs(float(r["offset_px"])) for r in level if r["outcome"] != CONVERGED]
    at_offset = [abs(float(r["depth_m"])) for r in rows
                 if float(r["offset_px"]) == min((float(x["offset_px"]) for x in rows), key=abs)
                 and r["outcome"] != CONVERGED]
    stats = budget["statistics"]
    misses = {case: (st.get("open_loop_true_image_error_px") or {}).get("p95")
              for case, st in stats.items()}
    misses = {case: m for case, m in misses.items() if m is not None}
    worst = max(misses.values()) if misses else None
    basin = min(failed) if failed else math.inf
    return {"open_loop_miss_p95_px": misses, "largest_open_loop_miss_px": worst,
            "basin_offset_px": None if math.isinf(basin) else basin,
            "basin_depth_m": min(at_offset) if at_offset else None,
            "margin": (None if worst is None or math.isinf(basin) or worst <= 0
                       else basin / worst)}
