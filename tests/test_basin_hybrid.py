"""CH's hybrid loop from an open-loop miss, and the miss set beside the error budget's."""

import pytest

from vservo.analysis.basin.hybrid import budget_margin, hybrid_start
from vservo.diagrams.scenario import load_scenario

SHORT = ["simulation.duration=4.0", "simulation.basin.settle_s=3.0"]


@pytest.mark.slow
def test_a_miss_of_tens_of_pixels_and_centimetres_converges():
    scenario = load_scenario("puma-hybrid", SHORT)
    row = hybrid_start(scenario, {"offset_px": 40.0, "depth_m": 0.05}, 30.0)
    assert row["outcome"] == "converged", row
    assert row["final_error_px"] < scenario.simulation.basin.tolerance_px
    assert row["final_depth_error_m"] < scenario.simulation.basin.tolerance_m


def test_the_margin_is_the_basin_over_the_budgets_largest_miss():
    rows = [{"offset_px": x, "depth_m": d, "outcome": "converged" if abs(x) < 100 else
             "diverged"} for x in (-150.0, -50.0, 0.0, 50.0, 150.0) for d in (-0.1, 0.0, 0.1)]
    budget = {"statistics": {"all": {"open_loop_true_image_error_px": {"p95": 0.25}},
                             "none": {"open_loop_true_image_error_px": {"p95": 0.001}}}}
    margin = budget_margin(rows, budget)
    assert margin["basin_offset_px"] == 150.0 and margin["largest_open_loop_miss_px"] == 0.25
    assert margin["margin"] == pytest.approx(600.0)
