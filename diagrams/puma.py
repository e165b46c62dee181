"""The PUMA 560 cell of Castaño & Hutchinson: the shared loop and the calibration (CH §3).

    joint plan or hybrid law --[qdot_d, qddot_d]--> inner loop (Kelly eq. 8-9, PUMA model)
    --tau--> PUMA 560 --> camera (rendered + extractor, or analytic) --> vision hold

The controller's model of the robot (its dynamics, for the inner loop, and its
kinematics, for every position it computes) carries the scenario's kinematic error; the
camera sees the true robot. The calibration motion visits tool positions spread
through the camera's view (a Latin hypercube in image coordinates and depth), planned by
inverse kinematics in the controller's model with the starting tool orientation held;
the recorder averages (P_m, I_m, J_m) over the settled half of each dwell.
"""

import dataclasses as dc

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Gain,
    RandomSource,
    TrajectorySource,
)

from vservo.diagrams.runner import RunLog, simulate
from vservo.diagrams.scenario_types import PumaCalibrationScenario, PumaHybridScenario
from vservo.diagrams.scene import (
    AddScene,
    Scene,
    analytic_camera,
    initial_positions,
    marker_search,
    robot_parameters,
)
from vservo.systems.calibration import CalibrationResult, calibrate, reprojection_rms
from vservo.systems.calibration_recorder import CalibrationRecorder
from vservo.systems.ch_projection import CHParameters, ch_parameters_from_camera
from vservo.systems.feature_extractor import FeatureExtractor
from vservo.systems.inner_loop import VelocityInnerLoop
from vservo.systems.motion_plan import DwellPlan, plan_dwell_motion
from vservo.systems.robot_model import RobotModel
from vservo.systems.tool_ik import tool_ik
from vservo.systems.vision_sampling import AddSampleAndHold, AddVisionLatency

__all__ = [
    "PumaLoop",
    "AddPumaLoop",
    "AddJointPlan",
    "export_loop_outputs",
    "controller_model",
    "calibration_targets",
    "calibration_plan",
    "MakePumaCalibrationDiagram",
    "CalibrationRun",
    "RunCalibration",
    "PUMA_OUTPUTS",
]

PumaScenario = PumaCalibrationScenario | PumaHybridScenario

PUMA_OUTPUTS = ("plant_state", "feature", "feature_true", "visible", "torque",
                "tool_position")
"""Output ports every PUMA diagram exports (the hybrid one adds its task and reference)."""


def controller_model(scenario: PumaScenario) -> RobotModel:
    """The controller's model of the PUMA: the published one with the kinematic error."""
    error = scenario.kinematic_error
    return RobotModel.build(robot_parameters(scenario),
                            joint_offsets=np.radians(error.joint_offsets_deg),
                            origin_offsets=error.joint_origin_offsets_m,
                            viscous=scenario.robot.viscous_friction)


@dc.dataclass
class PumaLoop:
    """The shared part of a PUMA diagram, as :func:`AddPumaLoop` built it."""

    scene: Scene
    """Robot, SceneGraph and (if rendered) camera."""
    inner_loop: object
    """The VelocityInnerLoop; connect the ``desired`` input."""
    encoders: object
    """Output port of the sampled [q, qdot] (the plant's state for a continuous loop)."""
    feature: object
    """Output port of the measured [I, J], held (and delayed) as the controller sees it."""
    visible: object
    """Output port of the marker's visibility (constant 1 for the analytic camera)."""
    truth: object
    """The analytic camera of the true robot (for logging)."""


def AddPumaLoop(builder, scenario: PumaScenario, model: RobotModel, *, camera: str,
                sampling: str) -> PumaLoop:
    """Add robot, camera, vision sampling and inner loop of a PUMA scenario to ``builder``."""
    if camera == "rendered" and sampling == "continuous":
        raise ValueError("a rendered camera takes images at the vision period: use "
                         "--sampling multirate, or --camera analytic for the continuous loop")
    timing, gains = scenario.timing, scenario.inner_loop
    scene = AddScene(builder, scenario, rendered=camera == "rendered")
    plant = scene.plant
    plant.SetDefaultPositions(initial_positions(scenario))
    state = plant.get_state_output_port()
    truth = builder.AddSystem(analytic_camera(scenario))
    builder.Connect(state, truth.state_input)
    multirate = sampling == "multirate"
    inner = builder.AddSystem(VelocityInnerLoop(model, gains.Kp, gains.Kv,
                                                timing.T_c if multirate else 0.0))
    inner.set_name("inner_loop")
    if multirate:
        encoders = AddSampleAndHold(builder, state, timing.T_c, name="encoders")
        if camera == "rendered":
            extractor = builder.AddSystem(FeatureExtractor(
                timing.T_v, marker_search(scenario), _projection_at_start(truth, plant)))
            extractor.set_name("feature_extractor")
            builder.Connect(scene.sensor.color_image_output_port(), extractor.image_input)
            sampled, visible = extractor.feature_output, extractor.visible_output
        else:
            sampled = AddSampleAndHold(builder, truth.feature_output, timing.T_v,
                                       name="vision_hold")
            visible = None
        feature = AddVisionLatency(builder, sampled, T_v=timing.T_v, T_c=timing.T_c,
                                   latency_steps=timing.latency_steps)
    else:
        encoders, feature, visible = state, truth.feature_output, None
    if visible is None:
        visible = builder.AddSystem(ConstantVectorSource([1.0])).get_output_port()
    builder.Connect(encoders, inner.state_input)
    builder.Connect(inner.torque_output, plant.get_actuation_input_port())
    return PumaLoop(scene=scene, inner_loop=inner, encoders=encoders, feature=feature,
                    visible=visible, truth=truth)


def _projection_at_start(truth, plant) -> np.ndarray:
    context = truth.CreateDefaultContext()
    q = plant.GetDefaultPositions()
    truth.state_input.FixValue(context, np.concatenate([q, np.zeros_like(q)]))
    return truth.feature_output.Eval(context).copy()


def export_loop_outputs(builder, loop: PumaLoop) -> None:
    """Export ``PUMA_OUTPUTS`` of a PUMA loop."""
    for name, port in (("plant_state", loop.scene.plant.get_state_output_port()),
                       ("feature", loop.feature), ("feature_true", loop.truth.feature_output),
                       ("visible", loop.visible), ("torque", loop.inner_loop.torque_output),
                       ("tool_position", loop.truth.position_output)):
        builder.ExportOutput(port, name)


def AddJointPlan(builder, plan: DwellPlan, T_c: float):
    """The plan's [qdot, qddot], sampled every control period; returns the output port."""
    source = builder.AddSystem(TrajectorySource(plan.trajectory.derivative(1), 1))
    source.set_name("joint_plan")
    return AddSampleAndHold(builder, source.get_output_port(), T_c, name="joint_plan_hold")


def calibration_targets(scenario: PumaScenario) -> np.ndarray:
    """World positions (N, 3) of the calibration motion, spread through the camera's view.

    A Latin hypercube (seeded by ``calibration.seed``) over the image, inside
    ``image_margin_px``, and over the depth range around ``distance_m``; visited in
    nearest-neighbour order from the start.
    """
    motion, cam = scenario.calibration, scenario.camera
    rng = np.random.default_rng(motion.seed)
    n = motion.points
    strata = (np.argsort(rng.random((3, n)), axis=1) + rng.random((3, n))) / n
    m = motion.image_margin_px
    u = m + strata[0] * (cam.width - 1 - 2 * m)
    v = m + strata[1] * (cam.height - 1 - 2 * m)
    z = motion.distance_m + (strata[2] - 0.5) * motion.depth_range_m
    p_C = np.column_stack([(u - cam.cx) / cam.fx * z, (v - cam.cy) / cam.fy * z, z])
    points = cam.C + p_C @ cam.R_WC.T
    order, left = [], list(range(n))
    here = cam.C + cam.R_WC[:, 2] * motion.distance_m
    while left:
        nearest = min(left, key=lambda i: np.linalg.norm(points[i] - here))
        order.append(nearest)
        left.remove(nearest)
        here = points[nearest]
    return points[order]


def calibration_plan(scenario: PumaScenario, model: RobotModel) -> tuple[DwellPlan, np.ndarray]:
    """The calibration motion: (plan, target positions), solved in the controller's model."""
    q0 = initial_positions(scenario)
    frame = robot_parameters(scenario).tool_frame
    rotation = model.pose(q0, frame).rotation()
    targets = calibration_targets(scenario)
    waypoints, q = [], q0
    for target in targets:
        q = tool_ik(model, frame, target, rotation, q)
        waypoints.append(q)
    motion = scenario.calibration
    return plan_dwell_motion(q0, waypoints, motion.move_s, motion.dwell_s), targets


def MakePumaCalibrationDiagram(scenario: PumaScenario, *, camera: str | None = None):
    """The calibration run of CH §3 as a diagram; returns (diagram, plan).

    The recorder (``calibration_recorder``) samples at the vision period, one control
    period after each image reaches the controller, during the second half of every
    dwell. With ``calibration.noise_px`` > 0, Gaussian noise from Drake's RandomSource
    is added to the measured coordinates it records.
    """
    camera = camera or scenario.simulation.camera
    timing, motion = scenario.timing, scenario.calibration
    builder = DiagramBuilder()
    model = controller_model(scenario)
    loop = AddPumaLoop(builder, scenario, model, camera=camera, sampling="multirate")
    plan, _ = calibration_plan(scenario, model)
    builder.Connect(AddJointPlan(builder, plan, timing.T_c), loop.inner_loop.desired_input)
    windows = [(start + 0.5 * (end - start), end) for start, end in plan.dwells]
    recorder = builder.AddSystem(CalibrationRecorder(
        model, robot_parameters(scenario).tool_frame, windows, timing.T_v,
        (timing.latency_steps + 1) * timing.T_c))
    recorder.set_name("calibration_recorder")
    measured = loop.feature
    if motion.noise_px > 0:
        noise = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, 2, timing.T_v))
        noise.set_name("pixel_noise")
        scale = builder.AddSystem(Gain(motion.noise_px, 2))
        adder = builder.AddSystem(Adder(2, 2))
        builder.Connect(noise.get_output_port(), scale.get_input_port())
        builder.Connect(loop.feature, adder.get_input_port(0))
        builder.Connect(scale.get_output_port(), adder.get_input_port(1))
        measured = adder.get_output_port()
    builder.Connect(measured, recorder.feature_input)
    builder.Connect(loop.visible, recorder.visible_input)
    builder.Connect(loop.scene.plant.get_state_output_port(), recorder.state_input)
    export_loop_outputs(builder, loop)
    diagram = builder.Build()
    diagram.set_name(scenario.name or "puma-calibration")
    return diagram, plan


@dc.dataclass
class CalibrationRun:
    """The outcome of :func:`RunCalibration`."""

    result: CalibrationResult | None
    """The estimate (None if the run stopped early)."""
    truth: CHParameters
    """The true camera's parameters."""
    points: tuple[np.ndarray, np.ndarray] | None
    """The recorded (P_m, [I_m, J_m]) means."""
    log: RunLog
    """The simulation log."""

    def errors(self) -> dict:
        """How far the estimate is from the truth.

        The camera-centre distance (m), the angle between true and estimated a (deg), and
        the reprojection RMS of the true camera on the recorded points (px).
        """
        est = self.result.params
        angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(est.a, self.truth.a)),
                                      est.a @ self.truth.a))
        P, IJ = self.points
        return {"camera_centre_m": float(np.linalg.norm(est.C - self.truth.C)),
                "a_angle_deg": float(angle),
                "true_camera_reprojection_rms_px": reprojection_rms(self.truth, P, IJ)}


def RunCalibration(scenario: PumaScenario, *, camera: str | None = None,
                   progress: bool = False, description: str | None = None) -> CalibrationRun:
    """Simulate the calibration motion and solve CH eq. 9-12 from what was recorded."""
    diagram, plan = MakePumaCalibrationDiagram(scenario, camera=camera)
    seed = scenario.calibration.seed

    def initialize(diagram, context):
        diagram.SetRandomContext(context, RandomGenerator(seed))

    def finish(diagram, context):
        recorder = diagram.GetSubsystemByName("calibration_recorder")
        return recorder.points(diagram.GetSubsystemContext(recorder, context))

    log = simulate(diagram, scenario.simulation.simulator, plan.duration,
                   log_period=scenario.simulation.log_period, initialize=initialize,
                   finish=finish, progress=progress, description=description or scenario.name)
    truth = ch_parameters_from_camera(scenario.camera)
    if not log.completed:
        return CalibrationRun(result=None, truth=truth, points=None, log=log)
    P, IJ, _ = log.result
    return CalibrationRun(result=calibrate(P, IJ), truth=truth, points=(P, IJ), log=log)
