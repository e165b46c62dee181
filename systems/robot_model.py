"""A robot as a controller or a sensor model knows it: kinematics and dynamics, scalar-generic.

A :class:`RobotModel` wraps a finalised MultibodyPlant_[T] of the robot alone and a
context of it. It may differ from the simulated robot on purpose: another parameter
set, encoder offsets (the model sees q + offset) and errors in the joint origins
(link-length errors, CH §5). Controllers and the analytic camera each own one, so no
system ever reads the simulated plant's truth by accident.
"""

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from vservo.systems.robots import RobotParameters, make_robot_plant

__all__ = ["RobotModel"]


class RobotModel:
    """Kinematics and dynamics of a robot model, in the scalar type of its plant."""

    def __init__(self, plant, context, joint_offsets: np.ndarray, params: RobotParameters,
                 T: type = float):
        """Wrap ``plant`` and its ``context``; prefer :meth:`build` and :meth:`ToScalarType`."""
        self.T = T
        """Scalar type of the model."""
        self.plant = plant
        self.context = context
        self.joint_offsets = np.asarray(joint_offsets, dtype=float)
        self.params = params
        self._frames = {}
        self.n = plant.num_positions()

    @staticmethod
    def build(params: RobotParameters, *, joint_offsets=(),
              origin_offsets=()) -> "RobotModel":
        """Build a double model from a parameter set, with optional kinematic errors.

        Parameters
        ----------
        params : PlanarArmParameters or PumaParameters
            The robot's published parameters.
        joint_offsets : sequence of float
            Encoder offsets (rad): the model is evaluated at q + offset. Empty for none.
        origin_offsets : sequence of 3-vectors
            Per joint, an error added to the joint origin in its parent link's frame (m).

        """
        plant = make_robot_plant(params)
        context = plant.CreateDefaultContext()
        for i, delta in enumerate(origin_offsets, start=1):
            frame = plant.GetJointByName(f"joint{i}").frame_on_parent()
            X = frame.GetPoseInParentFrame(context)
            X.set_translation(X.translation() + np.asarray(delta, dtype=float))
            frame.SetPoseInParentFrame(context, X)
        n = plant.num_positions()
        offsets = np.asarray(joint_offsets, dtype=float) if len(joint_offsets) else np.zeros(n)
        return RobotModel(plant, context, offsets, params)

    def ToScalarType(self, T) -> "RobotModel":
        """Return the same model (errors included) in scalar type ``T``."""
        if T is self.T:
            return self
        if self.T is not float:
            raise TypeError("a RobotModel converts from float only")
        plant = self.plant.ToScalarType[T]()
        context = plant.CreateDefaultContext()
        context.SetTimeStateAndParametersFrom(self.context)
        return RobotModel(plant, context, self.joint_offsets, self.params, T)

    def frame(self, name: str):
        """Return the plant frame called ``name`` (cached)."""
        if name not in self._frames:
            self._frames[name] = self.plant.GetFrameByName(name)
        return self._frames[name]

    def set_state(self, q, v=None) -> None:
        """Set the model's configuration to q (+ encoder offsets) and velocity to v."""
        q = np.asarray(q) + self.joint_offsets
        if v is None:
            self.plant.SetPositions(self.context, q)
        else:
            self.plant.SetPositionsAndVelocities(self.context, np.concatenate([q, v]))

    def mass_matrix(self, q):
        """Joint-space inertia M(q) (Kelly eq. 1)."""
        self.set_state(q)
        return self.plant.CalcMassMatrix(self.context)

    def gravity(self, q):
        """Gravity torque g(q) of Kelly eq. 1 (the torque that holds the arm still)."""
        self.set_state(q)
        return -self.plant.CalcGravityGeneralizedForces(self.context)

    def dynamics(self, q, v):
        """Return M(q), C(q, v) v and g(q) in one pass (Kelly eq. 1)."""
        self.set_state(q, v)
        return (self.plant.CalcMassMatrix(self.context),
                self.plant.CalcBiasTerm(self.context),
                -self.plant.CalcGravityGeneralizedForces(self.context))

    def position(self, q, frame: str):
        """World position of the origin of ``frame``."""
        self.set_state(q)
        return self.frame(frame).CalcPoseInWorld(self.context).translation()

    def pose(self, q, frame: str):
        """World pose (RigidTransform) of ``frame``."""
        self.set_state(q)
        return self.frame(frame).CalcPoseInWorld(self.context)

    def spatial_jacobian(self, q, frame: str):
        """Spatial-velocity Jacobian [w; v] of ``frame`` in the world (6 x n)."""
        self.set_state(q)
        world = self.plant.world_frame()
        return self.plant.CalcJacobianSpatialVelocity(
            self.context, JacobianWrtVariable.kV, self.frame(frame), np.zeros(3), world, world)

    def spatial_bias(self, q, v, frame: str):
        """Bias spatial acceleration Jdot(q, v) v of ``frame`` in the world (6,)."""
        self.set_state(q, v)
        world = self.plant.world_frame()
        bias = self.plant.CalcBiasSpatialAcceleration(
            self.context, JacobianWrtVariable.kV, self.frame(frame), np.zeros(3), world, world)
        return np.concatenate([bias.rotational(), bias.translational()])

