"""CH's hybrid loop from an open-loop miss, and the miss set beside the error budget's."""

import dataclasses as dc

import pytest
from ensemble_checks import ENSEMBLE, same_rows

from vservo.analysis.basin.hybrid import budget_margin, hybrid_start
from vservo.analysis.basin.outcome import CAUSES
from vservo.analysis.basin.starts import BasinSpec
from vservo.analysis.basin.worker import run_starts
from vservo.diagrams.scenario import load_scenario, scenario_to_data

SHORT = ["simulation.duration=4.0", "simulation.basin.settle_s=3.0"]


@pytest.mark.slow
def test_a_miss_of_tens_of_pixels_and_centimetres_converges():
    scenario = load_scenario("puma-hybrid", SHORT)
    row = hybrid_start(scenario, {"offset_px": 40.0, "depth_m": 0.05}, 30.0)
    assert row["outcome"] == "converged", row
    assert row["final_error_px"] < scenario.simulation.basin.tolerance_px
    assert row["final_depth_error_m"] < scenario.simulation.basin.tolerance_m


def test_a_start_whose_marker_is_outside_the_image_is_outside_image_without_a_run():
    scenario = load_scenario("puma-hybrid", SHORT)
    row = hybrid_start(scenario, {"offset_px": 360.0, "depth_m": 0.0}, 30.0)
    assert (row["outcome"], row["cause"]) == ("outside_image", CAUSES["outside_image"]), row
    assert "outside the" in row["stop_reason"] and "status" not in row


def test_the_margin_is_the_basin_over_the_budgets_largest_miss():
    rows = [{"offset_px": x, "depth_m": d, "outcome": "converged" if abs(x) < 100 else
             "diverged"} for x in (-150.0, -50.0, 0.0, 50.0, 150.0) for d in (-0.1, 0.0, 0.1)]
    budget = {"statistics": {"all": {"open_loop_true_image_error_px": {"p95": 0.25}},
                             "none": {"open_loop_true_image_error_px": {"p95": 0.001}}}}
    margin = budget_margin(rows, budget)
    assert margin["basin_offset_px"] == 150.0 and margin["largest_open_loop_miss_px"] == 0.25
    assert margin["margin"] == pytest.approx(600.0)


@pytest.mark.slow
def test_a_chunk_of_offset_starts_runs_as_one_ensemble_each_row_as_alone():
    """A 3 x 2 grid of misses, one chunk: the rows of the starts run one at a time.

    The largest offset puts the marker outside the image at q(0): those two starts are
    ``outside_image`` without a run, the four others run together for
    ``simulation.duration``.
    """
    scenario = load_scenario("puma-hybrid", ["simulation.duration=3.0",
                                             "simulation.basin.settle_s=1.25"])
    spec = BasinSpec(over="offset", ranges=((0.0, 360.0), (-0.1, 0.1)), n=(3, 2),
                     direction_deg=30.0)
    samples = [dc.asdict(s) for s in spec.sweep_spec().samples_list()]
    options = spec.options(camera="analytic", sampling=None, duration=None)
    together, alone = (run_starts(scenario_to_data(scenario), samples,
                                  {**options, "ensemble": ensemble}) for ensemble in (True, False))
    same_rows(alone, together)
    ran = [row for row in together if row["status"] is not None]
    assert [row["outcome"] for row in ran] == ["converged"] * 4
    assert all(row["simulated_s"] == pytest.approx(scenario.simulation.duration) for row in ran)
    assert all(row["form_note"].startswith(ENSEMBLE) and "(4 of its " in row["form_note"]
               for row in ran)
    assert not any((row["form_note"] or "").startswith(ENSEMBLE) for row in alone)
    outside = [row for row in together if row["status"] is None]
    assert len(outside) == 2 and all(row["outcome"] == "outside_image" for row in outside)
