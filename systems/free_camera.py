"""A free-flying camera: its pose X_WC moved exactly by a twist held over a control step.

The literature's simulators (ViSP's ``vpSimulatorCamera``, Corke's toolboxes) servo a
camera that is a kinematic body: the commanded twist v_c = (v, ω), in the camera's own
frame and linear part first (as C&H 2006 write it), is held over the step T and the pose
follows it exactly,

    X_WC(t + T) = X_WC(t) exp(T [v; ω]^)

with exp the exponential of se(3): for φ = T ω (θ = |φ|) and ρ = T v,

    R = I + (sin θ / θ) [φ]x + ((1 - cos θ) / θ²) [φ]x²
    p = (I + ((1 - cos θ) / θ²) [φ]x + ((θ - sin θ) / θ³) [φ]x²) ρ

(the coefficients from their series below θ² = 1e-6, where the closed forms lose
digits; the derivatives in AutoDiffXd stay finite at θ = 0). The pose is a pose vector
(:mod:`vservo.systems.pose_vector`); :class:`FreeCamera` is the Drake system (scalar-
generic: it converts to AutoDiffXd).
"""

import sys

import numpy as np
import pydrake.math as drake_math
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform_
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import scalar_math
from vservo.systems.pose_vector import POSE_SIZE, compose_poses, to_transform, to_vector
from vservo.systems.scalars import documented_template

__all__ = ["twist_exponential", "advance", "advance_transform", "FreeCamera", "FreeCamera_"]

_SERIES = 1e-6
"""Below this θ² the exponential's coefficients are taken from their series."""


def _coefficients(theta2, m) -> tuple:
    """(sin θ / θ, (1 - cos θ) / θ², (θ - sin θ) / θ³) for θ² = ``theta2``."""
    if theta2 < _SERIES:
        return (1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0,
                0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0,
                1.0 / 6.0 - theta2 / 120.0 + theta2 * theta2 / 5040.0)
    theta = m.sqrt(theta2)
    half = m.sin(0.5 * theta)
    sine = m.sin(theta)
    return (sine / theta, 2.0 * half * half / theta2, (theta - sine) / (theta2 * theta))


def twist_exponential(twist, T, m) -> list:
    """exp(T [v; ω]^) as a pose vector, for the twist (v, ω) of 6 scalars held over T.

    See the module docstring; ``m`` is the scalar type's math module
    (:func:`~vservo.systems.element.scalar_math`).
    """
    rho = (T * twist[0], T * twist[1], T * twist[2])
    phi = (T * twist[3], T * twist[4], T * twist[5])
    theta2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    A, B, C = _coefficients(theta2, m)
    K = ((0.0, -phi[2], phi[1]), (phi[2], 0.0, -phi[0]), (-phi[1], phi[0], 0.0))
    out = [0.0 * theta2] * POSE_SIZE
    for i in range(3):
        for j in range(3):   # K² = φ φᵀ - θ² I
            out[3 * i + j] = A * K[i][j] + B * phi[i] * phi[j]
        out[4 * i] = out[4 * i] + 1.0 - B * theta2
    cross = (phi[1] * rho[2] - phi[2] * rho[1], phi[2] * rho[0] - phi[0] * rho[2],
             phi[0] * rho[1] - phi[1] * rho[0])
    dot = phi[0] * rho[0] + phi[1] * rho[1] + phi[2] * rho[2]
    for i in range(3):
        out[9 + i] = rho[i] + B * cross[i] + C * (phi[i] * dot - theta2 * rho[i])
    return out


def advance(X_WC, twist, T, m) -> list:
    """X_WC exp(T [v; ω]^): the pose vector after the twist (camera frame) held over T."""
    return compose_poses(X_WC, twist_exponential(twist, T, m))


def advance_transform(X_WC, twist, T: float):
    """:func:`advance` of a ``RigidTransform`` (float or AutoDiffXd), as one."""
    return to_transform(advance(to_vector(X_WC), list(twist), T,
                                            drake_math))


# its module named, not found from the call stack (inspect.stack: a second per import)
@TemplateSystem.define("FreeCamera_", scope=sys.modules[__name__])
def FreeCamera_(T):
    """Scalar-generic free-flying camera; see :class:`FreeCamera`."""

    class Impl(LeafSystem_[T]):
        """A kinematic camera whose twist, held over each step, moves its pose exactly.

        .. pydrake_system::

            name: FreeCamera
            input_ports:
            - twist
            output_ports:
            - pose
            - X_WC
        """

        def _construct(self, X_WC, period: float, converter=None):
            """A camera starting at ``X_WC``, its pose advanced every ``period``.

            Parameters
            ----------
            X_WC : RigidTransform
                The camera's pose in the world at t = 0 (its default state).
            period : float
                The control step T (s): at t = k T the pose becomes X_WC exp(T [v; ω]^)
                with the twist (v, ω) then at the input.
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            Its input ``twist`` is (v, ω) in the camera frame (m/s, rad/s); its outputs
            are ``pose`` (X_WC as a pose vector, :mod:`vservo.systems.pose_vector`: the
            state) and ``X_WC`` (a ``RigidTransform``).

            """
            LeafSystem_[T].__init__(self, converter)
            if not period > 0:
                raise ValueError(f"the free camera's period must be positive, got {period!r}")
            self.X_WC, self.period = X_WC, float(period)
            self._m = scalar_math(T)
            self._twist = self.DeclareVectorInputPort("twist", 6)
            self._state = self.DeclareDiscreteState(
                BasicVector_[T](np.array([float(v) for v in to_vector(X_WC)])))
            self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)
            self.DeclareStateOutputPort("pose", self._state)
            self.DeclareAbstractOutputPort(
                "X_WC", lambda: AbstractValue.Make(RigidTransform_[T]()),
                lambda context, value: value.set_value(to_transform(
                    self._pose(context))),
                prerequisites_of_calc={self.discrete_state_ticket(self._state)})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.X_WC, other.period, converter=converter)

        def _pose(self, context) -> list:
            return context.get_discrete_state(self._state).CopyToVector().tolist()

        def set_pose(self, context, X_WC) -> None:
            """Set the camera's pose in ``context`` (a ``RigidTransform``)."""
            context.SetDiscreteState(self._state, np.array(to_vector(X_WC)))

        def _update(self, context, discrete_state):
            twist = self._twist.Eval(context).tolist()
            discrete_state.set_value(self._state, advance(self._pose(context), twist,
                                                          self.period, self._m))

    return Impl


FreeCamera = documented_template(FreeCamera_[None])
"""The free camera in double; ``FreeCamera_[T]`` for other scalar types."""
