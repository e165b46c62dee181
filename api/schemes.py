"""The kit a scheme of your own is written with: one module, every part it needs.

A scheme is a :class:`Scheme` whose :meth:`~Scheme.loop` puts a loop together from
vservo's shared parts, made known by :func:`register_scheme`; its scenarios then load
from YAML, run, are analysed, swept, reported and drawn as the papers' are. Everything
such a scheme uses is here:

* the interface: :class:`Scheme`, :class:`SchemeRun`, :func:`register_scheme`,
  :func:`scheme_for`, :class:`Equilibrium`;
* the scenario's sections and their checks: :class:`RobotConfig`, :class:`CameraConfig`,
  :class:`InnerLoopGains`, :class:`TimingConfig`, :class:`SimulationConfig`,
  :class:`FaultConfig`, :func:`within`, :data:`ANY`, :data:`POSITIVE`,
  :data:`NON_NEGATIVE`, :func:`check_fields`;
* the set-up a scenario resolves to: :class:`Setup`, :func:`resolve`;
* the loop's parts: :class:`LoopSetting`, :class:`LoopParts`, :func:`sensing` (camera,
  encoders, vision sampling), :func:`add_outer_law` (a law, its holds and the guard),
  :func:`add_inner_loop` (Kelly eq. 8-9), :func:`add_pixel_noise`, a target
  (:class:`StaticTarget`, :class:`CircleTarget`, :func:`target_element`);
* elements of your own: :class:`Element`, :class:`Port`, :class:`FunctionKernel`,
  :class:`Kernel`, :class:`Instant`, and :class:`Loop`;
* the diagram of a loop: :func:`MakeLoopDiagram`, :func:`AddLoop`;
* the camera model: :func:`ch_project`, :func:`ch_parameters_from_camera`,
  :func:`image_jacobian` (the general image Jacobian of a marker frame).

``tests/pendulum_scheme.py`` is a whole scheme written with this module alone.
"""

from vservo.analysis.schemes import Scheme, SchemeRun, register_scheme, scheme_for
from vservo.diagrams.handle import Equilibrium
from vservo.diagrams.outer_loop import add_outer_law
from vservo.diagrams.resolve import Setup, resolve
from vservo.diagrams.scenario_types import (
    FaultConfig,
    InnerLoopGains,
    RobotConfig,
    SimulationConfig,
    TimingConfig,
)
from vservo.diagrams.servo_diagram import AddLoop, MakeLoopDiagram
from vservo.diagrams.servo_loop import (
    LoopParts,
    LoopSetting,
    add_inner_loop,
    add_pixel_noise,
    sensing,
)
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project
from vservo.systems.element import Element, FunctionKernel, Instant, Kernel, Port
from vservo.systems.fields import ANY, NON_NEGATIVE, POSITIVE, check_fields, within
from vservo.systems.image_jacobian import image_jacobian
from vservo.systems.loop import Loop
from vservo.systems.target import CircleTarget, StaticTarget, target_element

__all__ = [
    "Scheme",
    "SchemeRun",
    "register_scheme",
    "scheme_for",
    "Equilibrium",
    "RobotConfig",
    "CameraConfig",
    "InnerLoopGains",
    "TimingConfig",
    "SimulationConfig",
    "FaultConfig",
    "within",
    "ANY",
    "POSITIVE",
    "NON_NEGATIVE",
    "check_fields",
    "Setup",
    "resolve",
    "LoopSetting",
    "LoopParts",
    "sensing",
    "add_outer_law",
    "add_inner_loop",
    "add_pixel_noise",
    "StaticTarget",
    "CircleTarget",
    "target_element",
    "Element",
    "Port",
    "FunctionKernel",
    "Kernel",
    "Instant",
    "Loop",
    "MakeLoopDiagram",
    "AddLoop",
    "ch_project",
    "ch_parameters_from_camera",
    "image_jacobian",
]
