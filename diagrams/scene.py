"""The robot-and-camera scene every diagram starts from.

:func:`AddScene` puts the simulated robot (a continuous MultibodyPlant with its
SceneGraph) into a builder and, for a rendered camera, the renderer (GL or VTK) and the
RgbdSensor at the scenario's camera pose. :func:`true_camera_element` is the analytic
camera of that scene's true camera and robot, and :func:`marker_search` says what the
feature extractor should take for the marker in its renders.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JointActuatorIndex

from vservo.diagrams.replay import AddReplayVisualizer
from vservo.diagrams.scenario_types import KellyScenario, Scenario
from vservo.systems.analytic_camera import camera_element
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.dh_error import DHErrorSizes, perturb_dh
from vservo.systems.element import Element, Instant
from vservo.systems.element_system import ElementSystem
from vservo.systems.faults import FaultPlan
from vservo.systems.feature_extractor import DiscSearch
from vservo.systems.friction import add_coulomb_friction
from vservo.systems.image_recorder import ImageRecorder
from vservo.systems.imaging import Imaging
from vservo.systems.kelly_camera import KellyParameters, kelly_parameters_from_camera
from vservo.systems.lens_distortion import BrownConrady, LensDistortion
from vservo.systems.rendered_camera import EngineChoice, add_rendered_camera, add_renderer
from vservo.systems.robot_model import RobotModel
from vservo.systems.robots import RobotParameters, add_robot

__all__ = [
    "Scene",
    "AddScene",
    "AddRobot",
    "projection_at_start",
    "true_camera_element",
    "analytic_camera",
    "marker_image",
    "camera_imaging",
    "lens_image",
    "fault_plan",
    "noise_seed",
    "initial_positions",
    "robot_parameters",
    "nominal_parameters",
    "true_robot_model",
    "marker_search",
    "kelly_camera_parameters",
    "RENDER_THRESHOLD",
]

RENDER_THRESHOLD = 40.0
"""Grey level below which a rendered pixel is dark: the marker renders below 10, the
lit robot above 80."""


@dc.dataclass
class Scene:
    """What :func:`AddScene` added to a builder."""

    plant: object
    """The simulated robot, a continuous MultibodyPlant."""
    scene_graph: object
    """Its SceneGraph."""
    params: RobotParameters
    """The robot's parameter set."""
    sensor: object | None
    """The rendered camera (RgbdSensor), or None for an analytic-camera diagram."""
    renderer: EngineChoice | None = None
    """The engine rendering it and why, or None for an analytic-camera diagram."""
    recorder: object = None
    """The ImageRecorder of the rendered images, or None."""
    visualizer: object = None
    """The MeshcatVisualizer, or None."""
    robot: object = None
    """The robot's model instance in ``plant`` (which may hold the caller's models too)."""


def nominal_parameters(scenario: Scenario) -> RobotParameters:
    """The published set of the scenario's robot, or its file: what its controller knows."""
    return scenario.robot.description()


def robot_parameters(scenario: Scenario) -> RobotParameters:
    """The parameter set of the scenario's simulated robot, the true one.

    The published set or, with DH error sizes in ``kinematic_error``, a robot as built:
    the published DH table plus errors drawn with ``kinematic_error.dh_seed``.
    """
    params = nominal_parameters(scenario)
    error = getattr(scenario, "kinematic_error", None)
    if error is None or not (error.dh_length_sd_m > 0 or error.dh_angle_sd_deg > 0):
        return params
    sizes = DHErrorSizes(length=error.dh_length_sd_m, angle=math.radians(error.dh_angle_sd_deg))
    return perturb_dh(params, sizes, error.dh_seed)


def true_robot_model(scenario: Scenario) -> RobotModel:
    """The exact model of the simulated robot (what the analytic camera sees through)."""
    return RobotModel.build(robot_parameters(scenario))


def AddRobot(plant, scenario: Scenario):
    """Add the scenario's robot to an unfinalised plant; its model instance.

    The robot has the scenario's friction -- viscous as joint damping, Coulomb as the
    smooth model of ``vservo.systems.friction`` -- and its actuators keep their effort
    limits only when ``robot.torque_limits`` is on. The caller may add models of its own
    to the same plant (a table, a second robot) before finalising it.
    """
    params = robot_parameters(scenario)
    instance = add_robot(plant, params, viscous=scenario.robot.viscous_friction)
    if not scenario.robot.torque_limits:
        # The URDF's effort limits would clamp the actuation inside the plant.
        for index in range(plant.num_actuators()):   # (indices by instance need Finalize)
            actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(index))
            if actuator.model_instance() == instance:
                actuator.set_effort_limit(float("inf"))
    if scenario.robot.coulomb_friction and np.any(params.coulomb):
        add_coulomb_friction(plant, params.coulomb, scenario.robot.coulomb_velocity,
                             model_instance=instance)
    return instance


def AddScene(builder, scenario: Scenario, *, rendered: bool, meshcat=None,
             record_images: bool = False, plant=None, scene_graph=None,
             robot=None) -> Scene:
    """Add the scenario's robot (and, if ``rendered``, its camera) to ``builder``.

    Without ``plant``, a continuous MultibodyPlant and its SceneGraph holding the robot
    (:func:`AddRobot`), finalised. With ``plant`` (finalised) and its ``scene_graph``, the
    caller's, in which :func:`AddRobot` put the robot as the model instance ``robot``.
    With ``meshcat`` a MeshcatVisualizer shows (and can record) the scene; with
    ``record_images`` (rendered only) an ImageRecorder keeps the image of every vision
    instant.
    """
    params = robot_parameters(scenario)
    if plant is None:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        plant.set_name("plant")
        robot = AddRobot(plant, scenario)
        plant.Finalize()
    elif robot is None or not plant.is_finalized() or scene_graph is None:
        raise ValueError("a loop around your own plant needs it finalised, its scene_graph, "
                         "and the robot's model instance (robot = AddRobot(plant, scenario))")
    if plant.time_step() > 0:
        raise ValueError("vservo's robot is continuous (MultibodyPlant time_step 0): the loop "
                         "samples it itself at T_c")
    sensor = renderer = recorder = visualizer = None
    if rendered:
        renderer = add_renderer(scene_graph, scenario.simulation.renderer)
        sensor = add_rendered_camera(builder, scene_graph, scenario.camera)
        if record_images:
            recorder = builder.AddSystem(ImageRecorder(scenario.timing.T_v))
            recorder.set_name("image_recorder")
            builder.Connect(sensor.color_image_output_port(), recorder.image_input)
    if meshcat is not None:
        visualizer = AddReplayVisualizer(builder, scene_graph, meshcat,
                                         gravity=plant.gravity_field().gravity_vector())
    return Scene(plant=plant, scene_graph=scene_graph, params=params, sensor=sensor,
                 renderer=renderer, recorder=recorder, visualizer=visualizer, robot=robot)


def camera_imaging(scenario: Scenario) -> Imaging | None:
    """How the scenario's real camera images the marker, or None for CH eq. 8's pin-hole.

    Its lens (``camera.distortion``) and, with ``camera.centroid_bias``, the centroid of
    the marker's silhouette (a ball or a disc of the marker's diameter).
    """
    cam = scenario.camera
    if not (cam.has_distortion or cam.centroid_bias):
        return None
    params = robot_parameters(scenario)
    return Imaging(R_WC=tuple(map(tuple, cam.R_WC.tolist())), C=tuple(cam.C.tolist()),
                   intrinsics=(cam.fx, cam.fy, cam.cx, cam.cy),
                   distortion=BrownConrady.of(cam),
                   marker_radius=params.marker_diameter / 2 if cam.centroid_bias else 0.0,
                   marker_shape=params.marker_shape)


def lens_image(builder, scenario, sensor):
    """The rendered colour image as the scenario's lens forms it (the sensor's, pin-hole)."""
    image = sensor.color_image_output_port()
    if not scenario.camera.has_distortion:
        return image
    lens = builder.AddSystem(LensDistortion(scenario.camera, BrownConrady.of(scenario.camera)))
    lens.set_name("lens")
    builder.Connect(image, lens.image_input)
    return lens.image_output


def true_camera_element(scenario: Scenario) -> Element:
    """The analytic camera of the scenario's true camera and robot (``analytic_camera``).

    It measures what the real camera would (:func:`camera_imaging`): input ``state``,
    outputs ``feature``, ``visible``, ``depth``, ``position``
    (:func:`~vservo.systems.analytic_camera.camera_element`).
    """
    params = robot_parameters(scenario)
    return camera_element(true_robot_model(scenario), params.tool_frame,
                          ch_parameters_from_camera(scenario.camera),
                          (scenario.camera.width, scenario.camera.height),
                          camera_imaging(scenario), name="analytic_camera")


def analytic_camera(scenario: Scenario) -> ElementSystem:
    """The true camera (:func:`true_camera_element`) as a Drake block, ``analytic_camera``."""
    block = ElementSystem(true_camera_element(scenario), scenario.timing.T_c)
    block.set_name("analytic_camera")
    return block


def marker_image(scenario: Scenario):
    """``image(q)``: the feature (px) the true camera measures of the robot at rest at q."""
    kernel = true_camera_element(scenario).kernel(float)
    scratch = [model.context.Clone() for model in kernel.models]

    def image(q) -> np.ndarray:
        x = [float(v) for v in q] + [0.0] * len(q)
        return np.array(kernel.output(Instant(t=0.0, step=0), [], [x], scratch)[0], float)

    return image


def marker_search(scenario: Scenario) -> DiscSearch:
    """What the feature extractor takes for the marker in this scene's renders.

    The marker's expected area at the nearest and farthest depth of the scenario's
    ``marker_depth_range()``, widened to 60% below and 50% above, bounds the blob: a
    marker cut by the border or half occluded falls below it and counts as not visible.
    """
    params = robot_parameters(scenario)
    near, far = scenario.marker_depth_range()
    f = math.sqrt(scenario.camera.fx * scenario.camera.fy)
    area = [math.pi * (f * params.marker_diameter / (2 * z)) ** 2 for z in (far, near)]
    return DiscSearch(min_area_px=0.6 * area[0], max_area_px=1.5 * area[1],
                      min_circularity=0.85, threshold=RENDER_THRESHOLD, flatten=False)


def kelly_camera_parameters(scenario: KellyScenario, camera: CameraConfig | None = None,
                            lam: float = 0.008) -> KellyParameters:
    """Exact Kelly eq. 5 parameters of the scenario's camera, for the marker's plane."""
    params = robot_parameters(scenario)
    return kelly_parameters_from_camera(camera or scenario.camera, params.marker_offset, lam)


def projection_at_start(scenario: Scenario) -> np.ndarray:
    """The marker's analytic image at the scenario's initial configuration, at rest."""
    return marker_image(scenario)(initial_positions(scenario))


def fault_plan(scenario) -> FaultPlan:
    """The scenario's vision faults as a :class:`FaultPlan`."""
    f = scenario.faults
    return FaultPlan(occlusions=tuple(tuple(w) for w in f.occlusions),
                     dropped_frame_rate=f.dropped_frame_rate,
                     garbage=tuple((g.time_s, g.kind) for g in f.garbage_frames),
                     jitter_steps=f.latency_jitter_steps, seed=f.seed)


def noise_seed(scenario: Scenario) -> int | None:
    """The seed of a diagram's random sources: ``faults.seed`` when encoders or camera are noisy.

    (The calibration diagram seeds with ``calibration.seed``.)
    """
    noisy = scenario.faults.encoder_noise_rad > 0 or scenario.camera.feature_noise_px > 0
    return scenario.faults.seed if noisy else None


def initial_positions(scenario: Scenario) -> np.ndarray:
    """Initial joint positions of the scenario (rad)."""
    return np.radians(scenario.robot.q0_deg)
