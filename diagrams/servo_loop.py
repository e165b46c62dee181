"""The part every visual-servo diagram shares: robot, camera, vision sampling, inner loop.

    desired [qdot_d, qddot_d] --> inner loop (Kelly eq. 8-9, the controller's model)
    --tau--> robot (its actuators' effort limits) --> camera (rendered + extractor, or analytic)
    --> vision hold (+ latency) --> feature, for the outer loop

Multirate: the encoders are sampled every T_c, the image every T_v, the inner loop's
integral is discrete. Continuous: no holds, the integral continuous. The outer loop
(Kelly's image law, CH's hybrid law, a user's law, a joint plan) is the caller's
(:mod:`vservo.diagrams.outer_loop`).

Two blocks of the vision chain can be the user's, each made by a factory that is given
the :class:`LoopSetting`:

* ``camera_model(setting)`` -- an analytic camera: input ``state`` ([q, qdot] of the
  simulated robot), output ``feature`` ([u, v], px). vservo samples it every T_v.
* ``extractor(setting)`` -- a feature extractor on the rendered image: input
  ``color_image`` (Drake ImageRgba8U), outputs ``feature`` (px) and ``visible`` (1 or
  0), sampling the image itself every T_v and holding its last good feature; and, if
  it can, ``feature_age`` (s since its last good image: without it the controllers
  never stop the arm for want of a feature).

The analytic camera's optional output ``visible`` (vservo's says whether the marker is
in front of the camera and inside the image) decides whether an image shows the marker;
the vision hold keeps the last good feature otherwise. The torque the log calls
applied is the plant's own net actuation, what the robot really receives.
"""

import dataclasses as dc

from pydrake.systems.primitives import ConstantVectorSource

from vservo.diagrams.handle import Holds
from vservo.diagrams.scenario_types import Scenario
from vservo.diagrams.scene import (
    AddScene,
    Scene,
    analytic_camera,
    fault_plan,
    initial_positions,
    lens_image,
    make_feature_extractor,
    nominal_parameters,
)
from vservo.systems.encoders import QuantisedEncoders, puma560_count_sizes
from vservo.systems.inner_loop import VelocityInnerLoop
from vservo.systems.named_ports import AddNamed
from vservo.systems.noise import AddGaussianNoise
from vservo.systems.robot_model import RobotModel
from vservo.systems.vision_hold import VisionHold
from vservo.systems.vision_sampling import AddImageArrival, AddSampleAndHold, held_block

__all__ = ["LoopSetting", "ServoLoop", "AddServoLoop", "LOOP_OUTPUTS", "export_loop_outputs",
           "require_ports", "role_name", "encoder_counts", "connect_fast_loop"]

LOOP_OUTPUTS = ("plant_state", "feature", "feature_true", "visible", "feature_age",
                "torque_commanded", "torque", "tool_position")
"""Output ports :func:`export_loop_outputs` exports."""


@dc.dataclass(frozen=True)
class LoopSetting:
    """What a block factory is told about the loop its block goes into."""

    scenario: Scenario
    """The scenario (validated)."""
    discretisation: str
    """``continuous``, ``held-feature`` or ``held-velocity``."""
    model: RobotModel
    """The controller's model of the robot (kinematics and dynamics)."""

    @property
    def T_c(self) -> float:
        """Control period (s)."""
        return self.scenario.timing.T_c

    @property
    def T_v(self) -> float:
        """Vision period (s)."""
        return self.scenario.timing.T_v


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
    """Output port of the marker's visibility."""
    feature_age: object
    """Output port of the time since the last image that showed the marker (s)."""
    truth: object
    """The analytic camera of the true robot (for logging, and the analytic vision)."""
    torque: object
    """Output port of the torque the robot applies (the plant's net actuation)."""
    holds: Holds
    """The holds added so far (encoders, vision, latency)."""
    extractor: object = None
    """The feature extractor (rendered camera), or None."""
    camera_model: object = None
    """The measuring analytic camera when it is not ``truth``, or None."""
    setting: LoopSetting | None = None
    """The setting the loop was built for."""


def AddServoLoop(builder, setting: LoopSetting, *, camera: str, sampling: str,
                 camera_model=None, extractor=None, meshcat=None,
                 record_images: bool = False) -> ServoLoop:
    """Add robot, camera, vision sampling and inner loop of a scenario to ``builder``.

    Parameters
    ----------
    builder : DiagramBuilder
        Where to add the systems.
    setting : LoopSetting
        The scenario, the discretisation and the controller's model.
    camera : {"rendered", "analytic"}
        Rendered camera and feature extractor, or the analytic projection.
    sampling : {"multirate", "continuous"}
        The real multi-rate loop or its continuous idealisation.
    camera_model : callable, optional
        ``camera_model(setting)`` returns the analytic camera that measures the feature
        (input ``state``, output ``feature``); default: the true camera.
    extractor : callable, optional
        ``extractor(setting)`` returns the feature extractor of the rendered image
        (input ``color_image``, outputs ``feature``, ``visible``); default: vservo's.
    meshcat : Meshcat, optional
        Show the scene in Meshcat (for a live view or a recorded replay).
    record_images : bool
        Keep the rendered image of every vision instant (for the camera's video).

    Raises
    ------
    ValueError
        For a rendered camera in a continuous loop, or a block without the ports of
        its contract.

    """
    if camera not in ("rendered", "analytic"):
        raise ValueError(f"camera must be 'rendered' or 'analytic', got '{camera}'")
    if sampling not in ("multirate", "continuous"):
        raise ValueError(f"sampling must be 'multirate' or 'continuous', got '{sampling}'")
    if camera == "rendered" and sampling == "continuous":
        raise ValueError("a rendered camera takes images at the vision period: use "
                         "--sampling multirate, or --camera analytic for the continuous loop")
    scenario = setting.scenario
    timing, gains = scenario.timing, scenario.inner_loop
    scene = AddScene(builder, scenario, rendered=camera == "rendered", meshcat=meshcat,
                     record_images=record_images)
    plant = scene.plant
    plant.SetDefaultPositions(initial_positions(scenario))
    state = plant.get_state_output_port()
    truth = builder.AddSystem(analytic_camera(scenario))
    builder.Connect(state, truth.state_input)
    multirate = sampling == "multirate"
    inner = builder.AddSystem(VelocityInnerLoop(setting.model, gains.Kp, gains.Kv,
                                                timing.T_c if multirate else 0.0))
    inner.set_name("inner_loop")
    holds = Holds()
    faults = fault_plan(scenario)
    measuring = None
    if camera_model is not None:
        measuring = builder.AddSystem(camera_model(setting))
        require_ports(measuring, "camera_model", ["state"], ["feature"])
        role_name(measuring, "camera_model")
        builder.Connect(state, measuring.GetInputPort("state"))
    measured = (measuring or truth).GetOutputPort("feature")
    in_view = _output_or(measuring, "visible", truth.visible_output)
    found = None
    if not multirate:
        _refuse_sampled_only(scenario)
        encoders, feature, visible = state, measured, in_view
        age = _constant(builder, 0.0, "no_feature_age", "feature_age")
    else:
        encoders = AddSampleAndHold(builder, _encoder_signal(builder, scenario, state),
                                    timing.T_c, name="encoders", signal="state")
        holds.encoders = held_block(encoders)
        if scene.sensor is not None:
            found = builder.AddSystem((extractor or make_feature_extractor)(setting))
            require_ports(found, "extractor", ["color_image"], ["feature", "visible"])
            role_name(found, "feature_extractor")
            builder.Connect(lens_image(builder, scenario, scene.sensor),
                            found.GetInputPort("color_image"))
            sampled = _feature_noise(builder, scenario, found.GetOutputPort("feature"))
            visible = found.GetOutputPort("visible")
            age = _output_or(found, "feature_age", None) or _constant(builder, 0.0,
                                                                      "feature_age_zero")
        else:
            hold = builder.AddSystem(VisionHold(timing.T_c, timing.steps_per_image, faults))
            hold.set_name("vision_hold")
            builder.Connect(_feature_noise(builder, scenario, measured), hold.feature_input)
            builder.Connect(in_view, hold.visible_input)
            holds.vision = hold
            sampled, visible, age = hold.feature_output, hold.visible_output, hold.age_output
        feature = sampled
        if timing.latency_steps:
            holds.latency, held = AddImageArrival(
                builder, {"feature": sampled}, T_c=timing.T_c,
                steps_per_image=timing.steps_per_image, latency_steps=timing.latency_steps,
                faults=faults, name="vision_latency")
            feature = held["feature"]
    builder.Connect(encoders, inner.state_input)
    # The torque limits are the plant's actuators' effort limits (robot.torque_limits).
    builder.Connect(inner.torque_output, plant.get_actuation_input_port())
    return ServoLoop(scene=scene, inner_loop=inner, encoders=encoders, feature=feature,
                     visible=visible, feature_age=age, truth=truth,
                     torque=plant.get_net_actuation_output_port(), holds=holds,
                     extractor=found, camera_model=measuring, setting=setting)


def _refuse_sampled_only(scenario) -> None:
    """Raise ValueError for a continuous loop asked for what only sampling has."""
    if scenario.camera.feature_noise_px > 0:
        raise ValueError("camera.feature_noise_px is a draw per image: the continuous loop "
                         "has no images (use the multirate loop, or set it to 0)")
    if scenario.faults.encoder_noise_rad > 0 or encoder_counts(scenario) is not None:
        raise ValueError("encoder noise and quantisation are of sampled encoders: the "
                         "continuous loop reads exact angles (use the multirate loop)")


def _feature_noise(builder, scenario, feature):
    """``feature`` with the camera's pixel noise (``camera.feature_noise_px``), if any."""
    sigma = scenario.camera.feature_noise_px
    if sigma <= 0:
        return feature
    return AddGaussianNoise(builder, feature, [sigma, sigma], scenario.timing.T_v,
                            name="feature_noise", signal="feature")


def _encoder_signal(builder, scenario, state):
    """The state the encoders read: the plant's, noisy and quantised if the scenario says.

    Gaussian noise on q (``faults.encoder_noise_rad``), then positions rounded to whole
    counts (``kinematic_error.encoder_count_scale``); the velocity passes through.
    """
    sigma = scenario.faults.encoder_noise_rad
    n = state.size() // 2
    if sigma > 0:
        state = AddGaussianNoise(builder, state, [sigma] * n + [0.0] * n, scenario.timing.T_c,
                                 name="encoder_noise", signal="state")
    counts = encoder_counts(scenario)
    if counts is None:
        return state
    encoders = builder.AddSystem(QuantisedEncoders(counts, 0.0))
    encoders.set_name("encoder_counts")
    builder.Connect(state, encoders.state_input)
    return encoders.measured_output


def encoder_counts(scenario):
    """The size of one encoder count per joint (rad), or None for exact encoders."""
    error = getattr(scenario, "kinematic_error", None)
    if error is None or error.encoder_count_scale <= 0:
        return None
    return error.encoder_count_scale * puma560_count_sizes(nominal_parameters(scenario))


def _output_or(system, name: str, default):
    """``system``'s output port ``name`` when it has one, else ``default``."""
    if system is not None:
        names = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
        if name in names:
            return system.GetOutputPort(name)
    return default


def _constant(builder, value: float, name: str, signal: str):
    """A constant scalar source with its port called ``signal``; returns the port."""
    source = ConstantVectorSource([value])
    return AddNamed(builder, source, name, outputs={signal: source.get_output_port()}
                    ).GetOutputPort(signal)


def role_name(system, default: str) -> None:
    """Give a user's block a role name unless it has a name of its own.

    A builder names an unnamed block after its class and address (``drake/...@0x..`` or
    ``module.Class@0x..``): that counts as no name.
    """
    name = system.get_name()
    if not name or name.startswith("drake/") or "@" in name:
        system.set_name(default)


def require_ports(system, role: str, inputs, outputs) -> None:
    """Raise ValueError unless ``system`` has the named ports of its role's contract."""
    have_in = {system.get_input_port(i).get_name() for i in range(system.num_input_ports())}
    have_out = {system.get_output_port(i).get_name()
                for i in range(system.num_output_ports())}
    missing = [f"input '{p}'" for p in inputs if p not in have_in]
    missing += [f"output '{p}'" for p in outputs if p not in have_out]
    if missing:
        raise ValueError(f"the {role} block '{system.get_name()}' lacks the port(s) "
                         f"{', '.join(missing)} of its contract")


def export_loop_outputs(builder, loop: ServoLoop) -> None:
    """Export ``LOOP_OUTPUTS`` of a servo loop."""
    for name, port in (("plant_state", loop.scene.plant.get_state_output_port()),
                       ("feature", loop.feature), ("feature_true", loop.truth.feature_output),
                       ("visible", loop.visible), ("feature_age", loop.feature_age),
                       ("torque_commanded", loop.inner_loop.torque_output),
                       ("torque", loop.torque), ("tool_position", loop.truth.position_output)):
        builder.ExportOutput(port, name)


def connect_fast_loop(builder, plant, loop) -> None:
    """Close a fast form's loop on the plant and export its ports.

    ``loop`` has the input ``plant_state`` and the outputs ``torque`` and
    ``controller_state`` (its whole state); the plant's applied torque is exported too.
    """
    builder.Connect(plant.get_state_output_port(), loop.GetInputPort("plant_state"))
    builder.Connect(loop.GetOutputPort("torque"), plant.get_actuation_input_port())
    for name, port in (("plant_state", plant.get_state_output_port()),
                       ("controller_state", loop.GetOutputPort("controller_state")),
                       ("torque_commanded", loop.GetOutputPort("torque")),
                       ("torque", plant.get_net_actuation_output_port())):
        builder.ExportOutput(port, name)
