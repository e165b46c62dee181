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

import math
import typing

from vservo.systems.element import Element, FunctionKernel, Port
from vservo.systems.faults import NO_FAULTS, FaultPlan

__all__ = ["hold_update", "image_seen", "first_hold", "vision_hold_element"]


def _finite(x) -> bool:
    """Whether a scalar (float or AutoDiffXd) is finite (NaN compares false)."""
    return abs(x) < math.inf


def hold_update(held, feature, seen: bool) -> list:
    """The next held [u, v, visible, images since the last good one] (one image later)."""
    if seen:
        return [feature[0], feature[1], 1.0 + 0.0 * feature[0], 0.0 * feature[0]]
    return [held[0], held[1], 0.0 * held[0], held[3] + 1.0]


def image_seen(in_view: bool, feature, faults: FaultPlan | None, t: float,
               period: float) -> bool:
    """Whether the image at t shows the marker: in view, a finite feature, not lost or spoilt.

    ``faults`` None: no image is lost or spoilt.
    """
    seen = in_view and _finite(feature[0]) and _finite(feature[1])
    if faults is not None:
        seen = seen and not faults.missing(t, period) and \
            faults.garbage_kind(t, period) is None
    return seen


def first_hold(feature, seen: bool) -> list:
    """The held [u, v, visible, images missed] after the first image.

    The first image is held even when unseen (its finite values), not zeros.
    """
    start = [feature[k] if _finite(feature[k]) else 0.0 * feature[k] for k in range(2)]
    return hold_update([start[0], start[1], 0.0 * start[0], -1.0 + 0.0 * start[0]], feature,
                       seen)


class VisionHoldConstants(typing.NamedTuple):
    """The vision hold's constants (:func:`vision_hold_element`)."""

    steps: int
    """Control periods per image."""
    period: float
    """The vision period T_v (s)."""
    faults: object
    """The fault plan when it loses or spoils images, else None."""


def _sampled(step, p) -> bool:
    """Whether an image arrives at control instant ``step`` (``p``: VisionHoldConstants)."""
    return step % p.steps == 0


def _next(t, step, x, feature, visible, p, m):
    """The hold after an image."""
    return hold_update(x, feature, image_seen(visible[0] > 0.5, feature, p.faults, t,
                                              p.period))


def _first(t, step, x, feature, visible, p, m):
    """The hold after the first image."""
    return first_hold(feature, image_seen(visible[0] > 0.5, feature, p.faults, t, p.period))


def _held(t, step, x, feature, visible, p, m):
    """The held feature, whether the last image showed the marker, and its age (s)."""
    return (x[0:2], x[2:3], [p.period * x[3]])


def vision_hold_element(T_c: float, steps_per_image: int, faults: FaultPlan = NO_FAULTS,
                        name: str = "vision_hold") -> Element:
    """The vision hold as a loop element: the feature sampled every T_v, the last good one kept.

    Inputs ``feature`` (the camera's [u, v] now, px) and ``visible`` (1 when the marker
    is in view); outputs the held feature, whether the last image showed the marker, and
    ``feature_age``, the time since the last image that did (s). An image every
    ``steps_per_image`` control periods (of ``T_c`` s), the first at t = 0; ``faults``
    say which images to lose or spoil.
    """
    return Element(name, inputs=(Port("feature", 2), Port("visible", 1)),
                   outputs=(Port("feature", 2), Port("visible", 1), Port("feature_age", 1)),
                   state=("u", "v", "visible", "missed"),
                   kernel=lambda T: FunctionKernel(
                       T, VisionHoldConstants(steps_per_image, T_c * steps_per_image,
                                              faults if faults.active else None),
                       output=_held, update=_next, start=_first, samples=_sampled,
                       uncompiled="its image faults are drawn in Python" if faults.active
                       else None),
                   doc="the image sampled every T_v, the last good feature held")
