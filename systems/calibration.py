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

How well the data determine the camera is judged against the noise they show: the
residual of the fit implies an image noise, the first-order covariance of the least
squares of CH eq. 11 carries it to the camera centre C, and a centre whose uncertainty
(1 sigma) exceeds ``CENTRE_SD_LIMIT`` of its distance from the points is refused. Every
result reports these figures (:class:`Conditioning`).

There is no nonlinear refinement: ``benchmarks/calibration_methods.py`` measured that
minimising the reprojection error improves the median camera-centre error by about 9 %
at 0.5 px noise, no more than the normalised DLT does.
"""

import dataclasses as dc

import numpy as np
from scipy.spatial import cKDTree

from vservo.systems.ch_projection import CHParameters, ch_project

__all__ = [
    "CENTRE_SD_LIMIT",
    "CalibrationError",
    "CalibrationResult",
    "Conditioning",
    "MIN_POINTS",
    "calibrate",
    "ch_calibration_system",
    "reprojection_rms",
]

MIN_POINTS = 7
"""Fewest calibration points: each of the I and J systems of CH eq. 10 has 7 unknowns."""

AXES = ("a_x", "a_y", "a_z")
"""Names of the component of a that the equations are divided by."""

CENTRE_SD_LIMIT = 0.05
"""Largest uncertainty of the camera centre, 1 sigma over its distance from the points,
that :func:`calibrate` accepts. Measured over 3300 noisy calibrations: below it the
actual error is what the covariance says (median ratio 0.8-1.4); above it the linear
estimate's bias takes over (the error 1.8-2.2 times the stated uncertainty in the
median, its 95th percentile 40-70 % of the distance). Above half of it a result carries
a "marginal calibration" warning."""

_FLAT_TOL = 1e-9
"""Smallest/largest singular value of the centred point cloud below which it is flat."""

_SMALLEST_EXTENT = 1e-50
"""Smallest extent of the point cloud (m) the solver can square."""

_RANK_TOL = 1e-10
"""Inverse condition number (after column scaling) below which a system is singular."""

_LARGEST = 1e6
"""Largest magnitude of a coordinate (m or px): a point a thousand kilometres away, or a
pixel a million columns out, is no calibration point (and squares of 1e154 overflow)."""


class CalibrationError(ValueError):
    """The calibration data cannot determine a camera; the message says why."""


@dc.dataclass(frozen=True)
class Conditioning:
    """How well the calibration data determine the camera, against the noise they show."""

    flatness: float
    """Smallest over largest singular value of the centred point cloud: its thickness
    over its extent (0 for coplanar points)."""
    noise_px: float
    """The image noise the fit's residual implies: sqrt(sum of squared reprojection
    residuals / (2N - 11)) (pixels)."""
    distance_m: float
    """Distance from the camera centre C to the centroid of the points (m)."""
    C_covariance_m2: np.ndarray
    """(3, 3) first-order covariance of C with that noise (m^2)."""
    C_sd_m: float
    """Uncertainty of C, sqrt of the trace of its covariance (m, 1 sigma)."""
    C_sd_relative: float
    """``C_sd_m / distance_m``; above ``CENTRE_SD_LIMIT`` the calibration is refused."""
    a_sd_deg: float
    """Uncertainty of the direction of a (degrees, 1 sigma)."""
    a_disagreement_sd_deg: float
    """The angle between the I-only and J-only estimates of a that the noise explains
    (degrees, 1 sigma; CH §3, issue 3)."""

    def as_dict(self) -> dict:
        """Return the figures as plain floats and lists."""
        return {f.name: np.asarray(getattr(self, f.name), dtype=float).tolist()
                for f in dc.fields(self)}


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
    conditioning: Conditioning
    """How well the data determine the camera: noise, uncertainties, flatness."""
    warnings: tuple[str, ...] = ()
    """What makes the estimate marginal, one sentence each (empty when nothing does)."""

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
            "conditioning": self.conditioning.as_dict(),
            "warnings": list(self.warnings),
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
    big = np.flatnonzero(np.any(np.abs(array) > _LARGEST, axis=1))
    if big.size:
        raise CalibrationError(f"{name} has values beyond {_LARGEST:g} in magnitude at "
                               f"{_listed(big, name_point, 'row')}: too large to compute with "
                               "in double precision")
    return array


def _validate(P, IJ, name_point=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Check the calibration data; return it as float arrays and the cloud's flatness.

    Raises CalibrationError for data that cannot determine a camera.
    """
    P = _as_array(P, "P", 3, name_point)
    IJ = _as_array(IJ, "IJ", 2, name_point)
    if len(P) != len(IJ):
        raise CalibrationError(f"P has {len(P)} points but IJ has {len(IJ)} image points")
    if len(P) < MIN_POINTS:
        raise CalibrationError(f"calibration needs at least {MIN_POINTS} points "
                               f"(CH eq. 10 has 7 unknowns per system), got {len(P)}")
    centred = P - P.mean(axis=0)
    span = float(np.max(np.abs(centred)))
    if 0 < span < _SMALLEST_EXTENT:
        raise CalibrationError(f"the calibration points span only {span:.2g} m: too close "
                               "together to compute with in double precision")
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
    s_image = np.linalg.svd(IJ - IJ.mean(axis=0), compute_uv=False)
    if s_image[1] <= _FLAT_TOL * s_image[0]:
        raise CalibrationError("degenerate image: the image points lie on a line, which no "
                               "camera makes of points that are not coplanar")
    return P, IJ, float(s[2] / s[0])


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


def _oriented(M: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undo the division by a_k (CH eq. 12): M scaled so that |a| = 1, most points in front.

    M has rows [H', -C'_H] (and [V', -C'_V]) and, last, [a', -C'_a], at any scale.
    Returns it and the depths a.(P_m - C) = P_m.a - C_a (CH eq. 6) of the points.
    """
    # CH eq. 12: a_k = +-1 / sqrt(1 + sum of the other a'^2) = +-1 / |a'| when a'_k = 1.
    M = M / np.linalg.norm(M[-1, :3])
    # The sign: a.(P_m - C) must be > 0 for every point; the majority decides.
    depth = P @ M[-1, :3] + M[-1, 3]
    if np.count_nonzero(depth < 0) > np.count_nonzero(depth > 0):
        return -M, -depth
    return M, depth


def _scale(M: np.ndarray, P: np.ndarray, what: str, name_point=None) -> np.ndarray:
    """Return M scaled by CH eq. 12 (:func:`_oriented`) with every point in front.

    Raises CalibrationError if not every point is in front of that camera.
    """
    M, depth = _oriented(M, P)
    if np.any(depth == 0):
        raise CalibrationError(f"calibration "
                               f"{_listed(np.flatnonzero(depth == 0), name_point, 'point')} "
                               f"lie in the focal plane of the camera ({what})")
    if np.any(depth < 0):
        raise CalibrationError(
            f"the least-squares camera ({what}) does not have every calibration point in "
            f"front of it: a.(P_m - C) has the other sign for "
            f"{_listed(np.flatnonzero(depth < 0), name_point, 'point')} of {len(P)} (points "
            "behind the camera, or image noise too large for this layout of points)")
    return M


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


def _unit_covariance(W: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Covariance of the least-squares solution of W x = B (CH eq. 11) for 1 px of noise.

    An error e_m in the I (or J) of row m moves that row's residual by -g_m e_m, with
    g_m = P_m.a' - C'_a (the row of CH eq. 9 differentiated by I), so to first order
    x moves by W^+ diag(g) e and, for independent errors of 1 px,
    Cov x = W^+ diag(g^2) W^+T. W^+ comes from the SVD of the column-scaled W (of the
    small R of its QR, :func:`_right_svd`).
    """
    scale = np.linalg.norm(W, axis=0)
    W = W / scale
    s, Vt = _right_svd(W)
    normal_inverse = (Vt.T / s**2) @ Vt  # (W^T W)^-1 of the scaled W
    G = W * g[:, None]
    covariance = normal_inverse @ (G.T @ G) @ normal_inverse
    return covariance / np.outer(scale, scale)


def _direction_jacobian(a_prime: np.ndarray, columns, others, size: int) -> np.ndarray:
    """d(a'/|a'|)/dU (3 x size) for the a'_others at ``columns`` of the unknowns U."""
    a = a_prime / np.linalg.norm(a_prime)
    E = np.zeros((3, size))
    E[others, columns] = 1.0
    return (np.eye(3) - np.outer(a, a)) / np.linalg.norm(a_prime) @ E


def _single_system(W: np.ndarray, B: np.ndarray, P: np.ndarray, k: int, name: str,
                   name_point=None):
    """Solve the I or J system (CH eq. 11, ``name`` "I" or "J") and scale it (CH eq. 12).

    Returns a, C_a, the covariance of a for 1 px of image noise, and the warnings: a
    camera from one system alone that has points behind it is CH's separate solve
    failing (it needs 7 independent points), not the joint estimate.
    """
    U, _ = _scaled_lstsq(W, B)
    # U = [H'_x, H'_y, H'_z, a'_others (2), C'_H, C'_a] (CH eq. 10), a'_k = 1.
    others = [i for i in range(3) if i != k]
    a_prime = np.ones(3)
    a_prime[others] = U[3:5]
    M, depth = _oriented(np.array([np.append(U[0:3], -U[5]), np.append(a_prime, -U[6])]), P)
    behind = np.flatnonzero(depth <= 0)
    warnings = () if not behind.size else (
        f"the {name} system alone (CH eq. 10-12) does not have "
        f"{_listed(behind, name_point, 'point')} of {len(P)} in front of its camera: the "
        "points do not determine a camera for it alone (too few independent points, or "
        f"too much image noise), so a_from_{name} and the I/J comparison are rough; the "
        "estimate is the joint solve",)
    J_a = _direction_jacobian(a_prime, [3, 4], others, 7)
    covariance = J_a @ _unit_covariance(W, P @ a_prime - U[6]) @ J_a.T
    return M[1, :3], float(-M[1, 3]), covariance, warnings


def _joint_system(P: np.ndarray, IJ: np.ndarray, k: int):
    """Solve the I and J systems of CH eq. 10 together, sharing a' and C'_a.

    Unknowns U = [H'(3), V'(3), a'_others(2), C'_H, C'_V, C'_a]; 2N rows. Returns the
    3 x 4 matrix [[H', -C'_H], [V', -C'_V], [a', -C'_a]], the condition number and the
    covariance of U for 1 px of image noise.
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
    g = P @ a_prime - U[10]
    return M, cond, _unit_covariance(W, np.concatenate([g, g]))


def _centre_uncertainty(M: np.ndarray, covariance: np.ndarray, k: int, P: np.ndarray,
                        noise: float) -> dict:
    """The uncertainty of C and a (fields of :class:`Conditioning`) from the joint solve.

    ``covariance`` is that of the unknowns U for 1 px of noise; ``noise`` the noise (px).
    C solves A C = c, A = [H'; V'; a'], c = [C'_H, C'_V, C'_a] (CH eq. 6), so
    dC = A^-1 (dc - dA C): the columns of D below are dc - dA C for each unknown of U.
    """
    A, C = M[:, :3], np.linalg.solve(M[:, :3], -M[:, 3])
    others = [i for i in range(3) if i != k]
    D = np.zeros((3, 11))
    D[0, 0:3], D[1, 3:6], D[2, 6:8] = -C, -C, -C[others]
    D[:, 8:11] = np.eye(3)
    J_C = np.linalg.solve(A, D)
    C_covariance = noise**2 * J_C @ covariance @ J_C.T
    J_a = _direction_jacobian(A[2], [6, 7], others, 11)
    C_sd = float(np.sqrt(np.trace(C_covariance)))
    distance = float(np.linalg.norm(C - P.mean(axis=0)))
    return {"distance_m": distance, "C_covariance_m2": C_covariance, "C_sd_m": C_sd,
            "C_sd_relative": C_sd / distance if distance > 0 else np.inf,
            "a_sd_deg": float(np.degrees(noise * np.sqrt(np.trace(J_a @ covariance
                                                                  @ J_a.T))))}


def _judged(centre: dict, flatness: float, noise: float) -> tuple[str, ...]:
    """Refuse a camera centre the data do not determine; return the warnings of the rest.

    ``centre`` is from :func:`_centre_uncertainty`.
    """
    sd, relative = centre["C_sd_m"], centre["C_sd_relative"]
    percent = 100 * relative
    if not relative <= CENTRE_SD_LIMIT:
        raise CalibrationError(
            f"the camera centre is not determined: its uncertainty is {sd:.3g} m "
            f"(1 sigma), {percent:.3g} % of its distance from the points (limit "
            f"{100 * CENTRE_SD_LIMIT:g} %), for points of thickness {flatness:.2g} of their "
            f"extent and the {noise:.2g} px of image noise the fit's residual implies: "
            "spread the points in depth, add points, or measure the image more precisely")
    if relative > CENTRE_SD_LIMIT / 2:
        return (f"marginal calibration: the camera centre is uncertain by {1e3 * sd:.0f} mm "
                f"(1 sigma), {percent:.2g} % of its distance from the points (refused above "
                f"{100 * CENTRE_SD_LIMIT:g} %): spread the points in depth or add points",)
    return ()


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

    The estimate is judged against the noise the data show: the reprojection residual
    implies an image noise (``conditioning.noise_px``), the first-order covariance of
    the least squares carries it to C, and a camera centre whose uncertainty (1 sigma)
    exceeds ``CENTRE_SD_LIMIT`` (5 %) of its distance from the points is refused; above
    half of that the result carries a warning, as it does when the I or the J system
    alone has points behind its camera.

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
        The estimate, the I-only and J-only a and C_a, residuals, diagnostics, the
        uncertainties (``conditioning``) and ``warnings``.

    Raises
    ------
    CalibrationError
        For too few points, wrong shapes, non-finite values, duplicate points, coplanar
        or collinear points, coordinates beyond double precision, a degenerate image
        (one point, or a line), a rank-deficient system, points that the estimate does
        not have in front of it, an estimate that reprojects the points worse than
        their centroid would (RMS above their spread in the image), or a camera centre
        the data do not determine (its uncertainty above ``CENTRE_SD_LIMIT`` of its
        distance from the points).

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
    P, IJ, flatness = _validate(P, IJ, name_point)
    k = _homogeneous_axis(P, IJ)
    M, cond, covariance = _joint_system(P, IJ, k)
    params = _matrix_to_params(M, P, "joint I and J system", name_point)  # CH eq. 12
    residuals = ch_project(P, params).T - IJ  # CH eq. 8
    rms = float(np.sqrt(np.mean(residuals**2)))
    spread = float(np.sqrt(np.mean((IJ - IJ.mean(axis=0)) ** 2)))
    if not rms < spread:  # worse than putting every point at the centroid of the image
        raise CalibrationError(
            f"the least-squares camera reprojects the points with an RMS of {rms:.1f} px, "
            f"more than their spread in the image ({spread:.1f} px): too few points, or too "
            "much image noise, for this layout of points")
    noise = float(np.sqrt(np.sum(residuals**2) / (2 * len(P) - 11)))
    centre = _centre_uncertainty(M, covariance, k, P, noise)
    warnings = _judged(centre, flatness, noise)
    W_I, B_I, W_J, B_J = ch_calibration_system(P, IJ, k)
    a_I, C_a_I, covariance_I, warnings_I = _single_system(W_I, B_I, P, k, "I", name_point)
    a_J, C_a_J, covariance_J, warnings_J = _single_system(W_J, B_J, P, k, "J", name_point)
    # The I and J systems see independent image errors: their a differ by both covariances.
    explained = noise * np.sqrt(np.trace(covariance_I + covariance_J))
    conditioning = Conditioning(flatness=flatness, noise_px=noise, **centre,
                                a_disagreement_sd_deg=float(np.degrees(explained)))
    angle = np.arctan2(np.linalg.norm(np.cross(a_I, a_J)), a_I @ a_J)
    # C solves H.C = C_H, V.C = C_V, a.C = C_a (CH eq. 6): CHParameters.C.
    return CalibrationResult(
        params=params, C=params.C, a_from_I=a_I, a_from_J=a_J, C_a_from_I=C_a_I,
        C_a_from_J=C_a_J, a_disagreement_deg=float(np.degrees(angle)),
        C_a_disagreement=abs(C_a_I - C_a_J), residuals_px=residuals,
        reprojection_rms_px=rms, condition_number=cond, normalised_by=AXES[k],
        points=len(P), conditioning=conditioning,
        warnings=warnings + warnings_I + warnings_J)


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
