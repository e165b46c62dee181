"""The reference of the hybrid loop (CH §5): a pixel held while the distance moves.

s*(t) = [I*, J*, d_I*(t)]: the tool centre stays on the projection ray of (I*, J*) while
its distance from the optical centre goes out by ``travel`` and back,

    d_I*(t) = d0 + travel (1 - cos(2 pi (t - t0) / T)) / 2,   t0 <= t <= t0 + T,

with zero speed at both ends -- the visual constraint surface motion of CH §4-5.
"""

import math
import typing

import numpy as np

from vservo.systems.element import Element, FunctionKernel, Port

__all__ = ["ray_reference", "ray_reference_element"]


class RayConstants(typing.NamedTuple):
    """The ray reference's constants (the arguments of :func:`ray_reference`)."""

    I: float
    """The target pixel's column I* (px)."""
    J: float
    """The target pixel's row J* (px)."""
    d0: float
    """The distance d_I* before and after the motion (m)."""
    travel: float
    """How far out along the ray the motion goes (m)."""
    t0: float
    """When the motion starts (s)."""
    duration: float
    """How long the motion out and back takes (s)."""


def ray_terms(t, p, m):
    """[s*, ds*/dt, d2s*/dt2] at time t (s* = [I*, J*, d_I*]); ``p`` a RayConstants."""
    d, d_dot, d_ddot = p.d0 + 0.0 * t, 0.0 * t, 0.0 * t
    if p.t0 <= t <= p.t0 + p.duration:
        w = 2 * math.pi / p.duration
        phase = w * (t - p.t0)
        d = p.d0 + 0.5 * p.travel * (1 - m.cos(phase))
        d_dot = 0.5 * p.travel * w * m.sin(phase)
        d_ddot = 0.5 * p.travel * w * w * m.cos(phase)
    return (p.I, p.J, d, 0.0, 0.0, d_dot, 0.0, 0.0, d_ddot)


def ray_reference(t: float, target_px, d0: float, travel: float, t0: float,
                  duration: float) -> np.ndarray:
    """[s*, ds*/dt, d2s*/dt2] at time t (s* = [I*, J*, d_I*])."""
    constants = RayConstants(float(target_px[0]), float(target_px[1]), d0, travel, t0,
                             duration)
    return np.array(ray_terms(float(t), constants, math))


def _ray(t, step, x, p, m):
    """The reference's output at t."""
    return (ray_terms(t, p, m),)


def _ray_rows(times, u_rows, p) -> list:
    """The reference at many times."""
    return [np.array([ray_terms(float(t), p, math) for t in times]).reshape(-1, 9)]


def ray_reference_element(target_px, d0: float, travel: float, t0: float, duration: float,
                          *, name: str = "target") -> Element:
    """The ray reference as a loop element: ``target`` = [s*, ds*/dt, d2s*/dt2] at t.

    The arguments are those of :func:`ray_reference`.
    """
    constants = RayConstants(float(target_px[0]), float(target_px[1]), float(d0),
                             float(travel), float(t0), float(duration))
    return Element(name, outputs=(Port("target", 9),), timed=True,
                   kernel=lambda T: FunctionKernel(T, constants, output=_ray, rows=_ray_rows),
                   doc="the pixel held while the distance moves out and back (CH §5)")
