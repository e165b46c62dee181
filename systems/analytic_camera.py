"""The analytic camera: the marker's image computed by projection instead of rendering.

It sees the robot through its own :class:`RobotModel` (the true one, built from the
simulated robot's parameters) and projects the marker with CH eq. 8, which is exact for
a pinhole camera; for the planar arm facing the camera this equals Kelly eq. 5. Given an
:class:`~vservo.systems.imaging.Imaging`, it measures what a real camera would instead:
the centroid of the marker's silhouette, through the lens.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.ch_projection import CHParameters, ch_depth, ch_project
from vservo.systems.element import Element, Kernel, Port, scalar_math
from vservo.systems.imaging import Imaging, imaged_feature
from vservo.systems.planar_kinematics import tip_terms
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import documented_template, to_float

__all__ = ["in_view", "marker_pose", "marker_feature", "AnalyticCamera", "AnalyticCamera_",
           "camera_element"]


def in_view(point, feature, camera: CHParameters, image_size) -> bool:
    """Whether a point imaged at ``feature`` is seen (in front, inside the image).

    In front of the camera, and its pixel centre inside the image of ``image_size`` =
    (width, height) px.
    """
    u, v = (to_float(x) for x in feature)
    width, height = image_size
    return (to_float(ch_depth(point, camera)) - camera.C_a > 0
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


@TemplateSystem.define("AnalyticCamera_")
def AnalyticCamera_(T):
    """Scalar-generic analytic camera; see :class:`AnalyticCamera`."""

    class Impl(LeafSystem_[T]):
        """Image feature and depth of the marker, from the robot's state.

        .. pydrake_system::

            name: AnalyticCamera
            input_ports:
            - state
            output_ports:
            - feature
            - visible
            - depth
            - position

        ``state`` is [q, qdot] of the robot; ``feature`` the marker's image [I, J] = [u, v]
        (pixels, CH eq. 8, or the real camera's centroid of it with ``imaging``);
        ``visible`` 1 when the marker is in front of the camera and inside the image
        (its pixel centre within the image's pixels), else 0;
        ``depth`` its d = a . P (CH eq. 14); ``position`` its world position P (m).
        """

        def _construct(self, model: RobotModel, frame: str, camera: CHParameters,
                       image_size=(np.inf, np.inf), imaging: Imaging | None = None,
                       converter=None):
            """Build the camera.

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
                The real camera (silhouette centroid, lens) the feature is measured
                through; None for CH eq. 8's projection of the marker's centre.
            converter : SystemScalarConverter, optional
                Drake's scalar conversion (TemplateSystem passes it).

            """
            LeafSystem_[T].__init__(self, converter)
            self.model = model
            self.frame = frame
            self.camera = camera
            self.image_size = tuple(float(x) for x in image_size)
            self.imaging = imaging
            self._model = model.ToScalarType(T)
            self._scratch = self._model.DeclareScratchContext(self)
            n = model.n
            self._n = n
            self.state_input = self.DeclareVectorInputPort("state", 2 * n)
            ticket = {self.input_port_ticket(self.state_input.get_index())}
            self._point_cache = self.DeclareCacheEntry(
                "marker position", ValueProducer(
                    allocate=lambda: AbstractValue.Make(np.zeros(6)),
                    calc=self._calc_point), prerequisites_of_calc=ticket)
            ticket = {self._point_cache.ticket()}
            self.feature_output = self.DeclareVectorOutputPort(
                "feature", 2, self._calc_feature, prerequisites_of_calc=ticket)
            self.visible_output = self.DeclareVectorOutputPort(
                "visible", 1, self._calc_visible, prerequisites_of_calc=ticket)
            self.depth_output = self.DeclareVectorOutputPort(
                "depth", 1, self._calc_depth, prerequisites_of_calc=ticket)
            self.position_output = self.DeclareVectorOutputPort(
                "position", 3, self._calc_position, prerequisites_of_calc=ticket)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.model, other.frame, other.camera, other.image_size,
                            other.imaging, converter=converter)

        def _calc_point(self, context, value):
            """The marker's position and (for a disc's silhouette) its normal."""
            value.set_value(marker_pose(self._model, self._scratch.Eval(context), self.frame,
                                        self.imaging,
                                        self.state_input.Eval(context)[: self._n]))

        def _point(self, context):
            return self._point_cache.Eval(context)[:3]

        def _image(self, context):
            """The measured feature: CH eq. 8, or the real camera's through ``imaging``."""
            return marker_feature(self._point_cache.Eval(context), self.camera, self.imaging)

        def _calc_feature(self, context, output):
            output.SetFromVector(self._image(context))

        def _calc_visible(self, context, output):
            seen = in_view(self._point(context), self._image(context), self.camera,
                           self.image_size)
            output.SetFromVector(np.array([1.0 if seen else 0.0]))

        def _calc_depth(self, context, output):
            output.SetFromVector(np.array([ch_depth(self._point(context), self.camera)]))

        def _calc_position(self, context, output):
            output.SetFromVector(self._point(context))

    return Impl


AnalyticCamera = documented_template(AnalyticCamera_[None])
"""The analytic camera in double; ``AnalyticCamera_[T]`` for other scalar types."""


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
        if self.planar is None or self.imaging is not None:
            return None
        p, q = self.planar, u_rows[0]
        x, y = tip_terms(q[:, 0], q[:, 1], p.links[0].length, p.links[1].length, np)
        point = np.column_stack([x, y, np.full_like(x, p.marker_offset)])
        feature = ch_project(point, self.camera).T.reshape(-1, 2)
        depth = point @ np.asarray(self.camera.a, dtype=float)
        width, height = self.image_size
        seen = ((depth - self.camera.C_a > 0) & (feature[:, 0] >= -0.5)
                & (feature[:, 0] <= width - 0.5) & (feature[:, 1] >= -0.5)
                & (feature[:, 1] <= height - 0.5))
        return [feature, seen[:, np.newaxis].astype(float), depth[:, np.newaxis], point]

    def output(self, instant, x, u, scratch):
        marker = self._marker(u[0][: self.n], scratch)
        point = marker[:3]
        feature = marker_feature(marker, self.camera, self.imaging)
        seen = in_view(point, feature, self.camera, self.image_size)
        return [list(feature), [1.0 if seen else 0.0], [ch_depth(point, self.camera)],
                list(point)]


def camera_element(model: RobotModel, frame: str, camera: CHParameters,
                   image_size=(np.inf, np.inf), imaging: Imaging | None = None, *,
                   name: str = "camera") -> Element:
    """The analytic camera as a loop element (see :class:`AnalyticCamera`)."""
    n = model.n
    return Element(name, inputs=(Port("state", 2 * n),),
                   outputs=(Port("feature", 2), Port("visible", 1), Port("depth", 1),
                            Port("position", 3)),
                   direct=frozenset({"state"}),
                   kernel=lambda T: _CameraKernel(T, model.ToScalarType(T), frame, camera,
                                                  tuple(float(s) for s in image_size),
                                                  imaging),
                   doc="the marker's image by projection (CH eq. 8, Kelly eq. 5)")
