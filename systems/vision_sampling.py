"""Multi-rate sampling: holds at the control period, and the image's arrival.

Signals sampled every T_c (the encoders, the target) go through Drake's ZeroOrderHold.
An image exposed at k T_v reaches the controller L control periods later (plus the
fault plan's jitter) and is held until the next one arrives: :func:`AddImageArrival`
adds an :class:`~vservo.systems.image_arrival.ImageArrival` for it, on the control
clock, together with whatever else is sampled at that instant.
"""

from pydrake.systems.primitives import ZeroOrderHold

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.faults import NO_FAULTS, FaultPlan
from vservo.systems.image_arrival import ImageArrival
from vservo.systems.named_ports import AddNamed

__all__ = ["AddSampleAndHold", "held_block", "AddImageArrival", "sample_hold_element"]


def AddSampleAndHold(builder, port, period: float, *, offset: float = 0.0, name: str,
                     signal: str = "signal"):
    """Connect ``port`` to a new ZeroOrderHold (``period``, first sample at ``offset``).

    The hold's ports are called ``signal`` (in and out; :func:`AddNamed`). Returns the
    held output port; its ``get_system()`` is the wrapper, the hold itself is the
    wrapper's one subsystem of the same name (what the handle primes).
    """
    hold = ZeroOrderHold(period, port.size(), offset)
    wrapper = AddNamed(builder, hold, name, inputs={signal: hold.get_input_port()},
                       outputs={signal: hold.get_output_port()})
    builder.Connect(port, wrapper.GetInputPort(signal))
    return wrapper.GetOutputPort(signal)


def held_block(port):
    """The ZeroOrderHold behind a port :func:`AddSampleAndHold` returned."""
    (hold,) = port.get_system().GetSystems()
    return hold


def AddImageArrival(builder, ports: dict, *, T_c: float, steps_per_image: int,
                    latency_steps: int, faults: FaultPlan = NO_FAULTS, name: str):
    """Hold ``ports`` (name -> output port) from each image's arrival to the next.

    Returns (the ImageArrival, {name: its held output port}).
    """
    hold = builder.AddSystem(ImageArrival(T_c, steps_per_image, latency_steps, faults,
                                          {k: port.size() for k, port in ports.items()}))
    hold.set_name(name)
    for key, port in ports.items():
        builder.Connect(port, hold.input(key))
    return hold, hold.outputs


class _SampleHoldKernel(Kernel):
    def update(self, instant, x, u, scratch):
        return u[0]

    def start(self, instant, x, u, scratch):
        return u[0]

    def output(self, instant, x, u, scratch):
        return [x]


def sample_hold_element(signal: str, size: int, *, name: str) -> Element:
    """A zero-order hold at the control period: ``signal`` sampled every T_c."""
    return Element(name, inputs=(Port(signal, size),), outputs=(Port(signal, size),),
                   state=tuple(f"{signal}[{k}]" for k in range(size)),
                   kernel=lambda T: _SampleHoldKernel(),
                   doc=f"{signal} sampled and held every T_c")
