"""Stability of the two loops: the continuous idealisation and the multirate lifted map.

Continuous (Kelly eq. 13): with exact models the closed loop is block-triangular in
(z, qtilde_dot, e), so its eigenvalues are those of [[0, I], [-Kp, -Kv]] and of -K Gamma
(-K for the linear law). For CH's hybrid loop they are the inner loop's, -k_R (three
times, the held orientation) and those of -gain J_true J_est^-1. The diagram is
linearised by Drake's ``Linearize`` and the two spectra are matched one to one.

Sampled: the lifted map over one vision period by AutoDiffXd, checked by central
differences and against the composition of block linearisations
(:mod:`vservo.analysis.composed`); its spectral radius is the verdict.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import Linearize
from scipy.optimize import linear_sum_assignment

from vservo.analysis.composed import ComposedLoop, loop_blocks
from vservo.analysis.equilibrium import (
    Equilibrium,
    hybrid_equilibrium,
    kelly_equilibrium,
    set_equilibrium,
)
from vservo.analysis.lifted import (
    LiftedMap,
    analysis_integrator,
    lifted_map_autodiff,
    lifted_map_differences,
    spectral_radius,
)
from vservo.diagrams.kelly import MakeKellyDiagram, controller_camera
from vservo.diagrams.puma_hybrid import MakeHybridDiagram, plan_hybrid_task
from vservo.diagrams.scenario import apply_overrides
from vservo.diagrams.scenario_types import KellyScenario, PumaHybridScenario, Scenario
from vservo.diagrams.scene import kelly_camera_parameters
from vservo.systems.ch_projection import (
    CHParameters,
    ch_hybrid_jacobian,
    ch_parameters_from_camera,
    perturb_ch_parameters,
)
from vservo.systems.inner_loop import inner_loop_matrix
from vservo.systems.kelly_camera import kelly_scale_matrix

__all__ = [
    "AnalysisSetup",
    "setup",
    "static_scenario",
    "ContinuousResult",
    "continuous_analysis",
    "predicted_eigenvalues",
    "SampledResult",
    "sampled_analysis",
    "largest_stable_gain",
    "match_spectra",
    "nominal_gain",
    "exact_models",
]


def static_scenario(scenario: Scenario) -> Scenario:
    """The scenario with a static target: a Kelly circle becomes its centre, friction off.

    The papers' stability arguments are about a fixed target and a frictionless arm
    (kelly-static); the hybrid loop holds its target pixel and distance (no ray motion).
    """
    if isinstance(scenario, KellyScenario) and scenario.target.kind != "static":
        return apply_overrides(scenario, ["target.kind=static"])
    return scenario


@dc.dataclass
class AnalysisSetup:
    """A scenario ready to analyse: its diagrams' factory and its equilibrium."""

    scenario: Scenario
    """The (static) scenario."""
    equilibrium: Equilibrium
    """Where to linearise."""
    camera: object
    """The camera model the controller uses (Kelly or CH parameters)."""
    truth: object
    """The true camera (Kelly or CH parameters)."""
    make: object
    """``make(sampling)`` returns the analytic-camera diagram of the scenario."""

    def diagram_at_equilibrium(self, sampling: str):
        """The diagram and a context at the equilibrium (holds primed)."""
        diagram = self.make(sampling)
        context = diagram.CreateDefaultContext()
        set_equilibrium(diagram, context, self.equilibrium)
        return diagram, context


def setup(scenario: Scenario) -> AnalysisSetup:
    """Prepare a ``kelly`` or ``puma-hybrid`` scenario for analysis.

    Raises
    ------
    ValueError
        For a scenario kind without a closed loop to analyse.

    """
    scenario = static_scenario(scenario)
    if isinstance(scenario, KellyScenario):
        return AnalysisSetup(
            scenario=scenario, equilibrium=kelly_equilibrium(scenario),
            camera=controller_camera(scenario), truth=kelly_camera_parameters(scenario),
            make=lambda sampling: MakeKellyDiagram(scenario, camera="analytic",
                                                   sampling=sampling))
    if isinstance(scenario, PumaHybridScenario):
        truth = ch_parameters_from_camera(scenario.camera)
        error = scenario.hybrid.calibration_error
        camera = perturb_ch_parameters(truth, error.rotation_deg, error.translation_m)
        task = plan_hybrid_task(scenario, camera)
        return AnalysisSetup(
            scenario=scenario, equilibrium=hybrid_equilibrium(scenario, task), camera=camera,
            truth=truth,
            make=lambda sampling: MakeHybridDiagram(scenario, task, camera="analytic",
                                                    sampling=sampling, phases=False))
    raise ValueError(f"'{scenario.name}' ({scenario.kind}) has no closed loop to analyse: "
                     "use a kelly or puma-hybrid scenario")


def exact_models(scenario: Scenario) -> Scenario:
    """The scenario with every model exact and no friction: the closed forms' setting."""
    if isinstance(scenario, KellyScenario):
        overrides = ["controller.camera_error.theta_deg=0",
                     "controller.camera_error.alpha_scale=1",
                     "controller.camera_error.depth_scale=1",
                     f"controller.model_preset={scenario.robot.preset}"]
    else:
        overrides = ["kinematic_error.joint_offsets_deg=[]",
                     "kinematic_error.joint_origin_offsets_m=[]",
                     "hybrid.calibration_error.rotation_deg=[0, 0, 0]",
                     "hybrid.calibration_error.translation_m=[0, 0, 0]"]
    overrides += ["robot.viscous_friction=false", "robot.coulomb_friction=false"]
    return apply_overrides(scenario, overrides)


def match_spectra(found, predicted) -> float:
    """Largest relative distance between two spectra matched one to one."""
    found, predicted = np.asarray(found), np.asarray(predicted)
    if len(found) != len(predicted):
        raise ValueError(f"{len(found)} eigenvalues found, {len(predicted)} predicted")
    cost = np.abs(found[:, None] - predicted[None, :]) / np.maximum(np.abs(predicted), 1e-12)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


def nominal_gain(scenario: Scenario) -> np.ndarray:
    """The outer loop's linear gain: K Gamma (tanh law), K (linear law), or the hybrid gain."""
    if isinstance(scenario, KellyScenario):
        c = scenario.controller
        return np.array(c.K) * (np.array(c.Gamma) if c.law == "tanh" else 1.0)
    return np.full(3, scenario.hybrid.gain)


def predicted_eigenvalues(s: AnalysisSetup) -> np.ndarray:
    """The closed forms: Kelly eq. 13, or CH's inner loop, orientation and -gain J J^-1."""
    scenario = s.scenario
    inner = np.linalg.eigvals(inner_loop_matrix(scenario.inner_loop.Kp, scenario.inner_loop.Kv))
    if isinstance(scenario, KellyScenario):
        # With a camera error the image block is -K Gamma S_true S_est^-1 (ideal tracking).
        M = kelly_scale_matrix(s.truth) @ np.linalg.inv(kelly_scale_matrix(s.camera))
        outer = np.linalg.eigvals(-np.diag(nominal_gain(scenario)) @ M)
        return np.concatenate([inner, outer])
    hybrid = scenario.hybrid
    J_meas, J_est = hybrid_jacobians(scenario, s.truth, s.camera)
    outer = np.linalg.eigvals(-hybrid.gain * J_meas @ np.linalg.inv(J_est))
    return np.concatenate([inner, np.full(3, -hybrid.orientation_gain), outer])


def hybrid_jacobians(scenario: PumaHybridScenario, truth: CHParameters,
                     estimate: CHParameters):
    """J_true of the measured s (true image rows, estimated depth row) and J_est, at rest."""
    (I, J), d = scenario.hybrid.target_px, scenario.hybrid.distance_m
    P = np.linalg.solve(np.vstack([truth.H - I * truth.a, truth.V - J * truth.a, estimate.a]),
                        [truth.C_H - I * truth.C_a, truth.C_V - J * truth.C_a, d + estimate.C_a])
    d_true = P @ truth.a - truth.C_a
    J_meas = np.vstack([ch_hybrid_jacobian(I, J, d_true, truth)[:2], estimate.a])
    return J_meas, ch_hybrid_jacobian(I, J, d, estimate)


@dc.dataclass
class ContinuousResult:
    """The continuous idealisation, linearised."""

    A: np.ndarray
    """Drake's Linearize of the continuous diagram at the equilibrium."""
    eigenvalues: np.ndarray
    """Its eigenvalues."""
    predicted: np.ndarray
    """The closed-form eigenvalues."""
    max_rel_error: float
    """Largest relative distance between the two, matched one to one."""


def continuous_analysis(s: AnalysisSetup) -> ContinuousResult:
    """Linearise the continuous diagram and compare it with the closed forms."""
    diagram, context = s.diagram_at_equilibrium("continuous")
    if context.num_discrete_state_groups():
        # Drake's Linearize ends the process (SystemExit) on several discrete groups.
        raise ValueError("Linearize takes the continuous idealisation only; the multirate "
                         "loop is analysed by its lifted map")
    linear = Linearize(diagram, context, input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput)
    eig = np.linalg.eigvals(linear.A())
    predicted = predicted_eigenvalues(s)
    return ContinuousResult(A=linear.A(), eigenvalues=eig, predicted=predicted,
                            max_rel_error=match_spectra(eig, predicted))


@dc.dataclass
class SampledResult:
    """The multirate loop over one vision period."""

    lifted: LiftedMap
    """Phi by AutoDiffXd simulation."""
    fd_agreement: float | None
    """Largest |Phi_AD - Phi_FD| / max |Phi_AD| (None when not computed)."""
    composed_agreement: float
    """Largest |E Phi_blocks - Phi_AD E| / max |Phi_AD| over the composed state."""
    composed: ComposedLoop
    """The block model, for maps."""

    @property
    def spectral_radius(self) -> float:
        """The verdict: stable below 1."""
        return self.lifted.spectral_radius


def sampled_analysis(s: AnalysisSetup, *, differences: bool = True) -> SampledResult:
    """The lifted map of the multirate loop, by AutoDiff, differences and blocks."""
    timing = s.scenario.timing
    diagram, context = s.diagram_at_equilibrium("multirate")
    config = analysis_integrator(timing.T_c)
    lifted = lifted_map_autodiff(diagram, context, timing.T_v, config)
    scale = np.max(np.abs(lifted.Phi))
    fd = None
    if differences:
        other = lifted_map_differences(diagram, context, timing.T_v, config)
        fd = float(np.max(np.abs(other.Phi - lifted.Phi)) / scale)
    outer = "outer_loop" if isinstance(s.scenario, KellyScenario) else "hybrid_loop"
    composed = ComposedLoop(loop_blocks(diagram, context, outer=outer), timing.T_c)
    L = timing.latency_steps
    Phi = composed.Phi(timing.steps_per_image, latency=L)
    E = composed.embed(lifted.labels, L)
    agreement = float(np.max(np.abs(E @ Phi - lifted.Phi @ E)) / scale)
    return SampledResult(lifted=lifted, fd_agreement=fd, composed_agreement=agreement,
                         composed=composed)


def largest_stable_gain(composed: ComposedLoop, steps: int, *, latency: int = 0,
                        upper: float = 200.0, tolerance: float = 1e-3) -> float:
    """The largest gain scale with spectral radius below 1 (bisection; inf if none found).

    Scans up from 0 to find the first unstable scale, then bisects: the loop is stable
    for small gains when its continuous idealisation is.
    """
    scales = np.geomspace(1e-3, upper, 60)
    unstable = next((k for k in scales
                     if spectral_radius(composed.Phi(steps, gain_scale=k, latency=latency))
                     >= 1.0), None)
    if unstable is None:
        return float("inf")
    low, high = 0.0, unstable
    while high - low > tolerance * high:
        mid = 0.5 * (low + high)
        if spectral_radius(composed.Phi(steps, gain_scale=mid, latency=latency)) < 1.0:
            low = mid
        else:
            high = mid
    return low
