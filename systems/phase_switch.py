"""A switch between two commands at a fixed time: the phases of a task.

The choice is discrete state, flipped by a single event at the switch time, so the
output depends on its inputs and that state only -- never on time directly -- and
whatever is downstream keeps its cached values between samples.
"""

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

__all__ = ["PhaseSwitch", "PhaseSwitch_"]

_NEVER_AGAIN = 1e9
"""Period of the switching event: it happens once."""


@TemplateSystem.define("PhaseSwitch_")
def PhaseSwitch_(T):
    """Scalar-generic switch; see :class:`PhaseSwitch`."""

    class Impl(LeafSystem_[T]):
        """Passes ``before`` until ``switch_time``, then ``after``.

        .. pydrake_system::

            name: PhaseSwitch
            input_ports:
            - before
            - after
            output_ports:
            - output
        """

        def _construct(self, size: int, switch_time: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._args = (int(size), float(switch_time))
            self.before_input = self.DeclareVectorInputPort("before", size)
            self.after_input = self.DeclareVectorInputPort("after", size)
            self._after = self.DeclareDiscreteState(BasicVector_[T](np.zeros(1)))
            self.DeclarePeriodicDiscreteUpdateEvent(_NEVER_AGAIN, switch_time, self._switch)
            tickets = {self.input_port_ticket(p.get_index())
                       for p in (self.before_input, self.after_input)}
            self.output = self.DeclareVectorOutputPort(
                "output", size, self._calc,
                prerequisites_of_calc=tickets | {self.discrete_state_ticket(self._after)})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        @property
        def switch_time(self) -> float:
            """When the output changes over to ``after`` (s)."""
            return self._args[1]

        def _switch(self, context, discrete_state):
            discrete_state.set_value(self._after, [1.0])

        def _calc(self, context, output):
            after = context.get_discrete_state(self._after).CopyToVector()[0] > 0.5
            port = self.after_input if after else self.before_input
            output.SetFromVector(port.Eval(context))

    return Impl


PhaseSwitch = PhaseSwitch_[None]
"""The switch in double; ``PhaseSwitch_[T]`` for other scalar types."""
