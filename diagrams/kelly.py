"""The two-loop direct visual servo of Kelly et al. as a Drake diagram (Kelly Fig. 1, §3).

    target --> outer loop (eq. 11-15) --qdot_d, qddot_d--> inner loop (eq. 8-9) --tau-->
    [saturation] --> planar arm (with its friction) --> camera --> vision hold --> outer

Multirate (the real loop): encoders and target are sampled every T_c, the image every
T_v (rendered and measured by the feature extractor, or projected analytically), with
an optional latency of whole control periods; the inner loop's integral is discrete.
The outer loop is discretised ``held-feature`` (the law runs every T_c on the latest
image and the fresh q, qdot) or ``held-velocity`` (it runs when an image arrives, on
the state sampled then; its qdot_d is held and qddot_d is zero). Continuous: no holds,
no delay, continuous integral -- the idealisation the paper's eq. 13 is about.
"""

from pydrake.systems.framework import DiagramBuilder

from vservo.diagrams.runner import RunLog, simulate
from vservo.diagrams.scenario_types import KellyScenario, TargetConfig
from vservo.diagrams.scene import (
    controller_model,
    kelly_camera_parameters,
    set_initial_velocities,
)
from vservo.diagrams.servo_loop import LOOP_OUTPUTS, AddServoLoop, export_loop_outputs
from vservo.systems.kelly_camera import KellyParameters
from vservo.systems.kelly_outer_loop import KellyOuterLoop
from vservo.systems.target import (
    CircleTarget,
    StaticTarget,
    TargetGenerator,
    TargetTrajectory,
    expression_target,
)
from vservo.systems.vision_sampling import AddSampleAndHold

__all__ = [
    "MakeKellyDiagram",
    "RunKelly",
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


def MakeKellyDiagram(scenario: KellyScenario, *, camera: str | None = None,
                     sampling: str | None = None):
    """Build the diagram of a ``kelly`` scenario.

    Parameters
    ----------
    scenario : KellyScenario
        The scenario; its ``simulation.camera`` and ``simulation.sampling`` are the
        defaults of the two options below.
    camera : {"rendered", "analytic"}, optional
        Rendered camera and feature extractor, or the analytic projection.
    sampling : {"multirate", "continuous"}, optional
        The real multi-rate loop or its continuous idealisation.

    Returns
    -------
    Diagram
        Named after the scenario, exporting ``KELLY_OUTPUTS``.

    """
    camera = camera or scenario.simulation.camera
    sampling = sampling or scenario.simulation.sampling
    timing, control = scenario.timing, scenario.controller
    held_velocity = sampling == "multirate" and control.outer_loop == "held-velocity"
    builder = DiagramBuilder()
    model = controller_model(scenario)
    loop = AddServoLoop(builder, scenario, model, camera=camera, sampling=sampling)
    state = loop.scene.plant.get_state_output_port()
    target = builder.AddSystem(TargetGenerator(make_target(scenario.target)))
    target.set_name("target")
    outer = builder.AddSystem(KellyOuterLoop(
        controller_camera(scenario), [k.length for k in model.params.links], control.K,
        control.Gamma, control.law, feedforward_acceleration=not held_velocity))
    outer.set_name("outer_loop")
    if sampling == "continuous":
        outer_state, outer_target = state, target.target_output
    elif held_velocity:
        offset = timing.latency_steps * timing.T_c
        outer_state = AddSampleAndHold(builder, state, timing.T_v, offset=offset,
                                       name="image_time_state")
        outer_target = AddSampleAndHold(builder, target.target_output, timing.T_v,
                                        offset=offset, name="image_time_target")
    else:
        outer_state = loop.encoders
        outer_target = AddSampleAndHold(builder, target.target_output, timing.T_c,
                                        name="target_hold")
    builder.Connect(loop.feature, outer.feature_input)
    builder.Connect(outer_state, outer.state_input)
    builder.Connect(outer_target, outer.target_input)
    builder.Connect(outer.desired_output, loop.inner_loop.desired_input)
    export_loop_outputs(builder, loop)
    builder.ExportOutput(target.target_output, "target")
    builder.ExportOutput(outer.desired_output, "desired")
    diagram = builder.Build()
    diagram.set_name(scenario.name or "kelly")
    return diagram


def RunKelly(scenario: KellyScenario, *, camera: str | None = None,
             sampling: str | None = None, duration: float | None = None,
             progress: bool = False) -> RunLog:
    """Build and simulate a ``kelly`` scenario; return its log (see :func:`simulate`)."""
    diagram = MakeKellyDiagram(scenario, camera=camera, sampling=sampling)
    return simulate(diagram, scenario.simulation.simulator,
                    scenario.simulation.duration if duration is None else duration,
                    log_period=scenario.simulation.log_period,
                    initialize=lambda d, c: set_initial_velocities(scenario, d, c),
                    progress=progress, description=scenario.name)
