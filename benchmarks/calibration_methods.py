"""How good is Castaño & Hutchinson's linear calibration (CH §3)? Compared with the usual ones.

Over 200 seeded draws of 20 non-coplanar points spread through the view of a 512 x 480,
f = 1600 px camera (uniform in the image inside a 40 px margin, 1.5-1.8 m deep along
the optical axis) and Gaussian pixel noise sigma = 0.5 px on I and J, tabulate the
camera-centre error (mm) and the reprojection RMS (px, over all 2N coordinates) of

* ``calibrate`` -- the CH solver of ``vservo.systems.calibration``;
* the normalised DLT of Hartley & Zisserman (Alg. 7.1, linear part): normalise points
  and pixels, the 3 x 4 projection matrix from the SVD, C its null vector;
* OpenCV ``calibrateCamera`` with an intrinsic guess (f = 1500 px, principal point at
  the image centre), distortion fixed at zero; C = -R^T t;
* the CH solution refined on the reprojection error (scipy Levenberg-Marquardt over its
  11 free parameters) -- here only, to decide whether ``calibrate`` needs a ``refine``
  option; it does not (see the last line printed).

Run: ``.venv/bin/python benchmarks/calibration_methods.py``.
"""

import time

import cv2
import numpy as np
from scipy.optimize import least_squares
from tabulate import tabulate

from vservo.systems.calibration import calibrate
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import ch_parameters_from_camera

DRAWS = 200
POINTS = 20
SIGMA_PX = 0.5
CAMERA = CameraConfig(width=512, height=480, fx=1600, fy=1600, cx=255.5, cy=239.5,
                      position=[1.9, 0.6, 1.25], look_at=[0.55, 0.0, 0.4], up=[0, 0, 1])


def points_in_view(camera: CameraConfig, n: int, rng, depth=(1.5, 1.8), margin=40.0):
    """World points uniform in the image (inside ``margin``) and in depth along the axis."""
    u = rng.uniform(margin, camera.width - 1 - margin, n)
    v = rng.uniform(margin, camera.height - 1 - margin, n)
    Z = rng.uniform(*depth, n)
    p_C = np.column_stack([(u - camera.cx) / camera.fx * Z, (v - camera.cy) / camera.fy * Z, Z])
    return camera.C + p_C @ camera.R_WC.T


def project_matrix(M, P):
    """Pixels (N, 2) of world points P (N, 3) through the 3 x 4 projection matrix M."""
    x = np.hstack([P, np.ones((len(P), 1))]) @ M.T
    return x[:, :2] / x[:, 2:]


def rms(residuals):
    return float(np.sqrt(np.mean(np.square(residuals))))


def _normaliser(X):
    """Similarity T with T [X, 1] centred and of mean distance sqrt(dim)."""
    dim = X.shape[1]
    centre = X.mean(axis=0)
    s = np.sqrt(dim) / np.mean(np.linalg.norm(X - centre, axis=1))
    T = np.eye(dim + 1)
    T[:dim, :dim] *= s
    T[:dim, dim] = -s * centre
    return T


def normalised_dlt(P, IJ):
    """Hartley & Zisserman's normalised DLT: return (C, reprojection RMS)."""
    T, U = _normaliser(P), _normaliser(IJ)
    Pn = (np.hstack([P, np.ones((len(P), 1))]) @ T.T)
    xn = (np.hstack([IJ, np.ones((len(IJ), 1))]) @ U.T)
    rows = []
    for X, (x, y, w) in zip(Pn, xn, strict=True):
        rows.append(np.concatenate([np.zeros(4), -w * X, y * X]))
        rows.append(np.concatenate([w * X, np.zeros(4), -x * X]))
    _, _, Vt = np.linalg.svd(np.array(rows))
    M = np.linalg.inv(U) @ Vt[-1].reshape(3, 4) @ T
    C = np.linalg.svd(M)[2][-1]
    return C[:3] / C[3], rms(project_matrix(M, P) - IJ)


def opencv(P, IJ, camera: CameraConfig):
    """OpenCV calibrateCamera with an intrinsic guess: return (C, reprojection RMS)."""
    K = np.array([[1500.0, 0.0, (camera.width - 1) / 2], [0.0, 1500.0, (camera.height - 1) / 2],
                  [0.0, 0.0, 1.0]])
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2
             | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST)
    _, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        [P.astype(np.float32)], [IJ.astype(np.float32)], (camera.width, camera.height), K,
        np.zeros(5), flags=flags)
    R, _ = cv2.Rodrigues(rvecs[0])
    C = -R.T @ tvecs[0].ravel()
    projected, _ = cv2.projectPoints(P, rvecs[0], tvecs[0], K, dist)
    return C, rms(projected.reshape(-1, 2) - IJ)


def ch(P, IJ):
    result = calibrate(P, IJ)
    return result.C, result.reprojection_rms_px


def ch_refined(P, IJ):
    """``calibrate``, then the reprojection error of CH eq. 8 minimised over M with a_k fixed."""
    result = calibrate(P, IJ)
    p = result.params
    M = np.array([[*p.H, -p.C_H], [*p.V, -p.C_V], [*p.a, -p.C_a]])
    k = ("a_x", "a_y", "a_z").index(result.normalised_by)
    M /= M[2, k]
    free = np.ones(12, dtype=bool)
    free[8 + k] = False

    def matrix(x):
        m = np.ones(12)
        m[free] = x
        return m.reshape(3, 4)

    solution = least_squares(lambda x: (project_matrix(matrix(x), P) - IJ).ravel(),
                             M.ravel()[free], method="lm", x_scale="jac")
    M = matrix(solution.x)
    C = np.linalg.solve(M[:, :3], -M[:, 3])
    return C, rms(project_matrix(M, P) - IJ)


METHODS = {
    "(a) CH linear, calibrate()": ch,
    "(b) normalised DLT (H&Z)": normalised_dlt,
    "(c) OpenCV calibrateCamera": lambda P, IJ: opencv(P, IJ, CAMERA),
    "(d) CH + reprojection refinement": ch_refined,
}


def main() -> None:
    axis = ch_parameters_from_camera(CAMERA).a
    errors = {name: [] for name in METHODS}
    across = {name: [] for name in METHODS}
    residual = {name: [] for name in METHODS}
    seconds = dict.fromkeys(METHODS, 0.0)
    for draw in range(DRAWS):
        rng = np.random.default_rng(draw)
        P = points_in_view(CAMERA, POINTS, rng)
        IJ = CAMERA.project(P) + rng.normal(0.0, SIGMA_PX, (POINTS, 2))
        for name, method in METHODS.items():
            t0 = time.perf_counter()
            C, r = method(P, IJ)
            seconds[name] += time.perf_counter() - t0
            error = C - CAMERA.C
            errors[name].append(1e3 * np.linalg.norm(error))
            across[name].append(1e3 * np.linalg.norm(error - (error @ axis) * axis))
            residual[name].append(r)
    rows = []
    for name in METHODS:
        e, r = np.array(errors[name]), np.array(residual[name])
        rows.append([name, np.median(e), np.percentile(e, 90), np.median(across[name]),
                     np.median(r), np.percentile(r, 90), 1e3 * seconds[name] / DRAWS])
    print(f"{DRAWS} draws, {POINTS} points, sigma = {SIGMA_PX} px, camera "
          f"{CAMERA.width}x{CAMERA.height} f = {CAMERA.fx:g} px at "
          f"{np.linalg.norm(np.subtract(CAMERA.look_at, CAMERA.position)):.2f} m "
          "from its look-at point")
    print(tabulate(rows, headers=["method", "|C err| median (mm)", "|C err| p90 (mm)",
                                  "across axis median (mm)", "RMS median (px)",
                                  "RMS p90 (px)", "ms per solve"],
                   floatfmt=".3f"))
    a, b, c, d = (np.array(errors[name]) for name in METHODS)
    print(f"CH's linear method: median camera-centre error {np.median(a):.1f} mm, "
          f"{100 * (np.median(a) / np.median(b) - 1):+.0f}% against the normalised DLT, "
          f"{100 * (np.median(a) / np.median(c) - 1):+.0f}% against OpenCV and "
          f"{100 * (np.median(a) / np.median(d) - 1):+.0f}% against its own refinement; "
          f"it beats the DLT in {100 * np.mean(a < b):.0f}% of the draws.")


if __name__ == "__main__":
    main()
