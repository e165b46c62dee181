"""Cost of the visual outputs of a run: the Meshcat recording, the replay page, the video.

kelly-circle with the analytic camera, 10 s (runs interleaved; best of 5, wall and
process CPU time, the latter less disturbed by other work on the machine):
* the run alone, and the run recorded by a MeshcatVisualizer at 30 frames/s: here a
  second, unsimulated copy of the robot's geometry follows the run's logged-out state
  (the diagram factories do not take a Meshcat yet), which is what the recording costs:
  forward kinematics and the SceneGraph's poses at each frame, plus the recording itself;
* writing replay.html (and its size);
* the camera-view video at the vision rate, drawn for the analytic camera (encode time,
  bytes per second of video).
"""

import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from vservo.analysis.reporting.camera_video import write_camera_video
from vservo.analysis.reporting.replay import draw_camera, draw_trail, write_replay
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import prime_holds, simulate
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scene import set_initial_velocities
from vservo.diagrams.visualizer import AddReplayVisualizer
from vservo.systems.robots import add_robot

RUNS = 5
DURATION = 10.0
FPS = 30.0


def recorded_diagram(scenario, meshcat):
    """The Kelly diagram and a geometry-only copy of its robot that Meshcat records."""
    builder = DiagramBuilder()
    kelly = builder.AddSystem(MakeKellyDiagram(scenario, camera="analytic"))
    scene_graph = builder.AddSystem(SceneGraph())
    plant = MultibodyPlant(0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    add_robot(plant, resolve(scenario).params)
    plant.Finalize()
    to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant, True))
    builder.Connect(kelly.GetOutputPort("plant_state"), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(
        plant.get_source_id()))
    visualizer = AddReplayVisualizer(builder, scene_graph, meshcat, fps=FPS)
    for i in range(kelly.num_output_ports()):
        builder.ExportOutput(kelly.get_output_port(i), kelly.get_output_port(i).get_name())
    diagram = builder.Build()
    diagram.set_name(scenario.name)
    return diagram, visualizer, kelly, plant


def run(scenario, diagram, inner=None):
    """Simulate ``diagram``, the Kelly diagram or one holding it as ``inner``."""

    def initialize(d, context):
        if inner is None:
            set_initial_velocities(scenario, d, context)
        else:  # the runner primes the holds of the diagram it is given, not of inner ones
            own = d.GetMutableSubsystemContext(inner, context)
            set_initial_velocities(scenario, inner, own)
            prime_holds(inner, own)

    return simulate(diagram, scenario.simulation.simulator, DURATION,
                    log_period=scenario.simulation.log_period, initialize=initialize)


def main():
    scenario = load_scenario("kelly-circle")
    plain, recorded = {"wall": [], "cpu": []}, {"wall": [], "cpu": []}
    meshcat = Meshcat()

    def timed(times, diagram, inner=None):
        cpu = time.process_time()
        log = run(scenario, diagram, inner)
        times["cpu"].append(time.process_time() - cpu)
        times["wall"].append(log.wall_time_s)
        assert log.completed, log.stop_reason
        return log

    for _ in range(RUNS):
        timed(plain, MakeKellyDiagram(scenario, camera="analytic"))
        meshcat.Delete()
        meshcat.DeleteRecording()
        diagram, visualizer, inner, _plant = recorded_diagram(scenario, meshcat)
        visualizer.StartRecording(set_transforms_while_recording=False)
        log = timed(recorded, diagram, inner)
    for clock in ("wall", "cpu"):
        base, rec = min(plain[clock]), min(recorded[clock])
        print(f"kelly-circle analytic, {DURATION:.0f} s, best {clock} time of {RUNS}: run "
              f"{base:.2f} s, recorded at {FPS:.0f} fps {rec:.2f} s: "
              f"{100 * (rec / base - 1):+.0f}%")

    out = Path(tempfile.mkdtemp(prefix="vservo-visual-"))
    start = time.perf_counter()
    draw_camera(meshcat, scenario.camera, depth=scenario.camera.position[2])
    draw_trail(meshcat, log.signals["time"], log.signals["tool_position"])
    page = write_replay(meshcat, out / "replay.html")
    print(f"replay.html: {time.perf_counter() - start:.2f} s to draw and write, "
          f"{page.stat().st_size / 1e6:.1f} MB")

    T_v = scenario.timing.T_v
    times = np.arange(0.0, DURATION + 1e-9, T_v)
    signals = log.signals

    def at(name):
        values = signals[name]
        return np.column_stack([np.interp(times, signals["time"], values[:, i])
                                for i in range(values.shape[1])])

    start = time.perf_counter()
    info = write_camera_video(out / "camera.webm", times, at("feature"), at("target")[:, :2],
                              marker=at("feature_true"),
                              size=(scenario.camera.width, scenario.camera.height))
    seconds = info.frames / info.fps
    print(f"camera.webm: {info.frames} frames {info.width}x{info.height} at {info.fps:.0f} "
          f"fps in {time.perf_counter() - start:.2f} s, {info.bytes / seconds / 1e3:.0f} kB "
          "per second of video")


if __name__ == "__main__":
    main()
