"""Dynamics of the two-link planar arm in closed form (Kelly eq. 1), generic in the scalar type.

    M(q) qddot + C(q, qdot) qdot + g(q) = tau                       (Kelly eq. 1)

    M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2
    M12 = M21 = m2 (lc2^2 + l1 lc2 cos q2) + I2,    M22 = m2 lc2^2 + I2
    C(q, qdot) = m2 l1 lc2 sin q2 [[-qdot2, -(qdot1 + qdot2)], [qdot1, 0]]
    g1 = (m1 lc1 + m2 l1) g0 sin q1 + m2 lc2 g0 sin(q1 + q2),   g2 = m2 lc2 g0 sin(q1 + q2)

with q1 from the downward vertical and q2 relative to link 1 (the CICESE arm's
convention). It is the same model as the arm's MultibodyPlant (tested to 1e-9); the
fused form of Kelly's loop uses it because it costs a few microseconds where the plant's
``CalcMassMatrix`` and bias terms cost tens.
"""

import numpy as np
import pydrake.math as drake_math

__all__ = ["arm_constants", "dynamics_terms", "planar_dynamics"]


def arm_constants(params) -> tuple:
    """A PlanarArmParameters' numbers as :func:`dynamics_terms` takes them.

    ((l1, lc1, m1, I1), (l2, lc2, m2, I2), g0).
    """
    (a, b) = ((float(k.length), float(k.com), float(k.mass), float(k.inertia))
              for k in params.links)
    return a, b, float(params.gravity)


def dynamics_terms(q1, q2, w1, w2, constants, m=drake_math):
    """M(q), C(q, qdot) qdot and g(q) of the two-link arm in scalars (Kelly eq. 1).

    Parameters
    ----------
    q1, q2, w1, w2 : scalars
        Joint positions (rad) and velocities (rad/s).
    constants : tuple
        Link lengths, centres of mass, masses, inertias and gravity
        (:func:`arm_constants`).
    m : module
        Of sin and cos: ``pydrake.math`` (floats and AutoDiffXd) or ``math`` (floats).

    Returns
    -------
    M : ((M11, M12), (M21, M22))
    Cqdot : (2,) tuple
    g : (2,) tuple

    """
    (l1, lc1, m1, I1), (l2, lc2, m2, I2), g0 = constants
    c2, s2 = m.cos(q2), m.sin(q2)
    a = m2 * l1 * lc2
    M12 = m2 * lc2 * lc2 + a * c2 + I2
    M = ((m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2) + 2 * a * c2 + I1 + I2, M12),
         (M12, m2 * lc2 * lc2 + I2))
    h = a * s2
    Cqdot = (-h * w2 * w1 - h * (w1 + w2) * w2, h * w1 * w1)
    s1, s12 = m.sin(q1), m.sin(q1 + q2)
    g = ((m1 * lc1 + m2 * l1) * g0 * s1 + m2 * lc2 * g0 * s12, m2 * lc2 * g0 * s12)
    return M, Cqdot, g


def planar_dynamics(q, qdot, params):
    """M(q), C(q, qdot) qdot and g(q) of the two-link arm (Kelly eq. 1), as arrays.

    Parameters
    ----------
    q, qdot : (2,) indexable
        Joint positions (rad) and velocities (rad/s).
    params : PlanarArmParameters
        Link lengths, centres of mass, masses, inertias and gravity.

    Returns
    -------
    M : (2, 2) ndarray
    Cqdot : (2,) ndarray
    g : (2,) ndarray

    """
    return tuple(np.array(x) for x in dynamics_terms(q[0], q[1], qdot[0], qdot[1],
                                                           arm_constants(params)))
