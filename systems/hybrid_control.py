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
from pydrake.math import inv

from vservo.systems.ch_projection import CHParameters, ch_hybrid_jacobian
from vservo.systems.element import Element, Kernel, Port
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import to_float

__all__ = [
    "orientation_error",
    "damped_least_squares",
    "hybrid_jacobian_rate",
    "HybridLaw",
    "hybrid_command",
    "hybrid_law_element",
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
    values = (np.array([[to_float(x) for x in row] for row in J]) if J.dtype == object
              else J)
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


def hybrid_command(law: HybridLaw, model: RobotModel, plant_context, x, reference, feature):
    """[qdot_d, qddot_d] of CH eq. 16-18, and the measured s = [I, J, d_I] it acted on.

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

    Returns
    -------
    (array, array)
        [qdot_d, qddot_d], and s = [I, J, d_I]: vision for I, J, the encoders for d_I
        (CH eq. 14).

    """
    camera, gain, k_R = law.camera, law.gain, law.orientation_gain
    n = len(x) // 2
    X, J_G, bias = model.frame_motion(x[:n], x[n:], law.frame, context=plant_context)
    s = np.array([feature[0], feature[1], X.translation() @ camera.a - camera.C_a])
    qdot = x[n:]
    e = reference[:3] - s
    J_CH = ch_hybrid_jacobian(s[0], s[1], s[2], camera)                  # CH eq. 18
    J_CH_inv = inv(J_CH)
    w_task = reference[3:6] + gain * e
    v = J_CH_inv @ w_task                                   # CH eq. 16-18, resolved rate
    w = k_R * orientation_error(law.R_ref, X.rotation().matrix())
    J_G_inv = damped_least_squares(J_G, law.damping)
    qdot_d = J_G_inv @ np.concatenate([w, v])
    V_now = J_G @ qdot                                      # [w; p_dot] of the tool
    s_dot = J_CH @ V_now[3:]                                # ds/dt through CH eq. 18
    e_dot = reference[3:6] - s_dot
    J_CH_dot = hybrid_jacobian_rate(s[0], s[1], s[2], s_dot, camera)
    v_dot = J_CH_inv @ (reference[6:9] + gain * e_dot) - J_CH_inv @ (
        J_CH_dot @ (J_CH_inv @ w_task))
    w_dot = -k_R * V_now[:3]
    qddot_d = J_G_inv @ (np.concatenate([w_dot, v_dot]) - bias)
    return np.concatenate([qdot_d, qddot_d]), s


class _LawKernel(Kernel):
    """CH's law; in double, the outputs of the last inputs are kept and given again.

    (The reference diagram evaluates the law at every T_c -- Drake marks every discrete
    state changed at each update -- though its held inputs change once per image.)
    """

    def __init__(self, T, law: HybridLaw):
        self.law, self.dtype = law, float if T is float else object
        self.models = (law.model.ToScalarType(T),)
        self.memo = T is float
        self._last = (None, None)

    def output(self, instant, x, u, scratch):
        key = tuple(v for values in u for v in values) if self.memo else None
        if key is not None and key == self._last[0]:
            return self._last[1]
        feature, state, target = (np.array(v, dtype=self.dtype) for v in u)
        desired, task = hybrid_command(self.law, self.models[0], scratch[0], state, target,
                                       feature)
        outputs = [desired.tolist(), task.tolist()]
        if self.memo:
            self._last = (key, outputs)
        return outputs


def hybrid_law_element(law: HybridLaw, *, name: str = "outer_loop") -> Element:
    """CH's hybrid law (eq. 16-18) as a loop element, with the outer law's ports.

    Inputs ``feature`` (the measured [I, J], px), ``state`` (the measured [q, qdot]) and
    ``target`` ([s*, ds*/dt, d2s*/dt2]); outputs ``desired`` ([qdot_d, qddot_d]) and
    ``task`` (the measured s = [I, J, d_I], d_I from the encoders, CH eq. 14).
    """
    n = law.model.n
    return Element(name, inputs=(Port("feature", 2), Port("state", 2 * n), Port("target", 9)),
                   outputs=(Port("desired", 2 * n), Port("task", 3)),
                   direct=frozenset({"feature", "state", "target"}),
                   kernel=lambda T: _LawKernel(T, law),
                   doc="CH's resolved-rate hybrid vision/position law (CH eq. 16-18)")
