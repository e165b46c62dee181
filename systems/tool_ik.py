"""Inverse kinematics of the tool centre with its orientation held (Drake's InverseKinematics).

Used to plan the calibration motion (CH §3) and the open-loop positioning (CH §4) in the
controller's own kinematic model, so that a kinematic error makes the motion miss.
"""

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from vservo.systems.robot_model import RobotModel

__all__ = ["tool_ik", "UnreachableError"]


class UnreachableError(ValueError):
    """No joint configuration within the limits puts the tool where it was asked."""


def tool_ik(model: RobotModel, frame: str, position, rotation: RotationMatrix, q_guess, *,
            position_tolerance: float = 1e-9, angle_tolerance: float = 1e-9) -> np.ndarray:
    """Joint positions that put ``frame`` at ``position`` with ``rotation``, in the model.

    Parameters
    ----------
    model : RobotModel
        The kinematic model (with its errors) to solve in.
    frame : str
        Name of the frame to place (the tool centre).
    position : array-like
        Desired world position of the frame's origin (m).
    rotation : RotationMatrix
        Desired world orientation of the frame.
    q_guess : array-like
        Initial guess and the configuration to stay close to (rad).
    position_tolerance, angle_tolerance : float
        Allowed error (m, rad).

    Returns
    -------
    ndarray
        Joint positions as the encoders read them (the model's offsets removed).

    Raises
    ------
    UnreachableError
        If the solver finds no configuration within the joint limits.

    """
    plant, offsets = model.plant, model.joint_offsets
    ik = InverseKinematics(plant, model.context, with_joint_limits=True)
    target = np.asarray(position, dtype=float)
    tool = model.frame(frame)
    ik.AddPositionConstraint(tool, np.zeros(3), plant.world_frame(),
                             target - position_tolerance, target + position_tolerance)
    ik.AddOrientationConstraint(plant.world_frame(), rotation, tool, RotationMatrix(),
                                angle_tolerance)
    q = ik.q()
    guess = np.asarray(q_guess, dtype=float) + offsets
    prog = ik.prog()
    prog.AddQuadraticErrorCost(np.eye(len(guess)), guess, q)
    prog.SetInitialGuess(q, guess)
    result = Solve(prog)
    if not result.is_success():
        raise UnreachableError(f"the tool cannot reach {np.round(target, 4).tolist()} m with "
                               "its orientation held inside the joint limits")
    return _polish(model, frame, target, rotation, result.GetSolution(q) - offsets)


def _polish(model: RobotModel, frame: str, position, rotation: RotationMatrix, q,
            iterations: int = 6) -> np.ndarray:
    """Newton steps on the pose error, to machine precision (the NLP stops near 1e-5 rad)."""
    for _ in range(iterations):
        X = model.pose(q, frame)
        w = (rotation @ X.rotation().inverse()).ToAngleAxis()
        error = np.concatenate([w.angle() * w.axis(), position - X.translation()])
        if np.max(np.abs(error)) < 1e-13:
            break
        q = q + np.linalg.lstsq(model.spatial_jacobian(q, frame), error, rcond=None)[0]
    return q
