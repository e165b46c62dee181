"""A switch between two commands: the phases of a task.

The phase is a signal, not an event: a step from 0 to 1 at the switch time
(:func:`phase_element`), sampled every control period like the other commands. The
switch (:func:`switch_element`) passes ``before`` while the sampled phase is 0 and
``after`` once it is 1, so at the switch instant the holds and the integral still read
the command of the period just ended, and the new one takes over after it -- the
sampling rule of every other signal in the loop. Its output depends on its inputs only.
"""

import typing

import numpy as np

from vservo.systems.element import Element, FunctionKernel, Port

__all__ = ["phase_element", "switch_element"]


class PhaseConstants(typing.NamedTuple):
    """The phase's constants (:func:`phase_element`)."""

    switch_time: float
    """When the phase turns 1 (s)."""


def _phase(t, step, x, p, m):
    """0 before the switch time, 1 from it on; ``p`` a :class:`PhaseConstants`."""
    return ([1.0 if t >= p.switch_time else 0.0],)


def _phase_rows(times, u_rows, p) -> list:
    """The phase at many times at once."""
    return [(np.asarray(times, dtype=float) >= p.switch_time).astype(float)[:, np.newaxis]]


def phase_element(switch_time: float, *, name: str = "phase") -> Element:
    """The phase as a loop element: 0 before ``switch_time`` (s), 1 from it on."""
    constants = PhaseConstants(float(switch_time))
    return Element(name, outputs=(Port("phase", 1),), timed=True,
                   kernel=lambda T: FunctionKernel(T, constants, output=_phase,
                                                   rows=_phase_rows),
                   doc="the task's phase: 0 open loop, 1 closed loop, a step of time")


def _switched(t, step, x, before, after, phase, p, m):
    """``after`` once the phase is 1, ``before`` until then (no constants)."""
    return (after if phase[0] > 0.5 else before,)


def switch_element(size: int, *, name: str = "phase_switch") -> Element:
    """The switch as a loop element: ``before`` while ``phase`` is 0, then ``after``."""
    return Element(name, inputs=(Port("before", size), Port("after", size), Port("phase", 1)),
                   outputs=(Port("output", size),),
                   direct=frozenset({"before", "after", "phase"}),
                   kernel=lambda T: FunctionKernel(T, output=_switched),
                   doc="the command of the phase: the plan, then the law")
