"""The reference form of an element: one thin LeafSystem that runs its kernel.

:class:`ElementSystem` declares the element's ports (named), its state (discrete, updated
every T_c from the values before the instant, with an initialisation event that primes
it; or continuous), and one output port per element output, whose prerequisites are the
element's state, the inputs it reads directly and, for a trajectory, the time -- so that
Drake never converts it to symbolic form to look for algebraic loops. The kernel's
outputs are computed once for all ports (a cache entry of those prerequisites).
"""

import sys

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Instant
from vservo.systems.image_arrival import control_step
from vservo.systems.scalars import documented_template, to_float

__all__ = ["ElementSystem", "ElementSystem_"]


# its module named, not found from the call stack (inspect.stack: a second per import)
@TemplateSystem.define("ElementSystem_", scope=sys.modules[__name__])
def ElementSystem_(T):
    """Scalar-generic element block; see :class:`ElementSystem`."""

    class Impl(LeafSystem_[T]):
        """One element of a loop as a Drake system (its ports are the element's).

        .. pydrake_system::

            name: ElementSystem
            input_ports:
            - (the element's inputs)
            output_ports:
            - (the element's outputs)
        """

        def _construct(self, element: Element, T_c: float, converter=None):
            """Build the block of ``element``.

            Parameters
            ----------
            element : Element
                The element (:mod:`vservo.systems.element`).
            T_c : float
                The control period: a discrete element is updated every T_c (s).
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            if element.doubles_only and T is not float:
                raise TypeError(f"the element '{element.name}' runs in double only "
                                f"({element.doubles_only})")
            self.element, self.T_c = element, float(T_c)
            self._kernel = element.kernel(T)
            self._scratch = [m.DeclareScratchContext(self) for m in self._kernel.models]
            self._inputs = []
            for port in element.inputs:
                if port.size:
                    self._inputs.append(self.DeclareVectorInputPort(port.name, port.size))
                else:
                    self._inputs.append(self.DeclareAbstractInputPort(
                        port.name, AbstractValue.Make(port.model)))
            n = len(element.state)
            self._state = None
            tickets = set()
            if n and element.rate == "discrete":
                self._state = self.DeclareDiscreteState(
                    BasicVector_[T](np.array(element.default_state)))
                self.DeclarePeriodicDiscreteUpdateEvent(self.T_c, 0.0, self._update)
                if self._kernel.primes:
                    self.DeclareInitializationDiscreteUpdateEvent(self._start)
                tickets.add(self.discrete_state_ticket(self._state))
            elif n:
                self.DeclareContinuousState(BasicVector_[T](np.array(element.default_state)))
                tickets.add(self.all_state_ticket())
            if element.timed:
                tickets.add(self.time_ticket())
            self._direct = [port.name in element.direct for port in element.inputs]
            tickets |= {self.input_port_ticket(p.get_index())
                        for p, direct in zip(self._inputs, self._direct, strict=True) if direct}
            tickets = tickets or {self.nothing_ticket()}
            self._values = self.DeclareCacheEntry(   # all outputs at once, for every port
                "outputs", ValueProducer(
                    allocate=lambda: AbstractValue.Make([]),
                    calc=lambda context, value: value.set_value(self._output(context))),
                prerequisites_of_calc=tickets)
            self._outputs = [
                self.DeclareVectorOutputPort(
                    port.name, port.size,
                    lambda context, output, k=k: output.SetFromVector(
                        self._values.Eval(context)[k]),
                    prerequisites_of_calc={self._values.ticket()})
                for k, port in enumerate(element.outputs)]

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.element, other.T_c, converter=converter)

        # -- the element's values ------------------------------------------------------
        def state(self, context) -> list:
            """The element's state (a list of scalars)."""
            if self._state is not None:
                return context.get_discrete_state(self._state).CopyToVector().tolist()
            if self.element.state:
                return context.get_continuous_state_vector().CopyToVector().tolist()
            return []

        def set_state(self, context, values) -> None:
            """Set the element's state (prime the diagram afterwards)."""
            if self._state is not None:
                context.SetDiscreteState(self._state, values)
            else:
                context.SetContinuousState(values)

        def _u(self, context, only_direct: bool) -> list:
            values = []
            for port, direct in zip(self._inputs, self._direct, strict=True):
                if only_direct and not direct:
                    values.append(None)
                elif self.element.inputs[port.get_index()].size:
                    values.append(port.Eval(context).tolist())
                else:   # read only when the kernel needs it (an image is rendered then)
                    values.append(lambda port=port: port.Eval(context))
            return values

        def _instant(self, context) -> Instant:
            t = to_float(context.get_time())
            return Instant(t=t, step=control_step(t, self.T_c))

        def _scratch_of(self, context) -> list:
            return [entry.Eval(context) for entry in self._scratch]

        def _output(self, context) -> list:
            return self._kernel.output(self._instant(context), self.state(context),
                                       self._u(context, True), self._scratch_of(context))

        # -- events ----------------------------------------------------------------------
        def _update(self, context, discrete_state):
            discrete_state.set_value(self._state, self._kernel.update(
                self._instant(context), self.state(context), self._u(context, False),
                self._scratch_of(context)))

        def _start(self, context, discrete_state):
            discrete_state.set_value(self._state, self._kernel.start(
                self._instant(context), self.state(context),
                self._u(context, False), self._scratch_of(context)))

        def DoCalcTimeDerivatives(self, context, derivatives):
            """The continuous element's d x / dt."""
            if self._state is not None or not self.element.state:
                return
            derivatives.get_mutable_vector().SetFromVector(self._kernel.derivatives(
                context.get_time(), self.state(context), self._u(context, False),
                self._scratch_of(context)))

    return Impl


ElementSystem = documented_template(ElementSystem_[None])
"""The element block in double; ``ElementSystem_[T]`` for other scalar types."""
