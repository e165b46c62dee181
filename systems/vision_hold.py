"""The image as the controller holds it: sampled every T_v, the last good one kept.

The analytic camera's projection is sampled at the vision instants like a zero-order
hold, with what a real camera adds: an image in which the marker is not seen -- outside
the image, behind the camera, occluded, dropped, or garbage (a non-finite feature) --
leaves the last good feature held, says so (``visible`` 0), and counts how many images
have passed since the last good one (``feature_age``). The rendered camera's feature
extractor behaves the same way (:mod:`vservo.systems.feature_extractor`). Its event
runs on the control clock (every T_c, sampling every T_v / T_c-th instant), so that its
instants are exactly the controllers' (see :mod:`vservo.systems.image_arrival`).
"""

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.faults import NO_FAULTS, FaultPlan
from vservo.systems.image_arrival import control_step
from vservo.systems.scalars import documented_template, to_float

__all__ = ["hold_update", "image_seen", "first_hold", "VisionHold", "VisionHold_",
           "vision_hold_element"]


def hold_update(held, feature, seen: bool) -> list:
    """The next held [u, v, visible, images since the last good one] (one image later)."""
    if seen:
        return [feature[0], feature[1], 1.0 + 0.0 * feature[0], 0.0 * feature[0]]
    return [held[0], held[1], 0.0 * held[0], held[3] + 1.0]


def image_seen(in_view: bool, feature, faults: FaultPlan, t: float, period: float) -> bool:
    """Whether the image at t shows the marker: in view, a finite feature, not lost or spoilt."""
    return (in_view and all(np.isfinite(to_float(x)) for x in feature)
            and not faults.missing(t, period) and faults.garbage_kind(t, period) is None)


def first_hold(feature, seen: bool) -> list:
    """The held [u, v, visible, images missed] after the first image.

    The first image is held even when unseen (its finite values), not zeros.
    """
    start = [x if np.isfinite(to_float(x)) else 0.0 * x for x in feature]
    return hold_update([start[0], start[1], 0.0 * start[0], -1.0 + 0.0 * start[0]], feature,
                       seen)


@TemplateSystem.define("VisionHold_")
def VisionHold_(T):
    """Scalar-generic vision hold; see :class:`VisionHold`."""

    class Impl(LeafSystem_[T]):
        """Samples the analytic feature every T_v and holds the last good one.

        .. pydrake_system::

            name: VisionHold
            input_ports:
            - feature
            - visible
            output_ports:
            - feature
            - visible
            - feature_age

        ``feature`` in is the camera's [u, v] now (px), ``visible`` in 1 when the marker
        is in view; out, the held feature, whether the last image showed the marker, and
        the time since the last image that did (s).
        """

        def _construct(self, T_c: float, steps_per_image: int,
                       faults: FaultPlan = NO_FAULTS, converter=None):
            """Build the hold.

            Parameters
            ----------
            T_c : float
                The control period (s).
            steps_per_image : int
                T_v / T_c: an image every this many control periods, the first at t = 0.
            faults : FaultPlan
                Images to lose or spoil (none by default).
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            self.T_c, self.steps = float(T_c), int(steps_per_image)
            self.period = self.T_c * self.steps
            self.faults = faults
            self.feature_input = self.DeclareVectorInputPort("feature", 2)
            self.visible_input = self.DeclareVectorInputPort("visible", 1)
            self._held = self.DeclareDiscreteState(BasicVector_[T](np.zeros(4)))
            self.DeclarePeriodicDiscreteUpdateEvent(T_c, 0.0, self._sample)
            self.DeclareInitializationDiscreteUpdateEvent(self._start)
            ticket = {self.discrete_state_ticket(self._held)}
            self.feature_output = self.DeclareVectorOutputPort(
                "feature", 2, self._calc_feature, prerequisites_of_calc=ticket)
            self.visible_output = self.DeclareVectorOutputPort(
                "visible", 1, self._calc_visible, prerequisites_of_calc=ticket)
            self.age_output = self.DeclareVectorOutputPort(
                "feature_age", 1, self._calc_age, prerequisites_of_calc=ticket)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.T_c, other.steps, other.faults, converter=converter)

        def _seen(self, context, feature) -> bool:
            return image_seen(self.visible_input.Eval(context)[0] > 0.5, feature, self.faults,
                              to_float(context.get_time()), self.period)

        def _sample(self, context, discrete_state):
            held = context.get_discrete_state(self._held).CopyToVector()
            if control_step(to_float(context.get_time()), self.T_c) % self.steps:
                discrete_state.set_value(self._held, held)
                return
            feature = self.feature_input.Eval(context)
            discrete_state.set_value(self._held,
                                     hold_update(held, feature, self._seen(context, feature)))

        def _start(self, context, discrete_state):
            """The first image, held even when unseen (its finite values), not zeros."""
            feature = self.feature_input.Eval(context)
            discrete_state.set_value(self._held, first_hold(feature,
                                                            self._seen(context, feature)))

        def _calc_feature(self, context, output):
            output.SetFromVector(context.get_discrete_state(self._held).CopyToVector()[:2])

        def _calc_visible(self, context, output):
            output.SetFromVector(context.get_discrete_state(self._held).CopyToVector()[2:3])

        def _calc_age(self, context, output):
            missed = context.get_discrete_state(self._held).CopyToVector()[3:4]
            output.SetFromVector(self.period * missed)

    return Impl


VisionHold = documented_template(VisionHold_[None])
"""The vision hold in double; ``VisionHold_[T]`` for other scalar types."""


class _VisionHoldKernel(Kernel):
    def __init__(self, T_c: float, steps: int, faults: FaultPlan):
        self.steps, self.period, self.faults = steps, T_c * steps, faults

    def _seen(self, instant, u) -> bool:
        feature, visible = u
        return image_seen(to_float(visible[0]) > 0.5, feature, self.faults, instant.t,
                          self.period)

    def samples(self, step):
        return step % self.steps == 0

    def update(self, instant, x, u, scratch):
        if instant.step % self.steps:
            return x
        return hold_update(x, u[0], self._seen(instant, u))

    def start(self, instant, x, u, scratch):
        return first_hold(u[0], self._seen(instant, u))

    def output(self, instant, x, u, scratch):
        return [x[:2], x[2:3], [self.period * x[3]]]


def vision_hold_element(T_c: float, steps_per_image: int, faults: FaultPlan = NO_FAULTS,
                        name: str = "vision_hold") -> Element:
    """The vision hold as a loop element (see :class:`VisionHold`)."""
    return Element(name, inputs=(Port("feature", 2), Port("visible", 1)),
                   outputs=(Port("feature", 2), Port("visible", 1), Port("feature_age", 1)),
                   state=("u", "v", "visible", "missed"),
                   kernel=lambda T: _VisionHoldKernel(T_c, steps_per_image, faults),
                   doc="the image sampled every T_v, the last good feature held")
