"""Hybrid vision/position control of CH §5: I, J by vision, d by the joint encoders.

The controlled variables are s = [I, J, d_I]: the tool centre's image coordinates,
measured by the camera, and its distance from the optical centre along the axis,
d_I = a . P - C_a (CH eq. 14), computed from forward kinematics of the measured joints,
never from the image. The resolved-rate law drives s to a reference s*(t):

    e = s* - s
    v = J_CH^-1 (ds*/dt + gain e)                      (CH eq. 16-18, resolved rate)

with J_CH the hybrid Jacobian of CH eq. 18 built from the (estimated) calibration at the
measured (I, J, d_I). The tool's orientation is held by w = k_R vee(R* R^T), and the
spatial velocity [w; v] becomes joint velocities by damped least squares on the tool's
Jacobian (damping only near singularities). For the continuous idealisation the law's
time derivative gives qddot_d, with the feature rate estimated through the Jacobians
(ds/dt = J_CH J_v qdot, as Kelly eq. 10 does); then, with exact models, the closed loop
is block-triangular and its eigenvalues are those of the inner loop, of -k_R and of
-gain J_true J_est^-1.
"""

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import inv
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.ch_projection import CHParameters, ch_hybrid_jacobian
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import documented_template, to_float

__all__ = [
    "orientation_error",
    "damped_least_squares",
    "hybrid_jacobian_rate",
    "HybridLaw",
    "measured_task",
    "hybrid_command",
    "HybridOuterLoop",
    "HybridOuterLoop_",
]


def orientation_error(R_ref, R):
    """Vee of the skew part of R_ref R^T: the rotation (axis times sin angle) still to go."""
    E = R_ref @ R.T
    return 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])


def damped_least_squares(J, damping: float, threshold: float = 0.05):
    """The damped inverse J^T (J J^T + mu^2 I)^-1, damped only near singularities.

    mu^2 = damping^2 (1 - (sigma_min / threshold)^2) when the smallest singular value
    sigma_min of J is below ``threshold``, else 0 (the exact inverse). Joint velocities
    are this matrix times a spatial velocity.
    """
    values = np.array([[to_float(x) for x in row] for row in J])
    sigma_min = np.linalg.svd(values, compute_uv=False)[-1]
    mu2 = damping**2 * (1.0 - (sigma_min / threshold) ** 2) if sigma_min < threshold else 0.0
    return J.T @ inv(J @ J.T + mu2 * np.eye(J.shape[0]))


def hybrid_jacobian_rate(I, J, d_I, s_dot, p: CHParameters):
    """Time derivative of the hybrid Jacobian of CH eq. 18 along ds/dt = s_dot."""
    I_dot, J_dot, d_dot = s_dot
    row_I = -(p.a * I_dot) / d_I - (p.H - p.a * I) * d_dot / d_I**2
    row_J = -(p.a * J_dot) / d_I - (p.V - p.a * J) * d_dot / d_I**2
    return np.vstack([row_I, row_J, 0.0 * p.a])


@dc.dataclass(frozen=True)
class HybridLaw:
    """The constants of CH's hybrid law: what the controller knows and its gains."""

    model: RobotModel
    """The controller's model of the robot (kinematics)."""
    frame: str
    """The tool frame whose centre is imaged."""
    camera: CHParameters
    """The calibration the controller uses (H, V, a, C_H, C_V, C_a)."""
    gain: float
    """Resolved-rate gain on s = [I, J, d_I] (1/s)."""
    orientation_gain: float
    """Gain k_R of the held tool orientation (1/s)."""
    R_ref: np.ndarray
    """The tool orientation held (world, 3 x 3)."""
    damping: float
    """Largest damping of the damped least-squares solution."""


def measured_task(law: HybridLaw, model: RobotModel, plant_context, q, feature):
    """Measured s = [I, J, d_I]: vision for I, J; encoders for d_I (CH eq. 14).

    ``model`` is ``law.model`` in the scalar type of ``q`` and ``plant_context`` its
    context.
    """
    P = model.position(q, law.frame, context=plant_context)
    return np.array([feature[0], feature[1], P @ law.camera.a - law.camera.C_a])


def hybrid_command(law: HybridLaw, model: RobotModel, plant_context, x, reference, feature):
    """[qdot_d, qddot_d] of CH eq. 16-18 from the measured state, reference and feature.

    Parameters
    ----------
    law : HybridLaw
        The law's constants.
    model, plant_context :
        ``law.model`` in the scalar type of ``x``, and a context of it.
    x : array
        The measured [q, qdot] (rad, rad/s).
    reference : array
        [s*, ds*/dt, d2s*/dt2] with s* = [I*, J*, d_I*].
    feature : array
        The measured [I, J] (px).

    """
    camera, gain, k_R = law.camera, law.gain, law.orientation_gain
    n, frame = len(x) // 2, law.frame
    q, qdot = x[:n], x[n:]
    s = measured_task(law, model, plant_context, q, feature)
    e = reference[:3] - s
    J_CH = ch_hybrid_jacobian(s[0], s[1], s[2], camera)                  # CH eq. 18
    J_CH_inv = inv(J_CH)
    w_task = reference[3:6] + gain * e
    v = J_CH_inv @ w_task                                   # CH eq. 16-18, resolved rate
    R = model.pose(q, frame, context=plant_context).rotation().matrix()
    w = k_R * orientation_error(law.R_ref, R)
    J_G = model.spatial_jacobian(q, frame, context=plant_context)
    J_G_inv = damped_least_squares(J_G, law.damping)
    qdot_d = J_G_inv @ np.concatenate([w, v])
    V_now = J_G @ qdot                                      # [w; p_dot] of the tool
    s_dot = J_CH @ V_now[3:]                                # ds/dt through CH eq. 18
    e_dot = reference[3:6] - s_dot
    J_CH_dot = hybrid_jacobian_rate(s[0], s[1], s[2], s_dot, camera)
    v_dot = J_CH_inv @ (reference[6:9] + gain * e_dot) - J_CH_inv @ (
        J_CH_dot @ (J_CH_inv @ w_task))
    w_dot = -k_R * V_now[:3]
    bias = model.spatial_bias(q, qdot, frame, context=plant_context)
    qddot_d = J_G_inv @ (np.concatenate([w_dot, v_dot]) - bias)
    return np.concatenate([qdot_d, qddot_d])


@TemplateSystem.define("HybridOuterLoop_")
def HybridOuterLoop_(T):
    """Scalar-generic hybrid outer loop; see :class:`HybridOuterLoop`."""

    class Impl(LeafSystem_[T]):
        """Resolved-rate hybrid vision/position law (CH §5) to joint velocity and acceleration.

        .. pydrake_system::

            name: HybridOuterLoop
            input_ports:
            - feature
            - state
            - target
            output_ports:
            - desired
            - task

        ``feature`` is the measured [I, J] (px); ``state`` the measured [q, qdot] (rad,
        rad/s); ``target`` the reference [s*, ds*/dt, d2s*/dt2] with s* = [I*, J*, d_I*]
        (px, m, and their rates). ``desired`` is [qdot_d, qddot_d] (rad/s, rad/s^2; in the
        held-velocity discretisation the diagram zeroes qddot_d after this block); ``task``
        the measured s = [I, J, d_I], d_I from the encoders (CH eq. 14).
        """

        def _construct(self, law: HybridLaw, converter=None):
            """Build the block of ``law``.

            ``law`` is a :class:`HybridLaw` (the controller's model, its calibration, the
            gains, the held orientation, the damping); ``converter`` is Drake's scalar
            conversion (TemplateSystem passes it).
            """
            LeafSystem_[T].__init__(self, converter)
            self.law = law
            model = law.model
            self._model = model.ToScalarType(T)
            self._scratch = self._model.DeclareScratchContext(self)
            n = self._n = model.n
            self.feature_input = self.DeclareVectorInputPort("feature", 2)
            self.state_input = self.DeclareVectorInputPort("state", 2 * n)
            self.target_input = self.DeclareVectorInputPort("target", 9)
            tickets = {self.input_port_ticket(p.get_index()) for p in
                       (self.feature_input, self.state_input, self.target_input)}
            self.desired_output = self.DeclareVectorOutputPort(
                "desired", 2 * n, self._calc_desired, prerequisites_of_calc=tickets)
            self.task_output = self.DeclareVectorOutputPort(
                "task", 3, self._calc_task, prerequisites_of_calc=tickets)
            # Drake marks every discrete state changed at each update of any (every T_c),
            # so the cached output is recomputed though its held inputs are not new.
            self._last = self.DeclareCacheEntry("last inputs and desired", ValueProducer(
                allocate=lambda: AbstractValue.Make({}), calc=lambda context, value: None),
                prerequisites_of_calc={self.nothing_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.law, converter=converter)

        def _task(self, context, plant_context):
            """Measured s = [I, J, d_I] (:func:`measured_task`)."""
            return measured_task(self.law, self._model, plant_context,
                                 self.state_input.Eval(context)[: self._n],
                                 self.feature_input.Eval(context))

        def _calc_task(self, context, output):
            output.SetFromVector(self._task(context, self._scratch.Eval(context)))

        def _calc_desired(self, context, output):
            if T is not float:
                output.SetFromVector(self._desired(context))
                return
            key = b"".join(port.Eval(context).tobytes() for port in
                           (self.feature_input, self.state_input, self.target_input))
            last = self._last.Eval(context)
            if last.get("key") != key:
                last["key"], last["desired"] = key, self._desired(context)
            output.SetFromVector(last["desired"])

        def _desired(self, context):
            """[qdot_d, qddot_d] of CH eq. 16-18 (:func:`hybrid_command`)."""
            return hybrid_command(self.law, self._model, self._scratch.Eval(context),
                                  self.state_input.Eval(context),
                                  self.target_input.Eval(context),
                                  self.feature_input.Eval(context))

    return Impl


HybridOuterLoop = documented_template(HybridOuterLoop_[None])
"""The hybrid outer loop in double; ``HybridOuterLoop_[T]`` for other scalar types."""
