"""What a sweep's distributed path costs per sample, and what building a sample costs.

Analytic kelly-circle runs of 10 s simulated each, swept over controller.K on a local
Dask cluster with 1 and 2 workers (warmed up first, so that imports are not counted),
against the same samples run directly in this process. Per sample it prints:

* samples per second per worker;
* the distributed overhead: a worker's share of the sweep's wall time per sample minus
  the time the worker spent inside ``run_sample`` (scheduling, serialisation, transfer,
  waiting for the next task, the client's own work), as a fraction of the sample's
  simulation (stepping) time, with its measured parts: pickling the task and its row,
  and one write of the Parquet file (done by the client beside the workers). The
  client's check of every grid value before it submits anything (``check_keys``) is
  timed on its own and left out: it grows with the grid's sides, not with the samples;
* one sample's phases run directly: reading the scenario and applying the sample's
  values, building the diagram, the simulator's set-up around it, stepping, and the
  summary -- what building once per worker and reusing the diagram could at most save.

Medians over trials.
"""

import dataclasses as dc
import logging
import os
import pickle
import statistics
import tempfile
import time
from pathlib import Path

from dask.distributed import Client, LocalCluster
from distributed.utils import silence_logging_cmgr

from vservo.analysis.batch.spec import SweepSpec, check_keys, overrides_for, parse_param
from vservo.analysis.batch.sweep import _write, run_sweep
from vservo.analysis.batch.worker import run_overrides, run_sample
from vservo.analysis.schemes import SchemeRun, scheme_for
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import (
    load_scenario,
    scenario_from_data,
    scenario_to_data,
)

SCENARIO = "kelly-circle"
OPTIONS = {"camera": "analytic", "sampling": None, "duration": 10.0, "analysis": False}
SAMPLES = 24
TRIALS = 3


def spec(seed: int) -> SweepSpec:
    return SweepSpec(grid=[parse_param(f"controller.K=100:140:{SAMPLES}")], randoms=[],
                     samples=1, seed=seed)


def phases(data: dict, sample: dict) -> dict:
    """Wall time of each phase of one sample, run here (s)."""
    times = {}
    start = time.perf_counter()
    scenario = scenario_from_data(data, overrides_for(data, sample["values"])
                                  + run_overrides(OPTIONS))
    times["scenario"] = time.perf_counter() - start
    scheme = scheme_for(scenario)
    start = time.perf_counter()
    handle = scheme.build(scenario)
    times["build"] = time.perf_counter() - start
    start = time.perf_counter()
    log = simulate(handle)
    times["stepping"] = log.wall_time_s
    times["simulator set-up and log"] = time.perf_counter() - start - log.wall_time_s
    start = time.perf_counter()
    scheme.summarise(SchemeRun(scenario=scenario, log=log, logs=[log]))
    times["summary"] = time.perf_counter() - start
    return times


def direct(scenario) -> tuple[float, dict]:
    """Median time of a whole sample run here, and the median of each of its phases.

    Whole samples and phased ones alternate, so that both see the same machine load.
    """
    data = scenario_to_data(scenario)
    samples = [dc.asdict(s) for s in spec(0).samples_list()[:8]]
    run_sample(data, samples[0], OPTIONS)  # warm-up
    whole, parts = [], []
    for sample in samples:
        start = time.perf_counter()
        run_sample(data, sample, OPTIONS)
        whole.append(time.perf_counter() - start)
        parts.append(phases(data, sample))
    return statistics.median(whole), {k: statistics.median(p[k] for p in parts)
                                      for k in parts[0]}


def dask_trial(scenario, workers: int, seed: int) -> tuple[float, list[dict]]:
    """Wall time of a sweep of SAMPLES samples on ``workers`` warmed-up workers, its rows."""
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        warm = dc.asdict(spec(seed).samples_list()[0])
        client.run(run_sample, scenario_to_data(scenario), warm, {**OPTIONS, "duration": 0.5})
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            result = run_sweep(scenario, spec(seed), Path(folder) / "bench.parquet",
                               options=OPTIONS, scenario_ref=SCENARIO,
                               scheduler=cluster.scheduler_address, progress=False)
            return time.perf_counter() - start, result.rows
    finally:
        with silence_logging_cmgr(logging.CRITICAL):
            client.close()
            cluster.close()


def serialisation(scenario, row: dict) -> tuple[int, float]:
    """Bytes and time (s) to pickle one task's arguments and one row, and unpickle them."""
    task = (scenario_to_data(scenario), dc.asdict(spec(0).samples_list()[0]), OPTIONS)
    start = time.perf_counter()
    for _ in range(100):
        blobs = pickle.dumps(task), pickle.dumps(row)
        pickle.loads(blobs[0]), pickle.loads(blobs[1])
    return sum(map(len, blobs)), (time.perf_counter() - start) / 100


def grid_check(scenario) -> float:
    """Median time (s) of the client's check of the grid values before it submits."""
    times = []
    for _ in range(3):
        start = time.perf_counter()
        check_keys(scenario, spec(0))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def parquet_write(rows: list[dict]) -> float:
    """Time (s) of one write of the sweep's file with ``rows``, as the sweep writes it."""
    with tempfile.TemporaryDirectory() as folder:
        times = []
        for _ in range(5):
            start = time.perf_counter()
            _write(Path(folder) / "bench.parquet", rows, {"fingerprint": "bench"})
            times.append(time.perf_counter() - start)
    return statistics.median(times)


if __name__ == "__main__":
    scenario = load_scenario(SCENARIO)
    load = os.getloadavg()[0]
    sample_s, parts = direct(scenario)
    stepping = parts["stepping"]
    upfront = grid_check(scenario)
    print(f"{SCENARIO}, analytic camera, {OPTIONS['duration']:.0f} s simulated per sample; "
          f"{SAMPLES} samples per sweep, medians of {TRIALS} trials; {os.cpu_count()} cores, "
          f"load average {load:.2f} at the start")
    print(f"direct, one process: {sample_s:.3f} s per sample "
          f"({1 / sample_s:.2f} samples/s), of which stepping {stepping:.3f} s")
    rows = []
    for workers in (1, 2):
        trials = [dask_trial(scenario, workers, seed) for seed in range(TRIALS)]
        wall = statistics.median(t[0] for t in trials)
        inside = statistics.median(statistics.mean(r["sample_wall_time_s"] for r in t[1])
                                   for t in trials)
        share = (wall - upfront) * workers / SAMPLES
        overhead = share - inside
        rows = trials[0][1]
        print(f"Dask, {workers} worker(s): {SAMPLES / wall / workers:.3f} samples/s per worker;"
              f" per sample {share:.3f} s of a worker, {inside:.3f} s inside run_sample; "
              f"overhead {1e3 * overhead:.0f} ms = {100 * overhead / stepping:.1f} % of the "
              f"simulation time")
    print(f"left out above: the client checks the {SAMPLES} grid values in "
          f"{1e3 * upfront:.0f} ms before it submits ({1e3 * upfront / SAMPLES:.0f} ms a sample "
          "here)")
    size, pickling = serialisation(scenario, rows[0])
    write = parquet_write(rows)
    print(f"measured parts: pickling a task and its row {size / 1e3:.1f} kB, "
          f"{1e3 * pickling:.2f} ms; one Parquet write of {len(rows)} rows "
          f"{1e3 * write:.1f} ms (the client's, at most every 2 s)")
    total = sum(parts.values())
    print("one sample, run directly: " + ", ".join(
        f"{name} {1e3 * value:.0f} ms ({100 * value / total:.1f} %)"
        for name, value in parts.items()))
    reusable = parts["build"] + parts["simulator set-up and log"]
    print(f"building the diagram and its simulator: {1e3 * reusable:.0f} ms of "
          f"{1e3 * total:.0f} ms; built once per worker, a sample would take at most "
          f"{100 * reusable / total:.1f} % less (and {100 * parts['scenario'] / total:.1f} % "
          "more if the scenario were read once too)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
