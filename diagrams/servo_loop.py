"""The part every visual-servo diagram shares: robot, camera, vision sampling, inner loop.

    desired [qdot_d, qddot_d] --> inner loop (Kelly eq. 8-9, the controller's model)
    --tau--> [torque limits] --> robot --> camera (rendered + extractor, or analytic)
    --> vision hold (+ latency) --> feature, for the outer loop

Multirate: the encoders are sampled every T_c, the image every T_v, the inner loop's
integral is discrete. Continuous: no holds, the integral continuous. The outer loop
(Kelly's image law, CH's hybrid law, a joint plan) is the caller's.
"""

import dataclasses as dc

from pydrake.systems.primitives import Saturation

from vservo.diagrams.scenario_types import Scenario
from vservo.diagrams.scene import (
    AddAlwaysVisible,
    AddScene,
    AddVisionChain,
    Scene,
    analytic_camera,
    initial_positions,
)
from vservo.systems.inner_loop import VelocityInnerLoop
from vservo.systems.robot_model import RobotModel
from vservo.systems.vision_sampling import AddSampleAndHold

__all__ = ["ServoLoop", "AddServoLoop", "LOOP_OUTPUTS", "export_loop_outputs"]

LOOP_OUTPUTS = ("plant_state", "feature", "feature_true", "visible", "torque_commanded",
                "torque", "tool_position")
"""Output ports :func:`export_loop_outputs` exports."""


@dc.dataclass
class ServoLoop:
    """What :func:`AddServoLoop` built."""

    scene: Scene
    """Robot, SceneGraph and (if rendered) camera."""
    inner_loop: object
    """The VelocityInnerLoop; connect its ``desired`` input."""
    encoders: object
    """Output port of the sampled [q, qdot] (the plant's state for a continuous loop)."""
    feature: object
    """Output port of the measured feature, held and delayed as the controller sees it."""
    visible: object
    """Output port of the marker's visibility (constant 1 for the analytic camera)."""
    truth: object
    """The analytic camera of the true robot (for logging, and the analytic vision)."""
    torque: object
    """Output port of the torque applied to the robot (after the limits)."""


def AddServoLoop(builder, scenario: Scenario, model: RobotModel, *, camera: str,
                 sampling: str) -> ServoLoop:
    """Add robot, camera, vision sampling and inner loop of a scenario to ``builder``.

    Parameters
    ----------
    builder : DiagramBuilder
        Where to add the systems.
    scenario : Scenario
        Robot, camera, gains and periods.
    model : RobotModel
        The controller's model of the robot (for the inner loop's M, C, g).
    camera : {"rendered", "analytic"}
        Rendered camera and feature extractor, or the analytic projection.
    sampling : {"multirate", "continuous"}
        The real multi-rate loop or its continuous idealisation.

    Raises
    ------
    ValueError
        For a rendered camera in a continuous loop.

    """
    if camera not in ("rendered", "analytic"):
        raise ValueError(f"camera must be 'rendered' or 'analytic', got '{camera}'")
    if sampling not in ("multirate", "continuous"):
        raise ValueError(f"sampling must be 'multirate' or 'continuous', got '{sampling}'")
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
        feature, visible = AddVisionChain(builder, scenario, scene, truth)
    else:
        encoders, feature, visible = state, truth.feature_output, AddAlwaysVisible(builder)
    builder.Connect(encoders, inner.state_input)
    torque = inner.torque_output
    limits = scene.params.torque_limits
    if scenario.robot.torque_limits and all(limit < float("inf") for limit in limits):
        saturation = builder.AddSystem(Saturation(-limits, limits))
        saturation.set_name("torque_limits")
        builder.Connect(torque, saturation.get_input_port())
        torque = saturation.get_output_port()
    builder.Connect(torque, plant.get_actuation_input_port())
    return ServoLoop(scene=scene, inner_loop=inner, encoders=encoders, feature=feature,
                     visible=visible, truth=truth, torque=torque)


def export_loop_outputs(builder, loop: ServoLoop) -> None:
    """Export ``LOOP_OUTPUTS`` of a servo loop."""
    for name, port in (("plant_state", loop.scene.plant.get_state_output_port()),
                       ("feature", loop.feature), ("feature_true", loop.truth.feature_output),
                       ("visible", loop.visible),
                       ("torque_commanded", loop.inner_loop.torque_output),
                       ("torque", loop.torque), ("tool_position", loop.truth.position_output)):
        builder.ExportOutput(port, name)
