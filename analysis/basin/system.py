"""The basin of any small Drake system: simulated starts, and Drake's certified estimate.

:func:`system_starts` simulates a system with continuous state from each start and
classifies it as :mod:`vservo.analysis.basin.region` reads rows: ``converged`` (within a
tolerance of the equilibrium at the end), ``diverged`` (beyond a bound, not finite, or
the integrator gave up) or ``not_converged``. :func:`region_of_attraction` is Drake's
``RegionOfAttraction`` (a sum-of-squares search on a system whose dynamics are
polynomial): a Lyapunov function V whose sublevel set {V <= 1} is proved to lie in the
basin. Kelly's loop is neither small nor polynomial: its simulated basin runs on the
sweep machinery (:mod:`vservo.analysis.basin.starts`) and its certificate is
:mod:`vservo.analysis.basin.certificate`.
"""

import dataclasses as dc

import numpy as np
from pydrake.symbolic import MakeVectorContinuousVariable
from pydrake.systems.analysis import RegionOfAttraction, RegionOfAttractionOptions, Simulator

__all__ = ["SublevelSet", "system_starts", "region_of_attraction"]


@dc.dataclass
class SublevelSet:
    """An estimate of a basin: {x : V(x - x*) <= level}, proved or sampled."""

    value: object
    """V(dx): a function of the deviation from the equilibrium (an array)."""
    level: float
    """The level of the sublevel set."""
    equilibrium: np.ndarray
    """x*."""
    proved: bool
    """True when a certificate proves V decreases on the set; False when sampled."""
    method: str
    """How it was found."""

    def contains(self, x) -> bool:
        """Whether the state ``x`` lies in the set."""
        return bool(self.value(np.asarray(x, float) - self.equilibrium) <= self.level)


def system_starts(system, starts, *, duration: float, tolerance: float, bound: float,
                  equilibrium=None, chunk: float = 0.05) -> list[dict]:
    """Simulate ``system`` from each start; one row per start (``x0``, ``x1``, ..., outcome).

    Parameters
    ----------
    system : System
        A Drake system (or diagram) whose state is continuous.
    starts : (N, n) array-like
        Initial states.
    duration : float
        Simulated time of each start (s).
    tolerance : float
        Converged when |x(duration) - x*| is below this.
    bound : float
        Diverged when |x - x*| exceeds this (checked every ``chunk`` s).
    equilibrium : array-like, optional
        x* (the origin by default).
    chunk : float
        Simulated time between two checks (s).

    """
    starts = np.atleast_2d(np.asarray(starts, float))
    x_star = np.zeros(starts.shape[1]) if equilibrium is None else np.asarray(equilibrium)
    rows = []
    for index, x0 in enumerate(starts):
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
        context.SetContinuousState(x0)
        outcome = _outcome(simulator, context, x_star, duration, tolerance, bound, chunk)
        rows.append({"sample_id": index, **{f"x{i}": float(v) for i, v in enumerate(x0)},
                     "outcome": outcome})
    return rows


def _outcome(simulator, context, x_star, duration, tolerance, bound, chunk) -> str:
    steps = max(1, int(np.ceil(duration / chunk)))
    try:
        simulator.Initialize()
        for k in range(1, steps + 1):
            simulator.AdvanceTo(min(duration, k * chunk))
            dx = context.get_continuous_state_vector().CopyToVector() - x_star
            if not (np.all(np.isfinite(dx)) and np.linalg.norm(dx) <= bound):
                return "diverged"
    except RuntimeError:   # the integrator gave up: a finite escape
        return "diverged"
    return "converged" if np.linalg.norm(dx) < tolerance else "not_converged"


def region_of_attraction(system, equilibrium) -> SublevelSet:
    """Drake's ``RegionOfAttraction`` of a polynomial system about ``equilibrium``.

    The quadratic Lyapunov candidate of the linearisation, and the largest sublevel set
    {V <= 1} on which sum-of-squares proves dV/dt < 0 (Drake's default solver among those
    shipped: Clarabel, CSDP or SCS).
    """
    x_star = np.asarray(equilibrium, float)
    context = system.CreateDefaultContext()
    context.SetContinuousState(x_star)
    options = RegionOfAttractionOptions()
    options.state_variables = MakeVectorContinuousVariable(len(x_star), "x")
    variables = list(options.state_variables)
    V = RegionOfAttraction(system, context, options)

    def value(dx):
        return float(V.Evaluate(dict(zip(variables, map(float, dx + x_star), strict=True))))

    return SublevelSet(value=value, level=1.0, equilibrium=x_star, proved=True,
                       method="Drake RegionOfAttraction (sum of squares)")
