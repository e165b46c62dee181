"""When an image reaches the controller, and what is held with it.

The image sampled at k T_v reaches the controller at k T_v + (L + j_k) T_c -- L the
latency in control periods, j_k the fault plan's jitter (0 without faults) -- and is
held until the next one arrives. The held-velocity discretisation also samples the
robot's state and the target at that instant. :func:`image_arrival_element` holds any
such set of signals, sampled together.

Every sampling instant of the loop is a control instant m T_c, and this hold (like the
vision hold) keeps the control clock: it is updated every T_c and samples when
:func:`arrives_now` says so. A zero-order hold at period T_v offset by L T_c would
compute its instants as L T_c + k T_v, which differs from m T_c by a rounding error in
about a third of the images, enough to put the sample before or after the control
instant it should share.
"""

import typing

from vservo.systems.element import Element, FunctionKernel, Port, state_output
from vservo.systems.faults import FaultPlan
from vservo.systems.vision_sampling import take_signal

__all__ = ["arrives_now", "control_step", "image_arrival_element"]


def control_step(t: float, T_c: float) -> int:
    """The index m of the control instant t = m T_c."""
    return int(round(t / T_c))


def arrives_now(step: int, steps_per_image: int, latency: int, faults) -> bool:
    """Whether control period ``step`` (t = step T_c) is when the current image arrives.

    ``faults`` (a FaultPlan) jitters the latency; None: it does not.
    """
    k, offset = divmod(step, steps_per_image)
    extra = 0 if faults is None else faults.extra_latency(k)
    return offset == latency + extra


class ArrivalConstants(typing.NamedTuple):
    """The constants of a hold of an image's arrival (:func:`image_arrival_element`)."""

    steps: int
    """Control periods per image."""
    latency: int
    """The latency in control periods."""
    faults: object
    """The fault plan when it jitters the latency, else None."""
    sizes: tuple
    """The sizes of the held signals, in their order."""


def _arrives(step, p) -> bool:
    """Whether the image arrives at ``step``; ``p`` an :class:`ArrivalConstants`."""
    return arrives_now(step, p.steps, p.latency, p.faults)


def _take_two(t, step, x, a, b, p, m):
    """The hold of two signals as their image arrives."""
    return [a[j] for j in range(len(a))] + [b[j] for j in range(len(b))]


def _take(t, step, x, *rest):
    """The hold of any number of signals as their image arrives (in Python only)."""
    return [v for values in rest[:-2] for v in values]


def _held_two(t, step, x, a, b, p, m):
    """The two held signals, the first of ``p.sizes[0]`` values."""
    first = p.sizes[0]
    return (x[0:first], x[first:len(x)])


def _held(t, step, x, *rest):
    """The held signals (any number of them; in Python only), of ``p.sizes``."""
    out, start = [], 0
    for size in rest[-2].sizes:
        out.append(x[start:start + size])
        start += size
    return tuple(out)


_FUNCTIONS = {1: (take_signal, state_output), 2: (_take_two, _held_two)}
"""The hold's update and output for one or two signals, which numba compiles."""


def _arrival_kernel(T, sizes: dict, steps: int, latency: int, faults: FaultPlan):
    """The hold's kernel: its functions, compiled for one or two signals without jitter."""
    take, held = _FUNCTIONS.get(len(sizes), (_take, _held))
    why = ("its latency's jitter is drawn in Python" if faults.jitter_steps else
           None if len(sizes) in _FUNCTIONS else "it holds more than two signals")
    return FunctionKernel(T, ArrivalConstants(steps, latency,
                                              faults if faults.jitter_steps else None,
                                              tuple(sizes.values())),
                          output=held, update=take, start=take, samples=_arrives,
                          uncompiled=why)


def image_arrival_element(sizes: dict, *, steps_per_image: int, latency_steps: int,
                          faults: FaultPlan, name: str) -> Element:
    """A hold of ``sizes`` (signal -> size) from each image's arrival to the next."""
    if faults.jitter_steps and latency_steps < 1:
        raise ValueError("a jittered latency needs at least one control period of "
                         "latency (timing.latency_steps >= 1)")
    ports = tuple(Port(signal, size) for signal, size in sizes.items())
    labels = tuple(f"{signal}[{k}]" for signal, size in sizes.items() for k in range(size))
    return Element(name, inputs=ports, outputs=ports, state=labels,
                   kernel=lambda T: _arrival_kernel(T, sizes, steps_per_image,
                                                    latency_steps, faults),
                   doc="what is sampled when an image reaches the controller, held")
