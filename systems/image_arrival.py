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

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.faults import FaultPlan

__all__ = ["arrives_now", "control_step", "image_arrival_element"]


def control_step(t: float, T_c: float) -> int:
    """The index m of the control instant t = m T_c."""
    return int(round(t / T_c))


def arrives_now(step: int, steps_per_image: int, latency: int, faults: FaultPlan) -> bool:
    """Whether control period ``step`` (t = step T_c) is when the current image arrives."""
    k, offset = divmod(step, steps_per_image)
    return offset == latency + faults.extra_latency(k)


class _ArrivalKernel(Kernel):
    def __init__(self, steps: int, latency: int, faults: FaultPlan, sizes: dict):
        self.steps, self.latency, self.faults = steps, latency, faults
        self.slices, start = [], 0
        for size in sizes.values():
            self.slices.append(slice(start, start + size))
            start += size

    def samples(self, step):
        return arrives_now(step, self.steps, self.latency, self.faults)

    def update(self, instant, x, u, scratch):
        if arrives_now(instant.step, self.steps, self.latency, self.faults):
            return [v for values in u for v in values]
        return x

    def start(self, instant, x, u, scratch):
        return [v for values in u for v in values]

    def output(self, instant, x, u, scratch):
        return [x[s] for s in self.slices]


def image_arrival_element(sizes: dict, *, steps_per_image: int, latency_steps: int,
                          faults: FaultPlan, name: str) -> Element:
    """A hold of ``sizes`` (signal -> size) from each image's arrival to the next."""
    if faults.jitter_steps and latency_steps < 1:
        raise ValueError("a jittered latency needs at least one control period of "
                         "latency (timing.latency_steps >= 1)")
    ports = tuple(Port(signal, size) for signal, size in sizes.items())
    labels = tuple(f"{signal}[{k}]" for signal, size in sizes.items() for k in range(size))
    return Element(name, inputs=ports, outputs=ports, state=labels,
                   kernel=lambda T: _ArrivalKernel(steps_per_image, latency_steps, faults,
                                                   sizes),
                   doc="what is sampled when an image reaches the controller, held")
