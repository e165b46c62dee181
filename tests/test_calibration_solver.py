"""The calibration solver of CH §3 (eq. 9-12): exact recovery, noise, and bad input."""

import json

import numpy as np
import pytest

import vservo
from vservo.systems.calibration import (
    CENTRE_SD_LIMIT,
    CalibrationError,
    CalibrationResult,
    calibrate,
    ch_calibration_system,
    reprojection_rms,
)
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project

REALISTIC = CameraConfig(width=512, height=480, fx=1600, fy=1600, cx=255.5, cy=239.5,
                         position=[1.9, 0.6, 1.25], look_at=[0.55, 0.0, 0.4], up=[0, 0, 1])

CAMERAS = {
    # name: (camera, expected normalised_by)
    "along +x": (CameraConfig(position=[-1.0, 0.2, 0.5], look_at=[2.0, 0.2, 0.5],
                              up=[0, 0, 1]), "a_x"),
    "along +y (a_x = 0)": (CameraConfig(position=[0.3, -1.2, 0.5], look_at=[0.3, 2.0, 0.5],
                                        up=[0, 0, 1]), "a_y"),
    "down -z (a_x = a_y = 0)": (CameraConfig(position=[0.5, 0.0, 2.0],
                                             look_at=[0.5, 0.0, 0.0], up=[1, 0, 0]), "a_z"),
    "oblique, a_x largest": (REALISTIC, "a_x"),
    "oblique, a_z largest": (CameraConfig(fx=900, fy=880, cx=330.0, cy=250.0,
                                          position=[0.4, 0.3, 2.2], look_at=[0.6, -0.1, 0.3],
                                          up=[1, 0, 0]), "a_z"),
}


def points_in_view(camera, n, rng, depth=(1.5, 1.8), margin=40.0):
    """World points uniform in the image (inside ``margin``) and in depth along the axis."""
    u = rng.uniform(margin, camera.width - 1 - margin, n)
    v = rng.uniform(margin, camera.height - 1 - margin, n)
    Z = rng.uniform(*depth, n)
    p_C = np.column_stack([(u - camera.cx) / camera.fx * Z, (v - camera.cy) / camera.fy * Z, Z])
    return camera.C + p_C @ camera.R_WC.T


def exact_data(camera=REALISTIC, n=20, seed=0, depth=(1.0, 2.5)):
    P = points_in_view(camera, n, np.random.default_rng(seed), depth=depth)
    return P, camera.project(P)


def assert_rel(estimate, truth, rtol, scale=None):
    """|estimate - truth| <= rtol * scale, scale defaulting to |truth|."""
    scale = np.linalg.norm(truth) if scale is None else scale
    assert np.linalg.norm(np.subtract(estimate, truth)) <= rtol * scale, (estimate, truth)


@pytest.mark.parametrize("name", CAMERAS)
def test_exact_data_recovers_the_camera(name):
    camera, axis = CAMERAS[name]
    truth = ch_parameters_from_camera(camera)
    P, IJ = exact_data(camera, seed=len(name))
    result = calibrate(P, IJ)
    p = result.params
    assert result.normalised_by == axis
    assert result.normalised_by == ("a_x", "a_y", "a_z")[int(np.argmax(np.abs(truth.a)))]
    for field in ("H", "V", "a"):
        assert_rel(getattr(p, field), getattr(truth, field), 1e-8)
    C_norm = np.linalg.norm(camera.C)
    for field, vector in (("C_H", truth.H), ("C_V", truth.V), ("C_a", truth.a)):
        assert_rel(getattr(p, field), getattr(truth, field), 1e-8,
                   scale=max(abs(getattr(truth, field)), C_norm * np.linalg.norm(vector)))
    assert_rel(result.C, camera.C, 1e-8)
    assert_rel(p.C, camera.C, 1e-8)
    assert np.isclose(np.linalg.norm(p.a), 1.0, rtol=1e-12)
    assert np.all(P @ p.a - p.C_a > 0)  # every point in front (CH eq. 12)
    assert result.reprojection_rms_px < 1e-8
    assert result.residuals_px.shape == (20, 2)
    assert result.points == 20
    # The I-only and J-only estimates (the paper's issue 3) agree with the truth.
    for a, C_a in ((result.a_from_I, result.C_a_from_I), (result.a_from_J, result.C_a_from_J)):
        assert_rel(a, truth.a, 1e-8)
        assert_rel(C_a, truth.C_a, 1e-8, scale=max(abs(truth.C_a), C_norm))
    assert result.a_disagreement_deg < 1e-6
    assert result.C_a_disagreement < 1e-8 * max(abs(truth.C_a), C_norm)


def test_paper_division_by_a_x_fails_when_a_x_is_zero():
    camera, _ = CAMERAS["along +y (a_x = 0)"]
    P, IJ = exact_data(camera)

    def scaled_condition(W):
        return np.linalg.cond(W / np.linalg.norm(W, axis=0))

    W_I, _, W_J, _ = ch_calibration_system(P, IJ, k=0)  # the paper's CH eq. 9-10
    assert scaled_condition(W_I) > 1e12 and scaled_condition(W_J) > 1e12
    W_I, _, W_J, _ = ch_calibration_system(P, IJ, k=1)  # divided by a_y instead
    assert scaled_condition(W_I) < 1e5 and scaled_condition(W_J) < 1e5


def test_calibration_system_rows_are_ch_eq_9():
    P, IJ = exact_data(n=8)
    W_I, B_I, W_J, B_J = ch_calibration_system(P, IJ, k=0)
    (x, y, z), (I, J) = P[3], IJ[3]
    np.testing.assert_array_equal(W_I[3], [x, y, z, -I * y, -I * z, -1, I])
    np.testing.assert_array_equal(W_J[3], [x, y, z, -J * y, -J * z, -1, J])
    assert B_I[3] == I * x and B_J[3] == J * x
    W_I, B_I, _, _ = ch_calibration_system(P, IJ, k=2)
    np.testing.assert_array_equal(W_I[3], [x, y, z, -I * x, -I * y, -1, I])
    assert B_I[3] == I * z
    with pytest.raises(CalibrationError, match="k must be 0"):
        ch_calibration_system(P, IJ, k=3)
    # The truth satisfies them (divided by a_z).
    t = ch_parameters_from_camera(REALISTIC)
    U = np.array([*t.H, t.a[0], t.a[1], t.C_H, t.C_a]) / t.a[2]
    np.testing.assert_allclose(W_I @ U, B_I, rtol=1e-10)


def test_as_dict_is_plain_and_complete():
    result = calibrate(*exact_data())
    assert isinstance(result, CalibrationResult)
    d = result.as_dict()
    for key in ("H", "V", "a", "C_H", "C_V", "C_a", "C", "reprojection_rms_px",
                "condition_number", "normalised_by", "a_from_I", "a_from_J", "C_a_from_I",
                "C_a_from_J", "a_disagreement_deg", "C_a_disagreement", "conditioning",
                "warnings"):
        assert key in d
    assert set(d["conditioning"]) == {"flatness", "noise_px", "distance_m", "C_sd_m",
                                      "C_sd_relative", "C_covariance_m2", "a_sd_deg",
                                      "a_disagreement_sd_deg"}
    assert json.loads(json.dumps(d)) == d
    assert d["normalised_by"] == "a_x"
    assert 10 < d["condition_number"] < 1e5


def test_reprojection_rms():
    P, IJ = exact_data()
    truth = ch_parameters_from_camera(REALISTIC)
    assert reprojection_rms(truth, P, IJ) < 1e-9
    shifted = IJ + np.array([0.3, -0.4])
    assert np.isclose(reprojection_rms(truth, P, shifted), np.sqrt((0.09 + 0.16) / 2))
    result = calibrate(P, IJ + np.random.default_rng(5).normal(0, 0.5, IJ.shape))
    noisy = IJ + np.random.default_rng(5).normal(0, 0.5, IJ.shape)
    assert np.isclose(reprojection_rms(result.params, P, noisy), result.reprojection_rms_px)
    np.testing.assert_allclose(result.residuals_px, ch_project(P, result.params).T - noisy)
    with pytest.raises(CalibrationError, match="P has 20 points but IJ has 19"):
        reprojection_rms(truth, P, IJ[:-1])


def noisy_runs(draws, depth=(1.5, 1.8), sigma=0.5):
    """Calibrate ``draws`` seeded noisy data sets of the realistic camera."""
    truth = ch_parameters_from_camera(REALISTIC)
    out = []
    for seed in range(draws):
        rng = np.random.default_rng(1000 + seed)
        P = points_in_view(REALISTIC, 20, rng, depth=depth)
        IJ = REALISTIC.project(P) + rng.normal(0.0, sigma, (20, 2))
        result = calibrate(P, IJ)
        error = result.C - REALISTIC.C
        along = error @ truth.a
        out.append((result, 1e3 * np.linalg.norm(error),
                    1e3 * np.linalg.norm(error - along * truth.a),
                    np.degrees(np.arccos(min(1.0, result.params.a @ truth.a)))))
    return out


def test_noise_half_a_pixel():
    # Measured over these 100 draws: RMS median 0.41 px (0.5 sqrt(29/40) = 0.43 expected
    # for 40 residuals and 11 parameters), max 0.57; |C error| median 24 mm, p90 53 mm,
    # max 89 mm -- almost all of it along the optical axis (perpendicular median 3.4 mm,
    # max 8.2 mm); a off by 0.90 deg (median). I/J disagreement median 1.7 deg (0.12 to
    # 4.8), C_a median 0.041 m. The bounds leave 30-50 % of headroom.
    runs = noisy_runs(100)
    rms = np.array([r.reprojection_rms_px for r, *_ in runs])
    c_err, c_perp, a_err = (np.array(column) for column in list(zip(*runs, strict=True))[1:])
    assert 0.38 < np.median(rms) < 0.47 and rms.max() < 0.7
    assert np.median(c_err) < 35.0 and np.percentile(c_err, 90) < 75.0
    assert np.median(c_perp) < 5.0
    assert np.median(a_err) < 1.3
    # The I-only and J-only estimates now differ a little (the paper's issue 3).
    dis = np.array([r.a_disagreement_deg for r, *_ in runs])
    dca = np.array([r.C_a_disagreement for r, *_ in runs])
    assert np.all(dis > 0) and 0.5 < np.median(dis) < 3.0
    assert np.all(dca > 0) and np.median(dca) < 0.08
    assert all(r.normalised_by == "a_x" for r, *_ in runs)


def test_noise_with_deep_point_cloud():
    # 1.0-2.5 m deep instead of 1.5-1.8 m: the depth spread pins the camera centre down
    # along the axis. Measured: |C error| median 4.6 mm, p90 10.5 mm.
    runs = noisy_runs(50, depth=(1.0, 2.5))
    c_err = np.array([e for _, e, *_ in runs])
    assert np.median(c_err) < 6.0 and np.percentile(c_err, 90) < 14.0


# ----------------------------------------------------------------------------- bad input


def test_too_few_points():
    P, IJ = exact_data(n=6)
    with pytest.raises(CalibrationError, match="at least 7 points.*got 6"):
        calibrate(P, IJ)
    calibrate(*exact_data(n=7))  # 7 is enough


@pytest.mark.parametrize("P_shape, IJ_shape, message", [
    ((20, 2), (20, 2), r"P must have shape \(N, 3\), not \(20, 2\)"),
    ((20, 3), (20, 3), r"IJ must have shape \(N, 2\), not \(20, 3\)"),
    ((60,), (20, 2), r"P must have shape \(N, 3\), not \(60,\)"),
    ((20, 3), (19, 2), "P has 20 points but IJ has 19"),
])
def test_wrong_shapes(P_shape, IJ_shape, message):
    with pytest.raises(CalibrationError, match=message):
        calibrate(np.ones(P_shape), np.ones(IJ_shape))


def test_not_numbers():
    P, IJ = exact_data()
    with pytest.raises(CalibrationError, match="P must be an array of numbers"):
        calibrate([["a", "b", "c"]] * 20, IJ)


def test_non_finite():
    P, IJ = exact_data()
    P[4, 1] = np.nan
    with pytest.raises(CalibrationError, match=r"P has non-finite values at row\(s\) \[4\]"):
        calibrate(P, IJ)
    P, IJ = exact_data()
    IJ[[2, 11], 0] = np.inf
    with pytest.raises(CalibrationError, match=r"IJ has non-finite .* \[2, 11\]"):
        calibrate(P, IJ)


def test_duplicate_points():
    P, IJ = exact_data()
    P[7] = P[3]
    with pytest.raises(CalibrationError, match=r"duplicate calibration points: P\[3 and 7\]"):
        calibrate(P, IJ)


def test_coplanar_points():
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(0.2, 0.8, 20), rng.uniform(-0.4, 0.4, 20),
                         np.full(20, 0.3)])
    with pytest.raises(CalibrationError, match="coplanar"):
        calibrate(P, REALISTIC.project(P))


def test_collinear_points():
    t = np.linspace(0.0, 1.0, 12)[:, None]
    P = np.array([0.3, -0.2, 0.2]) + t * np.array([0.4, 0.3, 0.3])
    with pytest.raises(CalibrationError, match="collinear"):
        calibrate(P, REALISTIC.project(P))


def test_nearly_coplanar_points_make_w_rank_deficient():
    P, _ = exact_data()
    n = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    # Flattened to 2e-9 of its thickness: the point cloud's singular values (ratio 1.06e-9)
    # just pass the coplanarity test (1e-9), the scaled W (condition 1.6e10) does not.
    P = P - np.outer((P - P.mean(axis=0)) @ n, n) * (1 - 2e-9)
    with pytest.raises(CalibrationError, match="rank-deficient.*nearly coplanar"):
        calibrate(P, REALISTIC.project(P))


def test_points_behind_the_camera():
    # Mirroring points through the optical centre keeps their pinhole image: the linear
    # system is still exactly consistent, but no camera has them all in front.
    P, IJ = exact_data()
    P[[5, 12]] = 2 * REALISTIC.C - P[[5, 12]]
    np.testing.assert_allclose(REALISTIC.project(P), IJ)
    with pytest.raises(CalibrationError,
                       match=r"does not have every calibration point in front of it.*"
                             r"point\(s\) \[5, 12\]"):
        calibrate(P, IJ)


def test_degenerate_image():
    P, IJ = exact_data()
    with pytest.raises(CalibrationError, match="degenerate image: all image points are the same"):
        calibrate(P, np.tile([200.0, 150.0], (20, 1)))
    IJ[:, 0] = 100.0
    with pytest.raises(CalibrationError, match="degenerate image: every I is equal"):
        calibrate(P, IJ)


# ------------------------------------------------------------------- conditioning


def flattened(thickness_m, n=20, seed=0, sigma=0.5):
    """The issue's case: n points spread in y and z, x = +-thickness_m, noisy pixels."""
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.choice([-thickness_m, thickness_m], n),
                         rng.uniform(-0.3, 0.3, n), rng.uniform(0.2, 0.8, n)])
    return P, REALISTIC.project(P) + rng.normal(0.0, sigma, (n, 2))


@pytest.mark.parametrize("thickness_m", [1e-5, 1e-3, 1e-2])
@pytest.mark.parametrize("seed", range(4))
def test_nearly_coplanar_noisy_points_are_refused_with_the_numbers(thickness_m, seed):
    # The issue: x = +-1e-5 m and 0.5 px gave a camera centre 1.65 m off, exit 0. Even
    # +-1 cm (a 2 cm slab seen from 2 m) leaves the centre undetermined
    # at this noise: the slab's depth moves the image by about a pixel.
    P, IJ = flattened(thickness_m, seed=seed)
    with pytest.raises(CalibrationError) as info:
        calibrate(P, IJ)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("the camera centre is not determined"), message
    assert f"(limit {100 * CENTRE_SD_LIMIT:g} %)" in message, message
    assert "spread the points in depth" in message, message
    flatness = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    assert f"thickness {flatness[2] / flatness[0]:.2g} of their extent" in message, message
    percent = float(message.split(" % of its distance")[0].rsplit(" ", 1)[1])
    assert percent > 100 * CENTRE_SD_LIMIT


def test_the_python_api_refuses_as_the_solver_does():
    with pytest.raises(ValueError, match="the camera centre is not determined"):
        vservo.calibrate(*flattened(1e-5))


def test_nearly_coplanar_exact_points_still_give_the_exact_camera():
    # Without noise the slab's depth is seen exactly: nothing is uncertain.
    P, IJ = flattened(1e-5, sigma=0.0)
    result = calibrate(P, IJ)
    assert_rel(result.C, REALISTIC.C, 1e-6)
    assert result.conditioning.C_sd_m < 1e-6 and not result.warnings


@pytest.mark.slow
@pytest.mark.parametrize("depth, flagged", [((1.5, 1.8), 0.1), ((1.0, 2.5), 0.0)])
def test_well_spread_noisy_clouds_are_never_refused(depth, flagged):
    # 20 points filling the view, 0.5 px. 1.5-1.8 m deep is the stock calibration's
    # layout: over 5000 draws C_sd_relative had median 0.016, p99 0.030, and one draw of
    # 5000 was refused (0.0505, its centre 229 mm off); over these 300, max 0.044, and
    # 5 % are marginal. 1.0-2.5 m deep: max 0.008 over 2000 draws.
    relative = []
    for seed in range(300):
        rng = np.random.default_rng(5000 + seed)
        P = points_in_view(REALISTIC, 20, rng, depth=depth)
        result = calibrate(P, REALISTIC.project(P) + rng.normal(0.0, 0.5, (20, 2)))
        relative.append(result.conditioning.C_sd_relative)
        assert bool(result.warnings) == (relative[-1] > CENTRE_SD_LIMIT / 2)
    assert np.mean(np.array(relative) > CENTRE_SD_LIMIT / 2) <= flagged


@pytest.mark.slow
def test_the_reported_uncertainty_is_the_scatter_of_the_estimates():
    # One layout, 400 noise draws: the spread of C, of a and of the I/J angle over the
    # draws against what each result reports (first-order covariance of CH eq. 11 with
    # the noise its residual implies).
    rng = np.random.default_rng(7)
    P = points_in_view(REALISTIC, 20, rng, depth=(1.5, 1.8))
    exact = REALISTIC.project(P)
    results = [calibrate(P, exact + rng.normal(0.0, 0.5, exact.shape)) for _ in range(400)]
    C = np.array([r.C for r in results])
    reported = np.median([r.conditioning.C_sd_m for r in results])
    assert 0.8 < np.sqrt(np.trace(np.cov(C.T))) / reported < 1.25
    covariance = np.median([r.conditioning.C_covariance_m2 for r in results], axis=0)
    np.testing.assert_allclose(np.sqrt(np.diag(np.cov(C.T))), np.sqrt(np.diag(covariance)),
                               rtol=0.25)
    a = np.array([r.params.a for r in results])
    a_sd = np.degrees(np.sqrt(np.trace(np.cov(a.T))))
    assert 0.8 < a_sd / np.median([r.conditioning.a_sd_deg for r in results]) < 1.25
    # CH's issue 3: the I and J systems' disagreement on a is what the noise explains.
    angle = np.sqrt(np.mean([r.a_disagreement_deg**2 for r in results]))
    explained = np.median([r.conditioning.a_disagreement_sd_deg for r in results])
    assert 0.8 < angle / explained < 1.25
    noise = np.array([r.conditioning.noise_px for r in results])
    assert 0.45 < np.median(noise) < 0.55


def test_exact_data_reports_no_uncertainty():
    result = calibrate(*exact_data())
    c = result.conditioning
    assert c.noise_px < 1e-9 and c.C_sd_m < 1e-9 and c.a_sd_deg < 1e-9
    assert c.distance_m == pytest.approx(np.linalg.norm(REALISTIC.C - exact_data()[0].mean(0)))
    assert 0.1 < c.flatness <= 1.0
    assert result.warnings == ()


def test_a_marginal_calibration_is_flagged():
    # 20 points only 0.1 m deep at 1.65 m with 0.5 px: determined, but barely.
    flagged = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        P = points_in_view(REALISTIC, 20, rng, depth=(1.6, 1.7))
        try:
            result = calibrate(P, REALISTIC.project(P) + rng.normal(0.0, 0.5, (20, 2)))
        except CalibrationError as e:
            assert str(e).startswith("the camera centre is not determined"), str(e)
            continue
        relative = result.conditioning.C_sd_relative
        assert relative <= CENTRE_SD_LIMIT
        if relative > CENTRE_SD_LIMIT / 2:
            flagged += 1
            (warning,) = result.warnings
            assert warning.startswith("marginal calibration: the camera centre is uncertain "
                                      f"by {1e3 * result.conditioning.C_sd_m:.0f} mm"), warning
        else:
            assert not result.warnings
    assert flagged >= 5


def test_nearly_collinear_noisy_points_are_refused():
    rng = np.random.default_rng(2)
    t = rng.uniform(-1.0, 1.0, (20, 1))
    P = np.array([0.5, 0.0, 0.4]) + t * [0.3, 0.2, 0.1] + rng.normal(0.0, 1e-4, (20, 3))
    with pytest.raises(CalibrationError, match="the camera centre is not determined"):
        calibrate(P, REALISTIC.project(P) + rng.normal(0.0, 0.5, (20, 2)))


@pytest.mark.parametrize("sigma", [0.05, 0.5])
def test_six_places_measured_again_and_again(sigma):
    # 24 rows but 6 places, each measured 4 times 10 um apart: the I and J systems of CH
    # eq. 10 (7 unknowns each) are not determined on their own, and used to refuse the
    # whole calibration ("points behind the camera"). The joint solve (11 unknowns, 2
    # equations a place) is, and is returned with its uncertainty; the separate solves
    # are reported as failed.
    rng = np.random.default_rng(4)
    P = np.repeat(points_in_view(REALISTIC, 6, rng), 4, axis=0) + rng.normal(0, 1e-5, (24, 3))
    result = calibrate(P, REALISTIC.project(P) + rng.normal(0.0, sigma, (24, 2)))
    assert np.linalg.norm(result.C - REALISTIC.C) < 3 * result.conditioning.C_sd_m
    separate = [w for w in result.warnings if "system alone (CH eq. 10-12)" in w]
    assert separate and all("the estimate is the joint solve" in w for w in separate)


def test_image_points_on_a_line_are_degenerate():
    # A camera images points that are not coplanar onto a line only if it is no camera.
    P, IJ = exact_data()
    IJ[:, 1] = 0.5 * IJ[:, 0] + 30.0
    with pytest.raises(CalibrationError, match="degenerate image: the image points lie on a "
                                               "line"):
        calibrate(P, IJ)


@pytest.mark.parametrize("which", ["P", "IJ"])
def test_coordinates_too_large_for_double_precision_are_refused(which):
    # P = 1e300 used to end in scipy's "Encountering floating point overflow", IJ = 1e300
    # in a "rank-deficient" system: the solver multiplies and squares the coordinates.
    P, IJ = exact_data()
    data = {"P": P, "IJ": IJ}
    data[which][[3, 8]] *= 1e300
    with pytest.raises(CalibrationError, match=rf"^{which} has values beyond [\d.e+]+ in "
                                               r"magnitude at row\(s\) \[3, 8\]"):
        calibrate(data["P"], data["IJ"])


def test_points_too_close_together_for_double_precision_are_refused():
    P, IJ = exact_data()
    with pytest.raises(CalibrationError, match=r"^the calibration points span only [\d.]+e-30\d "
                                               r"m: too close together"):
        calibrate(P * 1e-300, IJ)
