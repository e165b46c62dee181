"""The 40 x 40 image-plane basin of kelly-static against its floor, interleaved over rounds.

5 s per start, analytic camera, two local workers. Each round times, one after the
other on the same machine: the basin as ``run_basin`` runs it (its local cluster
started and closed, chunks of starts in ensembles, early stopping: the path of ``vservo
basin``), the same basin through the command line (``vservo basin ... --no-estimates``
in a new process: its imports, the figure and the summary too), and the floor -- the
plant alone (zero torque, the scenario's integrator) simulating 5 s, timed on
``FLOOR_SAMPLE`` starts and scaled to every simulated start shared by the two workers
(the two processes on this machine's two virtual cores run at about 0.6 of one alone);
and, as the issue counts its floor ("the plant alone for the 739 simulated starts is
about 10 s on two cores"), the same runs timed in this process alone, halved.
The machine's speed drifts by up to 2x within a minute, so the figures are medians over
the rounds, and each form's cost is the median of its ratio to the floor of its round.
The target, 20 s where the floor is 10 s, is a ratio of 2.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from loop_forms import floor

from vservo.analysis.basin.starts import BasinSpec, default_spec, run_basin, summarise
from vservo.diagrams.scenario import load_scenario

N = 40
DURATION = 5.0
WORKERS = 2
FLOOR_SAMPLE = 40
"""Plant-alone runs timed per round in each process (their mean scales to every simulated
start)."""
TARGET_RATIO = 2.0
"""The issue's target: 20 s where the plant alone takes 10 s."""


def _basin(scenario, spec) -> tuple[float, list[dict]]:
    """(wall time, rows) of the basin run afresh by ``run_basin``."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        result = run_basin(scenario, spec, Path(folder) / "basin.parquet",
                           scenario_ref="kelly-static", workers=WORKERS, progress=False)
        return time.perf_counter() - start, result.rows


def _plant_alone(count: int) -> float:
    """The mean wall time of ``count`` runs of 5 s of the plant alone (in a worker process)."""
    scenario = load_scenario("kelly-static", [f"simulation.duration={DURATION}",
                                              "simulation.camera=analytic"])
    return statistics.mean(floor(scenario, False, DURATION) for _ in range(count))


def _command(grid: int) -> float:
    """Wall time of ``vservo basin`` for the same basin in a new process."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        subprocess.run([Path(sys.executable).with_name("vservo"), "basin", "kelly-static",
                        "--over", "image", "--grid", str(grid), "--duration", str(DURATION),
                        "--set", "simulation.camera=analytic", "--workers", str(WORKERS),
                        "--no-estimates", "--out", folder], check=True,
                       stdout=subprocess.DEVNULL)
        return time.perf_counter() - start


def basin_arguments(description: str) -> tuple:
    """(--rounds and --grid, the scenario, the basin's starts) of a basin benchmark."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--grid", type=int, default=N, help="starts per coordinate")
    args = parser.parse_args()
    scenario = load_scenario("kelly-static", [f"simulation.duration={DURATION}",
                                              "simulation.camera=analytic"])
    spec = BasinSpec(over="image", ranges=default_spec(scenario, "image").ranges,
                     n=(args.grid, args.grid))
    return args, scenario, spec


def main() -> None:
    args, scenario, spec = basin_arguments(__doc__.splitlines()[0])
    times = {"run_basin": [], "vservo basin": [], "floor": [], "one core": []}
    rows = []
    pool = ProcessPoolExecutor(WORKERS)
    for _ in range(args.rounds):   # interleaved: the same load for the forms and the floor
        wall, rows = _basin(scenario, spec)
        times["run_basin"].append(wall)
        times["vservo basin"].append(_command(args.grid))
        simulated = sum(r["status"] is not None for r in rows)
        plant = statistics.mean(pool.map(_plant_alone, [FLOOR_SAMPLE] * WORKERS))
        times["floor"].append(plant * simulated / WORKERS)
        times["one core"].append(_plant_alone(FLOOR_SAMPLE) * simulated / WORKERS)
    pool.shutdown()
    simulated = sum(r["status"] is not None for r in rows)
    print(f"{args.grid} x {args.grid} image-plane basin of kelly-static, {DURATION:g} s per "
          f"start, {WORKERS} workers, {args.rounds} interleaved rounds (medians): "
          f"{simulated} starts simulated, {len(rows) - simulated} out of reach or view")
    print(f"  floor (the plant alone for the {simulated} simulated starts on {WORKERS} cores): "
          f"{statistics.median(times['floor']):.1f} s; one core at a time, halved: "
          f"{statistics.median(times['one core']):.1f} s")
    for form in ("run_basin", "vservo basin"):
        ratios = [statistics.median(t / f for t, f in zip(times[form], times[floor],
                                                           strict=True))
                  for floor in ("floor", "one core")]
        print(f"  {form:12s}: {statistics.median(times[form]):.1f} s wall "
              f"(rounds {', '.join(f'{t:.1f}' for t in times[form])}); {ratios[0]:.2f}x the "
              f"floor, {ratios[1]:.2f}x one core's (target {TARGET_RATIO:g}x of the issue's "
              f"floor: {'met' if ratios[1] <= TARGET_RATIO else 'not met'})")
    print(f"outcomes: {summarise(rows, scenario, spec)['outcomes']}")


if __name__ == "__main__":
    main()
