"""Castaño & Hutchinson's projection model: the parameters H, V, a, C_H, C_V, C_a.

CH eq. 4 writes the pinhole camera as I = D.H / D.a, J = D.V / D.a with D = P - C;
eq. 6-8 fold the optical centre C into three scalars so that a calibration can find
everything linearly. With vservo's pixel convention (``vservo.systems.camera``) and
camera axes x_C (along I), y_C (along J), a = z_C (optical axis):

    H = fx x_C + cx a,    V = fy y_C + cy a        (CH eq. 4, read as in docs/design.md)

I is the column index and J the row index, growing downwards. Every function here is
generic in the scalar type of the point (float, AutoDiffXd, symbolic Expression).
"""

import collections
import dataclasses as dc

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from vservo.systems.camera import CameraConfig

__all__ = [
    "CHParameters",
    "CHTerms",
    "ch_parameters_from_camera",
    "ch_project",
    "ch_depth",
    "ch_image_jacobian",
    "ch_hybrid_jacobian",
    "camera_axes",
    "perturb_ch_parameters",
]


@dc.dataclass(frozen=True)
class CHParameters:
    """The camera of CH eq. 8: I = (P.H - C_H) / (P.a - C_a), J = (P.V - C_V) / (P.a - C_a)."""

    H: np.ndarray
    """Horizontal vector H = (f/du) h + I0 a (pixels; CH eq. 4)."""
    V: np.ndarray
    """Vertical vector V = -(f/dv) v + J0 a (pixels; CH eq. 4)."""
    a: np.ndarray
    """Unit vector normal to the image plane, from the camera into the scene."""
    C_H: float
    """C . H (CH eq. 6)."""
    C_V: float
    """C . V (CH eq. 6)."""
    C_a: float
    """C . a (CH eq. 6)."""

    @property
    def C(self) -> np.ndarray:
        """Optical centre, the solution of the three equations of CH eq. 6 (m)."""
        return np.linalg.solve(np.vstack([self.H, self.V, self.a]),
                               [self.C_H, self.C_V, self.C_a])

    def terms(self) -> "CHTerms":
        """The parameters as :class:`CHTerms`, which the projection functions take too."""
        return CHTerms(*(np.ascontiguousarray(v, dtype=float) for v in (self.H, self.V, self.a)),
                       float(self.C_H), float(self.C_V), float(self.C_a))

    def as_dict(self) -> dict:
        """Return the six parameters as plain lists and floats."""
        return {"H": list(map(float, self.H)), "V": list(map(float, self.V)),
                "a": list(map(float, self.a)), "C_H": float(self.C_H),
                "C_V": float(self.C_V), "C_a": float(self.C_a)}


CHTerms = collections.namedtuple("CHTerms", [f.name for f in dc.fields(CHParameters)])
CHTerms.__doc__ = """The six parameters as a named tuple of float arrays and floats (for
compiled code, which takes no dataclass); :meth:`CHParameters.terms` makes one."""


def ch_parameters_from_camera(camera: CameraConfig) -> CHParameters:
    """Return the exact CH parameters of a pinhole camera (CH eq. 4 and 6)."""
    R = camera.R_WC
    x_C, y_C, a = R[:, 0], R[:, 1], R[:, 2]
    H = camera.fx * x_C + camera.cx * a
    V = camera.fy * y_C + camera.cy * a
    C = camera.C
    return CHParameters(H=H, V=V, a=a, C_H=float(C @ H), C_V=float(C @ V),
                        C_a=float(C @ a))


def ch_project(P, p: CHParameters):
    """Image coordinates [I, J] of the world point P (CH eq. 8)."""
    P = np.asarray(P)
    gamma = P @ p.a - p.C_a
    return np.array([(P @ p.H - p.C_H) / gamma, (P @ p.V - p.C_V) / gamma])


def ch_depth(P, p: CHParameters):
    """The depth coordinate d = a . P of the world point P (CH eq. 14).

    The plane a . P = d is parallel to the image plane at distance d_I = d - C_a from
    the optical centre.
    """
    return np.asarray(P) @ p.a


def ch_image_jacobian(I, J, d_I, p: CHParameters):
    """The image rows of CH eq. 18: d[I, J] / dP at a point imaged at (I, J), d_I deep.

    CH eq. 17: dI/du = (H_u - a_u I) / (P.a - C_a), and the same for J with V; here
    P.a - C_a = d_I, the distance of the point from the optical centre along a.
    """
    return np.vstack([(p.H - p.a * I) / d_I, (p.V - p.a * J) / d_I])


def ch_hybrid_jacobian(I, J, d_I, p: CHParameters):
    """The hybrid Jacobian of CH eq. 18: d[I, J, d] / dP, two image rows and a depth row.

    The depth row is d(a . P)/dP = a (CH §5). Returns a 3 x 3 array.
    """
    return np.vstack([ch_image_jacobian(I, J, d_I, p), p.a[np.newaxis, :]])


def camera_axes(p: CHParameters) -> np.ndarray:
    """Approximate camera axes [x_C, y_C, a] (columns) recovered from H, V and a.

    x_C is H with its a component removed (CH eq. 4), y_C = a x x_C; exact for parameters
    of a pinhole camera, close for estimated ones.
    """
    x = p.H - (p.H @ p.a) * p.a
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(p.a, x), p.a])


def perturb_ch_parameters(p: CHParameters, rotation_deg, translation_m) -> CHParameters:
    """The same camera turned about its optical centre and moved: a deliberate error.

    Parameters
    ----------
    p : CHParameters
        The camera.
    rotation_deg : array-like (3,)
        Rotation vector in the camera's axes (x along I, y along J, z along a), degrees.
    translation_m : array-like (3,)
        Displacement of the optical centre in the camera's axes (m).

    Returns
    -------
    CHParameters
        H, V, a turned by the rotation; C_H, C_V, C_a of the moved centre (CH eq. 6).

    """
    axes = camera_axes(p)
    rotvec = np.radians(np.asarray(rotation_deg, dtype=float))
    angle = float(np.linalg.norm(rotvec))
    R_cam = (RotationMatrix(AngleAxis(angle, rotvec / angle)).matrix() if angle > 0
             else np.eye(3))
    R = axes @ R_cam @ axes.T
    C = p.C + axes @ np.asarray(translation_m, dtype=float)
    H, V, a = R @ p.H, R @ p.V, R @ p.a
    return CHParameters(H=H, V=V, a=a, C_H=float(C @ H), C_V=float(C @ V), C_a=float(C @ a))
