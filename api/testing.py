"""Checks for your own pytest files: is my loop stable, does it track, do two forms agree.

Use them as plain assertions, or load the fixtures with ``pytest_plugins =
["vservo.testing"]`` in your ``conftest.py``::

    import vservo
    from vservo.testing import assert_stable, assert_tracks

    def test_my_law_is_stable_at_50_ms():
        scenario = vservo.load_scenario("kelly-static")
        assert_stable(scenario, outer_loop=my_law)            # lifted rho < 1

    def test_my_law_tracks_the_circle():
        scenario = vservo.load_scenario("kelly-circle", ["simulation.camera=analytic"])
        assert_tracks(scenario, bound_px=3.0, outer_loop=my_law)

Each failure message carries the numbers (the spectral radius and the lifted map's
largest eigenvalues; the error reached and where). Keeping such tests fast: a full
``vservo.analyze`` costs seconds (maps, margins, a second discretisation);
:func:`assert_stable` computes only the lifted map (about a second), and the
``analysed`` fixture keeps one result per scenario and law for a whole test session.
Simulate with the analytic camera (``simulation.camera=analytic``) and the fast form
(the default), for a few seconds of simulated time.
"""

import math

import numpy as np
import pytest

from vservo.analysis.analyze import analysis_json, analyze
from vservo.analysis.lifted import spectral_radius
from vservo.analysis.run_summary import TAIL_S, feature_error, tail_rms
from vservo.analysis.schemes import scheme_for
from vservo.analysis.stability import sampled_analysis, setup
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import apply_overrides, dump_scenario
from vservo.systems.fused_loop import COMPILED

__all__ = ["assert_stable", "assert_tracks", "assert_forms_agree", "assert_compiled_agrees",
           "assert_laws_agree", "assert_claim", "tracking_error", "analysed"]


def assert_stable(scenario, *, outer_loop=None, gain_scale: float = 1.0,
                  below: float = 1.0) -> float:
    """Assert that the multirate loop's lifted map has a spectral radius below ``below``.

    Parameters
    ----------
    scenario : Scenario or callable
        A closed-loop scenario, or a factory of your own diagram (see
        :func:`vservo.analysis.stability.setup`).
    outer_loop : callable, optional
        Your outer law's factory (in place of the scheme's).
    gain_scale : float
        Check the loop with the law's gain scaled by this (the composed block model).
    below : float
        The bound on the spectral radius.

    Returns
    -------
    float
        The spectral radius.

    """
    s = setup(scenario, outer_loop=outer_loop)
    result = sampled_analysis(s, differences=False)
    Phi = result.lifted.Phi
    if gain_scale != 1.0:
        timing = s.scenario.timing
        Phi = result.composed.Phi(timing.steps_per_image, gain_scale=gain_scale,
                                  latency=timing.latency_steps)
    rho = spectral_radius(Phi)
    if not rho < below:   # the eigenvalues of the map that was judged
        largest = sorted(np.abs(np.linalg.eigvals(Phi)))[-3:]
        raise AssertionError(
            f"the loop is not stable enough: spectral radius {rho:.6g} >= {below:g} "
            f"(gain scale {gain_scale:g}; the lifted map's largest |eigenvalues| "
            f"{[round(float(x), 6) for x in largest]}; T_v = {s.scenario.timing.T_v:g} s, "
            f"{s.discretisation})")
    return rho


def tracking_error(log) -> np.ndarray:
    """|target - true image| at every control instant of a run (px)."""
    return np.linalg.norm(feature_error(log.control), axis=1)


def assert_tracks(scenario, *, bound_px: float, outer_loop=None, tail_s: float = TAIL_S,
                  duration: float | None = None):
    """Assert that a run ends ``ok`` with a small RMS image error at its end.

    The RMS over its last ``tail_s`` seconds must be below ``bound_px``; returns the
    run's log (``duration``: the scenario's by default).
    """
    log = simulate(_build(scenario, outer_loop, scenario.simulation.form), duration)
    if log.status != "ok":
        raise AssertionError(f"the run did not end ok: {log.status} ({log.stop_reason or ''}"
                             f"{log.health})")
    error, t = tracking_error(log), log.control["time"]
    rms = tail_rms(error, t, tail_s)
    if not rms < bound_px:
        worst = int(np.argmax(np.where(t >= t[-1] - tail_s, error, -1.0)))
        raise AssertionError(f"RMS image error {rms:.4g} px over the last {tail_s:g} s >= "
                             f"{bound_px:g} px (worst {error[worst]:.4g} px at t = "
                             f"{t[worst]:.3f} s; final {error[-1]:.4g} px)")
    return log


def _build(scenario, outer_loop, form: str):
    """The scenario's diagram as its scheme builds it (its own law by default)."""
    return scheme_for(scenario).build(scenario, outer_loop=outer_loop, form=form)


def _assert_same(a, b, names: str, tolerance: float) -> None:
    """Assert that two runs logged the same columns, samples and values (within tolerance).

    A difference that is not a number (one run's NaN) is a difference.
    """
    if set(a.signals) != set(b.signals):
        raise AssertionError(f"{names} log different columns: "
                             f"{sorted(set(a.signals) ^ set(b.signals))}")
    if len(a.signals["time"]) != len(b.signals["time"]):
        raise AssertionError(f"{names} differ: {len(a.signals['time'])} and "
                             f"{len(b.signals['time'])} samples ({a.stop_reason or 'ran'}; "
                             f"{b.stop_reason or 'ran'})")
    differences = {c: np.abs(np.asarray(a.signals[c]) - np.asarray(b.signals[c]))
                   for c in sorted(a.signals)}
    worst = {c: (float(np.max(d, initial=0.0)) if np.all(np.isfinite(d)) else math.inf)
             for c, d in differences.items()}
    column = max(worst, key=worst.get)
    if not worst[column] <= tolerance:
        raise AssertionError(f"{names} differ: largest difference {worst[column]:.3g} in "
                             f"'{column}' (tolerance {tolerance:g}; inf: a NaN on one side)")


def assert_forms_agree(scenario, *, outer_loop=None, duration: float = 1.0,
                       tolerance: float = 1e-9) -> None:
    """Assert that the fused and the reference form of a loop log the same signals."""
    fast = _build(scenario, outer_loop, "fast")
    if fast.form != "fast":
        raise AssertionError(f"the loop has no fused form: {fast.form_note}")
    reference = _build(scenario, outer_loop, "reference")
    _assert_same(simulate(reference, duration), simulate(fast, duration),
                 "the fused and the reference form", tolerance)


def assert_compiled_agrees(scenario, *, outer_loop=None, duration: float = 1.0,
                           tolerance: float = 1e-9) -> None:
    """Assert that the fused form's compiled step logs what its Python step does.

    ``simulation.compiled`` on and off; the message says why a loop is not compiled.
    """
    on, off = (apply_overrides(scenario, [f"simulation.compiled={value}"])
               for value in ("true", "false"))
    compiled = _build(on, outer_loop, "fast")
    if compiled.fast_loop is None or compiled.fast_loop.compiled_note != COMPILED:
        raise AssertionError(f"the loop's step is not compiled: {compiled.form_note}")
    _assert_same(simulate(_build(off, outer_loop, "fast"), duration),
                 simulate(compiled, duration), "the compiled and the Python step", tolerance)


def assert_laws_agree(scenario, first, second, *, duration: float = 1.0,
                      tolerance: float = 1e-9) -> None:
    """Assert that two outer laws (factories) give the same run."""
    runs = [simulate(_build(scenario, law, scenario.simulation.form), duration)
            for law in (first, second)]
    _assert_same(*runs, "the two laws' runs", tolerance)


def assert_claim(result, claim: str) -> None:
    """Assert that an analysis's claim (found by the start of its text) holds.

    ``result`` is what :func:`vservo.analyze` returned; the message names the claim's
    verdict and its evidence.
    """
    claims = analysis_json(result)["claims"]
    found = [c for c in claims if c["claim"].startswith(claim)]
    if not found:
        known = "; ".join(c["claim"][:60] for c in claims)
        raise AssertionError(f"no claim starts with {claim!r} (claims: {known})")
    for c in found:
        if c["holds"] is not True:
            raise AssertionError(f"the claim '{c['claim']}' does not hold: {c['evidence']}")


@pytest.fixture(scope="session")
def analysed():
    """``analysed(scenario, outer_loop=None, **changes)``: vservo.analyze, once per session.

    Results are kept by the scenario's whole YAML (after ``changes``, dotted keys) and
    the law, so that several tests of one loop pay for one analysis.
    """
    cache = {}

    def run(scenario, outer_loop=None, **changes):
        if changes:
            scenario = apply_overrides(scenario, [f"{k}={v}" for k, v in changes.items()])
        scheme_for(scenario)   # a clear error for a scenario kind without a loop
        key = (dump_scenario(scenario), outer_loop)
        if key not in cache:
            cache[key] = analyze(scenario, outer_loop=outer_loop, differences=False)
        return cache[key]

    return run
