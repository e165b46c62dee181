"""The analytic camera: the marker's image computed by projection instead of rendering.

It sees the robot through its own :class:`RobotModel` (the true one, built from the
simulated robot's parameters) and projects the marker with CH eq. 8, which is exact for
a pinhole camera; for the planar arm facing the camera this equals Kelly eq. 5. Given an
:class:`~vservo.systems.imaging.Imaging`, it measures what a real camera would instead:
the centroid of the marker's silhouette, through the lens.
"""

import typing

import numpy as np

from vservo.systems.ch_projection import CHParameters, ch_depth, ch_project
from vservo.systems.element import Element, FunctionKernel, Kernel, Port, scalar_math
from vservo.systems.imaging import Imaging, imaged_feature
from vservo.systems.planar_kinematics import tip_terms
from vservo.systems.robot_model import RobotModel

__all__ = ["in_view", "marker_pose", "marker_feature", "camera_element"]


def in_view(point, feature, camera: CHParameters, image_size) -> bool:
    """Whether a point imaged at ``feature`` is seen (in front, inside the image).

    In front of the camera, and its pixel centre inside the image of ``image_size`` =
    (width, height) px.
    """
    u, v = feature[0], feature[1]
    width, height = image_size
    return (ch_depth(point, camera) - camera.C_a > 0
            and -0.5 <= u <= width - 0.5 and -0.5 <= v <= height - 0.5)


def marker_pose(model: RobotModel, plant_context, frame: str, imaging: Imaging | None, q):
    """The marker's world position and (for a disc's silhouette) its normal: 6 values."""
    pose = model.pose(q, frame, context=plant_context)
    normal = (pose.rotation().matrix()[:, 2]
              if imaging is not None and imaging.needs_normal else np.zeros(3))
    return np.concatenate([pose.translation(), normal])


def marker_feature(marker, camera: CHParameters, imaging: Imaging | None):
    """The measured feature of a marker (:func:`marker_pose`): CH eq. 8, or the centroid.

    With ``imaging``, the real camera's centroid of the silhouette, through its lens.
    """
    if imaging is None:
        return ch_project(marker[:3], camera)                                # CH eq. 8
    return imaged_feature(marker[:3], imaging, marker[3:])


class PlanarCameraConstants(typing.NamedTuple):
    """The constants of the analytic camera of the planar arm's marker (CH eq. 8)."""

    l1: float
    """The first link's length (m)."""
    l2: float
    """The second link's length (m)."""
    offset: float
    """The marker's offset from the arm's plane, along z (m)."""
    camera: tuple
    """The camera's CH eq. 8 terms (:meth:`CHParameters.terms`)."""
    image_size: tuple
    """The image's (width, height) (px)."""


def _planar_image(t, step, x, state, p, m):
    """The planar arm's marker imaged by CH eq. 8: feature, visible, depth, position.

    ``p`` is a :class:`PlanarCameraConstants`.
    """
    px, py = tip_terms(state[0], state[1], p.l1, p.l2, m)                  # Kelly eq. 2
    point = np.array([px, py, p.offset + 0.0 * px])
    feature = ch_project(point, p.camera)                                  # CH eq. 8
    seen = in_view(point, feature, p.camera, p.image_size)
    return ([feature[0], feature[1]], [1.0 if seen else 0.0],
            [ch_depth(point, p.camera)], [point[0], point[1], point[2]])


def _planar_markers(q, l1: float, l2: float, offset: float) -> np.ndarray:
    """The planar arm's markers (:func:`marker_pose`, facing the camera) at rows of q."""
    x, y = tip_terms(q[:, 0], q[:, 1], l1, l2, np)                         # Kelly eq. 2
    markers = np.zeros((len(q), 6))
    markers[:, 0], markers[:, 1], markers[:, 2], markers[:, 5] = x, y, offset, 1.0
    return markers


def _image_rows(markers, camera, imaging: Imaging | None, image_size) -> list:
    """The camera's outputs at many markers at once (rows of :func:`marker_pose`)."""
    point = markers[:, :3]
    if imaging is None:
        feature = ch_project(point, camera).T.reshape(-1, 2)
    else:
        feature = np.asarray(imaged_feature(point, imaging, markers[:, 3:]),
                             dtype=float).reshape(-1, 2)
    depth = point @ np.asarray(camera.a, dtype=float)
    width, height = image_size
    seen = ((depth - camera.C_a > 0) & (feature[:, 0] >= -0.5)
            & (feature[:, 0] <= width - 0.5) & (feature[:, 1] >= -0.5)
            & (feature[:, 1] <= height - 0.5))
    return [feature, seen[:, np.newaxis].astype(float), depth[:, np.newaxis], point]


def _planar_image_rows(times, u_rows, p) -> list:
    """:func:`_planar_image` at many samples at once (rows of [q, qdot])."""
    q = np.asarray(u_rows[0], dtype=float)
    return _image_rows(_planar_markers(q, p.l1, p.l2, p.offset), p.camera, None, p.image_size)


class _CameraKernel(Kernel):
    def __init__(self, T, model: RobotModel, frame: str, camera: CHParameters, image_size,
                 imaging: Imaging | None):
        planar = model.planar
        self.planar = planar if planar is not None and frame == planar.tool_frame else None
        self.models = () if self.planar else (model,)
        self.m = scalar_math(T)
        self.frame, self.camera, self.imaging = frame, camera, imaging
        self.image_size, self.n = image_size, model.n

    def _marker(self, q, scratch):
        """The marker's pose (:func:`marker_pose`); the planar arm's in closed form."""
        if self.planar is None:
            return marker_pose(self.models[0], scratch[0], self.frame, self.imaging, q)
        p = self.planar
        x, y = tip_terms(q[0], q[1], p.links[0].length, p.links[1].length, self.m)  # eq. 2
        return [x, y, p.marker_offset + 0.0 * x, 0.0, 0.0, 1.0]

    def output_rows(self, times, u_rows, scratch):
        q = np.asarray(u_rows[0], dtype=float)[:, : self.n]
        if self.planar is None:   # the plant's kinematics row by row, the rest at once
            markers = np.array([marker_pose(self.models[0], scratch[0], self.frame,
                                            self.imaging, row) for row in q]).reshape(-1, 6)
        else:
            p = self.planar
            markers = _planar_markers(q, p.links[0].length, p.links[1].length,
                                      p.marker_offset)
        return _image_rows(markers, self.camera, self.imaging, self.image_size)

    def output(self, instant, x, u, scratch):
        marker = self._marker(u[0][: self.n], scratch)
        point = marker[:3]
        feature = marker_feature(marker, self.camera, self.imaging)
        seen = in_view(point, feature, self.camera, self.image_size)
        return [list(feature), [1.0 if seen else 0.0], [ch_depth(point, self.camera)],
                list(point)]


def _camera_kernel(T, model: RobotModel, frame: str, camera: CHParameters, image_size,
                   imaging: Imaging | None) -> Kernel:
    """The camera's kernel in T.

    Functions for the planar arm's tool seen by CH eq. 8, else the robot model's
    kinematics (and the real camera's silhouette).
    """
    planar = model.planar
    if planar is None or frame != planar.tool_frame or imaging is not None:
        return _CameraKernel(T, model.ToScalarType(T), frame, camera, image_size, imaging)
    lengths = (float(planar.links[0].length), float(planar.links[1].length))
    return FunctionKernel(T, PlanarCameraConstants(*lengths, float(planar.marker_offset),
                                                   camera.terms(), tuple(image_size)),
                          output=_planar_image, rows=_planar_image_rows)


def camera_element(model: RobotModel, frame: str, camera: CHParameters,
                   image_size=(np.inf, np.inf), imaging: Imaging | None = None, *,
                   name: str = "camera") -> Element:
    """The analytic camera as a loop element: the marker's image and depth, from [q, qdot].

    Parameters
    ----------
    model : RobotModel
        The robot it sees (the true one, for the simulated camera).
    frame : str
        The frame whose origin is the marker's centre.
    camera : CHParameters
        The camera's parameters (CH eq. 8).
    image_size : (width, height)
        The image's size (px), for ``visible``; unbounded by default.
    imaging : Imaging, optional
        The real camera (silhouette centroid, lens) the feature is measured through;
        None for CH eq. 8's projection of the marker's centre.
    name : str
        The element's name.

    Its input is ``state`` ([q, qdot] of the robot); its outputs ``feature`` (the
    marker's image [I, J] = [u, v], px), ``visible`` (1 when the marker is in front of
    the camera and inside the image, else 0), ``depth`` (d = a . P, CH eq. 14) and
    ``position`` (its world position P, m).

    """
    n = model.n
    return Element(name, inputs=(Port("state", 2 * n),),
                   outputs=(Port("feature", 2), Port("visible", 1), Port("depth", 1),
                            Port("position", 3)),
                   direct=frozenset({"state"}),
                   kernel=lambda T: _camera_kernel(T, model, frame, camera,
                                                   tuple(float(s) for s in image_size),
                                                   imaging),
                   doc="the marker's image by projection (CH eq. 8, Kelly eq. 5)")
