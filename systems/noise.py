"""Gaussian noise on a signal, sampled at a period: Drake's RandomSource, scaled and added.

Used for the pixel noise of CH's calibration and the encoder noise fault. The random
source is seeded through the diagram's random context (the handle's ``random_seed``),
so a noisy run is repeatable.
"""

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, MatrixGain, RandomSource

from vservo.systems.element import Element, Kernel, Port

__all__ = ["AddGaussianNoise", "AddDraws", "noise_element"]


def AddGaussianNoise(builder, port, sigma, period: float, *, name: str, signal: str):
    """``port`` plus independent Gaussian noise of standard deviation ``sigma[i]``.

    Parameters
    ----------
    builder : DiagramBuilder
        Where to add the noise (one block named ``name``, ports named ``signal``).
    port : OutputPort
        The clean signal.
    sigma : sequence of float
        Standard deviation per component (0 for none).
    period : float
        A fresh draw every ``period`` s, held in between.
    name, signal : str
        The block's name and the name of its ports.

    Returns
    -------
    OutputPort
        The noisy signal.

    """
    n = port.size()
    inner = DiagramBuilder()
    source = inner.AddSystem(RandomSource(RandomDistribution.kGaussian, n, period))
    source.set_name("draws")
    scale = inner.AddSystem(MatrixGain(np.diag(np.asarray(sigma, dtype=float))))
    scale.set_name("sigma")
    adder = inner.AddSystem(Adder(2, n))
    adder.set_name("sum")
    inner.Connect(source.get_output_port(), scale.get_input_port())
    inner.Connect(scale.get_output_port(), adder.get_input_port(1))
    inner.ExportInput(adder.get_input_port(0), signal)
    inner.ExportOutput(adder.get_output_port(), signal)
    noise = inner.Build()
    noise.set_name(name)
    builder.AddSystem(noise)
    builder.Connect(port, noise.GetInputPort(signal))
    return noise.GetOutputPort(signal)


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
