"""A switch between two commands: the phases of a task.

The phase is a signal, not an event: a step from 0 to 1 at the switch time
(:func:`phase_element`), sampled every control period like the other commands. The
switch (:func:`switch_element`) passes ``before`` while the sampled phase is 0 and
``after`` once it is 1, so at the switch instant the holds and the integral still read
the command of the period just ended, and the new one takes over after it -- the
sampling rule of every other signal in the loop. Its output depends on its inputs only.
"""

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.scalars import to_float

__all__ = ["phase_element", "switch_element"]


class _PhaseKernel(Kernel):
    def __init__(self, switch_time: float):
        self.switch_time = switch_time

    def output(self, instant, x, u, scratch):
        return [[1.0 if instant.t >= self.switch_time else 0.0]]


def phase_element(switch_time: float, *, name: str = "phase") -> Element:
    """The phase as a loop element: 0 before ``switch_time`` (s), 1 from it on."""
    switch_time = float(switch_time)
    return Element(name, outputs=(Port("phase", 1),), timed=True,
                   kernel=lambda T: _PhaseKernel(switch_time),
                   doc="the task's phase: 0 open loop, 1 closed loop, a step of time")


class _SwitchKernel(Kernel):
    def output(self, instant, x, u, scratch):
        before, after, phase = u
        return [after if to_float(phase[0]) > 0.5 else before]


def switch_element(size: int, *, name: str = "phase_switch") -> Element:
    """The switch as a loop element: ``before`` while ``phase`` is 0, then ``after``."""
    return Element(name, inputs=(Port("before", size), Port("after", size), Port("phase", 1)),
                   outputs=(Port("output", size),),
                   direct=frozenset({"before", "after", "phase"}),
                   kernel=lambda T: _SwitchKernel(),
                   doc="the command of the phase: the plan, then the law")
