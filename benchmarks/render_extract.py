"""Wall time of one rendered frame plus feature extraction, per scene (median of 60 frames).

Each frame moves the robot a little so that the renderer cannot reuse its last image.
"""

import statistics
import time

import numpy as np

from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.snapshot import Snapshotter
from vservo.systems.feature_extractor import find_dark_discs

FRAMES = 60


def measure(name: str) -> None:
    scenario = load_scenario(name)
    snap = Snapshotter(scenario)
    q0 = np.radians(scenario.robot.q0_deg)
    plant, sensor = snap.scene.plant, snap.scene.sensor
    render, extract = [], []
    snap(q0)  # the first frame sets the renderer up
    for k in range(FRAMES):
        plant.SetPositions(snap.plant_context, q0 + 1e-3 * (k + 1))
        t0 = time.perf_counter()
        image = sensor.color_image_output_port().Eval(snap.sensor_context).data
        t1 = time.perf_counter()
        find_dark_discs(image, snap.search)
        t2 = time.perf_counter()
        render.append(t1 - t0)
        extract.append(t2 - t1)
    r, e = statistics.median(render), statistics.median(extract)
    w, h = scenario.camera.width, scenario.camera.height
    print(f"{name:18s} {w}x{h}: render {1e3 * r:6.2f} ms  extract {1e3 * e:5.2f} ms  "
          f"total {1e3 * (r + e):6.2f} ms per frame (median of {FRAMES})")


if __name__ == "__main__":
    for scene in ("kelly-circle", "puma-calibration"):
        measure(scene)
