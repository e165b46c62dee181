"""The inverse-dynamics joint-velocity inner loop with integral action (Kelly eq. 8-9).

    tau = M(q) [qddot_d + Kv qtilde_dot + Kp z] + C(q, qdot) qdot + g(q)     (Kelly eq. 8)
    dz/dt = qtilde_dot = qdot_d - qdot                                        (Kelly eq. 9)

M, C and g are the controller's own model (a :class:`RobotModel`, possibly not the
simulated robot's). With an exact model the closed loop is the linear system
d/dt [z, qtilde_dot] = [qtilde_dot, -Kp z - Kv qtilde_dot] (Kelly §3.1, read as in
docs/design.md, errata), whose eigenvalues are those of [[0, I], [-Kp, -Kv]].
"""

import typing

import numpy as np

from vservo.systems.element import Element, FunctionKernel, Kernel, Port
from vservo.systems.planar_dynamics import arm_constants, dynamics_terms
from vservo.systems.robot_model import RobotModel

__all__ = [
    "velocity_loop_torque",
    "inner_loop_matrix",
    "inner_loop_element",
]


def velocity_loop_torque(M, Cqdot, g, qddot_d, qtilde_dot, z, Kp, Kv):
    """Joint torque of Kelly eq. 8; Kp and Kv are the diagonals of the gain matrices.

    In scalars (lists or arrays alike, any scalar type); returns a list of n torques.
    """
    n = len(g)
    a = [qddot_d[j] + Kv[j] * qtilde_dot[j] + Kp[j] * z[j] for j in range(n)]
    tau = []
    for i in range(n):
        row = M[i][0] * a[0]
        for j in range(1, n):
            row = row + M[i][j] * a[j]
        tau.append(row + Cqdot[i] + g[i])
    return tau


def inner_loop_matrix(Kp, Kv) -> np.ndarray:
    """[[0, I], [-Kp, -Kv]]: the closed inner loop of Kelly eq. 8-9 in (z, qtilde_dot)."""
    n = len(Kp)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(Kp), -np.diag(Kv)]])


class InnerLoopConstants(typing.NamedTuple):
    """The inner loop's constants as a loop element (:func:`inner_loop_element`)."""

    n: int
    """Number of joints."""
    T_c: float
    """Control period (s)."""
    Kp: tuple
    """Integral gains, diagonal (1/s^2)."""
    Kv: tuple
    """Velocity gains, diagonal (1/s)."""
    arm: tuple
    """The planar arm's constants of its closed-form M, C, g (Kelly eq. 1), or ()."""


def _integral(t, step, x, state, desired, p, m):
    """Z after a control period (Kelly eq. 9, sampled); ``p`` an InnerLoopConstants."""
    n = p.n
    return [x[j] + p.T_c * (desired[j] - state[n + j]) for j in range(n)]


def _rate(t, step, x, state, desired, p, m):
    """dz/dt = qtilde_dot (Kelly eq. 9, continuous); ``p`` an InnerLoopConstants."""
    n = p.n
    return [desired[j] - state[n + j] for j in range(n)]


def _planar_torque(t, step, x, state, desired, p, m):
    """The torque of Kelly eq. 8 with the arm's closed-form M, C, g (Kelly eq. 1).

    ``p`` is an :class:`InnerLoopConstants`.
    """
    n = p.n
    qtilde_dot = [desired[j] - state[n + j] for j in range(n)]
    M, Cqdot, g = dynamics_terms(state[0], state[1], state[2], state[3], p.arm, m)
    qddot_d = [desired[n + j] for j in range(n)]
    return (velocity_loop_torque(M, Cqdot, g, qddot_d, qtilde_dot, x, p.Kp, p.Kv),)   # eq. 8


class _InnerLoopKernel(Kernel):
    """The inner loop by the controller plant's inverse dynamics (any arm)."""

    def __init__(self, model: RobotModel, Kp, Kv, T_c: float):
        self.models = (model,)
        self.Kp, self.Kv, self.n = tuple(Kp), tuple(Kv), model.n
        self.constants = InnerLoopConstants(model.n, T_c, self.Kp, self.Kv, ())

    def update(self, instant, x, u, scratch):
        return _integral(instant.t, instant.step, x, *u, self.constants, None)

    def derivatives(self, t, x, u, scratch):
        return _rate(t, None, x, *u, self.constants, None)

    def output(self, instant, x, u, scratch):
        n, (state, desired) = self.n, u
        a = [desired[n + j] + self.Kv[j] * (desired[j] - state[n + j]) + self.Kp[j] * x[j]
             for j in range(n)]          # Kelly eq. 8 by inverse dynamics: M a + C qdot + g
        return [self.models[0].inverse_dynamics(state[:n], state[n:], a,
                                                context=scratch[0]).tolist()]


def _inner_kernel(T, model: RobotModel, Kp, Kv, T_c: float) -> Kernel:
    """The inner loop's kernel in T: functions for the planar arm, else inverse dynamics."""
    model = model.ToScalarType(T)
    Kp, Kv = tuple(map(float, Kp)), tuple(map(float, Kv))
    if model.planar is None:
        return _InnerLoopKernel(model, Kp, Kv, T_c)
    constants = InnerLoopConstants(model.n, float(T_c), Kp, Kv, arm_constants(model.planar))
    return FunctionKernel(T, constants, output=_planar_torque, update=_integral,
                          derivatives=_rate)


def inner_loop_element(model: RobotModel, Kp, Kv, T_c: float, *, continuous: bool = False,
                       name: str = "inner_loop") -> Element:
    """The inner loop (Kelly eq. 8-9) as a loop element, its integral z sampled or not.

    Sampled, z gains T_c times the velocity error of the period just ended at each
    instant, and the torque is computed from z and the fresh inputs.
    """
    n = model.n
    return Element(name, inputs=(Port("state", 2 * n), Port("desired", 2 * n)),
                   outputs=(Port("torque", n),), state=tuple(f"z[{j}]" for j in range(n)),
                   rate="continuous" if continuous else "discrete",
                   direct=frozenset({"state", "desired"}),
                   kernel=lambda T: _inner_kernel(T, model, Kp, Kv, T_c),
                   doc="inverse-dynamics joint-velocity loop with integral (Kelly eq. 8-9)")
