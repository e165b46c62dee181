"""When an image reaches the controller, and what is held with it.

The image sampled at k T_v reaches the controller at k T_v + (L + j_k) T_c -- L the
latency in control periods, j_k the fault plan's jitter (0 without faults) -- and is
held until the next one arrives. The held-velocity discretisation also samples the
robot's state and the target at that instant. :class:`ImageArrival` holds any such set
of signals, sampled together.

Every sampling instant of the loop is a control instant m T_c, and this block (like the
vision hold) keeps the control clock: its event runs every T_c and samples when
:func:`arrives_now` says so. A zero-order hold at period T_v offset by L T_c would
compute its instants as L T_c + k T_v, which differs from m T_c by a rounding error in
about a third of the images, enough to put the sample before or after the control
instant it should share.
"""

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.faults import FaultPlan
from vservo.systems.scalars import documented_template, to_float

__all__ = ["arrives_now", "control_step", "ImageArrival", "ImageArrival_",
           "image_arrival_element"]


def control_step(t: float, T_c: float) -> int:
    """The index m of the control instant t = m T_c."""
    return int(round(t / T_c))


def arrives_now(step: int, steps_per_image: int, latency: int, faults: FaultPlan) -> bool:
    """Whether control period ``step`` (t = step T_c) is when the current image arrives."""
    k, offset = divmod(step, steps_per_image)
    return offset == latency + faults.extra_latency(k)


@TemplateSystem.define("ImageArrival_")
def ImageArrival_(T):
    """Scalar-generic image arrival; see :class:`ImageArrival`."""

    class Impl(LeafSystem_[T]):
        """Samples its inputs when an image arrives and holds them until the next one.

        .. pydrake_system::

            name: ImageArrival
            input_ports:
            - (one per held signal, e.g. feature, state, target)
            output_ports:
            - (the same names, held)
        """

        def _construct(self, T_c: float, steps_per_image: int, latency: int,
                       faults: FaultPlan, sizes: dict, converter=None):
            """Build the hold.

            Parameters
            ----------
            T_c : float
                Control period (s).
            steps_per_image : int
                T_v / T_c.
            latency : int
                The latency L (control periods); with jitter at least 1.
            faults : FaultPlan
                Draws each image's extra latency.
            sizes : dict
                Name -> size of each signal held (its input and output ports).
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            if faults.jitter_steps and latency < 1:
                raise ValueError("a jittered latency needs at least one control period of "
                                 "latency (timing.latency_steps >= 1)")
            self.T_c, self.steps, self.latency = float(T_c), int(steps_per_image), int(latency)
            self.faults, self.sizes = faults, dict(sizes)
            self.layout, start = {}, 0
            for name, size in self.sizes.items():
                self.layout[name] = slice(start, start + size)
                start += size
            self._inputs = {name: self.DeclareVectorInputPort(name, size)
                            for name, size in self.sizes.items()}
            self._held = self.DeclareDiscreteState(BasicVector_[T](np.zeros(start)))
            self.DeclarePeriodicDiscreteUpdateEvent(T_c, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._sample)
            ticket = {self.discrete_state_ticket(self._held)}
            self.outputs = {name: self.DeclareVectorOutputPort(
                name, size, lambda context, output, name=name: output.SetFromVector(
                    context.get_discrete_state(self._held).CopyToVector()[self.layout[name]]),
                prerequisites_of_calc=ticket) for name, size in self.sizes.items()}

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.T_c, other.steps, other.latency, other.faults,
                            other.sizes, converter=converter)

        def input(self, name: str):
            """The input port of a held signal."""
            return self._inputs[name]

        def _sample(self, context, discrete_state):
            discrete_state.set_value(self._held, np.concatenate(
                [self._inputs[name].Eval(context) for name in self.sizes]))

        def _update(self, context, discrete_state):
            step = control_step(to_float(context.get_time()), self.T_c)
            if arrives_now(step, self.steps, self.latency, self.faults):
                self._sample(context, discrete_state)
            else:
                discrete_state.set_value(self._held,
                                         context.get_discrete_state(self._held).CopyToVector())

    return Impl


ImageArrival = documented_template(ImageArrival_[None])
"""The image arrival in double; ``ImageArrival_[T]`` for other scalar types."""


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
