"""Sweeps on Dask: determinism, resume, worker loss, the lifted analysis against runs."""

import _thread
import contextlib
import dataclasses as dc
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from dask.distributed import Client, LocalCluster
from tqdm import tqdm

from vservo.analysis.batch import processes, sweep
from vservo.analysis.batch import spec as sweep_spec
from vservo.analysis.batch.spec import (
    SweepSpec,
    SweepSpecError,
    check_keys,
    parse_param,
    parse_random,
)
from vservo.analysis.batch.sweep import read_rows, rerun_command, run_sweep, worst_row
from vservo.analysis.batch.worker import EachSample, run_sample
from vservo.cli.main import build_parser
from vservo.cli.run_cmd import scenario_for_run
from vservo.diagrams.health import EXIT_CODES
from vservo.diagrams.scenario import dump_scenario, load_scenario, scenario_to_data

TIMING = {"wall_time_s", "realtime_factor", "sample_wall_time_s", "form", "form_note"}
"""The columns that say how and how fast a row's run ran (alone or in an ensemble)."""
SMALL = ["--param", "controller.K=log:80:240:4",
         "--random", "controller.camera_error.theta_deg=normal(0, 10)", "--samples", "3",
         "--duration", "1.0", "--workers", "2", "--seed", "11"]


def rows_without_timing(path):
    rows = pq.read_table(path).to_pylist()
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in rows),
                  key=lambda r: r["sample_id"])


@pytest.mark.slow
def test_small_sweep_is_deterministic(vservo_json, tmp_path):
    a = vservo_json("sweep", "kelly-static", *SMALL, "--out", tmp_path / "a.parquet")
    b = vservo_json("sweep", "kelly-static", *SMALL, "--out", tmp_path / "b.parquet")
    assert a["rows"] == b["rows"] == 12 and a["not_ok"] == 0 and a["statuses"] == {"ok": 12}
    first, second = rows_without_timing(tmp_path / "a.parquet"), rows_without_timing(
        tmp_path / "b.parquet")
    assert first == second
    assert len({r["seed"] for r in first}) == 12, "every sample has its own seed"
    thetas = [r["controller.camera_error.theta_deg"] for r in first]
    assert len(set(thetas)) == 12 and np.std(thetas) > 3
    assert a["rerun_worst"].startswith("vservo run kelly-static --set")


def sweep_process(args):
    """Start ``vservo ARGS`` in its own process group (the group is killed on leaving)."""
    exe = Path(sys.executable).parent / "vservo"
    return subprocess.Popen([str(exe), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


@contextlib.contextmanager
def running(args):
    process = sweep_process(args)
    try:
        yield process
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate(timeout=60)


def wait_for_rows(out, process, timeout=240.0) -> int:
    """Wait until the sweep has written its first rows; return how many it wrote."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if out.exists() and (count := len(read_rows(out)[0])):
            return count
        if process.poll() is not None:
            pytest.fail(f"the sweep ended (exit {process.returncode}) before it wrote a row: "
                        f"{process.stderr.read()}")
        time.sleep(0.05)
    pytest.fail(f"no row was written within {timeout:.0f} s")


@pytest.mark.slow
def test_resume_after_the_client_is_killed(vservo, tmp_path):
    # Each sample simulates 3 s; the client is killed as soon as a row is on disk, while
    # the ten samples still to come keep both workers busy for several samples' time.
    out = tmp_path / "resume.parquet"
    args = ["sweep", "kelly-static", "--param", "controller.K=log:80:240:12", "--duration",
            "3", "--workers", "2", "--out", str(out), "--json"]
    with running(args) as process:
        wait_for_rows(out, process)
        os.killpg(process.pid, signal.SIGKILL)
    partial = read_rows(out)[0]
    assert 1 <= len(partial) < 12, "killed mid-sweep, the rows written so far are kept"
    result = vservo(*args, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = read_rows(out)[0]
    assert sorted(r["sample_id"] for r in rows) == list(range(12))
    assert json.loads(result.stdout)["skipped"] == len(partial)
    again = vservo(*args, timeout=300)
    assert json.loads(again.stdout)["new"] == 0


@pytest.mark.parametrize("signum, whole_group", [
    (signal.SIGINT, True),    # Ctrl-C: the terminal signals the whole process group
    (signal.SIGTERM, False),  # kill PID
    (signal.SIGTERM, True),   # a batch system ending the job signals every process
])
@pytest.mark.slow
def test_a_signal_writes_every_finished_row_and_exits_quietly(tmp_path, signum, whole_group):
    out = tmp_path / "stopped.parquet"
    args = ["sweep", "kelly-static", "--param", "controller.K=log:80:240:12", "--duration",
            "3", "--workers", "2", "--out", out]
    with running(args) as process:
        seen = wait_for_rows(out, process)
        (os.killpg if whole_group else os.kill)(process.pid, signum)
        _, stderr = process.communicate(timeout=120)
    rows = read_rows(out)[0]
    assert process.returncode == 128 + signum, stderr
    assert stderr.splitlines() == [f"vservo: sweep interrupted: {len(rows)} of 12 samples "
                                   f"written to {out}"]
    assert seen <= len(rows) < 12
    assert len({r["sample_id"] for r in rows}) == len(rows)
    assert all(r["error"] is None and r["status"] == "ok" for r in rows)


def test_local_workers_start_with_the_workers_imports_done():
    # Forked from the worker server, which imported them once: a worker spawned afresh
    # would import Drake and vservo's workers itself, seconds each, before its first chunk.
    def imported():
        return [name for name in processes.WORKER_IMPORTS if name in sys.modules]

    client, cluster = sweep._client(1, None)
    try:
        assert list(client.run(imported).values()) == [list(processes.WORKER_IMPORTS)]
    finally:
        client.close()
        cluster.close()


@pytest.mark.slow
def test_local_workers_ignore_stop_signals_even_when_restarted():
    # Only the client handles Ctrl-C and SIGTERM; a worker that a terminal's SIGINT
    # reached would die with a traceback, and a restarted one must be as deaf as the first.
    def ignored():
        return all(signal.getsignal(s) == signal.SIG_IGN for s in sweep.STOP_SIGNALS)

    client, cluster = sweep._client(1, None)
    try:
        assert list(client.run(ignored).values()) == [True]
        (pid,) = client.run(os.getpid).values()
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 120
        while set(client.run(os.getpid, on_error="ignore").values()) in (set(), {pid}):
            if time.monotonic() > deadline:
                pytest.fail("the killed worker was not restarted within 120 s")
            time.sleep(0.2)
        client.wait_for_workers(1, timeout=120)
        assert list(client.run(ignored).values()) == [True]
    finally:
        client.close()
        cluster.close()


@pytest.mark.slow
def test_worker_loss_keeps_every_sample_once(tmp_path):
    scenario = load_scenario("kelly-static")
    spec = SweepSpec(grid=[parse_param("controller.K=log:80:240:12")], randoms=[], samples=1,
                     seed=0)
    out = tmp_path / "loss.parquet"
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    killed = []

    def kill_a_busy_worker():
        # As soon as the first row is on disk, kill a worker that is running a sample.
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and not (out.exists() and read_rows(out)[0]):
            time.sleep(0.05)
        busy = [address for address, keys in client.processing().items() if keys]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(pids[busy[0]])

    try:
        pids = client.run(os.getpid)
        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        # A sweep that has not ended in 10 minutes is stopped as Ctrl-C would stop it.
        watchdog = threading.Timer(600, _thread.interrupt_main)
        watchdog.start()
        try:
            result = run_sweep(scenario, spec, out, options={"camera": "analytic",
                                                             "duration": 3.0,
                                                             "analysis": False},
                               scenario_ref="kelly-static",
                               scheduler=cluster.scheduler_address, progress=False)
        finally:
            watchdog.cancel()
        killer.join(timeout=5)
        assert not result.interrupted, "the sweep did not end within 10 minutes"
        assert killed, "the sweep ended before a worker running a sample could be killed"
        assert killed[0] not in client.run(os.getpid).values(), "a worker was killed"
    finally:
        client.close()
        cluster.close()
    ids = [r["sample_id"] for r in read_rows(out)[0]]
    assert sorted(ids) == list(range(12))
    assert all(r["error"] is None for r in result.rows)


@pytest.mark.slow
def test_lifted_analysis_predicts_which_runs_diverge(vservo_json, tmp_path):
    out = tmp_path / "gain.parquet"
    vservo_json("sweep", "kelly-static", "--param", "controller.K=log:400:8000:6",
                "--set", "robot.q0_deg=[10.5, 54.8]", "--analysis", "--duration", "4",
                "--workers", "2", "--out", out)
    rows = read_rows(out)[0]
    for row in rows:
        limit = row["largest_stable_gain"] / 0.04
        if abs(np.log(row["controller.K"] / limit)) < np.log(1.3):
            continue  # too close to the boundary to call
        diverged = (row["stop_reason"] is not None or row["final_feature_error_px"] > 5.0
                    or row["torque_saturated_fraction"] > 0.1)
        print(row["controller.K"], row["spectral_radius"], row["final_feature_error_px"])
        assert diverged == (row["spectral_radius"] > 1.0)
    assert {r["spectral_radius"] > 1 for r in rows} == {True, False}


@pytest.mark.slow
def test_sweep_plot_draws_the_boundary(vservo, tmp_path):
    out = tmp_path / "grid.parquet"
    result = vservo("sweep", "kelly-static", "--param", "controller.K=log:400:8000:4",
                    "--param", "timing.T_v=0.025:0.075:3", "--set",
                    "robot.q0_deg=[10.5, 54.8]", "--analysis", "--duration", "2",
                    "--workers", "2", "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    figure = tmp_path / "map.png"
    plot = vservo("sweep-plot", out, "--x", "controller.K", "--y", "timing.T_v", "--metric",
                  "final_feature_error_px", "--out", figure)
    assert plot.returncode == 0, plot.stderr
    assert figure.is_file() and "lifted stability boundary" in plot.stdout


@pytest.mark.parametrize("args, message", [
    (["--param", "controller.K=1:2"], "expected dotted.key=START:STOP:N"),
    (["--param", "controller.K=log:-1:2:3"], "log spacing needs positive START and STOP"),
    (["--random", "controller.K=gauss(0, 1)"], "expected dotted.key=DIST(a, b)"),
    (["--random", "controller.K=uniform(3, 1)"], "the bounds must be low < high"),
    (["--param", "controller.gain=1:2:3"], "unknown key 'controller.gain'"),
    (["--param", "timing.T_v=0.025:0.026:3"], "must be a whole multiple of T_c"),
    ([], "nothing to sweep"),
])
@pytest.mark.slow
def test_bad_sweep_input_fails_with_one_line(vservo, tmp_path, args, message):
    result = vservo("sweep", "kelly-static", *args, "--out", tmp_path / "x.parquet")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "x.parquet").exists()


def test_an_unwritable_out_fails_before_any_worker_starts(tmp_path, monkeypatch):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep, "_client", no_cluster)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    spec = SweepSpec(grid=[parse_param("controller.K=log:80:240:3")], randoms=[], samples=1,
                     seed=0)
    with pytest.raises(OSError, match="cannot write there"):
        run_sweep(load_scenario("kelly-static"), spec, blocker / "x.parquet",
                  options={"camera": "analytic"}, scenario_ref="kelly-static",
                  progress=False)


@pytest.mark.slow
def test_an_unwritable_out_is_one_line(vservo, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = vservo("sweep", "kelly-static", "--param", "controller.K=log:80:240:3",
                    "--out", blocker / "x.parquet")
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vservo: error: ") and (
        "cannot write there" in lines[0]), result.stderr


def test_bad_values_fail_before_any_worker_starts(tmp_path, monkeypatch):
    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(sweep, "_client", no_cluster)
    spec = SweepSpec(grid=[parse_param("controller.K=log:80:240:3"),
                           parse_param("timing.T_v=0.05:0.0512:3")], randoms=[], samples=1,
                     seed=0)
    with pytest.raises(ValueError, match="timing.T_v: must be a whole multiple of T_c"):
        run_sweep(load_scenario("kelly-static"), spec, tmp_path / "x.parquet",
                  options={"camera": "analytic"}, scenario_ref="kelly-static",
                  progress=False)


def test_spec_expansion_and_seeds():
    spec = SweepSpec(grid=[parse_param("a.b=0:1:3"), parse_param("c=log:1:100:3")],
                     randoms=[parse_random("d=uniform(-5, 5)")], samples=2, seed=4)
    samples = spec.samples_list()
    assert len(samples) == 18
    np.testing.assert_allclose(sorted({s.values["c"] for s in samples}), [1, 10, 100])
    again = SweepSpec(grid=spec.grid, randoms=spec.randoms, samples=2, seed=4).samples_list()
    assert [s.values for s in samples] == [s.values for s in again]
    assert all(-5 <= s.values["d"] <= 5 for s in samples)


def test_a_refused_draw_is_a_row_whose_error_names_the_scenario_and_key():
    scenario = load_scenario("kelly-circle")
    sample = {"index": 7, "seed": 3, "values": {"timing.T_v": 0.021}}
    row = run_sample(scenario_to_data(scenario), sample,
                     {"camera": "analytic", "duration": 0.1})
    assert row["sample_id"] == 7 and row["timing.T_v"] == 0.021
    assert row["error"].startswith(f"scenario '{scenario.name}': timing.T_v: "), row["error"]


def test_the_summary_counts_every_status_that_is_not_ok():
    rows = [{"status": "ok", "error": None}, {"status": "marker_lost", "error": None},
            {"status": "marker_lost", "error": None}, {"status": "saturated", "error": None},
            {"status": None, "error": "scenario 'x': timing.T_v: must be positive"}]
    assert sweep.status_counts(rows) == {"ok": 1, "marker_lost": 2, "saturated": 1,
                                         "error": 1}
    assert sweep.not_ok(rows) == 4


OCCLUDED = ["faults.occlusions=[[0.05, 0.3]]"]
OCCLUDED_GRID = "faults.feature_timeout_s=0.1:0.2:2"


def sweep_rows(scenario, spec, options):
    """Every row of a sweep, run here one after the other (no cluster)."""
    data = scenario_to_data(scenario)
    return [run_sample(data, dc.asdict(s), options) for s in spec.samples_list()]


def rerun(command):
    """The scenario that the printed ``vservo run`` command runs, parsed as vservo does."""
    words = shlex.split(command)
    assert words[:2] == ["vservo", "run"], command
    return scenario_for_run(build_parser("run", lazy=True).parse_args(words[1:]))


def assert_same_row(rerun_row, row, keys):
    """The re-run gives the row: the same status and every metric (1e-9 relative)."""
    assert rerun_row["error"] == row["error"]
    for key in row:
        if key in TIMING or key in keys or key in ("sample_id", "seed"):
            continue
        if isinstance(row[key], float):
            assert rerun_row[key] == pytest.approx(row[key], rel=1e-9, abs=1e-12), key
        else:
            assert rerun_row[key] == row[key], key


@pytest.mark.parametrize("ref, overrides, params, randoms, options", [
    ("kelly-circle", OCCLUDED, [OCCLUDED_GRID], [],   # issue 21: the --set was dropped
     {"camera": "analytic", "sampling": None, "duration": 0.3, "analysis": False}),
    ("{file}", ["controller.K=[90, 120]", "simulation.log_period=0.01"],
     ["controller.K[0]=80:100:2"], ["controller.camera_error.theta_deg=normal(0, 10)"],
     {"camera": "analytic", "sampling": "continuous", "duration": 0.2, "analysis": False}),
])
def test_the_printed_rerun_command_reproduces_the_worst_row(tmp_path, ref, overrides, params,
                                                             randoms, options):
    if ref == "{file}":   # a scenario file of the user's, in a folder whose name has a space
        folder = tmp_path / "my scenarios"
        folder.mkdir()
        ref = str(folder / "circle.yaml")
        Path(ref).write_text(dump_scenario(load_scenario("kelly-circle")))
    scenario = load_scenario(ref, overrides)
    spec = SweepSpec(grid=[parse_param(p) for p in params],
                     randoms=[parse_random(r) for r in randoms], samples=1, seed=5)
    rows = sweep_rows(scenario, spec, options)
    info = {"grid": [p.key for p in spec.grid], "random": [r.key for r in spec.randoms],
            "options": options, "scenario": ref}
    worst = worst_row(rows, scenario.kind)
    again = rerun(rerun_command(worst, scenario, info))
    row = run_sample(scenario_to_data(again), {"index": 0, "seed": 0, "values": {}}, {})
    assert_same_row(row, worst, info["grid"] + info["random"])


@pytest.mark.slow
def test_a_sweep_of_unhealthy_rows_says_so_and_its_rerun_is_the_row(vservo, tmp_path):
    # issue 21: "0 failed or diverged" while both rows were marker_lost
    out = tmp_path / "s.parquet"
    result = vservo("sweep", "kelly-circle", "--set", OCCLUDED[0], "--param", OCCLUDED_GRID,
                    "--duration", "0.3", "--workers", "1", "--out", out)
    assert result.returncode == 0, result.stderr
    rows = read_rows(out)[0]
    assert [r["status"] for r in rows] == ["marker_lost", "marker_lost"]
    summary, worst = result.stdout.strip().splitlines()
    assert summary.endswith("2 of 2 samples (0 from an earlier run), 2 not ok: "
                            "marker_lost 2"), summary
    command = worst.split(": ", 1)[1]
    again = vservo(*shlex.split(command)[1:], "--out", tmp_path / "again", "--json")
    assert again.returncode == EXIT_CODES["marker_lost"], again.stderr
    data = json.loads(again.stdout)
    row = next(r for r in rows if f"(sample {r['sample_id']})" in worst)
    assert data["final_feature_error_px"] == pytest.approx(row["final_feature_error_px"],
                                                           rel=1e-9)


@pytest.mark.parametrize("text, message", [
    ("simulation.seed=integers(0, 1e30)", "int64"),
    ("simulation.seed=integers(-1e19, 0)", "int64"),
    ("controller.K=uniform(-1e308, 1e308)", "finite"),
    ("controller.K=uniform(0, 1e999)", "finite"),
    ("controller.K=loguniform(1, 1e999)", "finite"),
    ("controller.K=normal(0, 1e999)", "finite"),
    ("controller.K=normal(1e999, 1)", "finite"),
])
def test_a_draw_numpy_cannot_make_is_one_line_naming_the_option(text, message):
    with pytest.raises(SweepSpecError) as info:
        parse_random(text)
    assert str(info.value).startswith(f"--random '{text}': ") and message in str(info.value)


@pytest.mark.parametrize("text", ["controller.K=0:1e999:3", "controller.K=-1e308:1e308:3",
                                  "controller.K=log:1:1e999:3"])
def test_a_grid_numpy_cannot_space_is_one_line_naming_the_option(text):
    with pytest.raises(SweepSpecError) as info:
        parse_param(text)
    assert str(info.value).startswith(f"--param '{text}': ") and "finite" in str(info.value)


def test_a_sweep_too_large_to_list_is_refused_before_anything_runs(monkeypatch):
    huge = SweepSpec(grid=[parse_param("controller.K=1:2:100000"),
                           parse_param("timing.T_v=0.01:0.05:100000")], randoms=[],
                     samples=3, seed=0)
    assert huge.size == 3 * 10**10   # counted, not listed
    monkeypatch.setattr(sweep_spec, "MAX_SAMPLES", 10)  # listing 3e10 samples would not end
    spec = SweepSpec(grid=[parse_param("controller.K=1:2:4"),
                           parse_param("timing.T_v=0.01:0.05:3")], randoms=[], samples=1, seed=0)
    with pytest.raises(SweepSpecError, match="the sweep has 12 samples .* at most 10"):
        check_keys(load_scenario("kelly-static"), spec)


def _worker_with_a_bug(scenario_data, sample, options):
    """A sample's worker that fails with what is not a refusal (a bug) at its second sample."""
    if sample["index"] == 1:
        raise TypeError("a bug in the worker")
    return {"sample_id": sample["index"], "seed": sample["seed"], **sample["values"],
            "error": None}


@pytest.mark.slow
def test_a_worker_that_raises_a_bug_stops_the_sweep_naming_it_and_keeps_the_rows(tmp_path):
    """Not a TypeError of the collector's own: the sample and the worker's error, and the
    rows finished before it written."""
    spec = SweepSpec(grid=[parse_param("controller.K=log:80:240:3")], randoms=[], samples=1,
                     seed=0)
    out = tmp_path / "rows.parquet"
    with pytest.raises(sweep.SampleFailedError,
                       match="sample 1 failed in its worker: TypeError: a bug in the worker"):
        run_sweep(load_scenario("kelly-static"), spec, out, options={"camera": "analytic"},
                  scenario_ref="kelly-static", workers=1, progress=False,
                  worker=EachSample(_worker_with_a_bug))
    assert 0 in [row["sample_id"] for row in read_rows(out)[0]]


class _FakeFuture:
    """A collected sample as the client sees it: its key, status and result."""

    def __init__(self, index, status, result=None):
        self.key, self.status, self._result = f"vservo-f-{index}", status, result

    def exception(self):
        return self._result

    def result(self, timeout=None):
        return self._result


class _Batches:
    """``as_completed``'s batches, given in order."""

    def __init__(self, *batches):
        self._batches = list(batches)

    def next_batch(self, block=False):
        return self._batches.pop(0) if self._batches else []


def test_a_failed_sample_reported_before_a_finished_one_keeps_the_finished_row():
    """A worker's error reaches the client with its status, a finished sample's row only
    after it is fetched: the error may come first, in the same batch or before it; the
    rows finished by then are kept (CI lost sample 0's row this way)."""
    row = {"sample_id": 0}
    done = _FakeFuture(0, "finished", [row])   # a chunk of one sample: its rows
    failed = _FakeFuture(1, "error", TypeError("a bug in the worker"))
    for batches in ([[(failed, failed.exception()), (done, [row])]], [[(failed, None)]]):
        rows = []
        pending = {done.key: done, failed.key: failed}
        with pytest.raises(sweep.SampleFailedError, match="sample 1 failed"):
            sweep._collect(pending, _Batches(*batches), rows, lambda: None, sweep._Stop(),
                           tqdm(disable=True), write_every_s=0.0)
        assert rows == [row]
        assert list(pending) == [failed.key]


def test_a_chunk_key_tells_chunks_of_the_same_ends_apart():
    """A resumed sweep's chunk lacks the samples already done: its Dask key (which a
    scheduler shared with another client maps to a result) is not that of the whole
    range between the same first and last sample, and still names them."""
    whole = [sweep_spec.Sample(index=i, seed=i, values={}) for i in range(6)]
    resumed = [whole[0], whole[2], whole[5]]
    keys = {sweep._chunk_key("f", chunk) for chunk in (whole, resumed)}
    assert len(keys) == 2
    assert {sweep._chunk_name(key) for key in keys} == {"samples 0 to 5"}
    assert sweep._chunk_name(sweep._chunk_key("f", whole[3:4])) == "sample 3"
