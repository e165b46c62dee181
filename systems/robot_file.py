"""Any arm from a robot description file (URDF or SDFormat): a researcher's own robot.

Everything vservo needs of such an arm is read from the file, never typed twice: the
kinematics and dynamics (Drake's MultibodyPlant parses them), the joint limits, the
actuators' effort limits and the joints' damping. The scenario adds only what a file
cannot say: which frame carries the marker and where on it, which frame is welded to
the world, and the world's gravity. A ``package://`` URI is resolved through the given
package folders (each holding a ``package.xml``).

An :class:`ArmFromFile` plays the part the published parameter sets play for the named
models (``vservo.systems.robots``): a controller's model, the true robot, a table.
"""

import dataclasses as dc
import functools
import math
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JointActuatorIndex

__all__ = ["ArmFromFile", "is_robot_file", "arm_from_file", "add_arm_from_file",
           "MARKER_FRAME"]

MARKER_FRAME = "vservo_marker"
"""The frame vservo adds at the marker's centre (its pose in the marker's frame given)."""

MARKER_RGBA = (0.02, 0.02, 0.02, 1.0)
"""The marker's colour in a rendered image: black."""

_SUFFIXES = (".urdf", ".sdf", ".xml")


def is_robot_file(model: str) -> bool:
    """Whether ``robot.model`` names a robot description file rather than a named model."""
    return model.startswith("package://") or Path(model).suffix.lower() in _SUFFIXES \
        or "/" in model


@dc.dataclass(frozen=True)
class ArmFromFile:
    """An arm read from a URDF or SDF file, and what the scenario says of its marker."""

    model: str
    """The file, as the scenario gives it (a path, or a ``package://`` URI)."""
    path: str
    """The file's resolved path."""
    package_paths: tuple = ()
    """Folders of ``package.xml`` files for ``package://`` URIs."""
    marker_frame: str = ""
    """The frame (of the file) that carries the marker."""
    marker_offset_xyz: tuple = (0.0, 0.0, 0.0)
    """The marker's centre in that frame (m)."""
    base_frame: str = ""
    """The frame welded to the world; empty: the file's first body."""
    gravity_xyz: tuple = (0.0, 0.0, -9.81)
    """Gravity in the world frame (m/s^2)."""
    marker_diameter: float = 0.02
    """Diameter of the dark ball drawn at the marker for the rendered camera (m)."""
    joint_names: tuple = ()
    """The actuated joints, in the plant's order (read from the file)."""
    lower: tuple = ()
    """Lower joint limits (rad, read from the file; -inf where it has none)."""
    upper: tuple = ()
    """Upper joint limits (rad, read from the file; +inf where it has none)."""
    efforts: tuple = ()
    """Effort limits of the joints' actuators (N m, from the file; inf where none)."""
    damping: tuple = ()
    """Joints' viscous damping (N m s/rad, from the file)."""

    preset = ""
    description = "a robot of your own, from its description file"
    source = "the file"
    assumed = ()
    tool_frame = MARKER_FRAME
    marker_shape = "ball"
    as_built = False

    @property
    def configurations(self) -> dict:
        """Named joint configurations: none for a file."""
        return {}

    @property
    def flange_frame(self) -> str:
        """The frame carrying the marker (the file's)."""
        return self.marker_frame

    @property
    def urdf(self) -> str:
        """The description file (its path)."""
        return self.path

    @property
    def num_joints(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint limits (rad)."""
        return np.array(self.lower), np.array(self.upper)

    @property
    def torque_limits(self) -> np.ndarray:
        """Actuator effort limits (N m)."""
        return np.array(self.efforts)

    @property
    def viscous(self) -> np.ndarray:
        """Joint damping (N m s/rad)."""
        return np.array(self.damping)

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb friction: a description file has none."""
        return np.zeros(self.num_joints)

    @property
    def gravity_vector(self) -> np.ndarray:
        """Gravity in the world frame (m/s^2)."""
        return np.array(self.gravity_xyz)

    @property
    def gravity(self) -> float:
        """Magnitude of gravity (m/s^2)."""
        return float(np.linalg.norm(self.gravity_xyz))

    def table(self) -> tuple[list[str], list[list]]:
        """The joints' table: name, limits, effort limit and damping."""
        head = ["joint", "name", "q min (deg)", "q max (deg)", "tau max (N m)",
                "damping (N m s)"]
        rows = [[i, name, math.degrees(lo), math.degrees(hi), effort, damp]
                for i, (name, lo, hi, effort, damp) in enumerate(zip(
                    self.joint_names, self.lower, self.upper, self.efforts, self.damping,
                    strict=True), start=1)]
        return head, rows


def _parser(plant, package_paths) -> Parser:
    parser = Parser(plant)
    for folder in package_paths:
        parser.package_map().PopulateFromFolder(str(folder))
    return parser


def _resolve(model: str, package_paths) -> str:
    """The file a ``robot.model`` names, or ValueError naming what is missing."""
    if model.startswith("package://"):
        parser = _parser(MultibodyPlant(0.0), package_paths)
        try:
            return parser.package_map().ResolveUrl(model)
        except RuntimeError:
            known = ", ".join(parser.package_map().GetPackageNames()) or "none"
            raise ValueError(f"{model}: its package is not in robot.package_paths (packages "
                             f"found: {known})") from None
    path = Path(model).expanduser()
    if not path.is_file():
        raise ValueError(f"{model}: no such robot description file")
    return str(path.resolve())


def arm_from_file(model: str, *, package_paths=(), marker_frame: str = "",
                  marker_offset=(0.0, 0.0, 0.0), base_frame: str = "",
                  gravity=(0.0, 0.0, -9.81), marker_diameter: float = 0.02) -> ArmFromFile:
    """Read an arm from its description file (see the module docstring).

    Raises
    ------
    ValueError
        One line naming the file and what is wrong: no such file, Drake cannot parse
        it, no such frame, a joint that is not a 1-dof revolute or prismatic one, a
        floating base, no joint at all.

    """
    package_paths = tuple(str(p) for p in package_paths)
    path = _resolve(model, package_paths)
    return _read(model, path, Path(path).stat().st_mtime_ns, package_paths, marker_frame,
                 tuple(float(x) for x in marker_offset), base_frame,
                 tuple(float(x) for x in gravity), float(marker_diameter))


@functools.lru_cache(maxsize=64)
def _read(model, path, modified, package_paths, marker_frame, marker_offset, base_frame,
          gravity, marker_diameter) -> ArmFromFile:
    """The arm of the file at ``path`` as it was at ``modified`` (read once per version)."""
    arm = ArmFromFile(model=model, path=path, package_paths=package_paths,
                      marker_frame=marker_frame, marker_offset_xyz=marker_offset,
                      base_frame=base_frame, gravity_xyz=gravity,
                      marker_diameter=marker_diameter)
    if not marker_frame:
        raise ValueError(f"{model}: robot.marker_frame must name the frame that carries the "
                         "marker")
    plant = MultibodyPlant(0.0)
    instance = _add(plant, arm, viscous=True)
    plant.Finalize()
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(instance)]
    moving = [j for j in joints if j.num_positions() > 0]
    odd = [j.name() for j in moving if j.num_positions() != 1 or j.num_velocities() != 1]
    if odd:
        raise ValueError(f"{model}: joint '{odd[0]}' is not a 1-dof joint (vservo's arms "
                         "have revolute or prismatic joints only)")
    if not moving:
        raise ValueError(f"{model}: the robot has no joint that moves")
    order = sorted(moving, key=lambda j: j.position_start())
    efforts = {plant.get_joint_actuator(a).joint().name():
               plant.get_joint_actuator(a).effort_limit()
               for a in plant.GetJointActuatorIndices(instance)}
    return dc.replace(
        arm, joint_names=tuple(j.name() for j in order),
        lower=tuple(float(j.position_lower_limits()[0]) for j in order),
        upper=tuple(float(j.position_upper_limits()[0]) for j in order),
        efforts=tuple(float(efforts.get(j.name(), math.inf)) for j in order),
        damping=tuple(float(j.default_damping()) for j in order))


def _declared_efforts(path: str) -> dict:
    """The effort limit the file declares for each joint, by name.

    URDF ``<limit effort>`` and SDF ``<axis><limit><effort>``: Drake makes actuators
    only of joints with a transmission, so vservo reads the others' itself. A joint that
    declares none is absent.
    """
    root = ElementTree.parse(path).getroot()
    out = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        value = limit.get("effort") if limit is not None else None
        if value is None:
            value = joint.findtext("axis/limit/effort")
        if value is not None and float(value) > 0:
            out[joint.get("name")] = float(value)
    return out


def _add(plant, arm: ArmFromFile, *, viscous: bool):
    """Add the file's model to ``plant``: base welded, gravity, marker frame; its instance."""
    parser = _parser(plant, arm.package_paths)
    try:
        (instance,) = parser.AddModels(file_name=arm.path)
    except (RuntimeError, ValueError) as e:
        first = " ".join(str(e).split())[:300]
        raise ValueError(f"{arm.model}: Drake cannot read it as a robot ({first})") from None
    bodies = plant.GetBodyIndices(instance)
    try:
        base = (plant.GetFrameByName(arm.base_frame, instance) if arm.base_frame
                else plant.get_body(bodies[0]).body_frame())
        marker = plant.GetFrameByName(arm.marker_frame, instance)
    except RuntimeError as e:
        names = ", ".join(sorted(plant.get_frame(f).name()
                                 for f in plant.GetFrameIndices(instance)))
        which = "robot.base_frame" if "base" in str(e) and arm.base_frame else \
            "robot.marker_frame"
        raise ValueError(f"{arm.model}: {which}: no such frame (its frames: {names})") \
            from None
    plant.WeldFrames(plant.world_frame(), base)
    plant.mutable_gravity_field().set_gravity_vector(np.array(arm.gravity_xyz))
    offset = RigidTransform(np.array(arm.marker_offset_xyz))
    plant.AddFrame(FixedOffsetFrame(MARKER_FRAME, marker, offset))
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1 and not viscous:
            joint.set_default_damping(0.0)
    actuated = {plant.get_joint_actuator(JointActuatorIndex(a)).joint().index()
                for a in range(plant.num_actuators())}   # (by instance only once finalised)
    efforts = _declared_efforts(arm.path)
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if joint.num_velocities() == 1 and index not in actuated:
            plant.AddJointActuator(f"{joint.name()}_actuator", joint,
                                   efforts.get(joint.name(), math.inf))
    if plant.geometry_source_is_registered():
        X_BM = marker.GetFixedPoseInBodyFrame() @ offset
        plant.RegisterVisualGeometry(marker.body(), X_BM, Sphere(arm.marker_diameter / 2),
                                     "vservo_marker_visual", np.array(MARKER_RGBA))
    return instance


def add_arm_from_file(plant, arm: ArmFromFile, *, viscous: bool = True):
    """Add the arm to an unfinalised plant (base welded, gravity set); its model instance.

    Joints without an actuator in the file get one, with the effort limit the file
    declares for the joint (none where it declares none); the marker
    gets the frame :data:`MARKER_FRAME` and, when the plant has a SceneGraph, a black
    ball the rendered camera sees.
    """
    return _add(plant, arm, viscous=viscous)
