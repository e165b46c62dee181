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
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    TrajectorySource,
)

from vservo.diagrams.handle import Holds, ServoDiagram, role_blocks
from vservo.diagrams.runner import RunLog, simulate
from vservo.diagrams.scenario import check_scenario
from vservo.diagrams.scenario_types import PumaCalibrationScenario, PumaHybridScenario
from vservo.diagrams.scene import (
    initial_positions,
    noise_seed,
    nominal_parameters,
    robot_parameters,
)
from vservo.diagrams.servo_loop import (
    AddServoLoop,
    LoopSetting,
    ServoLoop,
    export_loop_outputs,
)
from vservo.systems.calibration import CalibrationResult, calibrate, reprojection_rms
from vservo.systems.calibration_recorder import CalibrationRecorder
from vservo.systems.ch_projection import CHParameters, ch_parameters_from_camera
from vservo.systems.hybrid_control import HybridLaw
from vservo.systems.motion_plan import DwellPlan, plan_dwell_motion
from vservo.systems.named_ports import AddNamed
from vservo.systems.noise import AddGaussianNoise
from vservo.systems.robot_model import RobotModel
from vservo.systems.tool_ik import tool_ik
from vservo.systems.vision_sampling import AddSampleAndHold, held_block

__all__ = [
    "puma_controller_model",
    "ch_law",
    "AddPumaLoop",
    "puma_handle",
    "AddJointPlan",
    "calibration_targets",
    "calibration_plan",
    "MakePumaCalibrationDiagram",
    "CalibrationRun",
    "RunCalibration",
]

PumaScenario = PumaCalibrationScenario | PumaHybridScenario


def puma_controller_model(scenario: PumaScenario) -> RobotModel:
    """The controller's model of the PUMA: the published robot, with the model's errors.

    The published DH table (the true robot may be one as built), with the scenario's
    encoder offsets and joint-origin errors (link-length errors), CH §5.
    """
    error = scenario.kinematic_error
    return RobotModel.build(nominal_parameters(scenario),
                            joint_offsets=np.radians(error.joint_offsets_deg),
                            origin_offsets=error.joint_origin_offsets_m)


def ch_law(scenario: PumaHybridScenario, task, model: RobotModel) -> HybridLaw:
    """CH's hybrid law (eq. 16-18) of a scenario for a task, with the controller's ``model``.

    The task gives the calibration the controller uses and the orientation it holds.
    """
    hybrid = scenario.hybrid
    return HybridLaw(model, robot_parameters(scenario).tool_frame, task.camera,
                     float(hybrid.gain), float(hybrid.orientation_gain),
                     np.asarray(task.rotation, dtype=float), float(hybrid.damping))


def AddPumaLoop(builder, scenario: PumaScenario, discretisation: str, *, camera: str,
                sampling: str, camera_model=None, extractor=None, meshcat=None,
                record_images: bool = False) -> ServoLoop:
    """The PUMA's servo loop (:func:`AddServoLoop`) with the controller's kinematic error."""
    setting = LoopSetting(scenario=scenario, discretisation=discretisation,
                          model=puma_controller_model(scenario))
    return AddServoLoop(builder, setting, camera=camera, sampling=sampling,
                        camera_model=camera_model, extractor=extractor, meshcat=meshcat,
                        record_images=record_images)


def puma_handle(diagram, scenario: PumaScenario, loop: ServoLoop, *, camera: str,
                sampling: str, discretisation: str, holds: Holds, plan=None, task=None,
                random_seed=None, **roles) -> ServoDiagram:
    """The handle of a PUMA diagram: the loop's blocks and the scheme's own, by role."""
    blocks = role_blocks(holds=holds, inner_loop=loop.inner_loop, truth=loop.truth,
                         extractor=loop.extractor, camera_model=loop.camera_model, **roles)
    return ServoDiagram(
        diagram=diagram, scenario=scenario, camera=camera, sampling=sampling,
        discretisation=discretisation, plant=loop.scene.plant,
        scene_graph=loop.scene.scene_graph, params=robot_parameters(scenario),
        blocks=blocks, sensor=loop.scene.sensor, plan=plan, task=task,
        random_seed=random_seed, visualizer=loop.scene.visualizer,
        image_recorder=loop.scene.recorder, renderer=loop.scene.renderer)


def AddJointPlan(builder, plan: DwellPlan, T_c: float):
    """The plan's [qdot, qddot], sampled every control period: (source, hold's port)."""
    source = TrajectorySource(plan.trajectory.derivative(1), 1)
    wrapper = AddNamed(builder, source, "joint_plan", outputs={
        "desired": source.get_output_port()})
    hold = AddSampleAndHold(builder, wrapper.GetOutputPort("desired"), T_c,
                            name="joint_plan_hold", signal="desired")
    return source, hold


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


def MakePumaCalibrationDiagram(scenario: PumaScenario, *, camera: str | None = None,
                               camera_model=None, extractor=None, meshcat=None,
                               record_images: bool = False) -> ServoDiagram:
    """The calibration run of CH §3 as a diagram.

    The recorder reads the tool's position through the controller's model at the joint
    angles the encoders read, as the real procedure does. It (``calibration_recorder``)
    samples at the vision period, one control period after each image reaches the
    controller, during the second half of every dwell. With ``calibration.noise_px`` > 0,
    Gaussian noise from Drake's RandomSource is added to the measured coordinates it
    records. The handle's ``plan`` is the
    calibration motion, ``recorder`` the recorder.
    """
    check_scenario(scenario, PumaCalibrationScenario)
    camera = camera or scenario.simulation.camera
    timing, motion = scenario.timing, scenario.calibration
    builder = DiagramBuilder()
    loop = AddPumaLoop(builder, scenario, "held-velocity", camera=camera, sampling="multirate",
                       camera_model=camera_model, extractor=extractor, meshcat=meshcat,
                       record_images=record_images)
    model = loop.setting.model
    plan, _ = calibration_plan(scenario, model)
    source, desired = AddJointPlan(builder, plan, timing.T_c)
    builder.Connect(desired, loop.inner_loop.desired_input)
    windows = [(start + 0.5 * (end - start), end) for start, end in plan.dwells]
    recorder = builder.AddSystem(CalibrationRecorder(
        model, robot_parameters(scenario).tool_frame, windows, timing.T_v,
        (timing.latency_steps + 1) * timing.T_c))
    recorder.set_name("calibration_recorder")
    measured = loop.feature
    if motion.noise_px > 0:
        measured = AddGaussianNoise(builder, loop.feature, [motion.noise_px] * 2, timing.T_v,
                                    name="pixel_noise", signal="feature")
    builder.Connect(measured, recorder.feature_input)
    builder.Connect(loop.visible, recorder.visible_input)
    builder.Connect(loop.encoders, recorder.state_input)
    export_loop_outputs(builder, loop)
    builder.ExportOutput(desired, "desired")
    diagram = builder.Build()
    diagram.set_name(scenario.name or "puma-calibration")
    holds = dc.replace(loop.holds, plan=held_block(desired))
    return puma_handle(diagram, scenario, loop, camera=camera, sampling="multirate",
                       discretisation="held-velocity", holds=holds, plan_source=source,
                       recorder=recorder, plan=plan, random_seed=_calibration_seed(scenario))


def _calibration_seed(scenario: PumaScenario) -> int:
    """The calibration's noise seed: ``faults.seed`` with a noisy camera or encoders.

    Then a drawn ``faults.seed`` draws the calibration's noise too; without camera or
    encoder noise, ``calibration.seed`` (which also lays out the motion) seeds
    ``calibration.noise_px``.
    """
    seed = noise_seed(scenario)
    return scenario.calibration.seed if seed is None else seed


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
    handle: object = None
    """The calibration motion's diagram."""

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
                   progress: bool = False, description: str | None = None, meshcat=None,
                   record_images: bool = False, realtime_rate: float = 0.0) -> CalibrationRun:
    """Simulate the calibration motion and solve CH eq. 9-12 from what was recorded."""
    handle = MakePumaCalibrationDiagram(scenario, camera=camera, meshcat=meshcat,
                                        record_images=record_images)

    def finish(context):
        return handle.recorder.points(handle.context_of(handle.recorder, context))

    log = simulate(handle, handle.plan.duration, finish=finish, progress=progress,
                   description=description or scenario.name, realtime_rate=realtime_rate)
    truth = ch_parameters_from_camera(scenario.camera)
    if not log.completed:
        return CalibrationRun(result=None, truth=truth, points=None, log=log, handle=handle)
    P, IJ, _ = log.result
    return CalibrationRun(result=calibrate(P, IJ), truth=truth, points=(P, IJ), log=log,
                          handle=handle)
