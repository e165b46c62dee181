"""Stability analysis: closed forms, lifted maps three ways, maps validated by simulation."""

import json

import numpy as np
import pytest

from vservo.analysis.analyze import analysis_json, analyze
from vservo.analysis.equilibrium import kelly_equilibrium
from vservo.analysis.lifted import spectral_radius
from vservo.analysis.lti import loop_margins, vision_loop_lti
from vservo.analysis.maps import stability_margin
from vservo.analysis.schemes import scheme_for
from vservo.analysis.stability import (
    composed_loop,
    continuous_analysis,
    largest_stable_gain,
    sampled_analysis,
    setup,
)
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import apply_overrides, load_scenario

TOL = 1e-6


def outer_gain(scenario) -> float:
    """The scenario's K (px/s for the tanh law): what a gain scale of 1 multiplies."""
    return float(scenario.controller.K[0])


def gain_unit(scenario) -> float:
    """The scenario's K Gamma (1/s)."""
    return float(np.max(scheme_for(scenario).nominal_gain(scenario)))


@pytest.mark.parametrize("overrides", [[], ["controller.law=linear", "controller.K=[5, 3]"],
                                       ["controller.Gamma=[0.02, 0.05]"]])
def test_kelly_continuous_equals_eq_13(overrides):
    result = continuous_analysis(setup(load_scenario("kelly-static", overrides)))
    print(np.sort(result.eigenvalues.real))
    assert result.max_rel_error < TOL
    assert np.max(result.eigenvalues.real) < 0


def test_hybrid_continuous_equals_the_closed_form_with_exact_models():
    base = load_scenario("puma-hybrid")
    scenario = scheme_for(base).exact_models(base)
    result = continuous_analysis(setup(scenario))
    assert len(result.eigenvalues) == 18
    assert result.max_rel_error < TOL
    hybrid = scenario.hybrid
    np.testing.assert_allclose(np.sort(result.predicted.real)[-6:],
                               [-hybrid.gain] * 3 + [-hybrid.orientation_gain] * 3, rtol=1e-9)


@pytest.mark.parametrize("overrides", [
    [],
    ["controller.outer_loop=held-velocity"],
    ["controller.outer_loop=held-velocity", "timing.latency_steps=3"],
    ["timing.latency_steps=5", "controller.camera_error.theta_deg=25"],
])
def test_kelly_lifted_map_three_ways(overrides):
    result = sampled_analysis(setup(load_scenario("kelly-static", overrides)))
    print(result.spectral_radius, result.fd_agreement, result.composed_agreement)
    assert result.fd_agreement < TOL
    assert result.composed_agreement < TOL
    assert result.spectral_radius < 1


def test_hybrid_lifted_map_three_ways():
    result = sampled_analysis(setup(load_scenario("puma-hybrid")))
    assert result.fd_agreement < TOL and result.composed_agreement < TOL
    assert result.spectral_radius < 1


def test_gain_scaling_of_the_outer_block_equals_relinearising():
    base = load_scenario("kelly-static")
    loop = composed_loop(setup(base))
    k = 2 * outer_gain(base)
    twice = composed_loop(setup(apply_overrides(base, [f"controller.K=[{k}, {k}]"])))
    n = base.timing.steps_per_image
    np.testing.assert_allclose(loop.Phi(n, gain_scale=2.0), twice.Phi(n), atol=1e-10)


def simulate_from_offset(scenario, seconds=2.5):
    """Run the multirate analytic loop from its equilibrium moved by a few pixels."""
    eq = kelly_equilibrium(scenario)
    start = apply_overrides(scenario, [f"robot.q0_deg=[{np.degrees(eq.q[0]) + 0.3}, "
                                       f"{np.degrees(eq.q[1]) - 0.3}]",
                                       "simulation.camera=analytic"])
    log = simulate(MakeKellyDiagram(start), seconds)
    e = np.linalg.norm(log.signals["target"][:, :2] - log.signals["feature_true"], axis=1)
    limits = resolve(scenario).params.torque_limits
    saturated = np.any(np.abs(log.signals["torque_commanded"]) >= limits, axis=1).any()
    return e[0], e[-1], log, saturated


def assert_behaviour(scenario, stable: bool, seconds=2.5, *, decay=0.2, growth=5.0):
    """Simulated from a small offset: stable decays below ``decay`` of it; unstable
    diverges, saturates the torques or grows beyond ``growth`` times it."""
    e0, e_end, log, saturated = simulate_from_offset(scenario, seconds)
    print("stable" if stable else "unstable", e0, e_end, log.stop_reason, saturated)
    if stable:
        assert log.completed and e_end < decay * e0
    else:
        assert not log.completed or saturated or e_end > growth * e0


@pytest.mark.parametrize("discretisation", ["held-velocity", "held-feature"])
def test_gain_boundary_is_confirmed_by_simulation(discretisation):
    base = load_scenario("kelly-static", [f"controller.outer_loop={discretisation}"])
    limit = largest_stable_gain(composed_loop(setup(base)), base.timing.steps_per_image)
    for factor, stable in ((0.85, True), (1.15, False)):
        k = outer_gain(base) * factor * limit
        assert_behaviour(apply_overrides(base, [f"controller.K=[{k}, {k}]"]), stable)


def test_period_boundary_is_confirmed_by_simulation():
    """A gain just above the limit at T_v = 100 ms diverges there and converges at 50 ms."""
    slow = load_scenario("kelly-static", ["controller.outer_loop=held-velocity",
                                          "timing.T_v=0.1"])
    limit = largest_stable_gain(composed_loop(setup(slow)), slow.timing.steps_per_image)
    k = outer_gain(slow) * 1.15 * limit
    slow = apply_overrides(slow, [f"controller.K=[{k}, {k}]"])
    assert spectral_radius(composed_loop(setup(slow)).Phi(slow.timing.steps_per_image)) > 1
    assert_behaviour(slow, False, 4.0)
    fast = apply_overrides(slow, ["timing.T_v=0.05"])
    assert spectral_radius(composed_loop(setup(fast)).Phi(fast.timing.steps_per_image)) < 1
    assert_behaviour(fast, True, 4.0)


def test_latency_boundary_is_confirmed_by_simulation():
    base = load_scenario("kelly-static", ["controller.outer_loop=held-velocity"])
    loop = composed_loop(setup(base))
    n = base.timing.steps_per_image
    scale = 0.6 * largest_stable_gain(loop, n)
    radii = [spectral_radius(loop.Phi(n, gain_scale=scale, latency=L)) for L in range(n)]
    boundary = next(L for L, rho in enumerate(radii) if rho >= 1)
    assert 2 <= boundary <= n - 3, radii
    k = outer_gain(base) * scale
    for latency, stable in ((boundary - 2, True), (boundary + 2, False)):
        assert_behaviour(apply_overrides(base, [f"controller.K=[{k}, {k}]",
                                                f"timing.latency_steps={latency}"]),
                         stable, 4.0)


@pytest.mark.slow
def test_sampled_rotation_and_scale_boundaries_are_confirmed_by_simulation():
    base = load_scenario("kelly-static")
    s = setup(base)
    theta = stability_margin(s, "rotation", sampled=True, start=0, stop=150, tolerance=0.1)
    for value, stable in ((theta - 5.0, True), (theta + 5.0, False)):
        assert_behaviour(apply_overrides(base, [f"controller.camera_error.theta_deg={value}"]),
                         stable, 5.0, decay=0.5, growth=2.0)
    # A small alpha estimate multiplies the loop gain: lost below the sampled boundary.
    alpha = stability_margin(s, "scale", sampled=True, start=1.0, stop=0.01, tolerance=0.002)
    assert 0.02 < alpha < 0.2
    for value, stable in ((1.5 * alpha, True), (alpha / 1.5, False)):
        assert_behaviour(apply_overrides(base, [f"controller.camera_error.alpha_scale={value}"]),
                         stable, 3.0)


def test_discretisations_differ():
    limits = {}
    for name in ("held-feature", "held-velocity"):
        s = setup(load_scenario("kelly-static", [f"controller.outer_loop={name}"]))
        limits[name] = gain_unit(s.scenario) * largest_stable_gain(
            composed_loop(s), s.scenario.timing.steps_per_image)
    print(limits)
    assert limits["held-velocity"] < limits["held-feature"] / 1.4
    # A sampled integrator e_{k+1} = (1 - k T_v) e_k is stable up to k = 2 / T_v; the inner
    # loop's lag and the latency of the held velocity move it, within a factor two.
    T_v = s.scenario.timing.T_v
    assert 1.0 / T_v < limits["held-velocity"] < 2.0 / T_v * 1.5


@pytest.mark.slow
def test_rotation_margin_continuous_and_sampled():
    s = setup(load_scenario("kelly-static"))
    continuous = stability_margin(s, "rotation", sampled=False, start=0, stop=150,
                                  tolerance=0.1)
    sampled = stability_margin(s, "rotation", sampled=True, start=0, stop=150, tolerance=0.1)
    print(continuous, sampled)
    assert 85.0 < continuous <= 90.0
    assert sampled < continuous
    base = load_scenario("kelly-static", ["simulation.sampling=continuous"])
    for theta, stable in ((continuous - 8.0, True), (continuous + 8.0, False)):
        assert_behaviour(apply_overrides(base, [f"controller.camera_error.theta_deg={theta}"]),
                         stable, 4.0, decay=0.5, growth=2.0)


def test_vision_loop_margin_matches_the_gain_limit():
    s = setup(load_scenario("kelly-static", ["controller.outer_loop=held-velocity"]))
    loop = composed_loop(s)
    n = s.scenario.timing.steps_per_image
    margins = loop_margins(vision_loop_lti(loop, n))
    limit = largest_stable_gain(loop, n)
    for m in margins:
        assert m.gain_margin == pytest.approx(limit, rel=0.02)
        assert 30 < m.phase_margin_deg < 180


@pytest.mark.slow
def test_analyze_json_and_report(tmp_path, vservo):
    result = vservo("analyze", "kelly-static", "--json", "--report", tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert {"scenario", "gains", "camera", "periods", "continuous", "sampled",
            "claims"} <= set(data)
    assert {"eigenvalues", "predicted", "max_rel_error"} <= set(data["continuous"])
    assert {"discretisation", "spectral_radius", "eigenvalues", "method_agreement",
            "largest_stable_gain"} <= set(data["sampled"])
    assert all(len(pair) == 2 for pair in data["continuous"]["eigenvalues"])
    assert all(c["holds"] for c in data["claims"]), data["claims"]
    for name in ("report.md", "eigenvalues.png", "discretisations.png", "gain_period_map.png",
                 "gain_latency_map.png", "camera_error.png", "step_response.png"):
        assert (tmp_path / name).is_file()
    text = (tmp_path / "report.md").read_text()
    assert "![discretisations](discretisations.png)" in text


def test_analyze_puma_hybrid_reports_the_model_errors():
    data = analysis_json(analyze(load_scenario("puma-hybrid"), differences=False))
    claims = {c["claim"]: c for c in data["claims"]}
    exact = next(c for k, c in claims.items() if k.startswith("with exact models"))
    assert exact["holds"]
    assert data["continuous"]["max_rel_error"] > 1e-3, "its own errors show"


@pytest.mark.slow
def test_analyze_refuses_a_calibration_scenario(vservo):
    result = vservo("analyze", "puma-calibration")
    assert result.returncode == 1 and "no closed loop to analyse" in result.stderr
