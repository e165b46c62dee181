"""The last block before the inner loop: the outer law's command, made safe and held.

Two rules, applied to whatever outer law runs the loop:

* held-velocity discretisation: the desired acceleration is zero between images (the
  law's velocity is held), so qddot_d is set to 0;
* no feature for longer than a timeout (the marker lost, the camera failing): the arm
  is stopped -- zero desired velocity and acceleration -- rather than driven by a
  stale image, until a feature arrives again.
"""

import typing

from vservo.systems.element import Element, FunctionKernel, Port

__all__ = ["guarded_command", "guard_element"]


def guarded_command(desired, age, timeout: float, held_velocity: bool) -> list:
    """[qdot_d, qddot_d] after the two rules (see the module docstring), a list."""
    n, blind = len(desired) // 2, age > timeout
    return [0.0 * desired[j] if blind or (held_velocity and j >= n) else desired[j]
            for j in range(2 * n)]


class GuardConstants(typing.NamedTuple):
    """The command guard's constants (:func:`guard_element`)."""

    timeout: float
    """Time without an image of the marker after which the arm is stopped (s)."""
    held_velocity: bool
    """Whether qddot_d is zeroed (the held-velocity discretisation)."""


def _guarded(t, step, x, desired, age, p, m):
    """The guard's output; ``p`` a :class:`GuardConstants`."""
    return (guarded_command(desired, age[0], p.timeout, p.held_velocity),)


def guard_element(size: int, timeout: float, held_velocity: bool,
                  name: str = "command_guard") -> Element:
    """The command guard as a loop element (the module docstring's two rules).

    Inputs ``desired`` (the law's [qdot_d, qddot_d], ``size`` = 2 n) and ``feature_age``
    (the time since the last image that showed the marker, s); output ``desired``: the
    arm stopped after ``timeout`` s without a feature, qddot_d zeroed when
    ``held_velocity``.
    """
    return Element(name, inputs=(Port("desired", size), Port("feature_age", 1)),
                   outputs=(Port("desired", size),),
                   direct=frozenset({"desired", "feature_age"}),
                   kernel=lambda T: FunctionKernel(
                       T, GuardConstants(float(timeout), bool(held_velocity)), output=_guarded),
                   doc="qddot_d zeroed in held-velocity; the arm stopped when blind")
