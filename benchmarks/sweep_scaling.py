"""Runs per second of the analytic kelly-static scenario (5 s simulated each) on Dask with
1 and 2 local workers, and the distributed path's per-run overhead against calling the
runner directly in one process. The machine's own ceiling is measured beside it: the
same runs in two plain processes at once, without Dask.
"""

import multiprocessing
import statistics
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster

from vservo.analysis.batch.spec import SweepSpec, parse_param
from vservo.analysis.batch.sweep import run_sweep
from vservo.analysis.batch.worker import run_sample
from vservo.diagrams.scenario import load_scenario, scenario_to_data

RUNS = 24
OPTIONS = {"camera": "analytic", "duration": 5.0, "analysis": False}


def direct_rate(scenario) -> float:
    data = scenario_to_data(scenario)
    times = []
    for i in range(6):
        start = time.perf_counter()
        run_sample(data, {"index": i, "seed": i, "values": {"controller.K": 120.0 + i}},
                   OPTIONS)
        times.append(time.perf_counter() - start)
    return 1.0 / statistics.median(times)


def _direct_batch(count: int) -> float:
    scenario = load_scenario("kelly-static")
    data = scenario_to_data(scenario)
    run_sample(data, {"index": 0, "seed": 0, "values": {"controller.K": 120.0}}, OPTIONS)
    start = time.perf_counter()
    for i in range(count):
        run_sample(data, {"index": i, "seed": i, "values": {"controller.K": 120.0 + i}},
                   OPTIONS)
    return time.perf_counter() - start


def plain_parallel_scaling(count: int = 8) -> float:
    """Throughput of two plain processes running at once, over one process alone."""
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        alone = pool.apply(_direct_batch, (count,))
        both = pool.map(_direct_batch, [count, count])
    return (2 * count / max(both)) / (count / alone)


def dask_rate(scenario, workers: int) -> float:
    spec = SweepSpec(grid=[parse_param(f"controller.K=100:200:{RUNS}")], randoms=[],
                     samples=1, seed=workers)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    try:
        client.run(lambda: __import__("vservo.analysis.batch.worker"))
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            run_sweep(scenario, spec, Path(folder) / "bench.parquet", options=OPTIONS,
                      scenario_ref="kelly-static", scheduler=cluster.scheduler_address,
                      progress=False)
            return RUNS / (time.perf_counter() - start)
    finally:
        client.close()
        cluster.close()


if __name__ == "__main__":
    scenario = load_scenario("kelly-static")
    direct = direct_rate(scenario)
    trials = [(dask_rate(scenario, 1), dask_rate(scenario, 2)) for _ in range(3)]
    one = statistics.median(t[0] for t in trials)
    two = statistics.median(t[1] for t in trials)
    ceiling = statistics.median(plain_parallel_scaling() for _ in range(3))
    print(f"direct, one process: {direct:.2f} runs/s")
    print(f"Dask, 1 worker: {one:.2f} runs/s; 2 workers: {two:.2f} runs/s (medians of 3); "
          f"scaling {two / one:.2f}x (target >= 1.8x); per trial "
          + ", ".join(f"{b / a:.2f}x" for a, b in trials))
    print(f"this machine's ceiling: two plain processes at once run {ceiling:.2f}x the runs "
          "of one")
    print(f"distributed overhead per run (1 worker against direct): "
          f"{1e3 * (1 / one - 1 / direct):.0f} ms")
