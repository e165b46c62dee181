"""The vision chain: camera models, projections, Jacobians, rendering, feature extraction."""

import dataclasses as dc
import math
import os
import shutil

import cv2
import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.sensors import ImageRgba8U
from synthetic_images import disc_image, photo_like_discs

from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import apply_overrides, load_scenario
from vservo.diagrams.scene import (
    analytic_camera,
    kelly_camera_parameters,
)
from vservo.diagrams.snapshot import Snapshotter
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import (
    ch_depth,
    ch_hybrid_jacobian,
    ch_image_jacobian,
    ch_parameters_from_camera,
    ch_project,
)
from vservo.systems.element_block import ElementSystem
from vservo.systems.feature_extractor import extractor_element
from vservo.systems.kelly_camera import kelly_image_jacobian, kelly_project
from vservo.systems.lens_distortion import CCD_16MM
from vservo.systems.planar_kinematics import (
    planar_jacobian,
    planar_jacobian_dot,
    planar_tip,
)
from vservo.systems.rendered_camera import registered_engine
from vservo.systems.tool_ik import tool_ik

SEED = 7


@pytest.fixture(scope="module")
def kelly():
    return load_scenario("kelly-circle")


@pytest.fixture(scope="module")
def puma():
    return load_scenario("puma-calibration")


@pytest.fixture(params=["gl", "vtk"])
def engine(request):
    """Each render engine; GL is skipped only where no X server can be had at all."""
    if request.param == "gl" and not os.environ.get("DISPLAY") and not shutil.which("Xvfb"):
        pytest.skip("RenderEngineGl needs an X server: install xvfb (make syslibs)")
    return request.param


def rendered_with(scenario, engine):
    """A Snapshotter of ``scenario`` rendered by ``engine``, checked to be the one used."""
    scenario = dc.replace(scenario, simulation=dc.replace(scenario.simulation,
                                                          renderer=engine))
    snap = Snapshotter(scenario)
    assert registered_engine(snap.scene.scene_graph) == engine
    return snap


def random_cameras(rng, count):
    for _ in range(count):
        position = rng.uniform(-2, 2, 3)
        look_at = position + rng.normal(0, 1, 3)
        yield CameraConfig(width=512, height=480, fx=rng.uniform(400, 2000),
                           fy=rng.uniform(400, 2000), cx=rng.uniform(200, 300),
                           cy=rng.uniform(200, 280), position=list(position),
                           look_at=list(look_at), up=list(rng.normal(0, 1, 3)))


def test_ch_parameters_reproduce_the_pinhole():
    rng = np.random.default_rng(SEED)
    for camera in random_cameras(rng, 20):
        p = ch_parameters_from_camera(camera)
        np.testing.assert_allclose(p.C, camera.C, atol=1e-12)
        assert np.linalg.norm(p.a) == pytest.approx(1.0)
        depth = rng.uniform(0.5, 3.0, 40)
        P = camera.C + depth[:, None] * camera.R_WC[:, 2] + rng.normal(0, 0.3, (40, 3))
        for point in P:
            np.testing.assert_allclose(ch_project(point, p), camera.project(point), atol=1e-9)
            assert ch_depth(point, p) - p.C_a == pytest.approx(
                camera.R_WC[:, 2] @ (point - camera.C), abs=1e-12)


def test_kelly_parameters_reproduce_the_pinhole_in_the_planar_scene(kelly):
    rng = np.random.default_rng(SEED)
    plane_z = 0.02
    for theta in np.radians([0.0, 12.0, -35.0, 170.0]):
        camera = CameraConfig(**{**kelly.camera.__dict__, "up": [-math.sin(theta),
                                                                   math.cos(theta), 0.0]})
        kp = kelly_camera_parameters(kelly, camera)
        assert kp.theta == pytest.approx(theta)
        assert kp.o_C[2] == pytest.approx(0.64)
        for _ in range(40):
            x = rng.uniform(-0.9, 0.9, 2)
            P = np.array([x[0], x[1], plane_z])
            np.testing.assert_allclose(kelly_project(x, kp), camera.project(P), atol=1e-9)
    assert kelly_camera_parameters(kelly).alpha_u == pytest.approx(1e5)
    tilted = CameraConfig(**{**kelly.camera.__dict__, "look_at": [0.5, -0.6, 0.0]})
    with pytest.raises(ValueError, match="optical axis normal to the arm's plane"):
        kelly_camera_parameters(kelly, tilted)


def ad_jacobian(f, x):
    y = f(InitializeAutoDiff(np.asarray(x, dtype=float)).flatten())
    return ExtractValue(y).flatten(), ExtractGradient(y)


def central_difference(f, x, h=1e-6):
    x = np.asarray(x, dtype=float)
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(x.size)]
    return np.column_stack(cols)


def test_ch_jacobians_against_autodiff_and_differences(puma):
    p = ch_parameters_from_camera(puma.camera)
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        P = p.C + rng.uniform(1.3, 2.0) * p.a + rng.normal(0, 0.2, 3)
        I, J = ch_project(P, p)
        d_I = ch_depth(P, p) - p.C_a
        image_rows = ch_image_jacobian(I, J, d_I, p)
        hybrid = ch_hybrid_jacobian(I, J, d_I, p)
        np.testing.assert_allclose(hybrid[:2], image_rows)

        def s(x):
            return np.concatenate([ch_project(x, p), [ch_depth(x, p)]])

        _, grad = ad_jacobian(s, P)
        np.testing.assert_allclose(hybrid, grad, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(hybrid, central_difference(s, P), rtol=1e-6, atol=1e-5)


def test_kelly_jacobians_against_autodiff_and_differences(kelly):
    kp = kelly_camera_parameters(kelly)
    l1 = l2 = 0.45
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        qdot = rng.normal(0, 1, 2)

        def h(x):
            return kelly_project(planar_tip(x, l1, l2), kp)

        _, grad = ad_jacobian(h, q)
        J = kelly_image_jacobian(planar_jacobian(q, l1, l2), kp)
        np.testing.assert_allclose(J, grad, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(J, central_difference(h, q), rtol=1e-6, atol=1e-4)
        dt = 1e-6
        Jdot = (planar_jacobian(q + dt * qdot, l1, l2)
                - planar_jacobian(q - dt * qdot, l1, l2)) / (2 * dt)
        np.testing.assert_allclose(planar_jacobian_dot(q, qdot, l1, l2), Jdot, atol=1e-8)


def test_analytic_camera_converts_to_autodiff(kelly):
    camera = analytic_camera(kelly)
    ad = camera.ToAutoDiffXd()
    q = np.radians([10.0, 70.0])
    for system, x in ((camera, np.r_[q, 0, 0]),
                      (ad, InitializeAutoDiff(np.r_[q, 0.0, 0.0]).flatten())):
        context = system.CreateDefaultContext()
        system.GetInputPort("state").FixValue(context, x)
        feature = system.GetOutputPort("feature").Eval(context)
        values = ExtractValue(feature).flatten() if system is ad else feature
        np.testing.assert_allclose(values, [262.0, 81.0], atol=1e-9)
    grad = ExtractGradient(feature)[:, :2]
    kp = kelly_camera_parameters(kelly)
    np.testing.assert_allclose(grad, kelly_image_jacobian(planar_jacobian(q, .45, .45), kp),
                               rtol=1e-10)


def planar_ik(x, y, l1, l2):
    """Elbow-up-or-down closed form; q1 from the downward vertical."""
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    q2 = math.acos(c2)
    q1 = math.atan2(x, -y) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    return np.array([q1, q2])


def test_kelly_preset_reproduces_the_paper(kelly):
    kp = kelly_camera_parameters(kelly)
    q0 = np.radians(kelly.robot.q0_deg)
    u0 = kelly_project(planar_tip(q0, .45, .45), kp)
    np.testing.assert_allclose(u0, [262.0, 81.0], atol=1.0)
    S = np.linalg.inv(kelly.camera.fx / 0.64 * np.diag([1.0, -1.0]))
    for t in np.linspace(0, 2 * np.pi, 73):
        ud = np.array([220 + 55 * math.sin(t), 220 + 55 * math.cos(t)])
        assert 0 <= ud[0] < kelly.camera.width and 0 <= ud[1] < kelly.camera.height
        x = np.array(kp.o_C[:2]) + S @ (ud - [kp.u0, kp.v0])
        q = planar_ik(x[0], x[1], .45, .45)
        np.testing.assert_allclose(kelly_project(planar_tip(q, .45, .45), kp), ud, atol=1e-9)
        assert math.radians(35) < q[1] < math.radians(75), "q2 must stay away from 0"


def kelly_configurations(kelly, count, rng, margin=25):
    kp = kelly_camera_parameters(kelly)
    out = []
    while len(out) < count:
        q = np.radians(kelly.robot.q0_deg) + rng.uniform(-0.35, 0.35, 2)
        u, v = kelly_project(planar_tip(q, .45, .45), kp)
        if margin <= u < 640 - margin and margin <= v < 480 - margin:
            out.append(q)
    return out


def puma_configurations(puma, count, rng, margin=30):
    """Tool positions spread through the view, orientation of q0 held, solved by IK."""
    model = resolve(puma).true_model
    q0 = np.radians(puma.robot.q0_deg)
    R = model.pose(q0, "tool").rotation()
    cam = puma.camera
    out = []
    while len(out) < count:
        u = rng.uniform(margin, cam.width - margin)
        v = rng.uniform(margin, cam.height - margin)
        z = rng.uniform(1.5, 1.8)
        p_C = np.array([(u - cam.cx) / cam.fx * z, (v - cam.cy) / cam.fy * z, z])
        P = cam.C + cam.R_WC @ p_C
        out.append(tool_ik(model, "tool", P, R, q0))
    return out


@pytest.mark.rendering
@pytest.mark.parametrize("scene", ["kelly", "puma", "puma-lens"])
def test_rendered_feature_matches_the_analytic_projection(scene, engine, kelly, puma):
    """Rendered and extracted vs analytic; with a lens, both through it (CH §4's camera model).

    ``puma-lens``: the PUMA cell's 16 mm lens (remapped after rendering, applied in the
    analytic camera) and the silhouette's centroid, over views spread through the image.
    """
    rng = np.random.default_rng(SEED)
    scenario = kelly if scene == "kelly" else puma
    if scene == "puma-lens":
        scenario = apply_overrides(puma, [f"camera.distortion={CCD_16MM.coefficients().tolist()}",
                                          "camera.centroid_bias=true"])
    configurations = (kelly_configurations(kelly, 60, rng) if scene == "kelly"
                      else puma_configurations(puma, 55, rng))
    snap = rendered_with(scenario, engine)
    errors, seen = [], []
    for q in configurations:
        result = snap(q)
        assert result.detected is not None, f"marker not found at q = {q}"
        errors.append(result.detected - result.analytic)
        seen.append(result.analytic)
    errors = np.array(errors)
    rms = math.sqrt(np.mean(np.sum(errors**2, axis=1)))
    worst = np.max(np.linalg.norm(errors, axis=1))
    print(f"{scene} {engine}: {len(errors)} views, RMS {rms:.3f} px, worst {worst:.3f} px")
    assert rms <= 0.25 and worst <= 0.75
    if scene == "puma-lens":
        pinhole = resolve(puma).marker_image
        moved = [np.linalg.norm(analytic - pinhole(q))
                 for q, analytic in zip(configurations, seen, strict=True)]
        assert math.sqrt(np.mean(np.square(moved))) > 4 * rms, "the lens moved the features"


def run_extractor(images, search, initial=(100.0, 100.0)):
    extractor = ElementSystem(extractor_element(0.05, 1, search, initial), 0.05)
    context = extractor.CreateDefaultContext()
    states = []
    for image in images:
        frame = ImageRgba8U(image.shape[1], image.shape[0])
        frame.mutable_data[:] = image
        extractor.GetInputPort("color_image").FixValue(context, frame)
        update = extractor.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.get_vector().get_value())
        states.append((extractor.GetOutputPort("feature").Eval(context).copy(),
                       extractor.GetOutputPort("visible").Eval(context)[0]))
    return states


def test_extractor_holds_the_last_good_value(kelly):
    search = resolve(kelly).marker_search
    radius = math.sqrt(0.5 * (search.min_area_px / 0.6 + search.max_area_px / 1.5)
                       / math.pi)
    good = disc_image((300.0, 200.0), radius)
    missing = disc_image((300.0, 200.0), radius, disc=250)
    half_out = disc_image((3.0, 200.0), radius)
    occluded = disc_image((300.0, 200.0), radius, cover=(300, 180, 330, 220))
    states = run_extractor([good, missing, half_out, occluded, good], search)
    m = cv2.moments((good[:, :, 0] < 128).astype(np.uint8), binaryImage=True)
    np.testing.assert_allclose(states[0][0], [m["m10"] / m["m00"], m["m01"] / m["m00"]],
                               atol=1e-9)
    assert states[0][1] == 1.0
    for feature, visible in states[1:4]:
        assert visible == 0.0
        assert np.all(np.isfinite(feature))
        np.testing.assert_allclose(feature, states[0][0])
    assert states[4][1] == 1.0


@pytest.mark.rendering
def test_rendered_marker_half_out_of_the_image_is_not_visible(engine, kelly):
    kp = kelly_camera_parameters(kelly)
    q0 = np.radians(kelly.robot.q0_deg)
    J = kelly_image_jacobian(planar_jacobian(q0, .45, .45), kp)
    u = kelly_project(planar_tip(q0, .45, .45), kp)
    q_edge = q0 + np.linalg.solve(J, np.array([0.0, -u[1]]))
    snap = rendered_with(kelly, engine)(q_edge)
    assert abs(snap.analytic[1]) < 1.0
    assert snap.detected is None


def test_tool_ik_holds_the_orientation(puma):
    model = resolve(puma).true_model
    q0 = np.radians(puma.robot.q0_deg)
    R = RotationMatrix(RollPitchYaw(np.radians([180.0, 0.0, 30.0])))
    target = model.position(q0, "tool") + [0.05, -0.05, 0.1]
    q = tool_ik(model, "tool", target, R, q0)
    X = model.pose(q, "tool")
    np.testing.assert_allclose(X.translation(), target, atol=1e-9)
    assert X.rotation().InvertAndCompose(R).ToAngleAxis().angle() < 1e-9


def test_features_command_on_a_photograph_like_image(tmp_path, vservo_json):
    image, centres = photo_like_discs(seed=SEED)
    path = tmp_path / "sheet.png"
    cv2.imwrite(str(path), image)
    data = vservo_json("features", path)
    assert set(data) == {"image", "width", "height", "discs", "rejected"}
    assert (data["width"], data["height"]) == (640, 480)
    found = np.array([[d["u"], d["v"]] for d in data["discs"]])
    assert len(found) == 36, "exactly the 36 discs, nothing else"
    errors = [np.min(np.linalg.norm(found - c, axis=1)) for c in centres]
    print(f"photo-like sheet: worst centroid error {max(errors):.3f} px")
    assert max(errors) <= 0.2
    assert data["rejected"].get("not round", 0) >= 2
    assert data["rejected"].get("too small", 0) >= 3


@pytest.mark.parametrize("args, message", [
    (("features", "/nonexistent/x.png"), "no such image file"),
    (("features", __file__), "not an image OpenCV can read"),
])
def test_features_bad_file_is_one_line(vservo, args, message):
    result = vservo(*args)
    assert result.returncode == 1
    assert result.stderr.strip() == result.stderr.strip().splitlines()[0]
    assert message in result.stderr


@pytest.mark.rendering
def test_snapshot_command(tmp_path, vservo_json):
    out = tmp_path / "view.png"
    data = vservo_json("snapshot", "kelly-circle", "--out", out)
    assert out.is_file()
    assert set(data) == {"feature_detected_px", "feature_analytic_px", "visible"}
    assert data["visible"] is True
    np.testing.assert_allclose(data["feature_analytic_px"], [262, 81], atol=1e-6)
    np.testing.assert_allclose(data["feature_detected_px"], [262, 81], atol=0.25)
