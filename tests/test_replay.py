"""The Meshcat replay: a recorded run, drawn extras, and the offline page in a browser."""

import numpy as np
import pytest
from browser import changed_pixels, pixel_spread
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from vservo.analysis.reporting.replay import (
    VIEW_FOV_DEG,
    Phase,
    animate_point,
    draw_camera,
    draw_pixel_ray,
    draw_points,
    draw_trail,
    first_view,
    frame_scene,
    pixel_points,
    robot_points,
    write_replay,
)
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scene import AddScene, analytic_camera
from vservo.diagrams.visualizer import AddReplayVisualizer, world_to_meshcat

DURATION = 1.0
PHASES = (Phase("first half", 0.0, 0.5), Phase("second half", 0.5, DURATION))
OFFSET = np.array([0.05, 0.0, 0.0])
"""Where the moving point is drawn relative to the tool."""
POINT_FROM = 0.25
"""The moving point has no position (NaN) before this time (s)."""

SHOWN = """(points) => {
  // Every vertex drawn under /drake and /replay, and the given world points, in the
  // view's normalised device coordinates (inside the picture: |x|, |y| <= 1, z < 1).
  viewer.animator.pause(); viewer.animator.time_scrubber.setValue(0);
  const drake = viewer.scene_tree.find(['drake']).object;
  viewer.scene.updateMatrixWorld(true);
  viewer.camera.updateMatrixWorld();
  const V = drake.position.constructor;
  const drawn = [];
  for (const name of ['drake', 'replay']) {
    viewer.scene_tree.find([name]).object.traverse(o => {
      const a = o.geometry && o.geometry.attributes && o.geometry.attributes.position;
      if (!a) return;
      for (let i = 0; i < a.count; i += Math.max(1, Math.floor(a.count / 40))) {
        const p = new V(a.getX(i), a.getY(i), a.getZ(i)).applyMatrix4(o.matrixWorld);
        drawn.push(p.project(viewer.camera).toArray());
      }
    });
  }
  const world = points.map(p => new V(...p).applyMatrix4(drake.matrixWorld)
                                   .project(viewer.camera).toArray());
  return [drawn, world];
}"""
"""JavaScript: where the replay's first view shows what it draws and the given world points."""


def assert_upright_and_framed(page, plant_gravity, origin):
    """The replay page's first view shows everything drawn, and the plant's up is up on it."""
    up = -np.asarray(plant_gravity) / np.linalg.norm(plant_gravity)
    drawn, (base, above) = page.evaluate(SHOWN, [list(origin), list(origin + 0.3 * up)])
    drawn = np.array(drawn)
    assert len(drawn) > 100
    assert np.abs(drawn[:, :2]).max() <= 1.0 and drawn[:, 2].max() < 1.0, "all in the view"
    rise, sideways = above[1] - base[1], abs(above[0] - base[0])
    assert rise > 0.1 and sideways < 0.3 * rise, "against gravity is up on the screen"


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


@pytest.fixture(scope="module")
def replay(meshcat, tmp_path_factory):
    """One second of the Kelly arm falling freely, recorded, with every drawn extra."""
    scenario = load_scenario("kelly-static")
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario, rendered=False)
    scene.plant.SetDefaultPositions(resolve(scenario).q0)
    truth = builder.AddSystem(analytic_camera(scenario))
    builder.Connect(scene.plant.get_state_output_port(), truth.GetInputPort("state"))
    logger = LogVectorOutput(truth.GetOutputPort("position"), builder, 0.01)
    gravity = scene.plant.gravity_field().gravity_vector()
    visualizer = AddReplayVisualizer(builder, scene.scene_graph, meshcat, gravity=gravity)
    simulator = Simulator(builder.Build())
    visualizer.StartRecording(set_transforms_while_recording=False)
    simulator.AdvanceTo(DURATION)
    log = logger.FindLog(simulator.get_context())
    times, tool = log.sample_times(), log.data().T
    camera = scenario.camera
    frustum = draw_camera(meshcat, camera, depth=camera.position[2])
    draw_trail(meshcat, times, tool, phases=PHASES)
    moving = tool + OFFSET
    moving[times < POINT_FROM] = np.nan
    animate_point(meshcat, "/replay/desired", times, moving)
    draw_points(meshcat, "/replay/calibration", tool[::25])
    draw_pixel_ray(meshcat, "/replay/ray", camera, (220.0, 220.0), near=0.1, far=0.7)
    frame_scene(meshcat, [frustum, tool, robot_points(scene.plant, resolve(scenario).q0)],
                gravity=gravity, toward=camera.C)
    path = write_replay(meshcat, tmp_path_factory.mktemp("replay") / "replay.html",
                        phases=PHASES, title="kelly-static replay")
    return path, times, tool, gravity


def test_pixel_points_project_back_to_their_pixels():
    camera = load_scenario("puma-hybrid").camera
    pixels = np.array([[10.0, 20.0], [300.5, 200.25], [camera.cx, camera.cy]])
    points = pixel_points(camera, pixels, [0.5, 1.0, 2.0])
    assert np.allclose(camera.project(points), pixels)
    depth = (points - camera.C) @ camera.R_WC[:, 2]
    assert np.allclose(depth, [0.5, 1.0, 2.0])


def test_trail_and_point_need_one_point_per_time(meshcat):
    with pytest.raises(ValueError, match="one per time"):
        draw_trail(meshcat, [0.0, 0.1], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="one point per time"):
        animate_point(meshcat, "/replay/bad", [], np.zeros((0, 3)))


@pytest.mark.browser
def test_replay_opens_offline_and_shows_the_scene(browser, replay):
    path, _, _, _ = replay
    page = browser.open(path, settle_s=1.0)
    assert page.errors == []
    assert page.requests == []
    assert page.evaluate("document.title") == "kelly-static replay"
    assert page.evaluate("viewer.animator.duration") == pytest.approx(DURATION, abs=0.05)
    # It plays by itself on opening (wait_for fails if it does not within its timeout).
    page.wait_for("viewer.animator.time > 0")
    page.evaluate("viewer.animator.pause(); viewer.animator.time_scrubber.setValue(0)")
    page.wait(0.3)
    assert pixel_spread(page.screenshot()) > 10.0


@pytest.mark.browser
def test_replay_animation_moves_the_arm_grows_the_trail_and_names_the_phase(browser, replay):
    path, times, tool, _ = replay
    page = browser.open(path, settle_s=1.0)
    seek = ("(t) => { viewer.animator.pause(); viewer.animator.time_scrubber.setValue(t);"
            " const piece = viewer.scene_tree.find(['replay', 'trail', 'second half', '010']);"
            " const point = viewer.scene_tree.find(['replay', 'desired']).object;"
            " return [piece.object.visible, point.visible,"
            "         [point.position.x, point.position.y, point.position.z]]; }")
    label = "document.getElementById('vservo-replay-label').textContent"
    shots, texts = [], []
    for t in (0.1, 0.9):
        piece_visible, point_visible, position = page.evaluate(seek, t)
        assert piece_visible == (t > 0.5)
        assert point_visible == (t > POINT_FROM)
        if point_visible:
            expected = [np.interp(t, times, tool[:, i]) for i in range(3)] + OFFSET
            assert np.allclose(position, expected, atol=1e-3)
        page.wait(0.3)
        shots.append(page.screenshot())
        texts.append(page.evaluate(label))
    assert changed_pixels(*shots) > 500
    assert texts == ["t = 0.10 s   first half", "t = 0.90 s   second half"]
    assert page.errors == []


def plant_gravity(name):
    builder = DiagramBuilder()
    return AddScene(builder, load_scenario(name), rendered=False).plant.gravity_field() \
        .gravity_vector()


def test_the_world_is_turned_so_that_its_gravity_points_down():
    kelly, puma = plant_gravity("kelly-static"), plant_gravity("puma-hybrid")
    rng = np.random.default_rng(21)
    cases = [kelly, puma, -puma, [0.0, -1e-3, 0.0], *rng.normal(size=(20, 3))]
    for g in cases:
        R = world_to_meshcat(g).rotation().matrix()
        assert np.allclose(R @ g, [0.0, 0.0, -np.linalg.norm(g)], atol=1e-12), g
        assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert not np.allclose(world_to_meshcat(kelly).rotation().matrix(), np.eye(3)), \
        "the CICESE arm's world has gravity along -y: it is turned"
    assert np.allclose(world_to_meshcat(puma).rotation().matrix(), np.eye(3)), \
        "the PUMA's world is z-up already"
    assert np.allclose(world_to_meshcat([0.0, 0.0, 0.0]).GetAsMatrix4(), np.eye(4))
    with pytest.raises(ValueError, match="gravity must be finite"):
        world_to_meshcat([0.0, np.nan, -9.8])


def in_view(view, points) -> np.ndarray:
    """Whether each point lies inside a view with Meshcat's field of view, any wide window."""
    forward = (view.target - view.position) / np.linalg.norm(view.target - view.position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(points) - view.position
    depth = d @ forward
    reach = np.tan(np.radians(VIEW_FOV_DEG / 2)) * depth
    return (depth > 0) & (np.abs(d @ right) <= reach + 1e-9) & (np.abs(d @ up) <= reach + 1e-9)


def test_the_first_view_shows_every_point_from_the_side_it_is_asked():
    rng = np.random.default_rng(13)
    for _ in range(30):
        points = rng.normal(size=(int(rng.integers(1, 50)), 3)) * rng.uniform(0.01, 3.0, 3) \
            + rng.uniform(-2, 2, 3)
        toward = points.mean(axis=0) + rng.normal(size=3) * 2
        view = first_view(points, toward=toward)
        assert in_view(view, points).all()
        look = view.position - view.target
        assert look[2] > 0, "from above the horizontal"
        assert look[:2] @ (toward - view.target)[:2] > 0, "from the side of `toward`"
    with pytest.raises(ValueError, match="finite point"):
        first_view(np.full((2, 3), np.nan))


@pytest.mark.browser
def test_the_replay_shows_the_arm_upright_and_every_mark_in_its_first_view(browser, replay):
    path, _, _, gravity = replay
    page = browser.open(path, settle_s=1.0)
    assert_upright_and_framed(page, gravity, np.zeros(3))
    assert page.errors == []


@pytest.mark.browser
def test_a_live_view_is_upright_from_the_start(browser, tmp_path):
    live = Meshcat()
    builder = DiagramBuilder()
    scene = AddScene(builder, load_scenario("kelly-static"), rendered=False, meshcat=live)
    path = tmp_path / "live.html"
    path.write_text(live.StaticHtml(), encoding="utf-8")
    page = browser.open(path)
    matrix = page.evaluate("viewer.scene_tree.find(['drake']).object.matrix.elements")
    R = np.array(matrix).reshape(4, 4).T[:3, :3]  # three.js keeps matrices column by column
    g = scene.plant.gravity_field().gravity_vector()
    assert np.allclose(R @ g, [0.0, 0.0, -np.linalg.norm(g)])
