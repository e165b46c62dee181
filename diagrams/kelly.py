"""The two-loop direct visual servo of Kelly et al. as a Drake diagram (Kelly Fig. 1, §3).

    target --> outer loop (eq. 11-15) --qdot_d, qddot_d--> inner loop (eq. 8-9) --tau-->
    planar arm (friction, torque limits) --> camera --> vision hold --> outer

Multirate (the real loop): encoders and target are sampled every T_c, the image every
T_v (rendered and measured by the feature extractor, or projected analytically), with
an optional latency of whole control periods; the inner loop's integral is discrete.
The outer loop is discretised ``held-feature`` (the law runs every T_c on the latest
image and the fresh q, qdot) or ``held-velocity`` (it runs when an image arrives, on
the state sampled then; its qdot_d is held and qddot_d is zero). Continuous: no holds,
no delay, continuous integral -- the idealisation the paper's eq. 13 is about.

:func:`MakeServoDiagram` takes any outer law with the ports of
:mod:`vservo.diagrams.outer_loop` (Kelly's is :func:`kelly_law`) and wires it the same
way; :func:`MakeKellyDiagram` is that with Kelly's law.
"""

from pydrake.systems.framework import DiagramBuilder

from vservo.diagrams.handle import Holds, ServoDiagram
from vservo.diagrams.outer_loop import AddOuterLoop
from vservo.diagrams.scenario import check_scenario
from vservo.diagrams.scenario_types import KellyScenario, TargetConfig
from vservo.diagrams.scene import (
    AddScene,
    fault_plan,
    initial_positions,
    kelly_camera_parameters,
    marker_search,
    noise_seed,
    projection_at_start,
    robot_parameters,
)
from vservo.diagrams.servo_loop import (
    LOOP_OUTPUTS,
    AddServoLoop,
    LoopSetting,
    connect_fast_loop,
    export_loop_outputs,
)
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.kelly_camera import KellyParameters, kelly_scale_matrix
from vservo.systems.kelly_fast_loop import KellyFastLoop, KellyLoopPlan
from vservo.systems.kelly_outer_loop import KellyOuterLoop
from vservo.systems.robot_model import RobotModel
from vservo.systems.robots import load_parameters
from vservo.systems.target import (
    CircleTarget,
    StaticTarget,
    TargetGenerator,
    TargetTrajectory,
    expression_target,
)

__all__ = [
    "MakeServoDiagram",
    "MakeKellyDiagram",
    "MakeFastKellyDiagram",
    "fast_form_refusal",
    "kelly_loop_plan",
    "kelly_law",
    "kelly_discretisation",
    "kelly_controller_model",
    "make_target",
    "controller_camera",
    "KELLY_OUTPUTS",
]

KELLY_OUTPUTS = (*LOOP_OUTPUTS, "target", "desired")
"""Output ports every Kelly diagram exports."""


def make_target(config: TargetConfig) -> TargetTrajectory:
    """The desired-feature trajectory a scenario's ``target`` section describes."""
    if config.kind == "circle":
        return CircleTarget(config.center_px, config.radius_px, config.omega)
    if config.kind == "static":
        return StaticTarget(config.center_px)
    return expression_target(config.u, config.v)


def controller_camera(scenario: KellyScenario) -> KellyParameters:
    """The controller's camera model: the exact one, with the scenario's deliberate error."""
    error = scenario.controller.camera_error
    return kelly_camera_parameters(scenario).with_error(
        error.theta_deg, error.alpha_scale, error.depth_scale)


def kelly_controller_model(scenario: KellyScenario) -> RobotModel:
    """The controller's model of M, C, g and the kinematics: ``controller.model_preset``."""
    preset = scenario.controller.model_preset or scenario.robot.preset or None
    return RobotModel.build(load_parameters(scenario.robot.model, preset))


def kelly_discretisation(scenario: KellyScenario, sampling: str) -> str:
    """The outer loop's discretisation: ``continuous`` or the scenario's ``outer_loop``."""
    return "continuous" if sampling == "continuous" else scenario.controller.outer_loop


def kelly_law(setting: LoopSetting) -> KellyOuterLoop:
    """Kelly's outer law (eq. 11-15) for a loop: the scenario's gains and camera model."""
    control = setting.scenario.controller
    return KellyOuterLoop(controller_camera(setting.scenario),
                          [k.length for k in setting.model.params.links], control.K,
                          control.Gamma, control.law)


def MakeServoDiagram(scenario: KellyScenario, *, outer_loop=kelly_law,
                     camera: str | None = None, sampling: str | None = None,
                     camera_model=None, extractor=None, meshcat=None,
                     record_images: bool = False) -> ServoDiagram:
    """Build the servo loop of a ``kelly`` scenario around an outer law.

    Parameters
    ----------
    scenario : KellyScenario
        The scenario (validated here); its ``simulation.camera`` and
        ``simulation.sampling`` are the defaults of the options below.
    outer_loop : callable
        ``outer_loop(setting)`` returns the outer law, a system with inputs ``feature``,
        ``state``, ``target`` and output ``desired`` (:mod:`vservo.diagrams.outer_loop`);
        it is wired for the discretisation ``setting.discretisation``. Default: Kelly's
        law of eq. 11-15.
    camera : {"rendered", "analytic"}, optional
        Rendered camera and feature extractor, or the analytic projection.
    sampling : {"multirate", "continuous"}, optional
        The real multi-rate loop or its continuous idealisation.
    camera_model, extractor : callable, optional
        Your own analytic camera or feature extractor
        (:mod:`vservo.diagrams.servo_loop`).
    meshcat : Meshcat, optional
        Show the scene in Meshcat (live, or recorded for a replay).
    record_images : bool
        Keep the rendered images (for the camera's video).

    Returns
    -------
    ServoDiagram
        Its diagram is named after the scenario and exports ``KELLY_OUTPUTS``.

    Examples
    --------
    >>> from vservo.diagrams.scenario import load_scenario
    >>> loop = MakeServoDiagram(load_scenario("kelly-static"), camera="analytic")
    >>> loop.discretisation, loop.outer_loop.get_name()
    ('held-feature', 'outer_loop')

    """
    check_scenario(scenario, KellyScenario)
    camera = camera or scenario.simulation.camera
    sampling = sampling or scenario.simulation.sampling
    discretisation = kelly_discretisation(scenario, sampling)
    setting = LoopSetting(scenario=scenario, discretisation=discretisation,
                          model=kelly_controller_model(scenario))
    builder = DiagramBuilder()
    loop = AddServoLoop(builder, setting, camera=camera, sampling=sampling,
                        camera_model=camera_model, extractor=extractor, meshcat=meshcat,
                        record_images=record_images)
    target = builder.AddSystem(TargetGenerator(make_target(scenario.target)))
    target.set_name("target")
    wiring = AddOuterLoop(builder, loop, outer_loop(setting), target.target_output,
                          discretisation, scenario.timing,
                          scenario.faults.feature_timeout_s, fault_plan(scenario))
    builder.Connect(wiring.desired, loop.inner_loop.desired_input)
    export_loop_outputs(builder, loop)
    builder.ExportOutput(target.target_output, "target")
    builder.ExportOutput(wiring.desired, "desired")
    diagram = builder.Build()
    diagram.set_name(scenario.name or "kelly")
    holds = loop.holds
    holds.target, holds.image_state = wiring.holds.target, wiring.holds.image_state
    holds.image_target = wiring.holds.image_target
    return ServoDiagram(
        diagram=diagram, scenario=scenario, camera=camera, sampling=sampling,
        discretisation=discretisation, plant=loop.scene.plant,
        scene_graph=loop.scene.scene_graph, params=robot_parameters(scenario),
        inner_loop=loop.inner_loop, truth=loop.truth, holds=holds, outer_loop=wiring.law,
        target_source=target, sensor=loop.scene.sensor, extractor=loop.extractor,
        camera_model=loop.camera_model, guard=wiring.guard,
        random_seed=noise_seed(scenario), visualizer=loop.scene.visualizer,
        image_recorder=loop.scene.recorder, renderer=loop.scene.renderer)


def MakeKellyDiagram(scenario: KellyScenario, *, camera: str | None = None,
                     sampling: str | None = None, form: str | None = None, meshcat=None,
                     record_images: bool = False) -> ServoDiagram:
    """The diagram of a ``kelly`` scenario with Kelly's law.

    Parameters
    ----------
    scenario : KellyScenario
        The scenario (validated here).
    camera, sampling : str, optional
        As for :func:`MakeServoDiagram`; the scenario's by default.
    form : {"fast", "reference"}, optional
        The fast form (the controller in one block, :mod:`vservo.systems.kelly_fast_loop`)
        or the reference diagram (one block per element, :func:`MakeServoDiagram`);
        ``simulation.form`` by default. The fast form exists for the analytic camera,
        multirate, without encoder noise; otherwise the reference is built and its
        ``form_note`` says why.
    meshcat, record_images :
        As for :func:`MakeServoDiagram`.

    Returns
    -------
    ServoDiagram

    """
    check_scenario(scenario, KellyScenario)
    camera = camera or scenario.simulation.camera
    sampling = sampling or scenario.simulation.sampling
    if (form or scenario.simulation.form) == "fast":
        why = fast_form_refusal(scenario, camera, sampling)
        if why is None:
            return MakeFastKellyDiagram(scenario, camera=camera, meshcat=meshcat,
                                        record_images=record_images)
        handle = MakeServoDiagram(scenario, camera=camera, sampling=sampling, meshcat=meshcat,
                                  record_images=record_images)
        handle.form_note = f"reference form: {why}"
        return handle
    return MakeServoDiagram(scenario, camera=camera, sampling=sampling, meshcat=meshcat,
                            record_images=record_images)


def fast_form_refusal(scenario: KellyScenario, camera: str, sampling: str) -> str | None:
    """Why the fast form cannot run this loop, or None when it can."""
    if sampling != "multirate":
        return "the fast form is of the multirate loop"
    if scenario.faults.encoder_noise_rad > 0:
        return "the fast form has no encoder noise"
    cam = scenario.camera
    if cam.has_distortion or cam.feature_noise_px > 0 or cam.centroid_bias:
        return "the fast form's camera is a noiseless pin-hole (no distortion, noise or bias)"
    return None


def kelly_loop_plan(scenario: KellyScenario, camera: str = "analytic") -> KellyLoopPlan:
    """The constants of the fast form of a scenario's loop (its camera, as given)."""
    control, gains, timing = scenario.controller, scenario.inner_loop, scenario.timing
    truth = robot_parameters(scenario)
    return KellyLoopPlan(
        T_c=timing.T_c, steps_per_image=timing.steps_per_image,
        latency=timing.latency_steps, held_velocity=control.outer_loop == "held-velocity",
        S=tuple(map(tuple, kelly_scale_matrix(controller_camera(scenario)).tolist())),
        controller=kelly_controller_model(scenario).params, truth=truth,
        camera=ch_parameters_from_camera(scenario.camera),
        image_size=(scenario.camera.width, scenario.camera.height),
        marker_offset=truth.marker_offset, K=tuple(control.K),
        Gamma=tuple(control.Gamma) if control.Gamma else (0.0, 0.0), law=control.law,
        Kp=tuple(gains.Kp), Kv=tuple(gains.Kv),
        target=make_target(scenario.target), faults=fault_plan(scenario),
        timeout=scenario.faults.feature_timeout_s,
        search=marker_search(scenario) if camera == "rendered" else None,
        initial_feature=tuple(projection_at_start(scenario)))


def MakeFastKellyDiagram(scenario: KellyScenario, *, camera: str = "analytic", meshcat=None,
                         record_images: bool = False) -> ServoDiagram:
    """The fast form of a ``kelly`` scenario's multirate loop.

    The simulated arm (a MultibodyPlant, with its friction and torque limits), the
    rendered camera if ``camera`` is ``rendered``, and one block for the controller
    (:class:`~vservo.systems.kelly_fast_loop.KellyFastLoop`).
    It exports ``plant_state``, ``controller_state`` (the block's state),
    ``torque_commanded`` and ``torque`` (the plant's applied torque); the handle's
    ``derive`` turns their logs into the reference diagram's columns.
    """
    check_scenario(scenario, KellyScenario)
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario, rendered=camera == "rendered", meshcat=meshcat,
                     record_images=record_images)
    plant = scene.plant
    plant.SetDefaultPositions(initial_positions(scenario))
    loop = builder.AddSystem(KellyFastLoop(kelly_loop_plan(scenario, camera)))
    loop.set_name("kelly_fast_loop")
    if scene.sensor is not None:
        builder.Connect(scene.sensor.color_image_output_port(), loop.image_input)
    connect_fast_loop(builder, plant, loop)
    diagram = builder.Build()
    diagram.set_name(scenario.name or "kelly")
    return ServoDiagram(
        diagram=diagram, scenario=scenario, camera=camera, sampling="multirate",
        discretisation=scenario.controller.outer_loop, plant=plant,
        scene_graph=scene.scene_graph, params=robot_parameters(scenario), inner_loop=None,
        truth=None, holds=Holds(), sensor=scene.sensor, form="fast", fast_loop=loop,
        derive=loop.log_columns, visualizer=scene.visualizer, image_recorder=scene.recorder,
        renderer=scene.renderer)
