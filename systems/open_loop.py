"""Open-loop positioning of CH §4: the world point on a pixel's projection ray at depth d_I.

The two projection equations, rewritten for the unknown point (CH eq. 13), and the plane
parallel to the image plane at distance d_I from the optical centre (CH eq. 14,
a . P = d with d = d_I + a . C) give the 3 x 3 system of CH eq. 15:

    [ H - I a ]       [ C_H - I C_a ]
    [ V - J a ] P  =  [ C_V - J C_a ]
    [    a    ]       [ d_I + C_a   ]
"""

import math
import numbers

import numpy as np

from vservo.systems.ch_projection import CHParameters
from vservo.systems.fields import excerpt

__all__ = ["ch_open_loop_point", "LARGEST"]

LARGEST = 1e6
"""The largest pixel coordinate (px) and distance (m) taken: no camera images beyond."""


def ch_open_loop_point(I_m: float, J_m: float, d_I: float, p: CHParameters) -> np.ndarray:
    """World point imaged at (I_m, J_m), d_I in front of the optical centre (CH eq. 15).

    Parameters
    ----------
    I_m, J_m : float
        The pixel (column, row; px).
    d_I : float
        Distance along the optical axis from the optical centre (m).
    p : CHParameters
        The camera (true, or a calibration's estimate).

    Returns
    -------
    (3,) ndarray
        The world point (m): the intersection of the pixel's projection ray with the plane
        a . P - C_a = d_I.

    Raises
    ------
    ValueError
        If the pixel is not two finite numbers, d_I is not finite and positive (the
        point would be behind the camera), or the camera is not finite or degenerate.

    Examples
    --------
    >>> from vservo.systems.camera import CameraConfig
    >>> from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project
    >>> p = ch_parameters_from_camera(CameraConfig(position=[0, 0, 2], look_at=[0, 0, 0]))
    >>> P = ch_open_loop_point(300.0, 200.0, 1.5, p)
    >>> [round(float(x), 6) for x in ch_project(P, p)]
    [300.0, 200.0]

    """
    I_m, J_m = (_real(value, name, "px") for name, value in (("I_m", I_m), ("J_m", J_m)))
    for name, value in (("I_m", I_m), ("J_m", J_m)):
        if not abs(value) <= LARGEST:
            raise ValueError(f"{name} = {value:g} px must be a finite number within "
                             f"{LARGEST:g} of the image")
    d_I = _real(d_I, "d_I", "m")
    if not 0 < d_I <= LARGEST:
        raise ValueError(f"the distance d_I = {d_I:g} m must be positive and finite (at most "
                         f"{LARGEST:g}): a point at or behind the optical centre is not imaged")
    _check_camera(p)
    A = np.vstack([p.H - I_m * p.a, p.V - J_m * p.a, p.a])   # CH eq. 13 and 14
    b = np.array([p.C_H - I_m * p.C_a, p.C_V - J_m * p.C_a, d_I + p.C_a])
    point = np.linalg.solve(A, b)                              # CH eq. 15
    if not np.all(np.isfinite(point)):
        raise ValueError(f"the point of pixel ({I_m:g}, {J_m:g}) at d_I = {d_I:g} m overflows "
                         "(the camera's numbers are too large)")
    return point


def _real(value, name: str, unit: str) -> float:
    """``value`` as a float (inf beyond the floats), or ValueError if it is no number."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise ValueError(f"{name} = {excerpt(value)} must be a number ({unit})")
    try:
        return float(value)
    except OverflowError:  # an int beyond the floats
        return math.copysign(math.inf, value)


def _check_camera(p) -> None:
    """Raise ValueError unless ``p`` is a finite, non-degenerate CHParameters."""
    if not isinstance(p, CHParameters):
        raise ValueError(f"the camera must be CHParameters (a calibration's params), got "
                         f"{excerpt(p)}")
    for name in ("H", "V", "a", "C_H", "C_V", "C_a"):
        if np.shape(getattr(p, name)) != ((3,) if len(name) == 1 else ()):
            raise ValueError(f"the camera's {name} must be "
                             f"{'3 numbers' if len(name) == 1 else 'a number'}, got "
                             f"{excerpt(getattr(p, name))}")
        if not np.all(np.isfinite(getattr(p, name))):
            raise ValueError(f"the camera's {name} has non-finite values: "
                             f"{excerpt(getattr(p, name))}")
    basis = np.vstack([p.H, p.V, p.a])
    if np.linalg.matrix_rank(basis) < 3:
        raise ValueError("the camera is degenerate: H, V and a are linearly dependent")
