"""vservo.testing, used as a user's own pytest file would: passing and failing checks."""

import pytest

import vservo
from vservo.diagrams.kelly import kelly_law
from vservo.testing import (  # analysed: the fixture, as a conftest's plugin would give it
    analysed,  # noqa: F401, F811
    assert_claim,
    assert_forms_agree,
    assert_laws_agree,
    assert_stable,
    assert_tracks,
)


@pytest.fixture(scope="module")
def static():
    return vservo.load_scenario("kelly-static")


def test_a_stable_loop_passes_and_an_unstable_one_fails_with_its_numbers(static):
    rho = assert_stable(static)
    assert 0 < rho < 1
    with pytest.raises(AssertionError, match=r"spectral radius [\d.]+ >= 1 \(gain scale 100"):
        assert_stable(static, gain_scale=100.0)


def test_tracking_passes_within_its_bound_and_fails_with_the_error_reached():
    circle = vservo.load_scenario("kelly-circle", ["simulation.camera=analytic"])
    target = circle.target
    bound = target.radius_px * target.omega * circle.timing.T_v   # a feature held for T_v
    log = assert_tracks(circle, bound_px=bound, duration=5.0)
    assert log.status == "ok"
    with pytest.raises(AssertionError, match=r"RMS image error [\d.]+ px over the last 3 s"):
        assert_tracks(circle, bound_px=1e-3, duration=5.0)


def test_forms_and_laws_agree():
    circle = vservo.load_scenario("kelly-circle", ["simulation.camera=analytic"])
    assert_forms_agree(circle, duration=0.5)

    def the_same_law(setting):
        return kelly_law(setting)

    assert_laws_agree(circle, kelly_law, the_same_law, duration=0.5)
    with pytest.raises(AssertionError, match="no fused form: reference form"):
        assert_forms_agree(vservo.load_scenario("kelly-circle", [
            "simulation.camera=analytic", "simulation.sampling=continuous"]), duration=0.1)


@pytest.mark.slow
def test_claims_are_checked_by_name_with_the_fixture_analysing_once(analysed, static):  # noqa: F811
    result = analysed(static)
    assert analysed(static) is result, "the session keeps one analysis per loop"
    assert_claim(result, "closed loop locally asymptotically stable")
    with pytest.raises(AssertionError, match="no claim starts with 'the moon'"):
        assert_claim(result, "the moon")
    wild = analysed(static, **{"controller.K": "[5000, 5000]"})
    with pytest.raises(AssertionError, match="does not hold: spectral radius"):
        assert_claim(wild, "sampled at T_v")
