"""What a real camera measures of the marker: its silhouette's centroid, through the lens.

CH eq. 8 projects the marker's centre through a pin-hole. A real camera differs in the
two ways CH §4 calls camera-model errors: the feature extractor finds the centroid of
the marker's image, which perspective moves off the image of its centre
(:mod:`vservo.systems.centroid_bias`), and the lens bends every ray (Brown-Conrady,
:mod:`vservo.systems.lens_distortion`). :func:`imaged_feature` composes the two, in
that order -- the silhouette is formed on the pin-hole image plane and the lens then
moves its centroid -- generic in the scalar type. (The lens moves the silhouette's
every point, and the centroid of the moved shape differs from the moved centroid by
the distortion's curvature over the marker's few pixels: a second-order term, about
(1/2) |d2 distortion| R^2/4, a few thousandths of a pixel at the corners of the PUMA
cell's image.)
"""

import dataclasses as dc

import numpy as np

from vservo.systems.centroid_bias import disc_image_centroid, sphere_image_centroid
from vservo.systems.lens_distortion import BrownConrady, distort_pixels

__all__ = ["Imaging", "imaged_feature"]


@dc.dataclass(frozen=True)
class Imaging:
    """A real camera's imaging of the marker: pose, intrinsics, lens, marker silhouette."""

    R_WC: tuple
    """Rotation of the camera frame in the world (3 x 3, rows)."""
    C: tuple
    """Optical centre in the world (m)."""
    intrinsics: tuple[float, float, float, float]
    """(fx, fy, cx, cy) in pixels, vservo's pixel-centre convention."""
    distortion: BrownConrady = BrownConrady()
    """The lens's distortion (none by default)."""
    marker_radius: float = 0.0
    """Radius of the marker's silhouette (m); 0 measures its centre's projection."""
    marker_shape: str = "ball"
    """``ball`` (the PUMA's) or ``disc`` (Kelly's, its normal the marker frame's z)."""

    def __post_init__(self):
        """Check the shape and the coefficients."""
        if self.marker_shape not in ("ball", "disc"):
            raise ValueError(f"marker shape must be 'ball' or 'disc', not '{self.marker_shape}'")
        self.distortion.validate()

    @property
    def needs_normal(self) -> bool:
        """Whether :func:`imaged_feature` needs the marker's normal (a disc's silhouette)."""
        return self.marker_radius > 0 and self.marker_shape == "disc"


def imaged_feature(P, imaging: Imaging, normal=None):
    """The feature [u, v] (px) a real camera measures of the marker centred at P (world).

    Parameters
    ----------
    P : array-like (..., 3)
        The marker's centre in the world (m); float or AutoDiffXd.
    imaging : Imaging
        The camera and the marker.
    normal : array-like (..., 3), optional
        The disc's normal in the world (needed when ``imaging.needs_normal``).

    Returns
    -------
    ndarray (..., 2)
        The centroid of the marker's silhouette, moved by the lens.

    """
    R = np.asarray(imaging.R_WC, dtype=float)
    p_C = (np.asarray(P) - np.asarray(imaging.C, dtype=float)) @ R
    fx, fy, cx, cy = imaging.intrinsics
    if imaging.marker_radius <= 0:
        uv = np.stack([fx * p_C[..., 0] / p_C[..., 2] + cx,
                       fy * p_C[..., 1] / p_C[..., 2] + cy], axis=-1)
    elif imaging.marker_shape == "ball":
        uv = sphere_image_centroid(p_C, imaging.marker_radius, fx, fy, cx, cy)
    else:
        uv = disc_image_centroid(p_C, np.asarray(normal) @ R, imaging.marker_radius,
                                 fx, fy, cx, cy)
    return distort_pixels(uv, fx, fy, cx, cy, imaging.distortion)
