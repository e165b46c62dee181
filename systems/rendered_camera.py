"""The rendered camera: Drake's RgbdSensor with the VTK engine, fixed in the world.

Only the colour image is ever evaluated (the depth camera exists because RgbdSensor's
constructor wants one; nobody reads it, so it is never rendered). The image has the
same axes, principal point and handedness as the analytic model: u to the right, v
down, pixel (i, j) centred at (i, j) (see ``vservo.systems.camera``).
"""

from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    Rgba,
)
from pydrake.math import RigidTransform
from pydrake.systems.sensors import RgbdSensor

from vservo.systems.camera import CameraConfig, drake_camera_info

__all__ = ["RENDERER", "add_renderer", "add_rendered_camera"]

RENDERER = "vservo_vtk"
"""Name of the VTK renderer vservo registers with the SceneGraph."""


def add_renderer(scene_graph, name: str = RENDERER) -> None:
    """Register a VTK renderer: white background, a headlight and four side lights.

    The side lights come from +-x and +-y, slightly from the camera's side, so that no
    face of the grey robot is left dark whatever its pose: only the marker is dark.
    """
    white = Rgba(1, 1, 1, 1)
    lights = [LightParameter(type="directional", frame="camera", direction=[0.0, 0.0, 1.0],
                             intensity=0.5, color=white)]
    for direction in ([1.0, 0.0, -0.2], [-1.0, 0.0, -0.2], [0.0, 1.0, -0.2],
                      [0.0, -1.0, -0.2]):
        lights.append(LightParameter(type="directional", frame="world", direction=direction,
                                     intensity=0.4, color=white))
    params = RenderEngineVtkParams(default_clear_color=[1.0, 1.0, 1.0], lights=lights)
    scene_graph.AddRenderer(name, MakeRenderEngineVtk(params))


def add_rendered_camera(builder, scene_graph, camera: CameraConfig, *,
                        name: str = "camera", renderer: str = RENDERER,
                        near: float = 0.05, far: float = 10.0) -> RgbdSensor:
    """Add an RgbdSensor at the camera's pose X_WC; return it (colour port: ``color_image``).

    Parameters
    ----------
    builder : DiagramBuilder
        The builder holding ``scene_graph``.
    scene_graph : SceneGraph
        Must have ``renderer`` registered (:func:`add_renderer`).
    camera : CameraConfig
        Pose and intrinsics.
    name : str
        Name of the sensor system.
    renderer : str
        Renderer name.
    near, far : float
        Clipping range (m).

    """
    core = RenderCameraCore(renderer, drake_camera_info(camera), ClippingRange(near, far),
                            RigidTransform())
    sensor = RgbdSensor(scene_graph.world_frame_id(), camera.X_WC, ColorRenderCamera(core),
                        DepthRenderCamera(core, DepthRange(near * 1.01, far * 0.99)))
    sensor.set_name(name)
    builder.AddSystem(sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor
