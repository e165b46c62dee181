"""The numbers behind the stability report: maps and sweeps of an analysis, computed once.

Everything here comes from the composed block models the analysis already built (one
per discretisation), so a full report costs seconds, not the minutes of AutoDiff per
point. :mod:`vservo.analysis.reporting.figures` draws them, :mod:`vservo.analysis.reporting.report`
writes them up.
"""

import dataclasses as dc

import control
import numpy as np

from vservo.analysis.analyze import Analysis
from vservo.analysis.lti import continuous_lti
from vservo.analysis.maps import (
    ErrorSweep,
    camera_error_sweep,
    gain_latency_map,
    gain_period_map,
    gain_sweep,
    largest_stable_gains,
)

__all__ = ["ReportMaps", "report_maps", "MAX_STEPS", "GAIN_SPAN", "ERROR_VALUES"]

MAX_STEPS = 50
"""The gain x vision-period map runs from T_v = T_c to MAX_STEPS T_c."""

GAIN_SPAN = (0.05, 200.0)
"""The gain axes run over these multiples of the scenario's gain."""

ERROR_VALUES = {"rotation": np.linspace(-120, 120, 25),
                "scale": np.geomspace(0.02, 5.0, 20),
                "depth": np.geomspace(0.02, 5.0, 20)}
"""The camera-model error values swept (deg; factors)."""


@dc.dataclass
class ReportMaps:
    """The maps of one analysis."""

    gains: np.ndarray
    """The gain axis (in the analysis's gain unit)."""
    discretisations: dict[str, np.ndarray]
    """Spectral radius over ``gains`` at the scenario's T_v, per discretisation."""
    periods: np.ndarray
    """The vision periods of the gain x T_v map (s)."""
    gain_period: np.ndarray
    """Spectral radius, rows ``periods``, columns ``gains``."""
    period_limit: np.ndarray
    """The largest stable gain at each of ``periods``."""
    gain_latency: np.ndarray
    """Spectral radius, rows latency 0 .. T_v/T_c - 1, columns ``gains``."""
    camera_errors: dict[str, ErrorSweep]
    """Stability against each camera-model error of the scheme (empty for a user's law)."""
    step: control.TimeResponseData
    """The continuous idealisation's response to a unit step of the target."""


def report_maps(a: Analysis) -> ReportMaps:
    """Compute every map and sweep of the report of ``a``."""
    timing = a.scenario.timing
    steps = timing.steps_per_image
    nominal = a.gain_unit
    scales = np.geomspace(*GAIN_SPAN, 50)
    disc = {name: gain_sweep(loop, scales, steps, timing.latency_steps)
            for name, loop in a.composed.items()}
    gain_period = gain_period_map(a.sampled.composed, scales, MAX_STEPS)
    limit = nominal * largest_stable_gains(a.sampled.composed, range(1, MAX_STEPS + 1))
    errors = {}
    if a.setup.closed_form_known and a.setup.rebuildable:
        errors = {kind: camera_error_sweep(a.setup, kind, ERROR_VALUES[kind])
                  for kind in a.setup.scheme.camera_errors}
    system = continuous_lti(a.sampled.composed)
    t = np.linspace(0, max(2.0, 6.0 / nominal), 400)
    return ReportMaps(gains=nominal * scales, discretisations=disc,
                      periods=timing.T_c * np.arange(1, MAX_STEPS + 1),
                      gain_period=gain_period, period_limit=limit,
                      gain_latency=gain_latency_map(a.sampled.composed, scales, steps),
                      camera_errors=errors, step=control.step_response(system, T=t))
