"""Sampling at the control period: a zero-order hold as a loop element.

Signals sampled every T_c (the target of a held-feature law, a joint plan, a task's
phase) are held by :func:`sample_hold_element`; what is sampled when an image arrives is
held by :func:`~vservo.systems.image_arrival.image_arrival_element`, on the same control
clock.
"""

from vservo.systems.element import Element, FunctionKernel, Port, state_output

__all__ = ["take_signal", "sample_hold_element"]


def take_signal(t, step, x, signal, p, m):
    """A hold's next state when it samples: the signal now."""
    return signal


def sample_hold_element(signal: str, size: int, *, name: str) -> Element:
    """A zero-order hold at the control period: ``signal`` sampled every T_c."""
    return Element(name, inputs=(Port(signal, size),), outputs=(Port(signal, size),),
                   state=tuple(f"{signal}[{k}]" for k in range(size)),
                   kernel=lambda T: FunctionKernel(T, output=state_output, update=take_signal,
                                                   start=take_signal),
                   doc=f"{signal} sampled and held every T_c")
