"""Joint motions of the PUMA scenarios: move, dwell, move... through joint waypoints.

Each move is a cubic Hermite segment with zero velocity at both ends, each dwell a
constant segment; the inner loop follows the plan's velocity and acceleration, and its
integral term makes it follow the plan's positions too (z = q_plan - q when the robot
starts on the plan).
"""

import dataclasses as dc

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

__all__ = ["DwellPlan", "plan_dwell_motion"]


@dc.dataclass
class DwellPlan:
    """A joint trajectory through waypoints, with the dwell interval at each."""

    trajectory: PiecewisePolynomial
    """Joint positions against time (rad)."""
    dwells: list[tuple[float, float]]
    """(start, end) time of the dwell at each waypoint (s)."""

    @property
    def duration(self) -> float:
        """End time of the plan (s)."""
        return self.trajectory.end_time()


def plan_dwell_motion(q_start, waypoints, move_s: float, dwell_s: float) -> DwellPlan:
    """Plan start -> waypoint 1 (dwell) -> waypoint 2 (dwell) -> ..., at rest at every knot.

    Parameters
    ----------
    q_start : array-like
        Configuration at t = 0 (rad).
    waypoints : sequence of array-like
        Configurations to visit (rad).
    move_s, dwell_s : float
        Duration of each move and of each dwell (s).

    """
    knots = [np.asarray(q_start, dtype=float)]
    breaks = [0.0]
    dwells = []
    for q in waypoints:
        q = np.asarray(q, dtype=float)
        t_arrive = breaks[-1] + move_s
        breaks += [t_arrive, t_arrive + dwell_s]
        knots += [q, q]
        dwells.append((t_arrive, t_arrive + dwell_s))
    samples = np.column_stack(knots)
    trajectory = PiecewisePolynomial.CubicHermite(breaks, samples, np.zeros_like(samples))
    return DwellPlan(trajectory=trajectory, dwells=dwells)
