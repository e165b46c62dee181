"""The typed handle every diagram factory returns: the Diagram and its blocks by role.

A :class:`ServoDiagram` is what a script, the runner, the analysis and the command line
hold on to. It names every block by what it does in the loop (the inner loop, the
outer law, the camera, each hold by what it samples), says how the loop is discretised,
and knows how to put a context of the diagram at the scenario's initial state or at an
equilibrium. Nothing in vservo looks a block up by its name.

Exported output ports (the columns of a run's log, :attr:`RunLog.signals`):

========================  ==========================================================
``plant_state``           [q, qdot] of the simulated robot (rad, rad/s)
``feature``               the image feature the controller sees: held, delayed (px)
``feature_true``          the true image of the marker now, analytic (px)
``visible``               1 when the last image showed the marker, else 0
``feature_age``           time since the last image that showed the marker (s)
``torque_commanded``      the inner loop's torque before the limits (N m)
``torque``                the torque the robot receives (N m)
``tool_position``         the marker's true world position (m)
``target``                Kelly: [u_d, v_d] and two derivatives (px, px/s, px/s^2);
                          CH: [s*, ds*/dt, d2s*/dt2], s* = [I*, J*, d_I*] (px, m)
``desired``               [qdot_d, qddot_d] into the inner loop (rad/s, rad/s^2)
``task``                  CH only: the measured s = [I, J, d_I] (px, m)
========================  ==========================================================
"""

import dataclasses as dc
import functools

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.primitives import ZeroOrderHold

__all__ = ["Equilibrium", "Holds", "ServoDiagram", "DISCRETISATIONS"]

DISCRETISATIONS = ("continuous", "held-feature", "held-velocity")
"""How an outer law meets the two rates: no sampling; the law every T_c on the held
image; the law once per image with its velocity held (qddot_d = 0)."""


@dc.dataclass(frozen=True)
class Equilibrium:
    """A rest point of a closed loop."""

    q: np.ndarray
    """Joint positions (rad)."""
    z: np.ndarray
    """Inner-loop integral state (rad)."""


@dc.dataclass
class Holds:
    """The zero-order holds of a multirate diagram, by what they sample (None if absent)."""

    encoders: object = None
    """[q, qdot] every T_c: what the inner loop (and a held-feature law) reads."""
    vision: object = None
    """The analytic feature every T_v, the last good one kept (a VisionHold; a rendered
    camera's extractor samples itself)."""
    latency: object = None
    """The image again when it reaches the controller, L control periods (plus jitter)
    later: an ImageArrival holding ``feature``."""
    target: object = None
    """The target every T_c (held-feature)."""
    image_state: object = None
    """[q, qdot] at each image's arrival (held-velocity): an ImageArrival holding
    ``state`` and ``target``."""
    image_target: object = None
    """The target at each image's arrival (held-velocity): the same ImageArrival."""
    plan: object = None
    """A joint plan's [qdot, qddot] every T_c."""
    phase: object = None
    """CH: the task's phase (0 open loop, 1 closed loop) every T_c."""

    def in_order(self) -> list:
        """The holds present (each once), every hold after the holds it samples from."""
        order = (self.encoders, self.vision, self.latency, self.target, self.image_state,
                 self.image_target, self.plan, self.phase)
        out = []
        for hold in order:
            if hold is not None and all(hold is not other for other in out):
                out.append(hold)
        return out


@dc.dataclass
class ServoDiagram:
    """A visual-servo diagram and its blocks by role.

    Build one with a factory (``MakeKellyDiagram``, ``MakeServoDiagram``,
    ``MakeHybridDiagram``, ``MakePumaCalibrationDiagram``); simulate it with
    :func:`vservo.diagrams.runner.simulate`; linearise or lift it with
    :mod:`vservo.analysis`. The exported output ports are listed in this module's
    docstring and in :attr:`outputs`.
    """

    diagram: object
    """The Drake Diagram, named after the scenario."""
    scenario: object
    """The (validated) scenario it was built from."""
    camera: str
    """``rendered`` or ``analytic``."""
    sampling: str
    """``multirate`` or ``continuous``."""
    discretisation: str
    """``continuous``, ``held-feature`` or ``held-velocity`` (see ``DISCRETISATIONS``)."""
    plant: object
    """The simulated robot, a continuous MultibodyPlant."""
    scene_graph: object
    """Its SceneGraph."""
    params: object
    """The simulated robot's parameter set."""
    inner_loop: object
    """The inverse-dynamics joint-velocity loop (Kelly eq. 8-9); None in the fast form."""
    truth: object
    """The analytic camera of the true robot (``feature_true``, ``tool_position``); None
    in the fast form."""
    holds: Holds
    """The zero-order holds, by what they sample (none in the fast form)."""
    outer_loop: object = None
    """The outer law (Kelly's, CH's hybrid law, or a user's); None for a joint plan."""
    target_source: object = None
    """The system producing the target (Kelly's desired feature, CH's ray reference)."""
    sensor: object = None
    """The rendered camera (RgbdSensor), or None."""
    extractor: object = None
    """The feature extractor on the rendered image, or None."""
    camera_model: object = None
    """The analytic camera that measures the feature, when it is not ``truth``."""
    phase_switch: object = None
    """CH: the switch from the open-loop plan to the hybrid law."""
    plan_source: object = None
    """A joint plan (calibration motion, open-loop move), or None."""
    recorder: object = None
    """CH calibration: the recorder of (P_m, I_m, J_m)."""
    plan: object = None
    """The joint plan itself (a DwellPlan), or None."""
    task: object = None
    """CH hybrid: the planned task (a HybridTask), or None."""
    guard: object = None
    """The CommandGuard between the outer law and the inner loop (held-velocity mask,
    stop when blind), or None for a joint plan."""
    random_seed: int | None = None
    """Seed of the diagram's random sources (pixel or encoder noise), None without any."""
    form: str = "reference"
    """``reference`` (one block per element) or ``fast`` (the controller in one block)."""
    form_note: str = ""
    """Why a run asked for the fast form got the reference one (empty otherwise)."""
    fast_loop: object = None
    """The fast form's controller block, or None."""
    derive: object = None
    """The fast form: ``derive(logged)`` turns the logs of its exported ports into the
    reference diagram's columns (the module docstring's table)."""
    visualizer: object = None
    """The MeshcatVisualizer showing the scene, or None."""
    image_recorder: object = None
    """The ImageRecorder of the rendered images (for the camera's video), or None."""
    renderer: object = None
    """The engine rendering the camera and why (an ``EngineChoice``), or None for the
    analytic camera."""
    logged: object = None
    """The runner's (diagram with loggers, loggers), built on first use and reused."""

    @property
    def ports(self) -> tuple[str, ...]:
        """Names of the diagram's exported output ports (what the runner logs)."""
        d = self.diagram
        return tuple(d.get_output_port(i).get_name() for i in range(d.num_output_ports()))

    @functools.cached_property
    def outputs(self) -> tuple[str, ...]:
        """Names of the logged signals (the columns of the log)."""
        if self.derive is None:
            return self.ports
        dummy = {name: np.zeros((1, self.diagram.GetOutputPort(name).size()))
                 for name in self.ports}
        return tuple(k for k in self.derive({"time": np.zeros(1), **dummy}) if k != "time")

    def signal(self, name: str, context) -> np.ndarray:
        """The current value of a logged signal, from the diagram's root ``context``."""
        return self.signals_now(context, [name])[name]

    def signals_now(self, context, names) -> dict:
        """The current values of logged signals (name -> value) from the root ``context``."""
        own = self.context_of(self.diagram, context)
        if self.derive is None:
            return {name: self.diagram.GetOutputPort(name).Eval(own) for name in names}
        row = {port: self.diagram.GetOutputPort(port).Eval(own)[np.newaxis, :]
               for port in self.ports}
        derived = self.derive({"time": np.array([own.get_time()]), **row})
        return {name: derived[name][0] for name in names}

    @property
    def initial_positions(self) -> np.ndarray:
        """The scenario's initial joint positions (rad)."""
        return np.radians(self.scenario.robot.q0_deg)

    @property
    def initial_velocities(self) -> np.ndarray:
        """The scenario's initial joint velocities (rad/s; zero when none are given)."""
        qdot0 = self.scenario.robot.qdot0_deg
        return np.radians(qdot0) if qdot0 else np.zeros(len(self.scenario.robot.q0_deg))

    def context_of(self, system, context):
        """The mutable context of one of the diagram's blocks, from the diagram's context.

        ``context`` may be the diagram's own context or the root context of a diagram
        that contains it (as the runner's logged one does).
        """
        return system.GetMyMutableContextFromRoot(context)

    def CreateDefaultContext(self):
        """A context of the diagram at the scenario's initial state, holds primed."""
        context = self.diagram.CreateDefaultContext()
        self.set_initial_state(context)
        return context

    def set_initial_state(self, context) -> None:
        """Seed the random sources; put ``context`` at q(0), qdot(0); prime the holds."""
        if self.random_seed is not None:
            self.diagram.SetRandomContext(self.context_of(self.diagram, context),
                                          RandomGenerator(self.random_seed))
        plant_context = self.context_of(self.plant, context)
        self.plant.SetPositions(plant_context, self.initial_positions)
        self.plant.SetVelocities(plant_context, self.initial_velocities)
        self.prime(context)

    def set_equilibrium(self, context, equilibrium: Equilibrium) -> None:
        """Put ``context`` at a rest point: arm at q*, still; integral at z*; primed."""
        plant_context = self.context_of(self.plant, context)
        self.plant.SetPositions(plant_context, equilibrium.q)
        self.plant.SetVelocities(plant_context, np.zeros_like(equilibrium.q))
        integral = self.inner_loop if self.fast_loop is None else self.fast_loop
        integral.set_z(self.context_of(integral, context), equilibrium.z)
        self.prime(context)

    def prime(self, context) -> None:
        """Give every hold the value it will sample at t = 0, as if at rest before it.

        Drake handles the discrete updates due at t = 0 at the start of the first step,
        after the publishes of the initial time; without this, loggers would record the
        holds' zero defaults at t = 0, and the integral's first update would add the
        velocity error of those defaults. The blocks' initialization events (the
        extractor measuring the first image, the encoders' first reading) run first,
        then the holds, each after those it samples.
        """
        self.diagram.ExecuteInitializationEvents(self.context_of(self.diagram, context))
        for hold in self.holds.in_order():
            own = self.context_of(hold, context)
            if isinstance(hold, ZeroOrderHold):
                hold.SetVectorState(own, hold.get_input_port().Eval(own))
            else:  # a vservo hold: its start again, now that its source has started
                hold.ExecuteInitializationEvents(own)
