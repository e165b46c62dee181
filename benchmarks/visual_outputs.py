"""Cost of the visual outputs of a run: the Meshcat recording, the replay page, the video.

kelly-circle with the analytic camera, 10 s. Each round runs it plain and recorded by
the diagram's MeshcatVisualizer at 30 frames/s (``meshcat=``: forward kinematics and the
SceneGraph's poses at each frame, plus the recording), one after the other; printed are
the medians of both wall times and of their per-round ratio. Then, once each: writing
replay.html (its size), and the camera-view video at the vision rate (encode time,
bytes per second of video), as ``vservo run --html --video`` writes them.
"""

import statistics
import tempfile
import time
from pathlib import Path

from pydrake.geometry import Meshcat

from vservo.analysis.reporting.run_media import save_camera_video, save_replay
from vservo.analysis.schemes import scheme_for
from vservo.diagrams.scenario import load_scenario

ROUNDS = 5
DURATION = 10.0


def main():
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic",
                                              f"simulation.duration={DURATION}"])
    scheme = scheme_for(scenario)
    meshcat = Meshcat()
    plain, recorded = [], []
    for _ in range(ROUNDS):
        start = time.perf_counter()
        assert scheme.run(scenario).log.completed
        plain.append(time.perf_counter() - start)
        meshcat.Delete()
        meshcat.DeleteRecording()
        start = time.perf_counter()
        run = scheme.run(scenario, meshcat=meshcat)
        recorded.append(time.perf_counter() - start)
        assert run.log.completed, run.log.stop_reason
    ratio = statistics.median(r / p for p, r in zip(plain, recorded, strict=True))
    print(f"kelly-circle analytic, {DURATION:.0f} s, medians of {ROUNDS} rounds: run "
          f"{statistics.median(plain):.2f} s, recorded in Meshcat "
          f"{statistics.median(recorded):.2f} s ({100 * (ratio - 1):+.0f}%)")

    out = Path(tempfile.mkdtemp(prefix="vservo-visual-"))
    start = time.perf_counter()
    page = Path(save_replay(scheme, run, meshcat, out / "replay.html"))
    print(f"replay.html: {time.perf_counter() - start:.2f} s to draw and write, "
          f"{page.stat().st_size / 1e6:.1f} MB")
    start = time.perf_counter()
    info = save_camera_video(scheme, run, out / "camera.webm")
    seconds = info.frames / info.fps
    print(f"camera.webm: {info.frames} frames {info.width}x{info.height} at {info.fps:.0f} "
          f"fps in {time.perf_counter() - start:.2f} s, {info.bytes / seconds / 1e3:.0f} kB "
          "per second of video")


if __name__ == "__main__":
    main()
