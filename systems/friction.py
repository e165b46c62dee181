"""Coulomb friction at the joints, smoothed so that the plant stays an ODE.

The published Coulomb level fc acts against the joint velocity; the step
-fc sign(qdot) is smoothed to

    tau_f = -fc tanh(qdot / v_s)

with v_s the velocity below which friction fades (``robot.coulomb_velocity`` of a
scenario). Drake's DoorHinge force element with only its dynamic-friction term is
exactly this torque, in C++ and inside the MultibodyPlant (so it converts to AutoDiffXd
with the plant); :func:`add_coulomb_friction` puts one on every joint. Viscous friction
is the plant's joint damping.
"""

import numpy as np
from pydrake.multibody.tree import DoorHinge, DoorHingeConfig

__all__ = ["smooth_coulomb_torque", "add_coulomb_friction"]


def smooth_coulomb_torque(qdot, fc, v_s):
    """Friction torque -fc tanh(qdot / v_s), generic in the scalar type of qdot."""
    return -np.asarray(fc) * np.tanh(np.asarray(qdot) / v_s)


def add_coulomb_friction(plant, fc, v_s: float, joint_names=None, model_instance=None) -> None:
    """Add :func:`smooth_coulomb_torque` to the joints of an unfinalised plant.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalised.
    fc : array-like
        Coulomb friction levels, one per joint (N m).
    v_s : float
        Velocity scale of the smoothing (rad/s).
    joint_names : list of str, optional
        The joints, in order; ``joint1``, ``joint2``, ... by default.
    model_instance : ModelInstanceIndex, optional
        The robot's instance, where the plant holds other models too.

    """
    names = joint_names or [f"joint{i}" for i in range(1, len(fc) + 1)]
    for name, level in zip(names, fc, strict=True):
        config = DoorHingeConfig(spring_zero_angle_rad=0.0, spring_constant=0.0,
                                 dynamic_friction_torque=float(level),
                                 static_friction_torque=0.0, viscous_friction=0.0,
                                 catch_width=0.0, catch_torque=0.0, motion_threshold=v_s)
        joint = (plant.GetJointByName(name) if model_instance is None
                 else plant.GetJointByName(name, model_instance))
        plant.AddForceElement(DoorHinge(joint, config))
