"""What a researcher opens after a run: the Meshcat replay and the camera's view as a video.

:func:`save_replay` finishes a run recorded in Meshcat (the handle was built with
``meshcat=``): the scheme draws what the robot's geometry does not show (the camera and
its frustum, the tool's trail, the desired feature or the calibrated ray), the scene is
turned upright (gravity down on the screen) and framed, and the page is written.
:func:`save_camera_video` draws, at every vision instant, what the loop saw
-- the rendered image, or for the analytic camera a drawn frame of the same size --
with the measured and desired feature, the error and the trail.
"""

import numpy as np

from vservo.analysis.reporting.camera_video import VideoInfo, write_camera_video
from vservo.analysis.reporting.replay import View, frame_scene, robot_points, write_replay

__all__ = ["vision_samples", "replay_view", "save_replay", "save_camera_video", "ROBOT_POSES"]


def vision_samples(signals: dict, T_v: float) -> np.ndarray:
    """Indices of the log samples that show each image just after it was taken.

    A log sample at a vision instant shows the values from before it, so each image's
    sample is the first one after its instant.
    """
    t = signals["time"]
    instants = np.arange(0.0, t[-1] + 1e-9, T_v)
    index = np.searchsorted(t, instants + 1e-9, side="left")
    return index[index < len(t)]


ROBOT_POSES = 12
"""How many of a run's configurations the first view of its replay frames the robot in."""


def replay_view(scheme, run, meshcat) -> tuple[list, View]:
    """Draw the scheme's marks into a recorded run's Meshcat, upright, and frame them.

    The scene is turned so that the plant's gravity points down on the screen, and the
    first view shows the robot (every body, in :data:`ROBOT_POSES` configurations of the
    run), the camera and its frustum and the scheme's marks (the trail, the target),
    seen from the camera's side, the floor's grid under the robot. Returns the run's
    phases and the view.
    """
    marks = scheme.replay_marks(run, meshcat)
    plant = run.handle.plant
    q = run.log.signals["plant_state"][:, :plant.num_positions()]
    poses = q[np.unique(np.linspace(0, len(q) - 1, ROBOT_POSES).round().astype(int))]
    robot = [robot_points(plant, poses), run.log.signals["tool_position"]]
    view = frame_scene(meshcat, [marks.points, *robot], gravity=plant.gravity_field()
                       .gravity_vector(), toward=run.scenario.camera.C, floor=robot)
    return marks.phases, view


def save_replay(scheme, run, meshcat, path) -> str:
    """Draw, turn upright and frame a recorded run's scene; write ``replay.html``."""
    phases, _ = replay_view(scheme, run, meshcat)
    return str(write_replay(meshcat, path, phases=phases,
                            title=f"vservo replay: {run.scenario.name}"))


def save_camera_video(scheme, run, path) -> VideoInfo:
    """Write the camera's view of a run, one frame per vision instant (``camera.webm``)."""
    s = run.log.signals
    timing = run.scenario.timing
    k = vision_samples(s, timing.T_v)
    recorder = None if run.handle is None else run.handle.image_recorder
    options = {}
    if recorder is not None and len(recorder):
        images = list(recorder.images())[:len(k)]
        k = k[:len(images)]
        options["images"] = images
    else:
        camera = run.scenario.camera
        options.update(marker=s["feature_true"][k], size=(camera.width, camera.height))
    overlay = scheme.video_overlay(run, k)
    return write_camera_video(path, s["time"][k], s["feature"][k], overlay["desired"][:len(k)],
                              visible=s["visible"][k, 0], target=overlay.get("target"),
                              phases=overlay.get("phases"), **options)
