"""What the analysis and the run summary say about a loop, in words that hold for it.

An arm of more than two joints has a null-space posture task that Kelly's eq. 13 does
not describe; a margin is read at its own crossover frequency; an RMS error says over
which window it was taken; a user's law is named as the user named it.
"""

import types

import control
import numpy as np
import pytest
from example_modules import example

from vservo.analysis.analyze import analysis_json, analyze, law_name
from vservo.analysis.lti import vision_loop_lti
from vservo.analysis.run_summary import TAIL_S, image_summary
from vservo.diagrams.scenario import load_scenario

ARM3 = example("three_joint_arm")


def _claim(result, start):
    (claim,) = [c for c in analysis_json(result)["claims"] if c["claim"].startswith(start)]
    return claim


@pytest.fixture(scope="module")
def arm3(tmp_path_factory):
    urdf = tmp_path_factory.mktemp("arm3") / "arm3.urdf"
    urdf.write_text(ARM3.URDF)
    scenario = ARM3.scenario_of(urdf, "kelly-static")
    return scenario, analyze(scenario, differences=False)


def test_a_three_joint_arms_modes_are_the_image_error_and_the_posture_task(arm3):
    scenario, result = arm3
    modes = result.exact.modes          # exact models: the image error's are -K Gamma
    k_gamma = np.sort(np.multiply(scenario.controller.K, scenario.controller.Gamma))
    np.testing.assert_allclose(np.sort(-modes["image error"].real), k_gamma, rtol=1e-6)
    assert len(modes["null-space posture task"]) == len(scenario.robot.q0_deg) - 2
    claim = _claim(result, "closed loop locally asymptotically stable")
    assert "posture task" in claim["claim"] and "(Kelly eq. 13)" not in claim["claim"]
    # The evidence names the mode of the slowest eigenvalue: the closed-form mode with the
    # largest real part (the linearisation matches the closed form one to one).
    predicted = result.continuous.modes
    slowest = max(predicted, key=lambda name: np.max(np.real(predicted[name])))
    assert claim["evidence"].endswith(f"the {slowest}'s")


def test_the_papers_arm_keeps_kellys_wording_and_names_its_slowest_mode():
    result = analyze(load_scenario("kelly-static"), differences=False)
    claim = _claim(result, "closed loop locally asymptotically stable")
    assert claim["claim"].endswith("(Kelly eq. 13)")
    assert claim["evidence"].endswith("the image error's")   # K Gamma = 4.8 < 20, 80 1/s
    for margins in result.margins:
        # The gain margin is read where the phase crosses -180 deg, the phase margin where
        # |L| = 1: two frequencies, each given with its margin.
        assert margins.gain_crossover_rad_s < margins.phase_crossover_rad_s
    system = vision_loop_lti(result.sampled.composed, load_scenario("kelly-static").timing
                             .steps_per_image)
    channel = -control.ss(system.A + system.B[:, [1]] @ system.C[[1], :], system.B[:, [0]],
                          system.C[[0], :], 0.0, dt=system.dt)
    w = result.margins[0].gain_crossover_rad_s
    assert abs(abs(complex(channel(np.exp(1j * w * system.dt)))) - 1.0) < 1e-3
    evidence = _claim(result, "loop broken at the vision input")["evidence"]
    assert evidence.count("rad/s") == 2 * len(result.margins)


def _log(duration, error_px):
    t = np.arange(0.0, duration + 1e-9, 0.01)
    target = np.zeros((len(t), 6))
    feature = np.column_stack([error_px(t), np.zeros_like(t)])
    control = {"time": t, "target": target, "feature_true": feature, "feature": feature,
               "torque_commanded": np.zeros((len(t), 2)), "torque": np.zeros((len(t), 2))}
    return types.SimpleNamespace(control=control, duration_s=duration, wall_time_s=1.0,
                                 realtime_factor=1.0)


@pytest.mark.parametrize("duration", [TAIL_S, 2 * TAIL_S])
def test_the_rms_error_says_over_which_window(duration):
    summary = image_summary(_log(duration, lambda t: 10.0 * np.exp(-t)), [1.0, 1.0])
    start, end = summary["rms_window_s"]
    assert end == pytest.approx(duration)
    assert start == pytest.approx(max(0.0, duration - TAIL_S))


def named_law(gain):
    def make(setting):
        return gain

    make.__name__ = f"saturated law (k = {gain:g})"
    return make


def plain_law(gain):
    def make(setting):
        return gain

    return make


def test_a_users_law_is_named_as_the_user_named_it():
    assert law_name(named_law(2.0)) == "saturated law (k = 2)"
    assert law_name(plain_law(2.0)) == "plain_law.<locals>.make"
