"""The PUMA 560 cell of Castaño & Hutchinson and its calibration (CH §3).

    joint plan or hybrid law --[qdot_d, qddot_d]--> servo loop (inner loop on the PUMA
    model, rendered or analytic camera; :mod:`vservo.diagrams.servo_loop`)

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
    Gain,
    RandomSource,
    TrajectorySource,
)

from vservo.diagrams.runner import RunLog, simulate
from vservo.diagrams.scenario_types import PumaCalibrationScenario, PumaHybridScenario
from vservo.diagrams.scene import (
    controller_model,
    initial_positions,
    robot_parameters,
    set_initial_velocities,
)
from vservo.diagrams.servo_loop import AddServoLoop, export_loop_outputs
from vservo.systems.calibration import CalibrationResult, calibrate, reprojection_rms
from vservo.systems.calibration_recorder import CalibrationRecorder
from vservo.systems.ch_projection import CHParameters, ch_parameters_from_camera
from vservo.systems.motion_plan import DwellPlan, plan_dwell_motion
from vservo.systems.robot_model import RobotModel
from vservo.systems.tool_ik import tool_ik
from vservo.systems.vision_sampling import AddSampleAndHold

__all__ = [
    "AddJointPlan",
    "calibration_targets",
    "calibration_plan",
    "MakePumaCalibrationDiagram",
    "CalibrationRun",
    "RunCalibration",
]

PumaScenario = PumaCalibrationScenario | PumaHybridScenario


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
    loop = AddServoLoop(builder, scenario, model, camera=camera, sampling="multirate")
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
        set_initial_velocities(scenario, diagram, context)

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
