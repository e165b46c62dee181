"""A sweep on a real Dask cluster: a ``dask scheduler`` and two ``dask worker`` processes,
started with Dask's own command lines; one worker is killed in the middle of the sweep.
"""

import contextlib
import dataclasses as dc
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dask.distributed import Client
from test_sweep import TIMING, rows_without_timing, wait_for_rows

from vservo.analysis.batch.spec import SweepSpec, parse_param
from vservo.analysis.batch.worker import run_sample
from vservo.diagrams.scenario import load_scenario, scenario_to_data

pytestmark = pytest.mark.cluster

BIN = Path(sys.executable).parent
SAMPLES = 10
PARAM = f"controller.K=log:80:240:{SAMPLES}"
OPTIONS = {"camera": "analytic", "sampling": None, "duration": 3.0, "analysis": False}
"""What ``vservo sweep --duration 3`` runs each sample with."""


@contextlib.contextmanager
def processes():
    """Start processes each in its own group; kill every group on leaving, whatever happened."""
    started = []

    def start(args, log: Path):
        with open(log, "wb") as handle:
            started.append(subprocess.Popen([str(a) for a in args], stdout=handle,
                                            stderr=subprocess.STDOUT, start_new_session=True))
        return started[-1]

    try:
        yield start
    finally:
        for process in started:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=60)


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler on 127.0.0.1 (a free port) and two single-threaded workers without nanny.

    Yields the scheduler's address, a client of it, and the two worker processes.
    """
    scheduler_file = tmp_path / "scheduler.json"
    with processes() as start:
        scheduler = start([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                           "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                           "--scheduler-file", scheduler_file], tmp_path / "scheduler.log")
        deadline = time.monotonic() + 120
        while not scheduler_file.exists():
            if scheduler.poll() is not None or time.monotonic() > deadline:
                pytest.fail("the scheduler did not start: "
                            + (tmp_path / "scheduler.log").read_text())
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [start([BIN / "dask", "worker", address, "--nthreads", "1", "--nworkers",
                          "1", "--no-nanny", "--no-dashboard", "--death-timeout", "60",
                          "--name", f"worker-{i}"], tmp_path / f"worker-{i}.log")
                   for i in range(2)]
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            yield address, client, workers


def serial_rows() -> list[dict]:
    """The sweep's rows, each sample run here, one after the other, without Dask."""
    scenario = load_scenario("kelly-static")
    spec = SweepSpec(grid=[parse_param(PARAM)], randoms=[], samples=1, seed=0)
    data = scenario_to_data(scenario)
    rows = [run_sample(data, dc.asdict(sample), OPTIONS) for sample in spec.samples_list()]
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


def test_a_worker_killed_mid_sweep_loses_no_sample(dask_cluster, tmp_path):
    address, client, workers = dask_cluster
    pids = client.run(os.getpid)
    out = tmp_path / "cluster.parquet"
    args = [BIN / "vservo", "sweep", "kelly-static", "--param", PARAM, "--duration",
            str(OPTIONS["duration"]), "--scheduler", address, "--out", out, "--json"]
    sweep = subprocess.Popen([str(a) for a in args], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_rows(out, sweep)
        busy = [worker for worker, keys in client.processing().items() if keys]
        assert busy, "the sweep ended before a worker running a sample could be killed"
        victim = next(w for w in workers if w.pid == pids[busy[0]])
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait(timeout=60)
        stdout, stderr = sweep.communicate(timeout=600)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.communicate(timeout=60)
    assert sweep.returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["rows"] == SAMPLES and not summary["interrupted"]
    assert list(client.scheduler_info()["workers"]) == [w for w in pids if w != busy[0]]
    rows = rows_without_timing(out)
    assert [r["sample_id"] for r in rows] == list(range(SAMPLES)), "every sample once"
    assert rows == serial_rows()
