"""CH §3-4 in the diagram: the calibration motion, the recorder, open-loop positioning, CLI."""

import json

import numpy as np
import pytest

from vservo.analysis.budget import without_causes
from vservo.cli.main import main
from vservo.diagrams.puma import (
    MakePumaCalibrationDiagram,
    RunCalibration,
    calibration_targets,
)
from vservo.diagrams.puma_hybrid import plan_hybrid_task
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.systems.calibration import CENTRE_SD_LIMIT, calibrate
from vservo.systems.calibration_recorder import recorded_points, recorder_element
from vservo.systems.ch_projection import ch_depth, ch_parameters_from_camera, ch_project
from vservo.systems.element import Instant
from vservo.systems.open_loop import ch_open_loop_point
from vservo.systems.tool_ik import tool_ik


@pytest.mark.rendering
def test_rendered_calibration_recovers_the_camera(calibration_run):
    run = calibration_run
    assert run.log.completed and run.result is not None
    errors = run.errors()
    print(f"calibration: centre {1e3 * errors['camera_centre_m']:.2f} mm, a "
          f"{errors['a_angle_deg']:.3f} deg, RMS {run.result.reprojection_rms_px:.3f} px, "
          f"I/J disagree {run.result.a_disagreement_deg:.3f} deg")
    assert errors["camera_centre_m"] <= 0.01
    assert errors["a_angle_deg"] <= 0.5
    assert run.result.reprojection_rms_px <= 0.5
    assert run.result.points == 20
    # Well determined by the noise it shows, and that uncertainty covers the error.
    assert not run.result.warnings
    assert run.result.conditioning.C_sd_relative < CENTRE_SD_LIMIT / 2
    assert errors["camera_centre_m"] < 3 * run.result.conditioning.C_sd_m
    assert np.all(run.log.signals["visible"][:, 0] == 1.0), "the marker stays in view"
    P, IJ = run.points
    assert np.linalg.svd(P - P.mean(0), compute_uv=False)[2] > 0.02, "not coplanar"


def test_targets_spread_through_the_view():
    s = load_scenario("puma-calibration")
    targets = calibration_targets(s)
    truth = ch_parameters_from_camera(s.camera)
    image = np.array([ch_project(p, truth) for p in targets])
    margin = s.calibration.image_margin_px
    assert np.all(image >= margin - 1e-6)
    assert np.all(image[:, 0] <= s.camera.width - 1 - margin + 1e-6)
    assert np.ptp(image[:, 0]) > 0.7 * (s.camera.width - 2 * margin)
    depth = np.array([ch_depth(p, truth) - truth.C_a for p in targets])
    assert np.ptp(depth) > 0.8 * s.calibration.depth_range_m


@pytest.mark.slow
def test_pixel_noise_is_seeded_and_degrades_the_fit():
    base = ["simulation.camera=analytic", "calibration.noise_px=0.5"]
    a = RunCalibration(load_scenario("puma-calibration", base))
    b = RunCalibration(load_scenario("puma-calibration", base))
    c = RunCalibration(load_scenario("puma-calibration", [*base, "calibration.seed=4"]))
    np.testing.assert_array_equal(a.points[1], b.points[1])
    assert not np.allclose(a.points[1], c.points[1])
    assert 0.1 < a.result.reprojection_rms_px < 0.6
    assert not a.result.warnings and a.result.conditioning.C_sd_relative < CENTRE_SD_LIMIT / 2
    assert a.errors()["camera_centre_m"] < 3 * a.result.conditioning.C_sd_m
    exact = RunCalibration(load_scenario("puma-calibration", ["simulation.camera=analytic"]))
    assert exact.result.reprojection_rms_px < 0.01


def test_recorder_converts_to_autodiff():
    loop = MakePumaCalibrationDiagram(load_scenario("puma-calibration"), camera="analytic",
                                      form="reference")
    assert loop.recorder.ToAutoDiffXd().num_input_ports() == 3


def test_open_loop_point_is_on_the_ray_at_the_distance():
    s = load_scenario("puma-hybrid")
    truth = ch_parameters_from_camera(s.camera)
    for I, J, d in ((300.0, 200.0, 1.6), (10.5, 470.0, 1.3), (256.0, 240.0, 2.0)):
        P = ch_open_loop_point(I, J, d, truth)
        np.testing.assert_allclose(ch_project(P, truth), [I, J], atol=1e-9)
        assert ch_depth(P, truth) - truth.C_a == pytest.approx(d, abs=1e-12)
    with pytest.raises(ValueError, match="must be positive"):
        ch_open_loop_point(300, 200, -0.5, truth)


def test_open_loop_positioning_lands_with_exact_models():
    """Exact calibration and kinematics: within 0.05 px and 0.1 mm (CH eq. 15 + IK)."""
    s = without_causes(load_scenario("puma-hybrid"))
    truth = ch_parameters_from_camera(s.camera)
    task = plan_hybrid_task(s, truth)
    P = resolve(s).true_model.position(task.q_target, "tool")
    assert np.linalg.norm(ch_project(P, truth) - s.hybrid.target_px) < 0.05
    assert abs(ch_depth(P, truth) - truth.C_a - s.hybrid.distance_m) < 1e-4
    model = resolve(s).true_model
    q = tool_ik(model, "tool", P, model.pose(task.q_target, "tool").rotation(), task.q_target)
    np.testing.assert_allclose(q, task.q_target, atol=1e-9)


def write_csv(path, rows, header="x,y,z,I,J"):
    path.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def camera_points(n=12, seed=1):
    s = load_scenario("puma-calibration")
    truth = ch_parameters_from_camera(s.camera)
    rng = np.random.default_rng(seed)
    P = truth.C + rng.uniform(1.4, 1.9, (n, 1)) * truth.a + rng.normal(0, 0.15, (n, 3))
    return truth, P, np.array([ch_project(p, truth) for p in P])


def test_calibrate_from_a_users_csv(tmp_path, vservo_json):
    truth, P, IJ = camera_points()
    path = write_csv(tmp_path / "points.csv", np.hstack([P, IJ]))
    data = vservo_json("calibrate", "--points", path)
    for key in ("H", "V", "a", "C_H", "C_V", "C_a", "C", "reprojection_rms_px",
                "condition_number", "normalised_by"):
        assert key in data
    np.testing.assert_allclose(data["C"], truth.C, atol=1e-8)
    np.testing.assert_allclose(data["a"], truth.a, atol=1e-10)
    assert np.linalg.norm(data["a"]) == pytest.approx(1.0)
    assert "truth" not in data


@pytest.mark.slow
def test_calibrate_scenario_reports_truth_and_errors(vservo_json, tmp_path):
    data = vservo_json("calibrate", "puma-calibration", "--camera", "analytic",
                       "--noise-px", "0.3", "--seed", "2")
    assert set(data["errors"]) == {"camera_centre_m", "a_angle_deg",
                                   "true_camera_reprojection_rms_px"}
    assert data["errors"]["camera_centre_m"] < 0.05
    assert data["warnings"] == [] and data["conditioning"]["C_sd_relative"] < CENTRE_SD_LIMIT
    np.testing.assert_allclose(data["truth"]["C"], [1.9, 0.6, 1.25])
    saved = tmp_path / "calibration.json"
    saved.write_text(json.dumps(data))
    from vservo.diagrams.puma_hybrid import load_calibration

    np.testing.assert_allclose(load_calibration(saved).a, data["a"])


@pytest.mark.parametrize("make, message", [
    (lambda d: write_csv(d / "c.csv", [[0, 0, 0, 1]], header="x,y,z,I"),
     "missing column(s) J"),
    (lambda d: write_csv(d / "c.csv", [[0, 0, 0, 1, 2], [0, "abc", 0, 1, 2]]),
     "line 3: 'abc' in column y is not a number"),
    (lambda d: write_csv(d / "c.csv", np.hstack(camera_points(5)[1:])),
     "at least 7 points"),
    (lambda d: write_csv(d / "c.csv", np.column_stack([
        np.arange(10.0), np.arange(10.0) ** 2 % 7, np.ones(10), np.arange(10.0),
        np.arange(10.0) * 3 % 11])), "coplanar"),
    (lambda d: d / "missing.csv", "no such file"),
])
def test_calibrate_bad_csv_is_one_line(tmp_path, vservo, make, message):
    result = vservo("calibrate", "--points", make(tmp_path))
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def issue_points(thickness_m=1e-5, sigma=0.5, seed=0):
    """The issue's calibration points: 20 points with x = +-thickness_m, noisy pixels."""
    truth = ch_parameters_from_camera(load_scenario("puma-calibration").camera)
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.choice([-thickness_m, thickness_m], 20),
                         rng.uniform(-0.3, 0.3, 20), rng.uniform(0.2, 0.8, 20)])
    return np.hstack([P, ch_project(P, truth).T + rng.normal(0.0, sigma, (20, 2))])


def test_calibrate_refuses_nearly_coplanar_points_with_the_numbers(tmp_path, vservo):
    # The issue: x = +-1e-5 m gave a camera centre 1.65 m off, 5.6 px RMS, exit 0.
    path = write_csv(tmp_path / "flat.csv", issue_points())
    result = vservo("calibrate", "--points", path)
    assert result.returncode == 1 and not result.stdout, result.stdout
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"vservo: error: {path}: the camera centre is not determined: "
                           "its uncertainty is "), line
    assert "(limit 5 %)" in line and "spread the points in depth" in line, line


def calibrate_command(capsys, *args):
    """Run ``vservo calibrate ARGS`` in this process: (exit code, stdout, stderr)."""
    code = main(["calibrate", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_calibrate_reports_the_uncertainty(tmp_path, capsys):
    rng = np.random.default_rng(3)
    truth, P, IJ = camera_points(n=30, seed=3)
    path = write_csv(tmp_path / "points.csv", np.hstack([P, IJ + rng.normal(0, 0.3, IJ.shape)]))
    code, out, err = calibrate_command(capsys, "--points", path, "--json")
    assert code == 0 and not err, err
    data = json.loads(out)
    c = data["conditioning"]
    assert data["warnings"] == [] and 0.2 < c["noise_px"] < 0.4
    assert 0 < c["C_sd_relative"] < CENTRE_SD_LIMIT / 2
    assert np.linalg.norm(np.subtract(data["C"], truth.C)) < 4 * c["C_sd_m"]
    code, out, err = calibrate_command(capsys, "--points", path)
    assert code == 0 and not err, err
    assert (f"uncertainty (1 sigma, from the {c['noise_px']:.2f} px of image noise the "
            f"residual implies): camera centre {1e3 * c['C_sd_m']:.1f} mm, "
            f"{100 * c['C_sd_relative']:.2g} % of its distance {c['distance_m']:.3g} m "
            "(refused above 5 %)") in out, out
    assert f"the noise explains {c['a_disagreement_sd_deg']:.3f} deg" in out, out


def test_calibrate_warns_of_a_marginal_calibration(tmp_path, capsys):
    rows = issue_points(thickness_m=0.05, sigma=0.5)  # a 10 cm slab: determined, barely
    result = calibrate(rows[:, :3], rows[:, 3:])
    assert CENTRE_SD_LIMIT / 2 < result.conditioning.C_sd_relative <= CENTRE_SD_LIMIT
    assert result.warnings and result.warnings[0].startswith("marginal calibration")
    path = write_csv(tmp_path / "marginal.csv", rows)
    for json_output in ([], ["--json"]):
        code, out, err = calibrate_command(capsys, "--points", path, *json_output)
        assert code == 0, err
        assert err.splitlines() == [f"vservo: warning: {w}" for w in result.warnings]
    assert json.loads(out)["warnings"] == list(result.warnings)


def test_the_recorder_samples_one_period_after_each_image_arrives_inside_its_windows():
    """It keeps the control clock: at (L + 1 + k T_v / T_c) T_c, in the windows only."""
    s = load_scenario("puma-calibration")
    model = resolve(s).true_model
    windows = [(0.1, 0.2), (0.5, 0.6)]
    kernel = recorder_element(model, "tool", windows, T_c=0.0025, steps_per_image=20,
                              latency_steps=2).kernel(float)
    steps = [k for k in range(400) if kernel.samples(k)]
    assert steps == [k for k in range(3, 400, 20)
                     if any(a <= k * 0.0025 <= b for a, b in windows)]
    scratch = [kernel.models[0].context.Clone()]
    x = [0.0] * 12
    state = [*np.radians(s.robot.q0_deg), *[0.0] * 6]
    for step, visible in ((steps[0], 1.0), (steps[0] + 1, 1.0), (steps[1], 0.0)):
        x = kernel.update(Instant(t=step * 0.0025, step=step), x, [[300.0, 200.0], [visible],
                                                                  state], scratch)
    P = model.position(state[:6], "tool")
    np.testing.assert_array_equal(x[:6], [*P, 300.0, 200.0, 1.0])
    assert x[6:] == [0.0] * 6, "an image without the marker is not recorded"
    _, _, counts = recorded_points([*x[:6], *x[:6]])
    np.testing.assert_array_equal(counts, [1.0, 1.0])
    with pytest.raises(ValueError, match=r"waypoint\(s\) \[2\]"):
        recorded_points(x)
