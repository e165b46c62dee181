"""Gaussian noise on a signal: standard normal draws from Drake's RandomSource, scaled, added.

Used for the camera's pixel noise and the pixel noise of CH's calibration (the encoders
add their own noise before counting, :mod:`vservo.systems.encoders`):
:func:`noise_element` adds ``sigma`` times the draws of its input, which
:func:`AddDraws` makes fresh every period. The random source is seeded through the
diagram's random context (the handle's ``random_seed``), so a noisy run is repeatable.
"""

import typing

from pydrake.common import RandomDistribution
from pydrake.systems.primitives import RandomSource

from vservo.systems.element import Element, FunctionKernel, Port

__all__ = ["AddDraws", "noise_element"]


def AddDraws(builder, size: int, period: float, *, name: str):
    """Standard normal draws, ``size`` of them, fresh every ``period`` s; the output port.

    The draws of a noise element (:func:`noise_element`), seeded through the diagram's
    random context like every RandomSource.
    """
    source = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, size, period))
    source.set_name(name)
    return source.get_output_port()


class NoiseConstants(typing.NamedTuple):
    """A noise element's constants (:func:`noise_element`)."""

    sigma: tuple
    """The standard deviation on each component of the signal."""


def _noisy(t, step, x, value, draws, p, m):
    """The signal plus sigma times the draws; ``p`` a :class:`NoiseConstants`."""
    return ([value[j] + p.sigma[j] * draws[j] for j in range(len(p.sigma))],)


def noise_element(signal: str, sigma, *, name: str) -> Element:
    """``signal`` plus Gaussian noise of standard deviation ``sigma[i]`` (input ``draws``)."""
    n = len(sigma)
    sigma = tuple(float(s) for s in sigma)
    return Element(name, inputs=(Port(signal, n), Port("draws", n)),
                   outputs=(Port(signal, n),), direct=frozenset({signal, "draws"}),
                   kernel=lambda T: FunctionKernel(T, NoiseConstants(sigma), output=_noisy),
                   doc=f"Gaussian noise on {signal}")
