"""A scenario resolved once: its robot, the models of it, its camera, faults and seeds.

A scenario is data: :meth:`validate` checks its numbers and their relations, and changes
nothing. :func:`resolve` turns a checked scenario into a :class:`Setup`, the frozen set
of what every diagram, element, scheme and analysis derives from it:

* the simulated robot's parameters (a PUMA as built has its DH errors drawn) and the
  published set or file the controller starts from;
* the true and the controller's :class:`~vservo.systems.robot_model.RobotModel` -- each
  built once, and the same object where the controller's model is the robot's own;
* the camera, placed (``camera.aim_distance_m`` aims it at the marker at q(0)), its
  Castaño--Hutchinson parameters (CH eq. 8), and how the real camera images the marker
  (its lens, the silhouette's centroid);
* the fault plan, the seed of the noise sources, the initial configuration.

Every check that needs a plant happens there, once: the marker seen at q(0), the target
inside the placed camera's image, a fixed step the stiffest joint can take. ``resolve``
keeps what it made: the same scenario (by value, with the same robot files) gives the
same set-up, so the factories, which resolve what they are given, build nothing twice.
"""

import collections
import copy
import dataclasses as dc
import functools
import math
from pathlib import Path

import numpy as np

from vservo.diagrams.scenario_types import (
    aimed_camera,
    marker_depth,
    require_marker_in_view,
    require_stable_step,
)
from vservo.systems.analytic_camera import camera_element
from vservo.systems.camera import CameraConfig
from vservo.systems.ch_projection import CHParameters, ch_parameters_from_camera
from vservo.systems.dh_error import DHErrorSizes, perturb_dh
from vservo.systems.element import Element, Instant
from vservo.systems.faults import FaultPlan
from vservo.systems.feature_extractor import DiscSearch
from vservo.systems.imaging import Imaging
from vservo.systems.lens_distortion import BrownConrady
from vservo.systems.rendered_camera import add_rendered_camera
from vservo.systems.robot_model import RobotModel
from vservo.systems.robots import RobotParameters, load_parameters

__all__ = ["Setup", "resolve", "is_resolved", "fault_plan", "RENDER_THRESHOLD", "KEPT_SETUPS"]

RENDER_THRESHOLD = 40.0
"""Grey level below which a rendered pixel is dark: the marker renders below 10, the
lit robot above 80."""

KEPT_SETUPS = 160
"""How many set-ups :func:`resolve` keeps (the most recently used): more than twice the
starts a sweep's worker runs together (``analysis.batch.chunks.CHUNK_MAX``), each of
which is resolved when it is staged, built, run and classified."""


@dc.dataclass(frozen=True, eq=False)
class Setup:
    """A scenario resolved once (see the module docstring): read it, never derive again."""

    scenario: object
    """The scenario, checked, with its camera placed: the set-up's own (read it, do not
    change it; ``load_scenario`` and ``replace`` give copies to change)."""
    params: RobotParameters
    """The simulated robot's parameters: the published set or the file, as built."""
    nominal: RobotParameters
    """The published set or the file: what the controller's model starts from."""
    true_model: RobotModel
    """The exact model of the simulated robot (what the analytic camera sees through)."""
    controller_model: RobotModel
    """The controller's model of M, C, g and the kinematics, with the scenario's errors."""
    truth: CHParameters
    """The true camera's Castaño--Hutchinson parameters (CH eq. 8)."""
    imaging: Imaging | None
    """How the real camera images the marker (lens, silhouette), or None: a pin-hole."""
    faults: FaultPlan
    """The scenario's vision faults."""
    seed: int | None
    """Seed of the diagram's random sources (``faults.seed`` when encoders or camera are
    noisy), or None."""
    marker_at_start: np.ndarray
    """The marker's world position at q(0), on the true robot (m)."""

    @property
    def camera(self) -> CameraConfig:
        """The camera, placed."""
        return self.scenario.camera

    @property
    def timing(self):
        """The scenario's control and vision periods."""
        return self.scenario.timing

    @property
    def q0(self) -> np.ndarray:
        """The initial joint positions (rad)."""
        return np.radians(self.scenario.robot.q0_deg)

    @property
    def tool_frame(self) -> str:
        """The frame of the marker (CH: the tool centre)."""
        return self.params.tool_frame

    def add_rendered_camera(self, builder, scene_graph, plant, robot):
        """Add the rendered camera to a scene (its renderer registered); the RgbdSensor.

        The papers' camera is fixed at its pose in the world; a set-up whose camera rides
        on the robot, or whose scene has more to draw than the robot, overrides this
        (``plant`` and ``robot``: the scene's plant, finalised, and the robot in it).
        """
        return add_rendered_camera(builder, scene_graph, self.camera)

    @functools.cached_property
    def true_camera(self) -> Element:
        """The analytic camera of the true camera and robot (``analytic_camera``).

        It measures what the real camera would (:attr:`imaging`): input ``state``,
        outputs ``feature``, ``visible``, ``depth``, ``position``
        (:func:`~vservo.systems.analytic_camera.camera_element`).
        """
        return camera_element(self.true_model, self.tool_frame, self.truth,
                              (self.camera.width, self.camera.height), self.imaging,
                              name="analytic_camera")

    @functools.cached_property
    def marker_image(self):
        """``image(q)``: the feature (px) the true camera measures of the robot at rest at q."""
        kernel = self.true_camera.kernel(float)
        scratch = [model.context.Clone() for model in kernel.models]

        def image(q) -> np.ndarray:
            if len(q) != len(self.q0):
                raise ValueError(f"the marker's image of {len(q)} joint positions: the arm "
                                 f"has {len(self.q0)} joints")
            x = [float(v) for v in q] + [0.0] * len(q)
            return np.array(kernel.output(Instant(t=0.0, step=0), [], [x], scratch)[0], float)

        return image

    @functools.cached_property
    def projection_at_start(self) -> np.ndarray:
        """The marker's image at the initial configuration, at rest (px)."""
        return self.marker_image(self.q0)

    def marker_depth_range(self) -> tuple[float, float]:
        """Nearest and farthest distance of the marker along the optical axis (m)."""
        return self.scenario.marker_depth_range(marker_depth(self.camera, self.marker_at_start))

    @functools.cached_property
    def marker_search(self) -> DiscSearch:
        """What the feature extractor takes for the marker in this scene's renders.

        The marker's expected area at the nearest and farthest depth of
        :meth:`marker_depth_range`, widened to 60% below and 50% above, bounds the blob:
        a marker cut by the border or half occluded falls below it and counts as not
        visible.
        """
        near, far = self.marker_depth_range()
        f = math.sqrt(self.camera.fx * self.camera.fy)
        area = [math.pi * (f * self.params.marker_diameter / (2 * z)) ** 2 for z in (far, near)]
        return DiscSearch(min_area_px=0.6 * area[0], max_area_px=1.5 * area[1],
                          min_circularity=0.85, threshold=RENDER_THRESHOLD, flatten=False)


def resolve(scenario) -> Setup:
    """The set-up of a checked scenario (a set-up is its own).

    Parameters
    ----------
    scenario : Scenario or Setup
        A scenario of well-typed values (``load_scenario``, ``replace`` and
        ``check_scenario`` give such); its ``validate`` runs here, the first time.

    Returns
    -------
    Setup
        The same object for the same scenario (by value) and robot files, while it is
        among the :data:`KEPT_SETUPS` last used.

    Raises
    ------
    FieldError
        Naming the key: what ``validate`` refuses, a marker the camera does not see at
        q(0), a target outside the placed camera's image, a fixed step the stiffest
        joint cannot take.

    """
    if isinstance(scenario, Setup):
        return scenario
    key = _key(scenario)
    if key in _KEPT:
        _KEPT.move_to_end(key)
        return _KEPT[key]
    setup = _resolved(scenario)
    for same in {key, _key(setup.scenario)}:
        _KEPT[same] = setup
    while len(_KEPT) > KEPT_SETUPS:
        _KEPT.popitem(last=False)
    return setup


def is_resolved(scenario) -> bool:
    """Whether :func:`resolve` has the set-up of ``scenario`` (it is checked already)."""
    return isinstance(scenario, Setup) or _key(scenario) in _KEPT


_KEPT: collections.OrderedDict = collections.OrderedDict()
"""The set-ups :func:`resolve` made, by :func:`_key`, the most recently used last."""


def _key(scenario) -> str:
    """A scenario's value, with the version of every robot file it reads, as text."""
    robot = getattr(scenario, "robot", None)   # a kind without a robot has no files
    files = [robot.model, robot.controller_model] if robot is not None and robot.from_file \
        else []
    versions = []
    for name in filter(None, files):
        try:
            status = Path(name).expanduser().stat()
            versions.append((name, status.st_mtime_ns, status.st_size))
        except OSError:   # a package:// URI, or a file gone: its text is its version
            versions.append((name, None, None))
    return repr((type(scenario).__qualname__, scenario, versions))   # its fields' reprs


def _resolved(scenario) -> Setup:
    """Resolve ``scenario`` (see :func:`resolve`): check it, then what needs its plant.

    The set-up keeps a copy of its own: a change to the caller's scenario afterwards is
    another scenario. A kind without a robot (the free camera's) resolves itself: its
    ``resolved()`` is its set-up.
    """
    scenario = copy.deepcopy(scenario)
    scenario.validate()
    if hasattr(scenario, "resolved"):
        return scenario.resolved()
    nominal = scenario.robot.description()
    params = _as_built(scenario, nominal)
    true_model = RobotModel.build(params)
    marker = true_model.position(np.radians(scenario.robot.q0_deg), params.tool_frame)
    camera = aimed_camera(scenario, marker, nominal.marker_diameter / 2)
    if camera is not scenario.camera:
        scenario = dc.replace(scenario, camera=camera)
    if hasattr(scenario, "validate_view"):
        scenario.validate_view(camera)
    require_marker_in_view(camera, marker)
    require_stable_step(scenario, true_model)
    controller = _controller_model(scenario, nominal, params, true_model)
    return Setup(scenario=scenario, params=params, nominal=nominal, true_model=true_model,
                 controller_model=controller, truth=ch_parameters_from_camera(camera),
                 imaging=_imaging(camera, params), faults=fault_plan(scenario.faults),
                 seed=_noise_seed(scenario), marker_at_start=marker)


def _as_built(scenario, nominal: RobotParameters) -> RobotParameters:
    """The simulated robot: the published set or, with DH error sizes, one as built.

    The published DH table plus errors drawn with ``kinematic_error.dh_seed``.
    """
    error = getattr(scenario, "kinematic_error", None)
    if error is None or not (error.dh_length_sd_m > 0 or error.dh_angle_sd_deg > 0):
        return nominal
    sizes = DHErrorSizes(length=error.dh_length_sd_m, angle=math.radians(error.dh_angle_sd_deg))
    return perturb_dh(nominal, sizes, error.dh_seed)


def _controller_model(scenario, nominal, params, true_model) -> RobotModel:
    """The controller's model: its parameter set, with the scenario's kinematic errors.

    A robot file's ``robot.controller_model`` (the robot's file by default), or a named
    model's ``controller.model_preset`` (the robot's preset by default); with the
    scenario's encoder offsets and joint-origin errors (CH §5). The true model itself
    when that is the simulated robot exactly.
    """
    robot = scenario.robot
    preset = getattr(getattr(scenario, "controller", None), "model_preset", "")
    if robot.from_file and robot.controller_model:
        known = robot.controller_description()
    elif not robot.from_file and preset and preset != robot.preset:
        known = load_parameters(robot.model, preset)
    else:
        known = nominal
    error = getattr(scenario, "kinematic_error", None)
    offsets = np.radians(error.joint_offsets_deg) if error is not None else ()
    origins = error.joint_origin_offsets_m if error is not None else ()
    if known is params and not np.any(offsets) and not np.any(np.asarray(origins, float)):
        return true_model
    return RobotModel.build(known, joint_offsets=offsets, origin_offsets=origins)


def _imaging(camera: CameraConfig, params: RobotParameters) -> Imaging | None:
    """How the real camera images the marker, or None for CH eq. 8's pin-hole.

    Its lens (``camera.distortion``) and, with ``camera.centroid_bias``, the centroid of
    the marker's silhouette (a ball or a disc of the marker's diameter).
    """
    if not (camera.has_distortion or camera.centroid_bias):
        return None
    return Imaging(R_WC=tuple(map(tuple, camera.R_WC.tolist())), C=tuple(camera.C.tolist()),
                   intrinsics=(camera.fx, camera.fy, camera.cx, camera.cy),
                   distortion=BrownConrady.of(camera),
                   marker_radius=params.marker_diameter / 2 if camera.centroid_bias else 0.0,
                   marker_shape=params.marker_shape)


def fault_plan(faults) -> FaultPlan:
    """The scenario's ``faults`` section as a :class:`FaultPlan`."""
    return FaultPlan(occlusions=tuple(tuple(w) for w in faults.occlusions),
                     dropped_frame_rate=faults.dropped_frame_rate,
                     garbage=tuple((g.time_s, g.kind) for g in faults.garbage_frames),
                     jitter_steps=faults.latency_jitter_steps, seed=faults.seed)


def _noise_seed(scenario) -> int | None:
    """``faults.seed`` when encoders or camera are noisy, else None.

    (The calibration diagram seeds with ``calibration.seed``.)
    """
    noisy = scenario.faults.encoder_noise_rad > 0 or scenario.camera.feature_noise_px > 0
    return scenario.faults.seed if noisy else None
