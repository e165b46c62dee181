"""The two-loop direct visual servo of Kelly et al. as a Drake diagram (Kelly Fig. 1, §3).

    target --> outer loop (eq. 11-15) --qdot_d, qddot_d--> inner loop (eq. 8-9) --tau-->
    planar arm (friction, torque limits) --> camera --> vision hold --> outer

The loop is a list of elements (:func:`vservo.diagrams.kelly_loop.kelly_loop`); both
forms are built from it (:mod:`vservo.diagrams.loop_builder`): the reference diagram,
one block per element (what is drawn, linearised and lifted), and the fused form, the
whole loop in one block beside the robot (what runs fastest). Multirate (the real
loop): encoders and target sampled every T_c, the image every T_v (rendered and
measured by the feature extractor, or projected analytically), with an optional
latency of whole control periods; the outer loop is discretised ``held-feature`` or
``held-velocity``. Continuous: no holds, no delay, continuous integral -- the
idealisation the paper's eq. 13 is about (reference form only).

:func:`MakeServoDiagram` takes any outer law with the ports of
:mod:`vservo.diagrams.outer_loop` (Kelly's is :func:`kelly_law`) and builds either form;
:func:`MakeKellyDiagram` is that with Kelly's law, in the scenario's form.
"""

from vservo.diagrams.handle import ServoDiagram
from vservo.diagrams.kelly_loop import LOG_COLUMNS, kelly_loop
from vservo.diagrams.outer_loop import LAW_INPUTS, LAW_OUTPUTS
from vservo.diagrams.scenario import check_scenario
from vservo.diagrams.scenario_types import KellyScenario, TargetConfig
from vservo.diagrams.scene import kelly_camera_parameters, noise_seed
from vservo.diagrams.servo_diagram import MakeLoopDiagram
from vservo.diagrams.servo_loop import LoopSetting, as_element, users_vision
from vservo.systems.element import Element
from vservo.systems.kelly_camera import KellyParameters
from vservo.systems.kelly_outer_loop import kelly_law_element
from vservo.systems.robot_model import RobotModel
from vservo.systems.robots import load_parameters
from vservo.systems.target import (
    CircleTarget,
    StaticTarget,
    TargetTrajectory,
    expression_target,
    target_element,
)

__all__ = [
    "MakeServoDiagram",
    "MakeKellyDiagram",
    "kelly_law",
    "kelly_discretisation",
    "kelly_controller_model",
    "make_target",
    "controller_camera",
    "KELLY_OUTPUTS",
]

KELLY_OUTPUTS = LOG_COLUMNS
"""Output ports every Kelly diagram exports (the columns of its log)."""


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


def kelly_law(setting: LoopSetting) -> Element:
    """Kelly's outer law (eq. 11-15) for a loop: the scenario's gains and camera model."""
    control = setting.scenario.controller
    return kelly_law_element(controller_camera(setting.scenario),
                             [k.length for k in setting.model.params.links], control.K,
                             control.Gamma, control.law)


def MakeServoDiagram(scenario: KellyScenario, *, outer_loop=kelly_law,
                     camera: str | None = None, sampling: str | None = None,
                     camera_model=None, extractor=None, form: str = "reference",
                     meshcat=None, record_images: bool = False) -> ServoDiagram:
    """Build the servo loop of a ``kelly`` scenario around an outer law, in either form.

    Parameters
    ----------
    scenario : KellyScenario
        The scenario (validated here); its ``simulation.camera`` and
        ``simulation.sampling`` are the defaults of the options below.
    outer_loop : callable
        ``outer_loop(setting)`` returns the outer law: a system with inputs ``feature``,
        ``state``, ``target`` and output ``desired`` (:mod:`vservo.diagrams.outer_loop`),
        or an :class:`~vservo.systems.element.Element` named ``outer_loop`` with those
        ports. Default: Kelly's law of eq. 11-15.
    camera : {"rendered", "analytic"}, optional
        Rendered camera and feature extractor, or the analytic projection.
    sampling : {"multirate", "continuous"}, optional
        The real multi-rate loop or its continuous idealisation.
    camera_model, extractor : callable, optional
        Your own analytic camera or feature extractor
        (:mod:`vservo.diagrams.servo_loop`), made by ``factory(setting)``.
    form : {"reference", "fast"}
        One block per element, or the whole loop in one fused block. A loop the fused
        form cannot run (the continuous loop, a user's block with a state of its own)
        is built as the reference, and ``form_note`` says why.
    meshcat : Meshcat, optional
        Show the scene in Meshcat (live, or recorded for a replay).
    record_images : bool
        Keep the rendered images (for the camera's video).

    Returns
    -------
    ServoDiagram
        Its diagram is named after the scenario; its log has the columns
        ``KELLY_OUTPUTS``.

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
    law = as_element(outer_loop(setting), "outer_loop", LAW_INPUTS, LAW_OUTPUTS)
    measuring, found = users_vision(setting, camera_model, extractor)
    loop = kelly_loop(setting, law=law, target=target_element(make_target(scenario.target)),
                      sampling=sampling, camera=camera, camera_model=measuring,
                      extractor=found)
    return MakeLoopDiagram(scenario, loop, form=form, camera=camera, sampling=sampling,
                           discretisation=discretisation, name="kelly", meshcat=meshcat,
                           record_images=record_images, random_seed=noise_seed(scenario))


def MakeKellyDiagram(scenario: KellyScenario, *, camera: str | None = None,
                     sampling: str | None = None, form: str | None = None, meshcat=None,
                     record_images: bool = False) -> ServoDiagram:
    """The diagram of a ``kelly`` scenario with Kelly's law, in ``simulation.form``.

    Parameters
    ----------
    scenario : KellyScenario
        The scenario (validated here).
    camera, sampling : str, optional
        As for :func:`MakeServoDiagram`; the scenario's by default.
    form : {"fast", "reference"}, optional
        The fused form or the reference diagram; ``simulation.form`` by default
        (:func:`MakeServoDiagram` says which runs and why in ``form_note``).
    meshcat, record_images :
        As for :func:`MakeServoDiagram`.

    Returns
    -------
    ServoDiagram

    """
    check_scenario(scenario, KellyScenario)
    return MakeServoDiagram(scenario, camera=camera, sampling=sampling,
                            form=form or scenario.simulation.form, meshcat=meshcat,
                            record_images=record_images)
