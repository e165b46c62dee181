"""Kinematics of the two-link planar arm (Kelly eq. 2-3), generic in the scalar type.

q1 is measured from the downward vertical and q2 relative to link 1; the tip is
x_R = [l1 sin q1 + l2 sin(q1 + q2), -l1 cos q1 - l2 cos(q1 + q2)] in the arm's plane.
"""

import numpy as np

__all__ = ["planar_tip", "planar_jacobian", "planar_jacobian_dot"]


def planar_tip(q, l1, l2):
    """Tip position x_R = f(q) in the arm's plane (Kelly eq. 2)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([l1 * s1 + l2 * s12, -l1 * c1 - l2 * c12])


def planar_jacobian(q, l1, l2):
    """Analytical Jacobian J_A(q) = df/dq of the tip (Kelly eq. 3)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array([[l1 * c1 + l2 * c12, l2 * c12],
                     [l1 * s1 + l2 * s12, l2 * s12]])


def planar_jacobian_dot(q, qdot, l1, l2):
    """Time derivative of J_A(q) along the motion qdot (for Kelly eq. 12 and 15)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    w1, w12 = qdot[0], qdot[0] + qdot[1]
    return np.array([[-l1 * s1 * w1 - l2 * s12 * w12, -l2 * s12 * w12],
                     [l1 * c1 * w1 + l2 * c12 * w12, l2 * c12 * w12]])
