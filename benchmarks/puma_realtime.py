"""Real-time factor of CH's hybrid sequence (steps 2-4), analytic camera, against the PUMA alone.

Both forms of the hybrid run: the fused form (the loop in one block, the default)
and the reference form (one Drake system per element). Each figure is the median of
RUNS runs of steps 2-4 (open-loop move, hybrid loop, ray motion) from one calibration,
wall clock and CPU time, compared with the PUMA alone (zero torque, the same
integrator and log, the same simulated time) in the same run. Both the scenario's
default (every cause of error on) and the causes off are timed: the causes add the
encoders' quantiser, the pixel noise and the lens to the loop.
"""

import statistics
import time

from kelly_realtime import RUNS, plant_alone

from vservo.analysis.budget import without_causes
from vservo.diagrams.puma_hybrid import MakeHybridDiagram, RunHybrid, plan_hybrid_task
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import load_scenario


def hybrid(scenario, task, form: str) -> tuple[float, float, float]:
    """(wall, CPU) real-time factors of steps 2-4 in ``form``, and their simulated time (s)."""
    times = []
    for _ in range(RUNS):
        handle = MakeHybridDiagram(scenario, task, form=form)
        assert handle.form == form, handle.form_note
        wall, cpu = time.perf_counter(), time.process_time()
        log = simulate(handle, task.t_end)
        assert log.completed, log.stop_reason
        times.append((time.perf_counter() - wall, time.process_time() - cpu))
    return (task.t_end / statistics.median(w for w, _ in times),
            task.t_end / statistics.median(c for _, c in times), task.t_end)


if __name__ == "__main__":
    default = load_scenario("puma-hybrid", ["simulation.camera=analytic"])
    for name, scenario in (("every cause on", default), ("causes off", without_causes(default))):
        task = plan_hybrid_task(scenario, RunHybrid(scenario).calibration.result.params)
        for form in ("fused", "reference"):
            wall, cpu, duration = hybrid(scenario, task, form)
            alone = plant_alone(scenario, duration)
            print(f"puma-hybrid analytic, {name:14s}, {form:9s}: {wall:6.1f}x wall, "
                  f"{cpu:6.1f}x CPU over {duration:.1f} s; PUMA alone {alone[0]:6.1f}x wall, "
                  f"{alone[1]:6.1f}x CPU; ratio {wall / alone[0]:.2f} wall, "
                  f"{cpu / alone[1]:.2f} CPU (median of {RUNS})")
