"""Basins and sweeps in chunks of starts run as ensembles: the rows of single runs.

A worker is handed a chunk of starts and simulates them as one ensemble
(:func:`~vservo.analysis.basin.worker.run_starts`,
:func:`~vservo.analysis.batch.worker.run_samples`); each start's row is the one it gives
run by itself -- early stopping included: a run stopped by its rule stops being stepped,
the others go on -- but for how it ran (``form_note``) and its time. What cannot be one
ensemble runs one start at a time and its row says why.
"""

import dataclasses as dc
import signal
import threading
import time

import numpy as np
import pytest
from ensemble_checks import ENSEMBLE, same_rows, what
from test_basin_early_stop import TURNED, TURNED_RANGES

from vservo.analysis.basin.starts import BasinSpec, run_basin
from vservo.analysis.basin.worker import run_starts
from vservo.analysis.batch.spec import SweepSpec, parse_param, parse_random
from vservo.analysis.batch.sweep import read_rows, run_sweep
from vservo.diagrams.scenario import load_scenario, scenario_to_data

pytest.importorskip("numba", reason="the ensemble's step is compiled (numba)")

def _basin_samples(spec: BasinSpec) -> list[dict]:
    return [dc.asdict(s) for s in spec.sweep_spec().samples_list()]


def _chunk(scenario, spec: BasinSpec, ensemble: bool) -> list[dict]:
    options = spec.options(camera="analytic", sampling=None, duration=None, early_stop=True)
    return run_starts(scenario_to_data(scenario), _basin_samples(spec),
                      {**options, "ensemble": ensemble})


@pytest.mark.slow
def test_an_ensemble_chunk_stopped_early_gives_the_rows_of_single_runs():
    """The grid of every outcome of the early-stop tests: held, marker lost, diverged."""
    scenario = load_scenario("kelly-static", TURNED)
    spec = BasinSpec(over="image", ranges=TURNED_RANGES, n=(6, 6))
    together, alone = _chunk(scenario, spec, True), _chunk(scenario, spec, False)
    same_rows(alone, together)
    ran = [row for row in together if row["status"] is not None]
    assert ran and all(row["form_note"].startswith(ENSEMBLE) for row in ran)
    assert all(not row["form_note"] for row in together if row["status"] is None)
    rules = {row["stop_rule"] for row in together}
    assert {"held", "marker_lost", "diverged"} <= rules, rules
    duration = scenario.simulation.duration
    assert all(row["stopped_at_s"] < duration for row in together
               if row["stop_rule"] in ("held", "marker_lost"))


def test_starts_the_ensemble_cannot_run_run_one_at_a_time_saying_why():
    scenario = load_scenario("kelly-static", ["simulation.sampling=continuous",
                                              "simulation.duration=0.3"])
    spec = BasinSpec(over="image", ranges=((200.0, 300.0), (150.0, 250.0)), n=(2, 2))
    together, alone = _chunk(scenario, spec, True), _chunk(scenario, spec, False)
    same_rows(alone, together)
    for row in together:
        assert row["form_note"].startswith("one start at a time: an ensemble runs the fused "
                                           "form's loop"), row["form_note"]
        assert "continuous" in row["form_note"]


def _sweep_rows(out, ensemble: bool) -> list[dict]:
    """A small Monte-Carlo of gains, camera errors and noise seeds on two local workers."""
    scenario = load_scenario("kelly-static", ["simulation.camera=analytic"])
    spec = SweepSpec(grid=[parse_param("controller.K=log:80:240:3")],
                     randoms=[parse_random("controller.camera_error.theta_deg=normal(0, 20)"),
                              parse_random("faults.seed=integers(0, 1000)")],
                     samples=4, seed=3)
    return run_sweep(scenario, spec, out, options={"camera": "analytic", "duration": 1.0},
                     scenario_ref="kelly-static", workers=2, progress=False,
                     ensemble=ensemble).rows


@pytest.mark.slow
def test_a_sweep_in_ensemble_chunks_gives_the_rows_of_single_runs(tmp_path):
    together = _sweep_rows(tmp_path / "together.parquet", True)
    alone = _sweep_rows(tmp_path / "alone.parquet", False)
    assert len(together) == 12
    same_rows(alone, together)
    assert all(row["form"] == "ensemble" and row["form_note"].startswith(ENSEMBLE)
               for row in together)
    assert all(row["form"] == "fused" for row in alone)


def _when_rows_are_written(out, then) -> threading.Thread:
    """A thread that calls ``then()`` once ``out`` holds a row (within 10 min)."""
    def watch():
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            if out.exists() and read_rows(out)[0]:
                then()
                return
            time.sleep(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_a_basin_resumed_after_an_interruption_in_an_ensemble_chunk_loses_and_repeats_no_row(
        tmp_path):
    """Ctrl-C once the first chunk's rows are written, while the other worker is in the
    middle of its chunk: resumed, every start once, each row the one of a whole run."""
    scenario = load_scenario("kelly-static", ["simulation.camera=analytic",
                                              "simulation.duration=2.0",
                                              "simulation.basin.settle_s=1.0"])
    spec = BasinSpec(over="image", ranges=((100.0, 540.0), (60.0, 420.0)), n=(6, 6))
    out = tmp_path / "basin.parquet"
    options = {"scenario_ref": "kelly-static", "workers": 2, "progress": False,
               "write_every_s": 0.0}
    watcher = _when_rows_are_written(out, lambda: signal.raise_signal(signal.SIGINT))
    first = run_basin(scenario, spec, out, **options)
    watcher.join()
    assert first.interrupted and first.signum == signal.SIGINT
    kept = read_rows(out)[0]
    assert 0 < len(kept) < spec.sweep_spec().size
    resumed = run_basin(scenario, spec, out, **options)
    assert not resumed.interrupted and resumed.skipped == len(kept)
    ids = [row["sample_id"] for row in resumed.rows]
    assert ids == list(range(spec.sweep_spec().size)), "every start once"
    by_id = {row["sample_id"]: row for row in what(resumed.rows)}
    assert all(by_id[row["sample_id"]] == row for row in what(kept)), "no row lost or changed"
    whole = run_basin(scenario, spec, tmp_path / "whole.parquet", **options, ensemble=False)
    same_rows(whole.rows, resumed.rows)
    assert any(row["form_note"].startswith(ENSEMBLE) for row in resumed.rows)
    assert np.all([row["form_note"] is None or not row["form_note"].startswith(ENSEMBLE)
                   for row in whole.rows])
