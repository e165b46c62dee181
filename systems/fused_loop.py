"""The fused form of a loop: every element in one block, run at each control instant.

In pydrake a simulated step costs mostly the number of Python blocks that run in it, so
the fused form runs the whole loop -- the same elements, the same kernels -- in one
discrete block beside the robot. At each control instant it does what Drake's events do
in the reference diagram (:class:`~vservo.systems.loop.LoopProgram`): every element is
updated from the values before the instant; then the kept signals (:meth:`Loop.kept`)
and the actuation are computed from the fresh state and kept in the block's state, so
that no Python runs between two instants (the robot and the loggers read state output
ports) and the next instant does not compute them again.

Its state is laid out from the elements' labels (:meth:`Loop.layout`), so the map to the
reference diagram's state follows from the element list too.
"""

import sys

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.compiled_step import compiled_step
from vservo.systems.element import Instant
from vservo.systems.image_arrival import control_step
from vservo.systems.loop import Loop
from vservo.systems.scalars import documented_template, to_float

__all__ = ["FusedLoop", "FusedLoop_", "COMPILED"]

COMPILED = "its step compiled (numba)"
"""A fused block's ``compiled_note`` when its step runs compiled."""


# its module named, not found from the call stack (inspect.stack: a second per import)
@TemplateSystem.define("FusedLoop_", scope=sys.modules[__name__])
def FusedLoop_(T):
    """Scalar-generic fused loop; see :class:`FusedLoop`."""

    class Impl(LeafSystem_[T]):
        """A whole loop of elements in one block (the fused form).

        .. pydrake_system::

            name: FusedLoop
            input_ports:
            - plant_state (and any other robot port the loop reads, plant_NAME)
            - (the loop's inputs, by name)
            output_ports:
            - actuation
            - controller_state

        ``actuation`` is the loop's command to the robot (the torque); ``controller_state``
        the block's whole state (:meth:`Loop.labels`).
        """

        def _construct(self, loop: Loop, compiled: bool = False, converter=None):
            """Build the fused block of ``loop`` (a :class:`~vservo.systems.loop.Loop`).

            With ``compiled``, its update at a control instant runs compiled
            (:mod:`~vservo.systems.compiled_step`) where it can, in float;
            :attr:`compiled_note` says whether it does, and why not.
            """
            LeafSystem_[T].__init__(self, converter)
            why = loop.fused_refusal()
            if why is not None:
                raise ValueError(why)
            only = [f"{e.name} ({e.doubles_only})" for e in loop.elements if e.doubles_only]
            if only and T is not float:
                raise TypeError(f"the fused loop runs {', '.join(only)}: in double only")
            self.loop, self.compiled = loop, compiled
            self._program = program = loop.program(T)
            self._scratch = self.DeclareCacheEntry(   # the models' contexts, by element
                "scratch contexts", ValueProducer(
                    allocate=lambda: AbstractValue.Make(program.scratch_by_element(
                        [m.context.Clone() for m in program.models])),
                    calc=lambda context, value: None),
                prerequisites_of_calc={self.nothing_ticket()}) if program.models else None
            self._no_scratch = program.scratch_by_element([])   # no model: no context
            self._plant = {name: self.DeclareVectorInputPort(f"plant_{name}", size)
                           for name, size in loop.plant.items()}
            self._inputs = {}
            for name, port in loop.input_ports.items():
                self._inputs[name] = (self.DeclareVectorInputPort(name, port.size) if port.size
                                      else self.DeclareAbstractInputPort(
                                          name, AbstractValue.Make(port.model)))
            self._plant_read = [(name, self._plant[name]) for name in program.plant_read]
            self._input_read = [(name, port, bool(loop.inputs[name]))
                                for name, port in self._inputs.items()]
            self._size = len(loop.labels())
            actuation = loop.element(loop.actuation.name).output(loop.actuation.port).size
            initial = [v for e in loop.elements for v in e.default_state]
            initial += [0.0] * (self._size - len(initial))
            self._x = self.DeclareDiscreteState(BasicVector_[T](np.array(initial)))
            self._read_x = ((lambda vector: vector.get_value().tolist()) if T is float
                            else (lambda vector: vector.CopyToVector().tolist()))
            self._u = self.DeclareDiscreteState(BasicVector_[T](np.zeros(actuation)))
            self.DeclarePeriodicDiscreteUpdateEvent(loop.T_c, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._start)
            self.actuation_output = self.DeclareStateOutputPort("actuation", self._u)
            self.state_output = self.DeclareStateOutputPort("controller_state", self._x)
            self._step, self.compiled_note = None, "its step in Python"
            if compiled:
                self._step, why = compiled_step(program, initial, actuation)
                self._step_ports = [port for _, port in self._plant_read] + \
                    [port for _, port, _ in self._input_read]
                self.compiled_note = (COMPILED if why is None else
                                      f"its step in Python: {why}")

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.loop, other.compiled, converter=converter)

        def plant_input(self, name: str = "state"):
            """The input port of the robot's port ``name`` (``state``: [q, qdot])."""
            return self._plant[name]

        def loop_input(self, name: str):
            """The input port of the loop input ``name``."""
            return self._inputs[name]

        def element_state(self, context, name: str) -> np.ndarray:
            """The state of element ``name`` in ``context``."""
            x = context.get_discrete_state(self._x).CopyToVector()
            return x[self.loop.layout()[name]]

        def set_element_state(self, context, name: str, values) -> None:
            """Set the state of element ``name`` (prime, or :meth:`refresh_kept`, after)."""
            self.set_element_states(context, {name: values})

        def set_element_states(self, context, states: dict) -> None:
            """Set the states of elements: name -> values (then prime, or refresh_kept)."""
            x = context.get_discrete_state(self._x).CopyToVector()
            layout = self.loop.layout()
            for name, values in states.items():
                x[layout[name]] = values
            context.SetDiscreteState(self._x, x)

        def refresh_kept(self, context) -> None:
            """Compute the kept signals and the actuation from the elements' states."""
            x = context.get_discrete_state(self._x).CopyToVector()
            program = self._program
            kept, actuation = program.kept_from(list(x[:program.size]),
                                                self._scratch_of(context))
            x[program.size:] = kept
            context.SetDiscreteState(self._x, x)
            context.SetDiscreteState(self._u, actuation)

        def _scratch_of(self, context) -> list:
            """The models' scratch contexts of ``context``, by element."""
            return self._scratch.Eval(context) if self._scratch else self._no_scratch

        def _run(self, context, discrete_state, first: bool) -> None:
            program = self._program
            t = context.get_time() if T is float else to_float(context.get_time())
            instant = Instant(t, 0 if first else control_step(t, self.loop.T_c))
            x = self._read_x(context.get_discrete_state(self._x))
            plant = {name: port.Eval(context).tolist() for name, port in self._plant_read}
            inputs = {name: (port.Eval(context).tolist() if vector
                             else lambda port=port: port.Eval(context))   # read when needed
                      for name, port, vector in self._input_read}
            scratch = self._scratch_of(context)
            if first:
                x, actuation = program.start(instant, program.states(x), plant, inputs, scratch)
            else:
                x, actuation = program.update(instant, x, plant, inputs, scratch)
            discrete_state.set_value(self._x, x)
            discrete_state.set_value(self._u, actuation)

        def _update(self, context, discrete_state):
            if self._step is None:
                self._run(context, discrete_state, first=False)
                return
            self._step(context.get_time(), discrete_state.get_mutable_value(self._x),
                       discrete_state.get_mutable_value(self._u),
                       [port.Eval(context) for port in self._step_ports])

        def _start(self, context, discrete_state):
            self._run(context, discrete_state, first=True)

    return Impl


FusedLoop = documented_template(FusedLoop_[None])
"""The fused loop in double; ``FusedLoop_[T]`` for other scalar types."""
