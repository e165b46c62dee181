"""The last block before the inner loop: the outer law's command, made safe and held.

Two rules, applied to whatever outer law runs the loop:

* held-velocity discretisation: the desired acceleration is zero between images (the
  law's velocity is held), so qddot_d is set to 0;
* no feature for longer than a timeout (the marker lost, the camera failing): the arm
  is stopped -- zero desired velocity and acceleration -- rather than driven by a
  stale image, until a feature arrives again.
"""

from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.scalars import documented_template, to_float

__all__ = ["guarded_command", "CommandGuard", "CommandGuard_", "guard_element"]


def guarded_command(desired, age: float, timeout: float, held_velocity: bool) -> list:
    """[qdot_d, qddot_d] after the two rules (see the module docstring), a list."""
    n = len(desired) // 2
    if age > timeout:
        return [0.0 * x for x in desired]
    if held_velocity:
        return [*desired[:n], *(0.0 * x for x in desired[n:])]
    return list(desired)


@TemplateSystem.define("CommandGuard_")
def CommandGuard_(T):
    """Scalar-generic command guard; see :class:`CommandGuard`."""

    class Impl(LeafSystem_[T]):
        """The outer law's [qdot_d, qddot_d], held-velocity masked and stopped when blind.

        .. pydrake_system::

            name: CommandGuard
            input_ports:
            - desired
            - feature_age
            output_ports:
            - desired

        ``feature_age`` is the time since the last image that showed the marker (s).
        """

        def _construct(self, size: int, timeout: float, held_velocity: bool,
                       converter=None):
            """Build the guard.

            Parameters
            ----------
            size : int
                Size of [qdot_d, qddot_d] (2 n).
            timeout : float
                Time without a feature after which the arm is stopped (s).
            held_velocity : bool
                Zero the desired acceleration (the held-velocity discretisation).
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            self.size, self.timeout = int(size), float(timeout)
            self.held_velocity = bool(held_velocity)
            self.desired_input = self.DeclareVectorInputPort("desired", size)
            self.age_input = self.DeclareVectorInputPort("feature_age", 1)
            tickets = {self.input_port_ticket(p.get_index())
                       for p in (self.desired_input, self.age_input)}
            self.desired_output = self.DeclareVectorOutputPort(
                "desired", size, self._calc, prerequisites_of_calc=tickets)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.size, other.timeout, other.held_velocity,
                            converter=converter)

        def _calc(self, context, output):
            output.SetFromVector(guarded_command(
                self.desired_input.Eval(context), to_float(self.age_input.Eval(context)[0]),
                self.timeout, self.held_velocity))

    return Impl


CommandGuard = documented_template(CommandGuard_[None])
"""The guard in double; ``CommandGuard_[T]`` for other scalar types."""


class _GuardKernel(Kernel):
    def __init__(self, timeout: float, held_velocity: bool):
        self.timeout, self.held_velocity = timeout, held_velocity

    def output(self, instant, x, u, scratch):
        desired, age = u
        return [guarded_command(desired, to_float(age[0]), self.timeout, self.held_velocity)]


def guard_element(size: int, timeout: float, held_velocity: bool,
                  name: str = "command_guard") -> Element:
    """The command guard as a loop element (see :class:`CommandGuard`)."""
    return Element(name, inputs=(Port("desired", size), Port("feature_age", 1)),
                   outputs=(Port("desired", size),),
                   direct=frozenset({"desired", "feature_age"}),
                   kernel=lambda T: _GuardKernel(timeout, held_velocity),
                   doc="qddot_d zeroed in held-velocity; the arm stopped when blind")
