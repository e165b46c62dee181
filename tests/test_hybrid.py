"""CH §5: hybrid vision/position control of the PUMA, its phases and its error dynamics."""

import re

import numpy as np
import pytest
import scipy.linalg
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.primitives import TrajectorySource

from vservo.analysis.budget import CAUSES
from vservo.diagrams.puma_hybrid import (
    MakeHybridDiagram,
    hybrid_errors,
    plan_hybrid_task,
)
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import load_scenario, replace
from vservo.systems.ch_projection import (
    ch_hybrid_jacobian,
    ch_parameters_from_camera,
    perturb_ch_parameters,
)
from vservo.systems.element import Instant
from vservo.systems.element_block import ElementSystem
from vservo.systems.hybrid_control import HybridLaw, damped_least_squares, hybrid_law_element
from vservo.systems.motion_plan import plan_element
from vservo.systems.phase_switch import phase_element, switch_element
from vservo.systems.ray_reference import ray_reference, ray_reference_element

EXACT_MODELS = [o for cause in CAUSES for o in cause.off]
"""Every cause of error off (CH §4's three reasons and the deliberate ones)."""


@pytest.mark.rendering
def test_sequence_meets_the_bounds(hybrid_run):
    scenario, run = hybrid_run
    assert run.log.completed
    e = hybrid_errors(run, scenario)
    print({k: round(v, 5) for k, v in e.items()})
    # CH §4: the open loop misses for the scenario's causes, the closed loop removes it.
    assert e["open_loop_true_image_error_px"] > 0.05, "more than with every cause off"
    assert e["final_true_image_error_px"] < 0.5 * e["open_loop_true_image_error_px"]
    assert e["final_error_px"] <= scenario.hybrid.tolerance_px
    assert e["final_depth_error_m"] <= 1e-3
    assert e["ray_motion_travel_m"] >= 0.2
    assert e["ray_motion_max_error_px"] <= 1.0
    assert np.all(run.log.signals["visible"] == 1.0)


def linear_decay_case(calibration_error):
    """Continuous hybrid loop from a small offset; its task error and the prediction."""
    s = load_scenario("puma-hybrid", [*EXACT_MODELS, "simulation.camera=analytic",
                                      "robot.viscous_friction=false"])
    truth = ch_parameters_from_camera(s.camera)
    estimate = perturb_ch_parameters(truth, *calibration_error)
    task = plan_hybrid_task(s, estimate)
    q_start = task.q_target + np.array([0.004, -0.003, 0.003, 0.0, 0.002, 0.0])
    start = replace(s, {"robot.q0_deg": np.degrees(q_start).tolist()})
    log = simulate(MakeHybridDiagram(start, task, sampling="continuous", phases=False), 1.5)
    sig = log.signals
    e = sig["target"][:, :3] - sig["task"]
    # The measured s is [I, J] of the true image and d_I of the estimated camera; at the
    # equilibrium P the true image is (I*, J*) and the estimate's depth is d_I*.
    (I, J), d = s.hybrid.target_px, s.hybrid.distance_m
    P = np.linalg.solve(np.vstack([truth.H - I * truth.a, truth.V - J * truth.a, estimate.a]),
                        [truth.C_H - I * truth.C_a, truth.C_V - J * truth.C_a,
                         d + estimate.C_a])
    d_true = P @ truth.a - truth.C_a
    J_meas = np.vstack([ch_hybrid_jacobian(I, J, d_true, truth)[:2], estimate.a])
    J_est = ch_hybrid_jacobian(I, J, d, estimate)
    A = -s.hybrid.gain * J_meas @ np.linalg.inv(J_est)
    return sig["time"], e, A


@pytest.mark.parametrize("calibration_error", [((0, 0, 0), (0, 0, 0)),
                                               ((0.3, -0.2, 1.0), (0.005, -0.005, 0.02))])
def test_error_dynamics_are_minus_gain_J_true_J_est_inverse(calibration_error):
    t, e, A = linear_decay_case(calibration_error)
    exact = calibration_error[0] == (0, 0, 0)
    if exact:
        np.testing.assert_allclose(A, -4.0 * np.eye(3), atol=1e-9)
    start = np.searchsorted(t, 0.6)  # the inner loop's slowest mode, -20 1/s, has died out
    for k in range(start + 20, len(t), 20):
        predicted = scipy.linalg.expm(A * (t[k] - t[start])) @ e[start]
        scale = np.linalg.norm(e[start])
        assert np.linalg.norm(e[k] - predicted) <= 2e-3 * scale, (t[k], e[k], predicted)
    assert np.linalg.norm(e[-1]) < 0.05 * np.linalg.norm(e[start]), "it decays"


def test_unreachable_targets_fail_before_simulating():
    s = load_scenario("puma-hybrid", ["hybrid.distance_m=3.0"])
    with pytest.raises(ValueError, match="outside the workspace"):
        plan_hybrid_task(s, ch_parameters_from_camera(s.camera), resolve(s).controller_model)


@pytest.mark.parametrize("overrides, message", [
    (["hybrid.target_px=[600, 100]"], "hybrid.target_px: (600, 100) px is outside the 512 x "
                                      "480 image"),
    (["hybrid.distance_m=-1.0"], "puts the target behind the camera"),
])
def test_a_target_outside_the_image_or_behind_the_camera_is_refused_at_load(overrides,
                                                                             message):
    with pytest.raises(ValueError, match=re.escape(message)):
        load_scenario("puma-hybrid", overrides)


@pytest.mark.slow
def test_unreachable_target_at_the_cli(vservo, tmp_path):
    result = vservo("run", "puma-hybrid", "--set", "hybrid.target_px=[-5, 10]",
                    "--set", "simulation.camera=analytic", "--out", tmp_path, "--quiet")
    assert result.returncode == 1 and "outside the 512 x 480 image" in result.stderr


def test_damped_least_squares_is_exact_away_from_singularities():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 6))
    V = rng.normal(size=6)
    np.testing.assert_allclose(J @ damped_least_squares(J, 0.02) @ V, V, atol=1e-10)
    singular = J.copy()
    singular[5] = singular[4]
    qdot = damped_least_squares(singular, 0.02) @ V
    assert np.all(np.isfinite(qdot)) and np.linalg.norm(qdot) < 1e4


def test_hybrid_loop_converts_to_autodiff():
    s = load_scenario("puma-hybrid")
    truth = ch_parameters_from_camera(s.camera)
    law = ElementSystem(hybrid_law_element(HybridLaw(resolve(s).controller_model, "tool", truth,
                                                     4.0, 4.0, np.eye(3), 0.02)), 0.0025)
    ad = law.ToAutoDiffXd()
    inputs = {"feature": [300.0, 200.0], "target": [310.0, 190.0, 1.6, *[0.0] * 6],
              "state": [*np.radians(s.robot.q0_deg), *[0.01] * 6]}
    values = []
    for system in (law, ad):
        context = system.CreateDefaultContext()
        for name, value in inputs.items():
            system.GetInputPort(name).FixValue(context, np.array(value, dtype=float)
                                               if system is law else
                                               [AutoDiffXd(v) for v in value])
        values.append([ExtractValue(system.GetOutputPort(p).Eval(context)).ravel()
                       for p in ("desired", "task")])
    for a, b in zip(*values, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_run_json_keys(vservo_json, tmp_path):
    data = vservo_json("run", "puma-hybrid", "--camera", "analytic", "--out", tmp_path)
    assert {"scenario", "open_loop_error_px", "final_error_px", "final_depth_error_m",
            "ray_motion_max_error_px", "ray_motion_travel_m", "wall_time_s",
            "realtime_factor", "outputs"} <= set(data)
    assert data["open_loop_true_image_error_px"] > 0.05, "the default's causes miss"
    assert data["final_error_px"] <= load_scenario("puma-hybrid").hybrid.tolerance_px
    for name in ("log.npz", "calibration.json", "errors.png", "image_path.png", "path_3d.png"):
        assert (tmp_path / name).is_file()


def test_the_joint_plan_is_drakes_trajectory_source_at_and_between_the_instants():
    """Tabulated at the control instants; elsewhere, and past the plan, the same values."""
    s = load_scenario("puma-hybrid")
    task = plan_hybrid_task(s, ch_parameters_from_camera(s.camera))
    T_c = s.timing.T_c
    kernel = plan_element(task.plan, T_c).kernel(float)
    source = TrajectorySource(task.plan.trajectory.derivative(1), output_derivative_order=1)
    context = source.CreateDefaultContext()
    for t in [*(k * T_c for k in range(0, 1200, 7)), 0.3337, task.plan.duration,
              task.plan.duration + 1e-9, 5.0]:
        context.SetTime(t)
        expected = source.get_output_port().Eval(context)
        got = kernel.output(Instant(t=t, step=round(t / T_c)), [], [], [])[0]
        np.testing.assert_array_equal(got, expected, err_msg=f"t = {t}")


def test_the_phase_switches_at_its_time_and_the_switch_follows_it():
    phase = phase_element(2.5).kernel(float)
    values = [phase.output(Instant(t=t, step=0), [], [], [])[0][0]
              for t in (0.0, np.nextafter(2.5, 0.0), 2.5, 9.0)]
    assert values == [0.0, 0.0, 1.0, 1.0]
    switch = switch_element(2).kernel(float)
    for value, expected in ((0.0, [1.0, 2.0]), (1.0, [3.0, 4.0])):
        out = switch.output(Instant(t=0.0, step=0), [], [[1.0, 2.0], [3.0, 4.0], [value]], [])
        assert list(out) == [expected]


def test_the_ray_reference_element_is_the_reference_at_once_and_row_by_row():
    args = ((300.0, 200.0), 1.6, 0.25, 5.5, 6.0)
    kernel = ray_reference_element(*args).kernel(float)
    times = np.linspace(0.0, 14.0, 57)
    rows = kernel.output_rows(times, [], [])[0]
    for t, row in zip(times, rows, strict=True):
        np.testing.assert_array_equal(row, ray_reference(t, *args))
        np.testing.assert_array_equal(kernel.output(Instant(t=t, step=0), [], [], [])[0], row)


def test_the_depth_panel_plots_the_laws_error_at_each_image_and_the_true_depth(tmp_path):
    from vservo.analysis.reporting.hybrid_figures import (
        LAW_DEPTH,
        TRUE_DEPTH,
        depth_errors,
        save_hybrid_figures,
    )
    from vservo.diagrams.puma_hybrid import RunHybrid, true_depth
    from vservo.diagrams.resolve import resolve

    scenario = load_scenario("puma-hybrid", ["simulation.camera=analytic"])
    run = RunHybrid(scenario)
    series = depth_errors(run, scenario)
    c, task = run.log.control, run.task
    along = (c["time"] >= task.t_ray) & (c["time"] <= task.t_ray + scenario.hybrid.ray_duration_s)
    # Between images the held d_I lags the moving d_I*: a saw-tooth of the sampling, which
    # the old panel showed as the depth error.
    saw = np.max(np.abs(c["task"][along, 2] - c["target"][along, 2]))
    t, law = series[LAW_DEPTH]
    on_ray = (t >= task.t_ray) & (t <= task.t_ray + scenario.hybrid.ray_duration_s)
    assert np.count_nonzero(on_ray) >= scenario.hybrid.ray_duration_s / scenario.timing.T_v - 1
    assert np.max(np.abs(law[on_ray])) < 0.25 * saw, (np.max(np.abs(law[on_ray])), saw)
    # The true tool's depth through the true camera, at every control instant.
    t, true = series[TRUE_DEPTH]
    np.testing.assert_allclose(true, true_depth(c["tool_position"], resolve(scenario))
                               - c["target"][:, 2])
    assert len(t) == len(c["time"])
    names = {p.rsplit("/", 1)[-1] for p in save_hybrid_figures(run, tmp_path, scenario)}
    assert names == {"errors.png", "image_path.png", "path_3d.png"}
