"""Intervals, enough to run the papers' scalar-generic equations over a box of states.

The equations of :mod:`vservo.systems` are written once in scalars, with ``m`` the module
of sin and cos; an :class:`Interval` and :data:`INTERVAL_MATH` let them run on intervals,
so that evaluating, say, Kelly eq. 8 on a box of states gives a box that holds every
value it takes there (the dependency between repeated variables makes it wider than
the true range, never narrower). Rounding is not directed: the enclosures hold to the
precision of double arithmetic, which the margins they are compared with dwarf.
"""

import dataclasses as dc
import math

__all__ = ["Interval", "INTERVAL_MATH", "hull"]


@dc.dataclass(frozen=True)
class Interval:
    """The closed interval [lo, hi]."""

    lo: float
    hi: float

    @staticmethod
    def of(x) -> "Interval":
        """``x`` as an interval (a number is a point)."""
        return x if isinstance(x, Interval) else Interval(float(x), float(x))

    @property
    def magnitude(self) -> float:
        """The largest |x| in the interval."""
        return max(abs(self.lo), abs(self.hi))

    def __add__(self, other):
        other = Interval.of(other)
        return Interval(self.lo + other.lo, self.hi + other.hi)

    __radd__ = __add__

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other):
        return self + (-Interval.of(other))

    def __rsub__(self, other):
        return Interval.of(other) - self

    def __mul__(self, other):
        other = Interval.of(other)
        products = (self.lo * other.lo, self.lo * other.hi, self.hi * other.lo,
                    self.hi * other.hi)
        return Interval(min(products), max(products))

    __rmul__ = __mul__

    def __truediv__(self, other):
        other = Interval.of(other)
        if other.lo <= 0.0 <= other.hi:
            raise ZeroDivisionError(f"division by an interval holding 0: {other}")
        return self * Interval(1.0 / other.hi, 1.0 / other.lo)

    def __rtruediv__(self, other):
        return Interval.of(other) / self


def hull(values) -> Interval:
    """The smallest interval holding the numbers ``values``."""
    values = list(values)
    return Interval(min(values), max(values))


def _cos(x) -> Interval:
    x = Interval.of(x)
    ends = [math.cos(x.lo), math.cos(x.hi)]
    k = math.ceil(x.lo / math.pi)
    while k * math.pi <= x.hi:       # the extrema inside: cos(k pi) = +-1
        ends.append(1.0 if k % 2 == 0 else -1.0)
        k += 1
    return hull(ends)


def _sin(x) -> Interval:
    return _cos(Interval.of(x) - math.pi / 2)


def _tanh(x) -> Interval:
    x = Interval.of(x)
    return Interval(math.tanh(x.lo), math.tanh(x.hi))


class _IntervalMath:
    """The ``m`` of the scalar-generic equations, for intervals: sin, cos, tanh."""

    sin = staticmethod(_sin)
    cos = staticmethod(_cos)
    tanh = staticmethod(_tanh)


INTERVAL_MATH = _IntervalMath()
"""Pass as ``m`` to an equation of :mod:`vservo.systems` to evaluate it on intervals."""
