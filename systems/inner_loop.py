"""The inverse-dynamics joint-velocity inner loop with integral action (Kelly eq. 8-9).

    tau = M(q) [qddot_d + Kv qtilde_dot + Kp z] + C(q, qdot) qdot + g(q)     (Kelly eq. 8)
    dz/dt = qtilde_dot = qdot_d - qdot                                        (Kelly eq. 9)

M, C and g are the controller's own model (a :class:`RobotModel`, possibly not the
simulated robot's). With an exact model the closed loop is the linear system
d/dt [z, qtilde_dot] = [qtilde_dot, -Kp z - Kv qtilde_dot] (Kelly §3.1, read as in
docs/design.md, errata), whose eigenvalues are those of [[0, I], [-Kp, -Kv]].
"""

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.element import Element, Kernel, Port, scalar_math
from vservo.systems.planar_dynamics import dynamics_terms
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import documented_template

__all__ = [
    "velocity_loop_torque",
    "inner_loop_matrix",
    "VelocityInnerLoop",
    "VelocityInnerLoop_",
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


@TemplateSystem.define("VelocityInnerLoop_")
def VelocityInnerLoop_(T):
    """Scalar-generic inner loop; see :class:`VelocityInnerLoop`."""

    class Impl(LeafSystem_[T]):
        """Inverse-dynamics joint-velocity controller with integral state z (Kelly eq. 8-9).

        .. pydrake_system::

            name: VelocityInnerLoop
            input_ports:
            - state
            - desired
            output_ports:
            - torque

        ``state`` is the measured [q, qdot]; ``desired`` the desired joint velocity and
        acceleration [qdot_d, qddot_d]. With ``period`` > 0 the integral z is discrete:
        every period, at the same instants as the input samples, z gains ``period`` times
        the velocity error of the inputs held over the past period (forward Euler), and the
        torque is computed from z and the fresh inputs; at t = 0 the "past period" is the
        holds' primed values, as if the loop had run one period at rest before. With
        ``period`` = 0 z is continuous (the idealisation of the papers).
        """

        def _construct(self, model: RobotModel, Kp, Kv, period: float, converter=None):
            """Build the inner loop.

            Parameters
            ----------
            model : RobotModel
                The controller's model of the robot (its M, C, g).
            Kp : (n,) sequence of float
                Integral gain on z, diagonal (1/s^2).
            Kv : (n,) sequence of float
                Proportional gain on the velocity error, diagonal (1/s).
            period : float
                Update period of the discrete integral (s); 0 for a continuous z.
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            self.model = model
            self.Kp = np.asarray(Kp, dtype=float)
            self.Kv = np.asarray(Kv, dtype=float)
            self._period = float(period)
            self._model = model.ToScalarType(T)
            self._scratch = self._model.DeclareScratchContext(self)
            n = self._n = model.n
            self.state_input = self.DeclareVectorInputPort("state", 2 * n)
            self.desired_input = self.DeclareVectorInputPort("desired", 2 * n)
            if period > 0:
                self._z = self.DeclareDiscreteState(n)
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update_z)
                z_ticket = self.discrete_state_ticket(self._z)
            else:
                self.DeclareContinuousState(n)
                z_ticket = self.all_state_ticket()
            tickets = {self.input_port_ticket(p.get_index()) for p in
                       (self.state_input, self.desired_input)}
            self.torque_output = self.DeclareVectorOutputPort(
                "torque", n, self._calc_torque, prerequisites_of_calc=tickets | {z_ticket})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.model, other.Kp, other.Kv, other.period,
                            converter=converter)

        @property
        def period(self) -> float:
            """Update period of z (s); 0 when z is continuous."""
            return self._period

        def z(self, context):
            """The integral state z."""
            if self._period > 0:
                return context.get_discrete_state(self._z).CopyToVector()
            return context.get_continuous_state_vector().CopyToVector()

        def set_z(self, context, z) -> None:
            """Set the integral state z."""
            if self._period > 0:
                context.SetDiscreteState(self._z, z)
            else:
                context.SetContinuousState(z)

        def _velocity_error(self, context):
            n = self._n
            return self.desired_input.Eval(context)[:n] - self.state_input.Eval(context)[n:]

        def _update_z(self, context, discrete_state):
            z = context.get_discrete_state(self._z).CopyToVector()
            discrete_state.set_value(self._z, z + self._period * self._velocity_error(context))

        def DoCalcTimeDerivatives(self, context, derivatives):
            """dz/dt = qdot_d - qdot (Kelly eq. 9), for the continuous variant."""
            if self._period > 0:
                return
            derivatives.get_mutable_vector().SetFromVector(self._velocity_error(context))

        def _calc_torque(self, context, output: BasicVector_[T]):
            n = self._n
            x = self.state_input.Eval(context)
            desired = self.desired_input.Eval(context)
            M, Cqdot, g = self._model.dynamics(x[:n], x[n:], context=self._scratch.Eval(context))
            output.SetFromVector(velocity_loop_torque(
                M, Cqdot, g, desired[n:], desired[:n] - x[n:], self.z(context), self.Kp,
                self.Kv))

    return Impl


VelocityInnerLoop = documented_template(VelocityInnerLoop_[None])
"""The inner loop in double; ``VelocityInnerLoop_[T]`` for other scalar types."""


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
        if self.planar:   # the closed form of the same model (Kelly eq. 1), a fast path
            M, Cqdot, g = dynamics_terms(*state, self.planar, self.m)
        else:
            M, Cqdot, g = self.models[0].dynamics(state[:n], state[n:], context=scratch[0])
        return [velocity_loop_torque(M, Cqdot, g, desired[n:],                # Kelly eq. 8
                                     [desired[j] - state[n + j] for j in range(n)], x,
                                     self.Kp, self.Kv)]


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
