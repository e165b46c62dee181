"""Real-time factor of 10 s of kelly-circle: fast and reference forms, analytic and rendered.

Every figure is the median of RUNS runs, wall clock and CPU time of this process (the
CPU figure moves less on a shared machine), and each is compared with the plant alone
(the arm with zero torque, the same fixed-step integrator and log) measured in the same
run. The rendered runs are compared with their render floor: the wall time of the run's
200 renders on their own, with the same engine.
"""

import statistics
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scene import AddScene
from vservo.diagrams.snapshot import Snapshotter

RUNS = 3
DURATION = 10.0


def _timed(run) -> tuple[float, float]:
    """(wall, CPU) seconds of ``run()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    run()
    return time.perf_counter() - wall, time.process_time() - cpu


def _factors(runs, duration: float = DURATION) -> tuple[float, float]:
    """Median real-time factors (wall, CPU) over the runs' (wall, CPU) times."""
    return (duration / statistics.median(w for w, _ in runs),
            duration / statistics.median(c for _, c in runs))


def plant_alone(scenario, duration: float = DURATION) -> tuple[float, float]:
    """The arm alone: zero torque, the scenario's integrator, the state logged."""
    def run():
        builder = DiagramBuilder()
        scene = AddScene(builder, scenario, rendered=False)
        scene.plant.SetDefaultPositions(resolve(scenario).q0)
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(scene.plant.num_actuators())))
        builder.Connect(zero.get_output_port(), scene.plant.get_actuation_input_port())
        LogVectorOutput(scene.plant.get_state_output_port(), builder,
                        scenario.simulation.log_period)
        simulator = Simulator(builder.Build())
        ApplySimulatorConfig(scenario.simulation.simulator, simulator)
        simulator.Initialize()
        simulator.AdvanceTo(duration)
    return _factors([_timed(run) for _ in range(RUNS)], duration)


def loop(scenario, camera: str, form: str) -> tuple[float, float]:
    """Kelly's loop in one form."""
    def run():
        log = simulate(MakeKellyDiagram(scenario, camera=camera, form=form), DURATION)
        assert log.completed, log.stop_reason
    return _factors([_timed(run) for _ in range(RUNS)])


def render_floor(scenario) -> float:
    """Wall time of rendering the frames of a run: one per T_v, the arm moving each time."""
    snap = Snapshotter(scenario)
    q0 = np.radians(scenario.robot.q0_deg)
    frames = round(DURATION / scenario.timing.T_v)
    snap(q0)
    times = []
    for _ in range(RUNS):
        start = time.perf_counter()
        for k in range(frames):
            snap.scene.plant.SetPositions(snap.plant_context, q0 + 1e-3 * np.sin(k))
            snap.scene.sensor.color_image_output_port().Eval(snap.sensor_context)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


if __name__ == "__main__":
    scenario = load_scenario("kelly-circle")
    alone = plant_alone(scenario)
    print(f"plant alone: {alone[0]:6.1f}x wall, {alone[1]:6.1f}x CPU (median of {RUNS})")
    for form in ("fused", "reference"):
        wall, cpu = loop(scenario, "analytic", form)
        print(f"kelly-circle analytic, {form:9s}: {wall:6.1f}x wall ({wall / alone[0]:.2f} of "
              f"the plant alone), {cpu:6.1f}x CPU ({cpu / alone[1]:.2f})")
    for engine in ("gl", "vtk"):
        rendered = load_scenario("kelly-circle", [f"simulation.renderer={engine}"])
        wall, cpu = loop(rendered, "rendered", "fast")
        floor = render_floor(rendered)
        print(f"kelly-circle rendered {engine}: {wall:6.1f}x wall; render floor {floor:.2f} s "
              f"for {round(DURATION / rendered.timing.T_v)} frames; run / floor = "
              f"{DURATION / wall / floor:.2f}")
