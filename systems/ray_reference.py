"""The reference of the hybrid loop (CH §5): a pixel held while the distance moves.

s*(t) = [I*, J*, d_I*(t)]: the tool centre stays on the projection ray of (I*, J*) while
its distance from the optical centre goes out by ``travel`` and back,

    d_I*(t) = d0 + travel (1 - cos(2 pi (t - t0) / T)) / 2,   t0 <= t <= t0 + T,

with zero speed at both ends -- the visual constraint surface motion of CH §4-5.
"""

import math

import numpy as np

from vservo.systems.element import Element, Kernel, Port

__all__ = ["ray_reference", "ray_reference_element"]


def ray_reference(t: float, target_px, d0: float, travel: float, t0: float,
                  duration: float) -> np.ndarray:
    """[s*, ds*/dt, d2s*/dt2] at time t (s* = [I*, J*, d_I*])."""
    d, d_dot, d_ddot = d0, 0.0, 0.0
    if t0 <= t <= t0 + duration:
        w = 2 * math.pi / duration
        phase = w * (t - t0)
        d = d0 + 0.5 * travel * (1 - math.cos(phase))
        d_dot = 0.5 * travel * w * math.sin(phase)
        d_ddot = 0.5 * travel * w * w * math.cos(phase)
    return np.array([target_px[0], target_px[1], d, 0.0, 0.0, d_dot, 0.0, 0.0, d_ddot])


class _RayKernel(Kernel):
    def __init__(self, target_px, d0: float, travel: float, t0: float, duration: float):
        self.args = (target_px, d0, travel, t0, duration)

    def output(self, instant, x, u, scratch):
        return [ray_reference(instant.t, *self.args).tolist()]

    def output_rows(self, times, u_rows, scratch):
        return [np.array([ray_reference(t, *self.args) for t in times]).reshape(-1, 9)]


def ray_reference_element(target_px, d0: float, travel: float, t0: float, duration: float,
                          *, name: str = "target") -> Element:
    """The ray reference as a loop element: ``target`` = [s*, ds*/dt, d2s*/dt2] at t.

    The arguments are those of :func:`ray_reference`.
    """
    args = (tuple(map(float, target_px)), float(d0), float(travel), float(t0),
            float(duration))
    return Element(name, outputs=(Port("target", 9),), timed=True,
                   kernel=lambda T: _RayKernel(*args),
                   doc="the pixel held while the distance moves out and back (CH §5)")
