"""Joint encoders: the joint angles the controllers read, in whole counts.

One of the kinematic errors of CH §4: the robot knows its joint angles only to the
resolution of its encoders. An incremental encoder on the motor shaft counts
``counts_per_rev`` times per motor revolution, so one count is, at the joint,

    count = 2 pi / (counts_per_rev |G|)          (G: motor turns per joint turn)

and the reading is q_hat = round(q / count) count: sampled and held every control period
(:func:`encoder_element`), and read at the instant an image reaches the controller by
whatever samples the joints then (:func:`encoder_reading_element`); the velocity is read
as it is (the Unimate boards' velocity filter is not modelled: no source for it was found).

PUMA 560 resolution: the counts per degree of each joint, ``PUMA560_COUNTS_PER_DEGREE``,
are those of S. Graves (Texas A&M), "Puma 560 encoders->degrees", comp.robotics,
4 Oct 1990, for the Unimate controller's servo interface (joint 6 with its
divide-by-two bit set). With the toolbox gear ratios G they are 1000 counts per motor
revolution (250-line encoders read in quadrature) on joints 1, 3, 4 and 5, 800 on joint
2 and 500 on joint 6 (1000 halved): ``PUMA560_COUNTS_PER_MOTOR_REV``. The coupling of the
wrist (joint 6's motor also turns with joint 5, by -0.18 of it, per the same post) is not
modelled: each joint is quantised on its own.
"""

import math
import typing

import numpy as np

from vservo.systems.element import Element, FunctionKernel, Kernel, Port, state_output
from vservo.systems.robots import PumaParameters

__all__ = [
    "PUMA560_COUNTS_PER_DEGREE",
    "PUMA560_COUNTS_PER_MOTOR_REV",
    "count_size",
    "puma560_count_sizes",
    "quantise",
    "encoder_element",
    "encoder_reading_element",
]

PUMA560_COUNTS_PER_DEGREE = (173.92, 239.59, 149.18, 211.21, 199.79, 106.51)
"""Encoder counts per joint degree, joints 1-6 (Graves 1990; magnitudes, signs dropped)."""

PUMA560_COUNTS_PER_MOTOR_REV = (1000, 800, 1000, 1000, 1000, 500)
"""Counts per motor revolution: ``PUMA560_COUNTS_PER_DEGREE`` x 360 / |G|, toolbox G."""


def count_size(counts_per_rev, gear_ratio):
    """Joint angle of one encoder count, 2 pi / (counts_per_rev |G|) (rad).

    Parameters
    ----------
    counts_per_rev : float or array-like
        Encoder counts per motor revolution (after quadrature decoding).
    gear_ratio : float or array-like
        Motor turns per joint turn G (its sign, the direction, does not matter).

    Returns
    -------
    float or ndarray

    """
    return 2.0 * math.pi / (np.asarray(counts_per_rev, dtype=float) * np.abs(gear_ratio))


def puma560_count_sizes(params: PumaParameters) -> np.ndarray:
    """Count sizes of the PUMA 560's six joints (rad), with the gear ratios of ``params``."""
    return count_size(PUMA560_COUNTS_PER_MOTOR_REV, [j.G for j in params.joints])


def quantise(q, count):
    """The encoder reading round(q / count) count of joint angles q.

    For AutoDiffXd the value is quantised and the derivatives are those of the
    identity: a quantiser has zero slope almost everywhere, but its average gain is 1,
    and a linearisation through it must still see the joint angle (with zero slope the
    loop would look open). The quantisation error then enters as a disturbance.

    Parameters
    ----------
    q : float, ndarray of float or of AutoDiffXd
        Joint angles (rad).
    count : float or array-like
        Count size of each joint (rad), broadcast against q.

    Returns
    -------
    Same type and shape as q.

    """
    q = np.asarray(q)
    count = np.asarray(count, dtype=float)
    if count.shape != q.shape:
        count = np.broadcast_to(count, q.shape)
    if q.dtype != object:
        return np.round(q / count) * count
    flat = [x + (np.round(x.value() / c) * c - x.value())
            for x, c in zip(q.ravel(), count.ravel(), strict=True)]
    return np.array(flat, dtype=object).reshape(q.shape)


class EncoderConstants(typing.NamedTuple):
    """The encoders' constants (:func:`encoder_element`)."""

    n: int
    """Number of joints."""
    counts: np.ndarray
    """Count size per joint (rad); empty for exact encoders."""
    noise_sd: float
    """Standard deviation of the noise on the positions (rad); 0 for none."""


def _read(t, step, x, state, p, m):
    """The encoders' reading of [q, qdot], in whole counts if counted (``p``: constants)."""
    n = p.n
    return _whole([state[j] for j in range(n)], p.counts) + [state[n + j] for j in range(n)]


def _read_noisy(t, step, x, state, draws, p, m):
    """The reading with Gaussian noise on the positions (``p``: EncoderConstants)."""
    n = p.n
    q = [state[j] + p.noise_sd * draws[j] for j in range(n)]
    return _whole(q, p.counts) + [state[n + j] for j in range(n)]


def _whole(q, counts):
    """Floats in whole counts (:func:`quantise`'s rounding, half to even).

    As they are without counts (an empty ``counts``); a non-finite angle is read as it
    is, for the run's divergence check to see.
    """
    if len(counts) == 0:
        return q
    return [round(q[j] / counts[j]) * counts[j] if math.isfinite(q[j]) else q[j]
            for j in range(len(q))]


def _reading(t, step, x, state, p, m):
    """The reading as a stateless element's output (:func:`_read`)."""
    return (_read(t, step, x, state, p, m),)


def _reading_noisy(t, step, x, state, draws, p, m):
    """The noisy reading as a stateless element's output (:func:`_read_noisy`)."""
    return (_read_noisy(t, step, x, state, draws, p, m),)


class _EncoderKernel(Kernel):
    """The encoders in AutoDiffXd with counts: :func:`quantise` keeps the derivatives.

    ``held``: the hold's kernel (its state is the reading at the last control instant);
    otherwise the reading now, with no state.
    """

    def __init__(self, n: int, counts, noise_sd: float, held: bool):
        self.n, self.counts, self.noise_sd, self.held = n, counts, noise_sd, held

    def _read(self, u) -> list:
        n, x = self.n, u[0]
        q = x[:n]
        if self.noise_sd > 0:
            q = [q[j] + self.noise_sd * u[1][j] for j in range(n)]
        return [*quantise(q, self.counts), *x[n:]]

    def update(self, instant, x, u, scratch):
        return self._read(u)

    def start(self, instant, x, u, scratch):
        return self._read(u)

    def output(self, instant, x, u, scratch):
        return [x] if self.held else [self._read(u)]


def _encoder_kernel(T, n: int, counts, noise_sd: float, held: bool) -> Kernel:
    """The encoders' kernel in T: functions, or :class:`_EncoderKernel` for AutoDiffXd counts."""
    if counts is not None and T is not float:
        return _EncoderKernel(n, counts, noise_sd, held)
    whole = np.array(counts if counts is not None else [], dtype=float)
    noisy = noise_sd > 0
    params = EncoderConstants(n, whole, float(noise_sd))
    if not held:
        return FunctionKernel(T, params, output=_reading_noisy if noisy else _reading)
    read = _read_noisy if noisy else _read
    return FunctionKernel(T, params, output=state_output, update=read, start=read)


def _encoder_ports(n: int, counts, noise_sd: float) -> tuple:
    """The encoders' input ports and their checked count sizes (a tuple, or None)."""
    inputs = (Port("state", 2 * n),) + ((Port("noise", 2 * n),) if noise_sd > 0 else ())
    if counts is not None:
        values = np.asarray(counts, dtype=float)
        if values.shape != (n,) or not np.all(np.isfinite(values) & (values > 0)):
            raise ValueError("encoder count sizes must be positive finite numbers, one per "
                             f"joint; got {values.tolist()}")
        counts = tuple(values.tolist())
    return inputs, counts


def encoder_element(n: int, *, counts=None, noise_sd: float = 0.0,
                    name: str = "encoders") -> Element:
    """The joint encoders, sampled every T_c: [q, qdot] read, noisy and counted if asked.

    Parameters
    ----------
    n : int
        Number of joints.
    counts : array-like, optional
        Count size per joint (rad): positions are read in whole counts (:func:`quantise`).
    noise_sd : float
        Standard deviation of Gaussian noise on the positions (rad), from the input
        ``noise`` (standard normal draws, 2n of them, the last n unused).
    name : str
        The element's name.

    Raises
    ------
    ValueError
        For count sizes that are not one positive finite number per joint.

    """
    inputs, counts = _encoder_ports(n, counts, noise_sd)
    return Element(name, inputs=inputs, outputs=(Port("state", 2 * n),),
                   state=tuple(f"state[{k}]" for k in range(2 * n)),
                   kernel=lambda T: _encoder_kernel(T, n, counts, float(noise_sd), True),
                   doc="the joint encoders, read every T_c")


def encoder_reading_element(n: int, *, counts=None, noise_sd: float = 0.0,
                            name: str = "encoder_reading") -> Element:
    """The encoders' reading now, not held: what a hold of the joints at an image's arrival reads.

    At a control instant it equals the reading that :func:`encoder_element` takes then
    (the same inputs, the same noise draw), not the one it holds from the instant before.

    The parameters are :func:`encoder_element`'s.
    """
    inputs, counts = _encoder_ports(n, counts, noise_sd)
    return Element(name, inputs=inputs, outputs=(Port("state", 2 * n),),
                   direct=frozenset(p.name for p in inputs),
                   kernel=lambda T: _encoder_kernel(T, n, counts, float(noise_sd), False),
                   doc="the joint encoders' reading at the instant")
