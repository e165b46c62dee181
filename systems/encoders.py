"""Joint encoders: the quantised joint angles (and their differences) the controllers read.

One of the kinematic errors of CH §4: the robot knows its joint angles only to the
resolution of its encoders. An incremental encoder on the motor shaft counts
``counts_per_rev`` times per motor revolution, so one count is, at the joint,

    count = 2 pi / (counts_per_rev |G|)          (G: motor turns per joint turn)

and the reading is q_hat = round(q / count) count. The PUMA's servos have no
tachometers: velocity is the difference of successive position readings over the
servo period (assumed, as for any encoder-only servo; no source for the Unimate boards'
filter was found), qdot_hat_k = (q_hat_k - q_hat_{k-1}) / T.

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

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.robots import PumaParameters
from vservo.systems.scalars import documented_template

__all__ = [
    "PUMA560_COUNTS_PER_DEGREE",
    "PUMA560_COUNTS_PER_MOTOR_REV",
    "count_size",
    "puma560_count_sizes",
    "quantise",
    "QuantisedEncoders",
    "QuantisedEncoders_",
    "encoder_element",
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


@TemplateSystem.define("QuantisedEncoders_")
def QuantisedEncoders_(T):
    """Scalar-generic joint encoders; see :class:`QuantisedEncoders`."""

    class Impl(LeafSystem_[T]):
        """The joint state as the controllers read it: quantised, and differenced.

        .. pydrake_system::

            name: QuantisedEncoders
            input_ports:
            - state
            output_ports:
            - measured_state

        ``state`` is the robot's true [q, qdot]; ``measured_state`` the reading
        [q_hat, qdot_hat]. With ``period`` T > 0 the encoders are read every T (first
        at t = 0): q_hat_k = :func:`quantise` (q(kT)) and qdot_hat_k = (q_hat_k -
        q_hat_{k-1}) / T, both held until the next reading; it replaces the servo's
        sample-and-hold. The reading before t = 0 is taken as q(0) - T qdot(0), as if
        the robot had moved at its initial velocity for one period; an initialisation
        event sets it. With T = 0 (the continuous idealisation)
        the positions are quantised and qdot passes through: there is no previous
        reading to difference.

        The discrete state is [q_hat_{k-1}, q_hat_k, qdot_hat_k]; the first block
        differs from the second only until the first reading.
        """

        def _construct(self, counts, period: float, converter=None):
            LeafSystem_[T].__init__(self, converter)
            counts = np.asarray(counts, dtype=float)
            if counts.ndim != 1 or not np.all(np.isfinite(counts) & (counts > 0)):
                raise ValueError("encoder count sizes must be positive finite numbers, "
                                 f"one per joint; got {counts.tolist()}")
            if not (period >= 0 and math.isfinite(period)):
                raise ValueError(f"encoder period must be >= 0 s, got {period}")
            self._counts = counts
            self._period = float(period)
            n = self._n = counts.size
            self.state_input = self.DeclareVectorInputPort("state", 2 * n)
            if period > 0:
                self._reading = self.DeclareDiscreteState(3 * n)
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._read)
                self.DeclareInitializationDiscreteUpdateEvent(self._initialise)
                ticket = self.discrete_state_ticket(self._reading)
            else:
                ticket = self.input_port_ticket(self.state_input.get_index())
            self.measured_output = self.DeclareVectorOutputPort(
                "measured_state", 2 * n, self._calc_measured, prerequisites_of_calc={ticket})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._counts, other._period, converter=converter)

        @property
        def counts(self) -> np.ndarray:
            """Count size of each joint (rad)."""
            return self._counts.copy()

        @property
        def period(self) -> float:
            """Reading period T (s); 0 for the continuous idealisation."""
            return self._period

        def _primed(self, context):
            n, x = self._n, self.state_input.Eval(context)
            before = quantise(x[:n] - self._period * x[n:], self._counts)
            now = quantise(x[:n], self._counts)
            return np.concatenate([before, now, (now - before) / self._period])

        def _initialise(self, context, discrete_state):
            discrete_state.set_value(self._reading, self._primed(context))

        def _read(self, context, discrete_state):
            n = self._n
            previous = context.get_discrete_state(self._reading).CopyToVector()[:n]
            now = quantise(self.state_input.Eval(context)[:n], self._counts)
            discrete_state.set_value(
                self._reading, np.concatenate([now, now, (now - previous) / self._period]))

        def _calc_measured(self, context, output: BasicVector_[T]):
            n = self._n
            if self._period > 0:
                output.SetFromVector(context.get_discrete_state(self._reading).CopyToVector()[n:])
                return
            x = self.state_input.Eval(context)
            output.SetFromVector(np.concatenate([quantise(x[:n], self._counts), x[n:]]))

    return Impl


QuantisedEncoders = documented_template(QuantisedEncoders_[None])
"""The encoders in double; ``QuantisedEncoders_[T]`` for other scalar types."""


class _EncoderKernel(Kernel):
    def __init__(self, n: int, counts, noise_sd: float):
        self.n, self.counts, self.noise_sd = n, counts, noise_sd

    def _read(self, u) -> list:
        n, x = self.n, u[0]
        q = x[:n]
        if self.noise_sd > 0:
            q = [q[j] + self.noise_sd * u[1][j] for j in range(n)]
        if self.counts is not None:
            q = list(quantise(q, self.counts))
        return [*q, *x[n:]]

    def update(self, instant, x, u, scratch):
        return self._read(u)

    def start(self, instant, x, u, scratch):
        return self._read(u)

    def output(self, instant, x, u, scratch):
        return [x]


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

    """
    inputs = (Port("state", 2 * n),) + ((Port("noise", 2 * n),) if noise_sd > 0 else ())
    counts = None if counts is None else np.asarray(counts, dtype=float)
    return Element(name, inputs=inputs, outputs=(Port("state", 2 * n),),
                   state=tuple(f"state[{k}]" for k in range(2 * n)),
                   kernel=lambda T: _EncoderKernel(n, counts, float(noise_sd)),
                   doc="the joint encoders, read every T_c")
