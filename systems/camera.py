"""One physical camera: a fixed pose X_WC and pinhole intrinsics.

Pixel convention, used everywhere in vservo: pixel (i, j) -- column i, row j -- has its
centre at image coordinates (u, v) = (i, j); u (CH's I) grows to the right along a row,
v (CH's J) grows downwards along a column. This is the convention of OpenCV's image
moments, so a centroid needs no correction. Drake's ``CameraInfo`` puts pixel centres at
half-integers, so the principal point handed to Drake is (cx + 0.5, cy + 0.5); that
conversion happens in :func:`drake_camera_info` and nowhere else.

The camera frame C has x along u (right), y along v (down) and z along the optical axis
(into the scene), as Drake's render cameras do.
"""

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.sensors import CameraInfo

from vservo.systems.fields import (
    ANY,
    NON_NEGATIVE,
    POSITIVE,
    FieldError,
    Range,
    check_fields,
    within,
)

__all__ = [
    "CameraConfig",
    "camera_rotation",
    "pinhole_project",
    "drake_camera_info",
]


IMAGE_SIZE = Range(1, 16384)
"""Image width and height (pixels): at most 16384 (an RGBA image 16384 square is 1 GiB)."""


@dc.dataclass
class CameraConfig:
    """A fixed pinhole camera: pose in the world and intrinsics (the scenario's camera)."""

    preset: str = ""
    """Name of the preset in ``models/cameras`` this camera started from, if any."""
    description: str = ""
    """One line saying what the camera is."""
    assumed: list[str] = dc.field(default_factory=list)
    """Every number that is chosen or derived rather than published, and why."""
    width: int = within(IMAGE_SIZE, 640)
    """Image width (pixels)."""
    height: int = within(IMAGE_SIZE, 480)
    """Image height (pixels)."""
    fx: float = within(POSITIVE, 800.0)
    """Focal length along u (pixels)."""
    fy: float = within(POSITIVE, 800.0)
    """Focal length along v (pixels)."""
    cx: float = within(ANY, 319.5)
    """Principal point u0 (pixels, pixel-centre convention)."""
    cy: float = within(ANY, 239.5)
    """Principal point v0 (pixels, pixel-centre convention)."""
    position: list[float] = within(ANY, factory=lambda: [0.0, 0.0, 1.0])
    """Optical centre C in the world frame (m)."""
    look_at: list[float] = within(ANY, factory=lambda: [0.0, 0.0, 0.0])
    """A world point on the optical axis (m)."""
    up: list[float] = within(ANY, factory=lambda: [0.0, 1.0, 0.0])
    """A world direction that appears upwards (towards -v) in the image."""
    rpy_deg: list[float] = within(ANY, factory=list)
    """The camera frame's roll, pitch and yaw in the world (deg; Drake's RollPitchYaw of
    the frame with x along u, y along v, z along the optical axis); when given, it sets
    the orientation instead of ``look_at`` and ``up``."""
    aim_distance_m: float = within(NON_NEGATIVE, 0.0)
    """When > 0: place the camera this far from the marker (CH: the tool) at q(0), looking
    at it, along its viewing direction as given (from ``look_at`` to ``position``, or
    ``rpy_deg``); ``position`` and ``look_at`` are then set at load, once (m; 0 after)."""
    distortion: list[float] = within(ANY, factory=list)
    """Lens distortion (k1, k2, p1, p2, k3), OpenCV's Brown-Conrady coefficients; empty
    for a pin-hole lens."""
    feature_noise_px: float = within(NON_NEGATIVE, 0.0)
    """Standard deviation of Gaussian noise on each measured image coordinate (px), a
    fresh draw per image."""
    centroid_bias: bool = False
    """The analytic camera measures the centroid of the marker's silhouette (which
    perspective moves off its centre's image, as the rendered camera's extractor
    sees it) instead of the projection of its centre."""

    def validate(self, key: str = "camera") -> None:
        """Raise FieldError (a ValueError) naming the first field that makes no camera.

        ``key`` is the camera's own dotted key, prefixed to its fields' names.
        """
        check_fields(self, key)
        for name in ("position", "look_at", "up"):
            if len(getattr(self, name)) != 3:
                raise FieldError(f"{key}.{name}", "must be 3 numbers, got "
                                 f"{len(getattr(self, name))}")
        if self.rpy_deg and len(self.rpy_deg) != 3:
            raise FieldError(f"{key}.rpy_deg", "must be 3 numbers (roll, pitch, yaw), or "
                             f"empty for look_at and up; got {len(self.rpy_deg)}")
        if self.rpy_deg:
            return self._validate_lens(key)
        axis = np.subtract(self.look_at, self.position)
        if np.linalg.norm(axis) < 1e-9:
            raise FieldError(f"{key}.look_at", "must differ from the camera's position",
                             also=(f"{key}.position",))
        if np.linalg.norm(np.cross(axis, self.up)) < 1e-9 * np.linalg.norm(axis):
            raise FieldError(f"{key}.up", "must not be parallel to the optical axis",
                             also=(f"{key}.position", f"{key}.look_at"))
        self._validate_lens(key)

    def _validate_lens(self, key: str) -> None:
        if self.distortion and len(self.distortion) != 5:
            raise FieldError(f"{key}.distortion", "must be 5 numbers (k1, k2, p1, p2, k3), "
                             f"or empty for none; got {len(self.distortion)}")

    @property
    def has_distortion(self) -> bool:
        """Whether the lens distorts (any non-zero coefficient)."""
        return any(x != 0 for x in self.distortion)

    @property
    def C(self) -> np.ndarray:
        """Optical centre in the world frame (m)."""
        return np.asarray(self.position, dtype=float)

    @property
    def R_WC(self) -> np.ndarray:
        """Rotation of the camera frame in the world: columns x_C (u), y_C (v), z_C (axis)."""
        if self.rpy_deg:
            return RollPitchYaw(np.radians(self.rpy_deg)).ToRotationMatrix().matrix()
        return camera_rotation(self.position, self.look_at, self.up)

    def aimed_at(self, point, distance: float) -> "CameraConfig":
        """The camera moved to look at ``point`` from ``distance``, along its own view.

        Its viewing direction (the optical axis as given) and ``up`` are kept; the
        position becomes ``point - distance z_C`` and ``look_at`` the point. The placement
        is then resolved (``aim_distance_m`` 0): a scenario checked again, with another
        q(0) say, keeps its camera where it was placed.
        """
        axis = self.R_WC[:, 2]
        point = np.asarray(point, dtype=float)
        return dc.replace(self, position=(point - distance * axis).tolist(),
                          look_at=point.tolist(), aim_distance_m=0.0)

    @property
    def X_WC(self) -> RigidTransform:
        """Pose of the camera frame in the world."""
        return RigidTransform(RotationMatrix(self.R_WC), self.C)

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (pixel-centre convention)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, P):
        """Project world points (..., 3) to pixels (..., 2) with :func:`pinhole_project`."""
        return pinhole_project(P, self.R_WC, self.C, self.fx, self.fy, self.cx, self.cy)


def camera_rotation(position, look_at, up) -> np.ndarray:
    """Return R_WC for a camera at ``position`` looking at ``look_at`` with ``up`` upwards.

    z_C points along the optical axis, y_C (image down) is -up made normal to it, and
    x_C = y_C x z_C completes a right-handed frame.
    """
    z = np.subtract(look_at, position).astype(float)
    z /= np.linalg.norm(z)
    y = -(np.asarray(up, dtype=float) - np.dot(up, z) * z)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def pinhole_project(P, R_WC, C, fx, fy, cx, cy):
    """Pinhole projection of world points P (..., 3) to pixel coordinates (..., 2).

    u = fx X/Z + cx, v = fy Y/Z + cy with [X, Y, Z] = R_WC^T (P - C). Generic in the
    scalar type of P.
    """
    p_C = (np.asarray(P) - C) @ R_WC
    u = fx * p_C[..., 0] / p_C[..., 2] + cx
    v = fy * p_C[..., 1] / p_C[..., 2] + cy
    return np.stack([u, v], axis=-1)


def drake_camera_info(camera: CameraConfig) -> CameraInfo:
    """Drake intrinsics of ``camera``: the one place where pixel centres move by half a pixel.

    Drake puts the centre of pixel (i, j) at (i + 0.5, j + 0.5); vservo at (i, j).
    """
    return CameraInfo(width=camera.width, height=camera.height, focal_x=camera.fx,
                      focal_y=camera.fy, center_x=camera.cx + 0.5, center_y=camera.cy + 0.5)
