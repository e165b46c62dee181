"""A run's health and the faults it can be given: nothing wrong is reported as right."""

import dataclasses as dc
import json

import numpy as np
import pytest

import vservo
from vservo.diagrams.health import EXIT_CODES
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import ScenarioError, load_scenario
from vservo.diagrams.scene import analytic_camera
from vservo.support.files import PARTIAL
from vservo.systems.analytic_camera import camera_element
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.element_block import ElementSystem

ANALYTIC = ["simulation.camera=analytic"]
WILD = ["controller.law=linear", "controller.K=[1e4, 1e4]"]
"""A gain far past the stability limit: the loop diverges within a second."""


def run(name, overrides, duration=None):
    scenario = load_scenario(name, [*ANALYTIC, *overrides])
    return scenario, vservo.simulate(vservo.MakeKellyDiagram(scenario), duration)


def test_torque_limits_switch_switches_and_the_log_shows_the_applied_torque():
    limits = resolve(load_scenario("kelly-circle")).params.torque_limits
    _, limited = run("kelly-circle", WILD, 0.3)
    _, free = run("kelly-circle", [*WILD, "robot.torque_limits=false"], 0.3)
    s = limited.signals
    assert np.all(np.abs(s["torque"]) <= limits * (1 + 1e-12))
    np.testing.assert_allclose(s["torque"], np.clip(s["torque_commanded"], -limits, limits),
                               rtol=1e-12, atol=1e-9)
    f = free.signals
    n = min(len(f["time"]), len(s["time"]))
    assert np.any(np.abs(f["torque"][:n]) > limits), "without limits the torque passes them"
    np.testing.assert_allclose(f["torque"], f["torque_commanded"], rtol=1e-12)
    assert not np.array_equal(f["plant_state"][:n], s["plant_state"][:n])


@pytest.mark.slow
def test_a_diverging_run_is_diverged_not_ok(vservo, tmp_path):
    _, log = run("kelly-circle", WILD, 2.0)
    assert log.status == "diverged" and not log.completed
    assert log.duration_s < 2.0, "it stops when it diverges"
    result = vservo("run", "kelly-circle", "--duration", "2", "--camera", "analytic", "--json",
                    "--set", "controller.law=linear", "--set", "controller.K=[1e4,1e4]",
                    "--out", tmp_path / "wild")
    assert result.returncode == EXIT_CODES["diverged"], result.stderr
    summary = json.loads(result.stdout)
    assert summary["status"] == "diverged" and summary["stop_reason"].startswith("diverged")
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_the_analytic_camera_sees_only_inside_the_image_and_in_front():
    scenario = load_scenario("kelly-circle")
    camera = analytic_camera(scenario)
    context = camera.CreateDefaultContext()

    def seen(q):
        camera.GetInputPort("state").FixValue(context, np.concatenate([np.radians(q), [0.0, 0.0]]))
        return (camera.GetOutputPort("visible").Eval(context)[0],
                camera.GetOutputPort("feature").Eval(context))

    visible, feature = seen(scenario.robot.q0_deg)
    assert visible == 1.0
    visible, feature = seen([150.0, 20.0])
    width, height = scenario.camera.width, scenario.camera.height
    assert not (0 <= feature[0] < width and 0 <= feature[1] < height)
    assert visible == 0.0
    # A scenario whose camera is behind the marker at q(0) is refused at load
    # (tests/test_own_setup.py); the camera itself still says it cannot see it.
    behind = dc.replace(scenario.camera, position=[0.56673, -0.64652, -0.5],
                        look_at=[0.56673, -0.64652, -1.0])
    setup = resolve(scenario)
    camera = ElementSystem(camera_element(setup.true_model, setup.tool_frame,
                                          ch_parameters_from_camera(behind),
                                          (behind.width, behind.height), None,
                                          name="analytic_camera"), scenario.timing.T_c)
    context = camera.CreateDefaultContext()
    camera.GetInputPort("state").FixValue(
        context, np.concatenate([np.radians(scenario.robot.q0_deg), [0.0, 0.0]]))
    assert camera.GetOutputPort("visible").Eval(context)[0] == 0.0


@pytest.mark.slow
def test_a_run_that_loses_the_marker_says_so(vservo, tmp_path):
    result = vservo("run", "kelly-circle", "--duration", "1", "--camera", "analytic", "--json",
                    "--set", "faults.occlusions=[[0.1, 0.9]]", "--out", tmp_path / "blind")
    assert result.returncode == EXIT_CODES["marker_lost"], result.stderr
    summary = json.loads(result.stdout)
    assert summary["status"] == "marker_lost"
    assert summary["health"]["marker_lost_fraction"] > 0.5
    assert "lacked the marker" in result.stderr


def test_a_target_outside_the_image_is_refused():
    with pytest.raises(ScenarioError, match="target.center_px"):
        load_scenario("kelly-circle", ["target.center_px=[2000, 2000]"])


def test_occlusion_holds_the_feature_then_stops_the_arm_then_recovers():
    scenario, log = run("kelly-circle", ["faults.occlusions=[[1.0, 2.5]]",
                                         "faults.feature_timeout_s=0.5"], 4.0)
    s, t = log.signals, log.signals["time"]
    hidden = (t > 1.06) & (t < 2.5)
    assert np.all(s["visible"][hidden] == 0.0)
    held = s["feature"][hidden]
    np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))
    assert s["feature_age"][hidden].max() > 1.0
    stopped = (t > 1.0 + 0.5 + 0.15) & (t < 2.5)
    np.testing.assert_array_equal(s["desired"][stopped], 0.0)
    assert np.max(np.abs(s["plant_state"][stopped][-20:, 2:])) < 0.05, "the arm is stopped"
    after = t > 3.5
    assert np.all(s["visible"][after] == 1.0) and np.all(s["feature_age"][after] == 0.0)
    e = np.linalg.norm(s["target"][:, :2] - s["feature_true"], axis=1)
    assert e[after].max() < 10.0, "the loop recovers the circle"
    assert log.status == "marker_lost"


def test_dropped_frames_at_a_rate_are_seeded():
    rate = 0.3
    _, a = run("kelly-circle", [f"faults.dropped_frame_rate={rate}", "faults.seed=3"], 3.0)
    _, b = run("kelly-circle", [f"faults.dropped_frame_rate={rate}", "faults.seed=3"], 3.0)
    _, c = run("kelly-circle", [f"faults.dropped_frame_rate={rate}", "faults.seed=4"], 3.0)
    np.testing.assert_array_equal(a.signals["visible"], b.signals["visible"])
    assert not np.array_equal(a.signals["visible"], c.signals["visible"])
    images = a.signals["visible"][::10, 0]        # one logged sample per image
    lost = np.mean(images == 0.0)
    assert abs(lost - rate) < 0.15, lost
    assert a.completed


def test_latency_jitter_delays_each_image_by_its_draw():
    scenario, log = run("kelly-circle", ["timing.latency_steps=2", "faults.latency_jitter_steps=4",
                                         "faults.seed=1"], 1.0)

    plan, timing = resolve(scenario).faults, scenario.timing
    s, t = log.signals, log.signals["time"]
    changes = t[1:][np.any(np.diff(s["feature"], axis=0) != 0, axis=1)]
    period = scenario.simulation.log_period
    for change in changes[:10]:
        k = int((change - 1e-9) // timing.T_v)
        expected = k * timing.T_v + (timing.latency_steps + plan.extra_latency(k)) * timing.T_c
        # A log sample at an event's instant shows the value from before it.
        assert expected < change <= expected + period + 1e-9, (change, expected)
    assert len({plan.extra_latency(k) for k in range(20)}) > 1


@pytest.mark.parametrize("form", ["fused", "reference"])
def test_encoder_noise_is_on_the_encoders_not_the_plant(form):
    sigma = 1e-3
    scenario = load_scenario("kelly-circle", [*ANALYTIC, f"faults.encoder_noise_rad={sigma}"])
    handle = vservo.MakeKellyDiagram(scenario, form=form)
    assert handle.form == form
    context = handle.CreateDefaultContext()
    encoders = handle.holds.encoders
    errors = []
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(handle.diagram, context)
    for k in range(1, 200):
        simulator.AdvanceTo(k * scenario.timing.T_c + 1e-6)
        q_read = np.asarray(encoders.state(handle.context_of(encoders, context)))
        q_true = handle.plant.GetPositions(handle.context_of(handle.plant, context))
        errors.append(q_read[:2] - q_true)
    spread = np.std(np.array(errors))
    assert 0.5 * sigma < spread < 2.0 * sigma, spread


@pytest.mark.parametrize("kind", ["nan"])
def test_a_garbage_frame_is_an_image_without_the_marker(kind):
    _, log = run("kelly-circle", [f"faults.garbage_frames=[{{time_s: 0.5, kind: {kind}}}]"], 1.0)
    s, t = log.signals, log.signals["time"]
    # A log sample at an event's instant shows the value from before it.
    at = (t > 0.5) & (t <= 0.55)
    assert np.all(s["visible"][at] == 0.0) and np.all(s["visible"][(t > 0.55)] == 1.0)
    assert np.all(np.isfinite(s["feature"]))


@pytest.mark.rendering
@pytest.mark.parametrize("kind", ["dark", "bright"])
def test_a_dark_or_bright_rendered_frame_loses_the_marker(kind):
    scenario = load_scenario("kelly-circle", [f"faults.garbage_frames=[{{time_s: 0.2, kind: "
                                              f"{kind}}}]"])
    log = vservo.simulate(vservo.MakeKellyDiagram(scenario), 0.4)
    s, t = log.signals, log.signals["time"]
    at = (t > 0.2) & (t <= 0.25)
    assert np.all(s["visible"][at] == 0.0) and np.all(s["visible"][t > 0.25] == 1.0)


@pytest.mark.slow
def test_drakes_own_failure_is_a_diverged_run_with_its_log(vservo, tmp_path):
    result = vservo("run", "puma-hybrid", "--camera", "analytic", "--json", "--quiet",
                    "--set", "hybrid.gain=1000", "--set", "hybrid.orientation_gain=1000",
                    "--out", tmp_path / "wild", timeout=900)
    assert result.returncode == EXIT_CODES["diverged"], result.stderr[-2000:]
    assert "Traceback" not in result.stderr and "Failure at" not in result.stderr
    summary = json.loads(result.stdout)
    assert summary["status"] == "diverged"
    assert (tmp_path / "wild" / "log.npz").is_file()


@pytest.mark.slow
def test_a_run_that_stops_at_once_says_why(vservo, tmp_path):
    result = vservo("run", "kelly-circle", "--duration", "0.5", "--camera", "analytic",
                    "--quiet", "--set", "robot.q0_deg=[41, 0]", "--out", tmp_path / "singular")
    assert result.returncode == EXIT_CODES["singular"], result.stderr   # stretched out
    assert "singular at t = 0.000" in result.stderr and "logged nothing" not in result.stderr


@pytest.mark.slow
def test_an_earlier_complete_result_is_kept_beside_a_partial_one(vservo, tmp_path):
    out = tmp_path / "run"
    ok = vservo("run", "kelly-circle", "--duration", "0.3", "--camera", "analytic", "--quiet",
                "--out", out)
    assert ok.returncode == 0, ok.stderr
    before = (out / "log.npz").read_bytes()
    bad = vservo("run", "kelly-circle", "--duration", "2", "--camera", "analytic", "--quiet",
                 "--set", "controller.law=linear", "--set", "controller.K=[1e4,1e4]",
                 "--out", out)
    assert bad.returncode == EXIT_CODES["diverged"]
    assert (out / "log.npz").read_bytes() == before
    partial = np.load(out / PARTIAL / "log.npz")
    assert str(partial["status"]) == "diverged"
    assert f"wrote what it had to {out / PARTIAL}" in bad.stderr
    assert not list(out.rglob(".vservo-[tw]*")), "temporary files left behind"


@pytest.mark.slow
def test_an_unwritable_out_fails_before_the_run(vservo, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = vservo("run", "kelly-circle", "--duration", "5", "--camera", "analytic",
                    "--quiet", "--out", blocker / "sub")
    assert result.returncode == 1 and "cannot write" in result.stderr
