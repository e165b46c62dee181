"""Gaussian noise on a signal: standard normal draws from Drake's RandomSource, scaled, added.

Used for the camera's pixel noise and the pixel noise of CH's calibration (the encoders
add their own noise before counting, :mod:`vservo.systems.encoders`):
:func:`noise_element` adds ``sigma`` times the draws of its input, which
:func:`AddDraws` makes fresh every period. The random source is seeded through the
diagram's random context (the handle's ``random_seed``), so a noisy run is repeatable.
"""

from pydrake.common import RandomDistribution
from pydrake.systems.primitives import RandomSource

from vservo.systems.element import Element, Kernel, Port

__all__ = ["AddDraws", "noise_element"]


def AddDraws(builder, size: int, period: float, *, name: str):
    """Standard normal draws, ``size`` of them, fresh every ``period`` s; the output port.

    The draws of a noise element (:func:`noise_element`), seeded through the diagram's
    random context like every RandomSource.
    """
    source = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, size, period))
    source.set_name(name)
    return source.get_output_port()


class _NoiseKernel(Kernel):
    def __init__(self, sigma):
        self.sigma = sigma

    def output(self, instant, x, u, scratch):
        value, draws = u
        return [[v + s * d for v, s, d in zip(value, self.sigma, draws, strict=True)]]


def noise_element(signal: str, sigma, *, name: str) -> Element:
    """``signal`` plus Gaussian noise of standard deviation ``sigma[i]`` (input ``draws``)."""
    n = len(sigma)
    sigma = tuple(float(s) for s in sigma)
    return Element(name, inputs=(Port(signal, n), Port("draws", n)),
                   outputs=(Port(signal, n),), direct=frozenset({signal, "draws"}),
                   kernel=lambda T: _NoiseKernel(sigma),
                   doc=f"Gaussian noise on {signal}")
