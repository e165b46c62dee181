"""The Meshcat visualizer of a loop's scene, shown upright (what a replay records).

:func:`AddReplayVisualizer` adds Drake's MeshcatVisualizer of the scene's illustration
geometry to a builder; the scene is turned so that the plant's -gravity is Meshcat's up
(:func:`show_upright`). What is drawn beside the robot and how a run's replay is written
is the report's (:mod:`vservo.analysis.reporting.replay`).
"""

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.math import RigidTransform, RotationMatrix

__all__ = ["REPLAY_FPS", "ROOT", "SCENE_ROOTS", "AddReplayVisualizer", "world_to_meshcat",
           "show_upright"]

REPLAY_FPS = 30.0
"""Frames per second of the recording."""
ROOT = "/replay"
"""Meshcat path under which everything the report draws lives."""
SCENE_ROOTS = ("/drake", ROOT)
"""Meshcat paths of the whole world: the visualizer's geometry and what the report draws."""


def AddReplayVisualizer(builder, scene_graph, meshcat, *, fps: float = REPLAY_FPS,
                        gravity=None):
    """Add a MeshcatVisualizer of ``scene_graph``'s illustration geometry; return it.

    It publishes (and, once ``StartRecording`` is called on it, records) ``fps`` times
    per second of simulated time. With the plant's ``gravity`` the scene is shown upright
    (:func:`show_upright`), live as in a replay.
    """
    if not fps > 0:
        raise ValueError(f"replay frame rate must be positive, got {fps}")
    params = MeshcatVisualizerParams(publish_period=1.0 / fps, role=Role.kIllustration)
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    visualizer.set_name("meshcat_visualizer")
    if gravity is not None:
        show_upright(meshcat, gravity)
    return visualizer


def world_to_meshcat(gravity) -> RigidTransform:
    """The pose of the world in Meshcat that shows it upright: -``gravity`` along +z.

    The smallest rotation that takes the direction of -gravity to Meshcat's up (+z): a
    rotation of 90 deg about x for a world with gravity along -y (the CICESE arm's), the
    identity for one with gravity along -z (the PUMA's) or without gravity.
    """
    g = np.asarray(gravity, dtype=float).reshape(3)
    if not np.all(np.isfinite(g)):
        raise ValueError(f"gravity must be finite, got {g}")
    size = np.linalg.norm(g)
    if size == 0:
        return RigidTransform()
    up, z = -g / size, np.array([0.0, 0.0, 1.0])
    axis = np.cross(up, z)
    sine, cosine = np.linalg.norm(axis), float(up @ z)
    if sine < 1e-12:  # already up, or upside down: a half turn about x
        return RigidTransform(RotationMatrix() if cosine > 0 else
                              RotationMatrix.MakeXRotation(np.pi))
    return RigidTransform(RotationMatrix(AngleAxis(np.arctan2(sine, cosine), axis / sine)))


def show_upright(meshcat, gravity) -> RigidTransform:
    """Turn the whole scene (:data:`SCENE_ROOTS`) by :func:`world_to_meshcat`; return it."""
    X = world_to_meshcat(gravity)
    for root in SCENE_ROOTS:
        meshcat.SetTransform(root, X)
    return X

