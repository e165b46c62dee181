"""Castaño & Hutchinson's linear camera calibration (CH §3, eq. 9-12) as pure functions.

Each calibration point P_m = [x_m, y_m, z_m] imaged at (I_m, J_m) gives the two linear,
homogeneous equations of CH eq. 7 in the twelve unknowns H, V, a, C_H, C_V, C_a:

    P_m.H - C_H - I_m P_m.a + I_m C_a = 0,    P_m.V - C_V - J_m P_m.a + J_m C_a = 0

The paper divides them by a_x to make them non-homogeneous (CH eq. 9-10), solves the I
and the J system by least squares (CH eq. 11, with SVD in double precision: its issue
1), and scales the solution back so that |a| = 1 with every point in front of the
camera (CH eq. 12). Its issue 2 -- the division fails when a_x ~ 0 -- is handled here
by dividing by the component a_k of largest magnitude, found from a first homogeneous
solve; its issue 3 -- the I and the J system give two estimates of a and C_a -- is
reported, and the estimate used is the joint solve of both systems with one shared a
and C_a. The optical centre C follows from CH eq. 6.

Coordinates follow ``vservo.systems.camera``: I is the column, J the row (downwards),
pixel (i, j) centred at (I, J) = (i, j). Everything here is double precision numpy.
There is no nonlinear refinement: ``benchmarks/calibration_methods.py`` measured that
minimising the reprojection error improves the median camera-centre error by about 9 %
at 0.5 px noise, no more than the normalised DLT does.
"""

import dataclasses as dc

import numpy as np
from scipy.spatial import cKDTree

from vservo.systems.ch_projection import CHParameters, ch_project

__all__ = [
    "CalibrationError",
    "CalibrationResult",
    "MIN_POINTS",
    "calibrate",
    "ch_calibration_system",
    "reprojection_rms",
]

MIN_POINTS = 7
"""Fewest calibration points: each of the I and J systems of CH eq. 10 has 7 unknowns."""

AXES = ("a_x", "a_y", "a_z")
"""Names of the component of a that the equations are divided by."""

_FLAT_TOL = 1e-9
"""Smallest/largest singular value of the centred point cloud below which it is flat."""

_RANK_TOL = 1e-10
"""Inverse condition number (after column scaling) below which a system is singular."""

_LARGEST = 1e6
"""Largest magnitude of a coordinate (m or px): a point a thousand kilometres away, or a
pixel a million columns out, is no calibration point (and squares of 1e154 overflow)."""


class CalibrationError(ValueError):
    """The calibration data cannot determine a camera; the message says why."""


@dc.dataclass(frozen=True)
class CalibrationResult:
    """The outcome of :func:`calibrate`: the estimate, its I and J variants, and checks."""

    params: CHParameters
    """The combined estimate, scaled as CH eq. 12 leaves it: |a| = 1, a pointing from
    the camera into the scene (every point has a.(P_m - C) > 0)."""
    C: np.ndarray
    """Optical centre (m), the solution of CH eq. 6."""
    a_from_I: np.ndarray
    """a from the I system (CH eq. 10-12) alone."""
    a_from_J: np.ndarray
    """a from the J system alone."""
    C_a_from_I: float
    """C_a from the I system alone."""
    C_a_from_J: float
    """C_a from the J system alone."""
    a_disagreement_deg: float
    """Angle between ``a_from_I`` and ``a_from_J`` (degrees; CH §3, issue 3)."""
    C_a_disagreement: float
    """|C_a_from_I - C_a_from_J| (m)."""
    residuals_px: np.ndarray
    """(N, 2) reprojection residuals [I, J] of ``params`` (CH eq. 8), predicted minus
    measured (pixels)."""
    reprojection_rms_px: float
    """RMS of ``residuals_px`` over all 2N coordinates (pixels)."""
    condition_number: float
    """2-norm condition number of the joint least-squares matrix, after scaling each
    column to unit norm."""
    normalised_by: str
    """The component of a the equations were divided by: "a_x", "a_y" or "a_z"."""
    points: int
    """Number of calibration points N."""

    def as_dict(self) -> dict:
        """Return the result as plain lists and floats (JSON-ready), without residuals."""
        out = self.params.as_dict()
        out.update({
            "C": [float(c) for c in self.C],
            "a_from_I": [float(c) for c in self.a_from_I],
            "a_from_J": [float(c) for c in self.a_from_J],
            "C_a_from_I": float(self.C_a_from_I),
            "C_a_from_J": float(self.C_a_from_J),
            "a_disagreement_deg": float(self.a_disagreement_deg),
            "C_a_disagreement": float(self.C_a_disagreement),
            "reprojection_rms_px": float(self.reprojection_rms_px),
            "condition_number": float(self.condition_number),
            "normalised_by": self.normalised_by,
            "points": int(self.points),
        })
        return out


def _listed(indices, name_point, noun: str, limit: int = 10) -> str:
    """Name the points at ``indices`` in a message: by ``name_point``, or by index.

    "line 7, line 9" with ``name_point(i)`` giving "line ..."; else "point(s) [3, 7]"
    with ``noun`` "point".
    """
    indices = [int(i) for i in indices]
    more = f" and {len(indices) - limit} more" if len(indices) > limit else ""
    if name_point is None:
        return f"{noun}(s) {indices[:limit]}{more}"
    return ", ".join(name_point(i) for i in indices[:limit]) + more


def _as_array(value, name: str, columns: int, name_point=None) -> np.ndarray:
    """Return ``value`` as a float (N, columns) array, or raise CalibrationError."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise CalibrationError(f"{name} must be an array of numbers ({error})") from None
    if array.ndim != 2 or array.shape[1] != columns:
        raise CalibrationError(f"{name} must have shape (N, {columns}), not {array.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
    if bad.size:
        raise CalibrationError(f"{name} has non-finite values at "
                               f"{_listed(bad, name_point, 'row')}")
    bad = np.flatnonzero(np.any(np.abs(array) > _LARGEST, axis=1))
    if bad.size:
        raise CalibrationError(f"{name} has values beyond {_LARGEST:g} in magnitude at "
                               f"{_listed(bad, name_point, 'row')}")
    return array


def _validate(P, IJ, name_point=None) -> tuple[np.ndarray, np.ndarray]:
    """Check the calibration data; return it as float arrays or raise CalibrationError."""
    P = _as_array(P, "P", 3, name_point)
    IJ = _as_array(IJ, "IJ", 2, name_point)
    if len(P) != len(IJ):
        raise CalibrationError(f"P has {len(P)} points but IJ has {len(IJ)} image points")
    if len(P) < MIN_POINTS:
        raise CalibrationError(f"calibration needs at least {MIN_POINTS} points "
                               f"(CH eq. 10 has 7 unknowns per system), got {len(P)}")
    centred = P - P.mean(axis=0)
    extent = float(np.max(np.linalg.norm(centred, axis=1)))
    pairs = sorted(cKDTree(P).query_pairs(r=1e-9 * extent))
    if pairs:
        if name_point is None:
            shown = "P[" + ", ".join(f"{i} and {j}" for i, j in pairs[:5]) + "]"
        else:
            shown = ", ".join(f"{name_point(i)} and {name_point(j)}" for i, j in pairs[:5])
        more = f" (and {len(pairs) - 5} more pairs)" if len(pairs) > 5 else ""
        raise CalibrationError(f"duplicate calibration points: {shown} are the same "
                               f"point{more}")
    for column, name in enumerate("IJ"):
        values = IJ[:, column]
        if np.ptp(values) <= 1e-9 * (1.0 + np.max(np.abs(values))):
            what = ("all image points are the same" if np.ptp(IJ, axis=0).max()
                    <= 1e-9 * (1.0 + np.max(np.abs(IJ))) else f"every {name} is equal")
            raise CalibrationError(f"degenerate image: {what} ({name} = {values[0]:g}); "
                                   "the points must spread over the image")
    s = np.linalg.svd(centred, compute_uv=False)
    if s[1] <= _FLAT_TOL * s[0]:
        raise CalibrationError("the calibration points are collinear; CH §3 needs points "
                               "that are not coplanar")
    if s[2] <= _FLAT_TOL * s[0]:
        raise CalibrationError("the calibration points are coplanar; CH §3 needs points "
                               "that are not coplanar")
    return P, IJ


def ch_calibration_system(P, IJ, k: int = 0):
    """Return W_I, B_I, W_J, B_J of CH eq. 10, the equations divided by a_k.

    Row m of W_I U'_I = B_I is CH eq. 9 (one equation per point, printed over two
    lines in the paper), for k = 0 (a_x):

        x H'_x + y H'_y + z H'_z - I y a'_y - I z a'_z - C'_H + I C'_a = I x

    with U'_I = [H'_x, H'_y, H'_z, a'_y, a'_z, C'_H, C'_a], primes meaning "divided by
    a_k". For k = 1 or 2 the two a' columns are the other two components, in order, and
    B_I = I P_k. W_J, B_J are the same with J and V.

    Parameters
    ----------
    P : array_like
        (N, 3) world points (m).
    IJ : array_like
        (N, 2) image coordinates [I, J] (pixels).
    k : int
        Index of the component of a divided by: 0 (a_x, the paper's choice), 1 or 2.

    Returns
    -------
    tuple of ndarray
        W_I (N, 7), B_I (N,), W_J (N, 7), B_J (N,).

    """
    if k not in (0, 1, 2):
        raise CalibrationError(f"k must be 0 (a_x), 1 (a_y) or 2 (a_z), not {k!r}")
    P, IJ = np.asarray(P, dtype=float), np.asarray(IJ, dtype=float)
    others = [i for i in range(3) if i != k]
    ones = np.ones((len(P), 1))
    systems = []
    for column in range(2):
        s = IJ[:, column:column + 1]
        # CH eq. 9-10: [x, y, z, -s P_others, -1, s] U' = s P_k, with s = I or J.
        W = np.hstack([P, -s * P[:, others], -ones, s])
        systems += [W, s[:, 0] * P[:, k]]
    return tuple(systems)


def _scaled_lstsq(W: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, float]:
    """SVD least squares of W x = B after scaling columns to unit norm (CH eq. 11).

    Returns the solution and the condition number of the scaled matrix. Column scaling
    leaves the least-squares solution unchanged and only improves the arithmetic.
    """
    scale = np.linalg.norm(W, axis=0)
    # CH eq. 11, U' = (W^T W)^-1 W^T B, computed by SVD (numpy's lstsq, LAPACK gelsd).
    x, _, _, s = np.linalg.lstsq(W / scale, B, rcond=None)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else np.inf
    if not cond * _RANK_TOL < 1.0:
        raise CalibrationError(
            f"the calibration system W is rank-deficient (condition number {cond:.3g} "
            "after column scaling): the points are nearly coplanar or collinear, or the "
            "image coordinates do not determine a camera")
    return x / scale, cond


def _scale(M: np.ndarray, P: np.ndarray, what: str, name_point=None) -> np.ndarray:
    """Undo the division by a_k (CH eq. 12): return M scaled so that |a| = 1, points in front.

    M has rows [H', -C'_H] (and [V', -C'_V]) and, last, [a', -C'_a], at any scale.
    """
    # CH eq. 12: a_k = +-1 / sqrt(1 + sum of the other a'^2) = +-1 / |a'| when a'_k = 1.
    M = M / np.linalg.norm(M[-1, :3])
    # The sign: a.(P_m - C) = P_m.a - C_a (CH eq. 6) must be > 0 for every point.
    depth = P @ M[-1, :3] + M[-1, 3]
    positive, negative = np.flatnonzero(depth > 0), np.flatnonzero(depth < 0)
    if positive.size + negative.size < len(P):
        raise CalibrationError(f"calibration "
                               f"{_listed(np.flatnonzero(depth == 0), name_point, 'point')} "
                               f"lie in the focal plane of the camera ({what})")
    if positive.size and negative.size:
        minority = negative if negative.size <= positive.size else positive
        raise CalibrationError(
            f"the least-squares camera ({what}) does not have every calibration point in "
            f"front of it: a.(P_m - C) has the other sign for "
            f"{_listed(minority, name_point, 'point')} of {len(P)} (points behind the camera, or "
            "image noise too large for this layout of points)")
    return M if positive.size else -M


def _matrix_to_params(M: np.ndarray, P: np.ndarray, what: str,
                      name_point=None) -> CHParameters:
    """CHParameters from the rows [H, -C_H], [V, -C_V], [a', -C'_a] of any scale."""
    M = _scale(M, P, what, name_point)
    return CHParameters(H=M[0, :3], V=M[1, :3], a=M[2, :3], C_H=float(-M[0, 3]),
                        C_V=float(-M[1, 3]), C_a=float(-M[2, 3]))


def _right_svd(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and right singular vectors of a tall matrix, in O(rows) memory.

    A = Q R (Householder QR, backward stable), so A and the small square R have the same
    singular values and right singular vectors; the SVD is of R. A full SVD of A would
    also build its rows x rows left factor (2N x 2N here).
    """
    R = np.linalg.qr(A, mode="r")
    _, s, Vt = np.linalg.svd(R)
    return s, Vt


def _homogeneous_axis(P: np.ndarray, IJ: np.ndarray) -> int:
    """Index of the largest component of a from the homogeneous system of CH eq. 7.

    The 2N x 12 system in [H, V, a, C_H, C_V, C_a] is solved by its SVD null vector
    (columns scaled to unit norm first; the SVD is of the 12 x 12 R of its QR, see
    :func:`_right_svd`); a second near-null direction means the data do not determine
    a camera.
    """
    n = len(P)
    zeros, zero, ones = np.zeros((n, 3)), np.zeros((n, 1)), np.ones((n, 1))
    I, J = IJ[:, :1], IJ[:, 1:]
    # CH eq. 7: P.H - C_H - I P.a + I C_a = 0 and P.V - C_V - J P.a + J C_a = 0.
    A = np.vstack([np.hstack([P, zeros, -I * P, -ones, zero, I]),
                   np.hstack([zeros, P, -J * P, zero, -ones, J])])
    scale = np.linalg.norm(A, axis=0)
    s, Vt = _right_svd(A / scale)
    if s[-2] <= _RANK_TOL * s[0]:
        raise CalibrationError(
            "the calibration system is rank-deficient (more than one camera fits the "
            "data): the points are nearly coplanar or collinear, or the image "
            "coordinates are degenerate")
    x = Vt[-1] / scale
    return int(np.argmax(np.abs(x[6:9])))


def _single_system(W: np.ndarray, B: np.ndarray, P: np.ndarray, k: int, what: str,
                   name_point=None):
    """Solve one of the I or J systems (CH eq. 11) and scale it (CH eq. 12): a, C_a."""
    U, _ = _scaled_lstsq(W, B)
    # U = [H'_x, H'_y, H'_z, a'_others (2), C'_H, C'_a] (CH eq. 10), a'_k = 1.
    others = [i for i in range(3) if i != k]
    a_prime = np.ones(3)
    a_prime[others] = U[3:5]
    M = _scale(np.array([np.append(U[0:3], -U[5]), np.append(a_prime, -U[6])]), P, what,
               name_point)
    return M[1, :3], float(-M[1, 3])


def _joint_system(P: np.ndarray, IJ: np.ndarray, k: int):
    """Solve the I and J systems of CH eq. 10 together, sharing a' and C'_a.

    Unknowns [H'(3), V'(3), a'_others(2), C'_H, C'_V, C'_a]; 2N rows. Returns the
    3 x 4 matrix [[H', -C'_H], [V', -C'_V], [a', -C'_a]] and the condition number.
    """
    W_I, B_I, W_J, B_J = ch_calibration_system(P, IJ, k)
    n = len(P)
    zeros, zero = np.zeros((n, 3)), np.zeros((n, 1))
    # Columns of W_I/W_J: [P (3), -s P_others (2), -1, s].
    W = np.vstack([np.hstack([W_I[:, :3], zeros, W_I[:, 3:6], zero, W_I[:, 6:]]),
                   np.hstack([zeros, W_J[:, :3], W_J[:, 3:5], zero, W_J[:, 5:]])])
    U, cond = _scaled_lstsq(W, np.concatenate([B_I, B_J]))
    others = [i for i in range(3) if i != k]
    a_prime = np.ones(3)
    a_prime[others] = U[6:8]
    M = np.vstack([np.append(U[0:3], -U[8]), np.append(U[3:6], -U[9]),
                   np.append(a_prime, -U[10])])
    return M, cond


def calibrate(P, IJ, *, name_point=None) -> CalibrationResult:
    """Estimate the camera parameters H, V, a, C_H, C_V, C_a from point correspondences.

    The method of CH §3: the equations of CH eq. 9-10, divided by the component a_k of
    a with the largest magnitude (found from a homogeneous solve of CH eq. 7; the paper
    divides by a_x, which fails when a_x ~ 0), solved by SVD least squares (CH eq. 11)
    and scaled back to |a| = 1 with every point in front (CH eq. 12). The I and the J
    systems are also solved separately, each giving its own a and C_a (the paper's
    issue 3); the estimate returned in ``params`` is the joint least-squares solve of
    both systems with a shared a and C_a (2N equations, 11 unknowns). C is from CH
    eq. 6.

    Parameters
    ----------
    P : array_like
        (N, 3) world points (m), N >= 7, not coplanar.
    IJ : array_like
        (N, 2) image coordinates [I, J] of the points (pixels).
    name_point : callable, optional
        ``name_point(i)`` is what messages call point i, e.g. ``"line 7"`` of the file it
        came from; by default points are named by their 0-based index.

    Returns
    -------
    CalibrationResult
        The estimate, the I-only and J-only a and C_a, residuals and diagnostics.

    Raises
    ------
    CalibrationError
        For too few points, wrong shapes, non-finite values, duplicate points, coplanar
        or collinear points, a degenerate image, a rank-deficient system, points that
        the estimate does not have in front of it, or an estimate that reprojects the
        points worse than their centroid would (RMS above their spread in the image).

    Examples
    --------
    >>> from vservo.systems.camera import CameraConfig
    >>> from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project
    >>> truth = ch_parameters_from_camera(CameraConfig(position=[2, 0.5, 1], look_at=[0, 0, 0]))
    >>> P = np.random.default_rng(0).uniform(-0.3, 0.3, (20, 3))
    >>> estimate = calibrate(P, ch_project(P, truth).T)
    >>> bool(np.linalg.norm(estimate.params.C - truth.C) < 1e-9)
    True

    """
    P, IJ = _validate(P, IJ, name_point)
    k = _homogeneous_axis(P, IJ)
    W_I, B_I, W_J, B_J = ch_calibration_system(P, IJ, k)
    a_I, C_a_I = _single_system(W_I, B_I, P, k, "I system", name_point)
    a_J, C_a_J = _single_system(W_J, B_J, P, k, "J system", name_point)
    M, cond = _joint_system(P, IJ, k)
    params = _matrix_to_params(M, P, "joint I and J system", name_point)  # CH eq. 12
    residuals = ch_project(P, params).T - IJ  # CH eq. 8
    rms = float(np.sqrt(np.mean(residuals**2)))
    spread = float(np.sqrt(np.mean((IJ - IJ.mean(axis=0)) ** 2)))
    if not rms < spread:  # worse than putting every point at the centroid of the image
        raise CalibrationError(
            f"the least-squares camera reprojects the points with an RMS of {rms:.1f} px, "
            f"more than their spread in the image ({spread:.1f} px): too few points, or too "
            "much image noise, for this layout of points")
    angle = np.arctan2(np.linalg.norm(np.cross(a_I, a_J)), a_I @ a_J)
    # C solves H.C = C_H, V.C = C_V, a.C = C_a (CH eq. 6): CHParameters.C.
    return CalibrationResult(
        params=params, C=params.C, a_from_I=a_I, a_from_J=a_J, C_a_from_I=C_a_I,
        C_a_from_J=C_a_J, a_disagreement_deg=float(np.degrees(angle)),
        C_a_disagreement=abs(C_a_I - C_a_J), residuals_px=residuals,
        reprojection_rms_px=rms,
        condition_number=cond, normalised_by=AXES[k], points=len(P))


def reprojection_rms(params: CHParameters, P, IJ) -> float:
    """RMS reprojection error (pixels) of ``params`` over all 2N image coordinates.

    Each point is projected with CH eq. 8 (:func:`~vservo.systems.ch_projection.ch_project`)
    and compared with its measured [I, J].
    """
    P = _as_array(P, "P", 3)
    IJ = _as_array(IJ, "IJ", 2)
    if len(P) != len(IJ):
        raise CalibrationError(f"P has {len(P)} points but IJ has {len(IJ)} image points")
    return float(np.sqrt(np.mean((ch_project(P, params).T - IJ) ** 2)))
