"""A run stopped by the arm's singularity has its own status (not ``diverged``)."""

import pytest

import vservo
from vservo.diagrams.health import EXIT_CODES, STATUSES
from vservo.diagrams.scenario import load_scenario


@pytest.mark.parametrize("form", ["fused", "reference"])
@pytest.mark.parametrize("q0", [[29.0, 0.0], [41.0, 0.0], [56.0, 0.0]])   # in the image
def test_a_start_stretched_out_is_singular_not_diverged(form, q0):
    scenario = load_scenario("kelly-static", [f"simulation.form={form}",
                                              f"robot.q0_deg={q0}"])
    log = vservo.simulate(vservo.MakeKellyDiagram(scenario), 0.2)
    assert log.status == "singular", log.stop_reason
    assert log.stop_reason.startswith("singular at t = 0.000 s")
    assert "Jacobian" in log.stop_reason


def test_a_target_that_divides_by_zero_is_still_diverged():
    scenario = load_scenario("kelly-circle", [
        "simulation.camera=analytic", "target.kind=expression", "target.u=220+1/(t-0.5)",
        "target.v=200+0*t", "simulation.duration=1.0"])
    log = vservo.simulate(vservo.MakeKellyDiagram(scenario))
    assert log.status == "diverged", log.stop_reason


def test_the_singular_status_has_its_own_exit_code():
    assert "singular" in STATUSES
    codes = list(EXIT_CODES.values())
    assert len(set(codes)) == len(codes)
    assert EXIT_CODES["singular"] not in (0, 1, 2, 130)
