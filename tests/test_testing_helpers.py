"""vservo.testing, used as a user's own pytest file would: passing and failing checks."""

import dataclasses as dc

import numpy as np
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

    def stiffer_law(setting):   # K 10 % higher: another run, which the check must see
        K = [1.1 * k for k in setting.scenario.controller.K]
        return kelly_law(dc.replace(setting, scenario=vservo.replace(
            setting.scenario, {"controller.K": K})))

    with pytest.raises(AssertionError, match="the two laws' runs differ: largest difference"):
        assert_laws_agree(circle, kelly_law, stiffer_law, duration=0.5)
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


def test_runs_that_differ_by_a_nan_or_in_length_or_columns_do_not_agree():
    """The comparison of two logs: a NaN in any column, another length, another column."""
    from types import SimpleNamespace

    from vservo.testing import _assert_same

    def log(**columns):
        return SimpleNamespace(signals={"time": np.arange(3.0), **columns}, stop_reason=None)

    same = np.zeros(3)
    _assert_same(log(a=same, b=same), log(a=same, b=same), "runs", 1e-9)
    with pytest.raises(AssertionError, match="largest difference inf in 'b'"):
        _assert_same(log(a=same, b=same), log(a=same, b=np.array([0, np.nan, 0])), "runs",
                     1e-9)
    longer = SimpleNamespace(signals={"time": np.arange(4.0), "a": np.zeros(4),
                                      "b": np.zeros(4)}, stop_reason="diverged at t = 3 s")
    with pytest.raises(AssertionError, match="3 and 4 samples"):
        _assert_same(log(a=same, b=same), longer, "runs", 1e-9)
    with pytest.raises(AssertionError, match=r"log different columns: \['b'\]"):
        _assert_same(log(a=same, b=same), log(a=same), "runs", 1e-9)
