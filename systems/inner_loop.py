"""The inverse-dynamics joint-velocity inner loop with integral action (Kelly eq. 8-9).

    tau = M(q) [qddot_d + Kv qtilde_dot + Kp z] + C(q, qdot) qdot + g(q)     (Kelly eq. 8)
    dz/dt = qtilde_dot = qdot_d - qdot                                        (Kelly eq. 9)

M, C and g are the controller's own model (a :class:`RobotModel`, possibly not the
simulated robot's). With an exact model the closed loop is the linear system
d/dt [z, qtilde_dot] = [qtilde_dot, -Kp z - Kv qtilde_dot] (Kelly §3.1, read as in
docs/design.md, errata), whose eigenvalues are those of [[0, I], [-Kp, -Kv]].
"""

import numpy as np

from vservo.systems.element import Element, Kernel, Port, scalar_math
from vservo.systems.planar_dynamics import dynamics_terms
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
    return [sum(M[i][j] * a[j] for j in range(n)) + Cqdot[i] + g[i] for i in range(n)]


def inner_loop_matrix(Kp, Kv) -> np.ndarray:
    """[[0, I], [-Kp, -Kv]]: the closed inner loop of Kelly eq. 8-9 in (z, qtilde_dot)."""
    n = len(Kp)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(Kp), -np.diag(Kv)]])


class _InnerLoopKernel(Kernel):
    def __init__(self, T, model: RobotModel, Kp, Kv, T_c: float):
        self.planar, self.m = model.planar, scalar_math(T)
        self.models = () if self.planar else (model,)
        self.Kp, self.Kv, self.T_c, self.n = tuple(Kp), tuple(Kv), T_c, model.n

    def update(self, instant, x, u, scratch):
        n, (state, desired) = self.n, u
        return [x[j] + self.T_c * (desired[j] - state[n + j]) for j in range(n)]  # eq. 9

    def derivatives(self, t, x, u, scratch):
        n, (state, desired) = self.n, u
        return [desired[j] - state[n + j] for j in range(n)]                 # Kelly eq. 9

    def output(self, instant, x, u, scratch):
        n, (state, desired) = self.n, u
        qtilde_dot = [desired[j] - state[n + j] for j in range(n)]
        if self.planar:   # the closed form of the same model (Kelly eq. 1), a fast path
            M, Cqdot, g = dynamics_terms(*state, self.planar, self.m)
            return [velocity_loop_torque(M, Cqdot, g, desired[n:], qtilde_dot, x,  # eq. 8
                                         self.Kp, self.Kv)]
        a = [desired[n + j] + self.Kv[j] * qtilde_dot[j] + self.Kp[j] * x[j]  # Kelly eq. 8
             for j in range(n)]                  # by inverse dynamics: M a + C qdot + g
        return [self.models[0].inverse_dynamics(state[:n], state[n:], a,
                                                context=scratch[0]).tolist()]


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
                   kernel=lambda T: _InnerLoopKernel(T, model.ToScalarType(T), Kp, Kv, T_c),
                   doc="inverse-dynamics joint-velocity loop with integral (Kelly eq. 8-9)")
