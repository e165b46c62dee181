"""The analysis of a scenario: its numbers, and the papers' claims checked against them.

:func:`analyze` linearises the continuous idealisation (Drake ``Linearize``), computes
the lifted map of the multirate loop (AutoDiff, checked by differences and by the
composed blocks), the largest stable outer gain for both Kelly discretisations, the
camera-rotation margin continuous and sampled, and python-control's poles, damping and
margins; :func:`claims` turns them into verdicts with their evidence.
"""

import dataclasses as dc

import numpy as np

from vservo.analysis.composed import ComposedLoop
from vservo.analysis.lifted import to_continuous
from vservo.analysis.lti import (
    LoopMargins,
    continuous_lti,
    damping,
    loop_margins,
    vision_loop_lti,
)
from vservo.analysis.maps import composed_loop, stability_margin
from vservo.analysis.stability import (
    AnalysisSetup,
    ContinuousResult,
    SampledResult,
    continuous_analysis,
    exact_models,
    largest_stable_gain,
    nominal_gain,
    sampled_analysis,
    setup,
)
from vservo.diagrams.scenario import apply_overrides, scenario_to_data
from vservo.diagrams.scenario_types import KellyScenario, Scenario
from vservo.systems.inner_loop import inner_loop_matrix

__all__ = ["Analysis", "analyze", "claims", "analysis_json", "AGREEMENT_TOLERANCE"]

AGREEMENT_TOLERANCE = 1e-6
"""Relative agreement required between two computations of the same linearisation."""

OTHER = {"held-feature": "held-velocity", "held-velocity": "held-feature"}


@dc.dataclass
class Analysis:
    """Everything :func:`analyze` found."""

    setup: AnalysisSetup
    """The scenario (static), its equilibrium and camera models."""
    continuous: ContinuousResult
    """The continuous idealisation."""
    exact: ContinuousResult
    """The continuous idealisation with exact models and no friction."""
    sampled: SampledResult
    """The multirate loop's lifted map."""
    largest_gain: dict[str, float]
    """Largest stable outer gain (1/s) at the scenario's T_v, per discretisation."""
    rotation_margin_deg: dict[str, float] | None
    """Camera rotation error at which stability is lost, continuous and sampled (Kelly)."""
    margins: list[LoopMargins]
    """Loop-at-a-time margins of the loop broken at the vision input."""
    damping: tuple
    """(natural frequencies, damping ratios, poles) of the continuous idealisation."""

    @property
    def scenario(self) -> Scenario:
        """The analysed (static) scenario."""
        return self.setup.scenario

    @property
    def discretisation(self) -> str:
        """The outer loop's discretisation."""
        if isinstance(self.scenario, KellyScenario):
            return self.scenario.controller.outer_loop
        return "held-velocity"

    @property
    def composed(self) -> ComposedLoop:
        """The block model of the multirate loop."""
        return self.sampled.composed


def _gain_unit(scenario: Scenario) -> float:
    """The outer gain a gain scale of 1 stands for (1/s)."""
    return float(np.max(nominal_gain(scenario)))


def analyze(scenario: Scenario, *, differences: bool = True) -> Analysis:
    """Analyse a ``kelly`` or ``puma-hybrid`` scenario (a moving target is made static).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    differences : bool
        Also compute the lifted map by central differences (a check; costs a second).

    """
    s = setup(scenario)
    continuous = continuous_analysis(s)
    exact = continuous_analysis(setup(exact_models(s.scenario)))
    sampled = sampled_analysis(s, differences=differences)
    steps = s.scenario.timing.steps_per_image
    latency = s.scenario.timing.latency_steps
    unit = _gain_unit(s.scenario)
    largest = {}
    rotation = None
    if isinstance(s.scenario, KellyScenario):
        mine = s.scenario.controller.outer_loop
        largest[mine] = unit * largest_stable_gain(sampled.composed, steps, latency=latency)
        other = setup(apply_overrides(s.scenario, [f"controller.outer_loop={OTHER[mine]}"]))
        largest[OTHER[mine]] = unit * largest_stable_gain(composed_loop(other), steps,
                                                          latency=latency)
        rotation = {kind: stability_margin(s, "rotation", sampled=kind == "sampled",
                                           start=0.0, stop=150.0, tolerance=0.1)
                    for kind in ("continuous", "sampled")}
    else:
        largest["held-velocity"] = unit * largest_stable_gain(sampled.composed, steps,
                                                              latency=latency)
    margins = loop_margins(vision_loop_lti(sampled.composed, steps, latency=latency))
    return Analysis(setup=s, continuous=continuous, exact=exact, sampled=sampled,
                    largest_gain=largest,
                    rotation_margin_deg=rotation, margins=margins,
                    damping=damping(continuous_lti(sampled.composed)))


def _pairs(values) -> list[list[float]]:
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((values.imag, values.real))
    return [[float(v.real), float(v.imag)] for v in values[order]]


def _fmt(values, digits: int = 3) -> str:
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((values.imag, values.real))
    return ", ".join(f"{v.real:.{digits}g}" + (f"{v.imag:+.{digits}g}j" if abs(v.imag) > 1e-9
                                               else "") for v in values[order])


def claims(a: Analysis) -> list[dict]:
    """The papers' claims with a verdict and the evidence for it."""
    scenario, timing = a.scenario, a.scenario.timing
    kelly = isinstance(scenario, KellyScenario)
    paper = "Kelly" if kelly else "CH"
    inner = np.linalg.eigvals(inner_loop_matrix(scenario.inner_loop.Kp, scenario.inner_loop.Kv))
    out = [{
        "claim": "inner loop globally exponentially stable (Kelly eq. 8-9)",
        "holds": bool(np.max(inner.real) < 0),
        "evidence": f"eigenvalues of [[0, I], [-Kp, -Kv]]: {_fmt(inner)} 1/s",
    }]
    cmax = float(np.max(a.continuous.eigenvalues.real))
    out.append({
        "claim": ("closed loop locally asymptotically stable (Kelly eq. 13)" if kelly else
                  "hybrid loop locally asymptotically stable, continuous (CH eq. 18)"),
        "holds": cmax < 0,
        "evidence": f"largest real part of the linearised diagram's eigenvalues {cmax:.4g} 1/s",
    })
    closed_form = ("eigenvalues of [[0, I], [-Kp, -Kv]] and of -K Gamma (Kelly eq. 13)" if kelly
                   else "eigenvalues of the inner loop, -k_R and -gain J_true J_est^-1 (CH §5)")
    out.append({
        "claim": f"with exact models, the linearisation equals the closed form: {closed_form}",
        "holds": a.exact.max_rel_error < AGREEMENT_TOLERANCE,
        "evidence": f"largest relative difference {a.exact.max_rel_error:.3g} (tolerance "
                    f"{AGREEMENT_TOLERANCE:g}); with this scenario's own models and friction "
                    f"{a.continuous.max_rel_error:.3g}",
    })
    rho = a.sampled.spectral_radius
    out.append({
        "claim": f"sampled at T_v = {1e3 * timing.T_v:g} ms ({a.discretisation}, latency "
                 f"{timing.latency_steps} x T_c): stable",
        "holds": rho < 1,
        "evidence": f"spectral radius of the lifted map {rho:.4f}",
    })
    if a.sampled.fd_agreement is not None:
        out.append({
            "claim": "lifted map by AutoDiffXd simulation equals central differences",
            "holds": a.sampled.fd_agreement < AGREEMENT_TOLERANCE,
            "evidence": f"largest relative difference {a.sampled.fd_agreement:.3g}",
        })
    out.append({
        "claim": "lifted map equals the composition of per-block linearisations",
        "holds": a.sampled.composed_agreement < AGREEMENT_TOLERANCE,
        "evidence": f"largest relative difference {a.sampled.composed_agreement:.3g}",
    })
    gains = ", ".join(f"{v:.4g} 1/s ({k})" for k, v in a.largest_gain.items())
    nominal = _gain_unit(scenario)
    mine = a.largest_gain[a.discretisation]
    out.append({
        "claim": f"largest stable outer gain at T_v = {1e3 * timing.T_v:g} ms",
        "holds": nominal < mine,
        "evidence": f"{gains}; the scenario's gain {nominal:.4g} 1/s is "
                    f"{mine / nominal:.3g} times below its limit",
    })
    if a.rotation_margin_deg is not None:
        cont, samp = a.rotation_margin_deg["continuous"], a.rotation_margin_deg["sampled"]
        out.append({
            "claim": "rotation-error margin: continuous close to the classical |theta~| < 90 deg",
            "holds": cont >= 85.0,
            "evidence": f"continuous idealisation stable up to {cont:.1f} deg (the classical "
                        "90 deg assumes ideal velocity tracking); sampled at "
                        f"{1e3 * timing.T_v:g} ms up to {samp:.1f} deg, "
                        f"{100 * samp / cont:.0f}% of it",
        })
    worst = min(a.margins, key=lambda m: m.gain_margin)
    out.append({
        "claim": "loop broken at the vision input: gain margin above 2, phase margin above 30 "
                 "deg (loop at a time)",
        "holds": all(m.gain_margin > 2 and m.phase_margin_deg > 30 for m in a.margins),
        "evidence": "; ".join(f"{'uv'[m.axis] if kelly else 'IJ'[m.axis]}: GM "
                              f"{m.gain_margin:.3g}, PM {m.phase_margin_deg:.1f} deg"
                              for m in a.margins)
                    + f" (worst {worst.gain_margin:.3g}; {paper})",
    })
    return out


def analysis_json(a: Analysis) -> dict:
    """The result as ``vservo analyze --json`` prints it."""
    scenario, timing = a.scenario, a.scenario.timing
    data = scenario_to_data(scenario)
    if isinstance(scenario, KellyScenario):
        gains = {**data["inner_loop"], **{k: data["controller"][k] for k in ("law", "K", "Gamma")},
                 "outer_gain": nominal_gain(scenario).tolist()}
        camera = {"model": a.setup.camera.as_dict(), "truth": a.setup.truth.as_dict(),
                  "error": data["controller"]["camera_error"]}
    else:
        gains = {**data["inner_loop"], "gain": scenario.hybrid.gain,
                 "orientation_gain": scenario.hybrid.orientation_gain}
        camera = {"model": a.setup.camera.as_dict(), "truth": a.setup.truth.as_dict(),
                  "error": data["hybrid"]["calibration_error"]}
    return {
        "scenario": scenario.name,
        "gains": gains,
        "camera": camera,
        "periods": {"T_c": timing.T_c, "T_v": timing.T_v,
                    "latency_steps": timing.latency_steps},
        "continuous": {"eigenvalues": _pairs(a.continuous.eigenvalues),
                       "predicted": _pairs(a.continuous.predicted),
                       "max_rel_error": a.continuous.max_rel_error},
        "sampled": {
            "discretisation": a.discretisation,
            "spectral_radius": a.sampled.spectral_radius,
            "eigenvalues": _pairs(a.sampled.lifted.eigenvalues),
            "continuous_equivalent": _pairs(to_continuous(a.sampled.lifted.eigenvalues,
                                                          timing.T_v)),
            "method_agreement": {"finite_differences": a.sampled.fd_agreement,
                                 "block_composition": a.sampled.composed_agreement},
            "largest_stable_gain": a.largest_gain[a.discretisation],
            "largest_stable_gain_by_discretisation": a.largest_gain,
        },
        "rotation_margin_deg": a.rotation_margin_deg,
        "margins": [dc.asdict(m) for m in a.margins],
        "claims": claims(a),
    }
