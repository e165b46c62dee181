"""Claims that can fail: the analysis says what it found, never a holding claim by default."""

import json
import signal
import subprocess
import sys
import time

import pytest

from vservo.analysis.analyze import analysis_json, analyze, claims
from vservo.analysis.reporting.report import why_discretisations_differ
from vservo.diagrams.scenario import load_scenario

TOO_HIGH = ["controller.K=[1e4, 1e4]"]
"""A gain far above the largest stable one at 50 ms."""


@pytest.fixture(scope="module")
def too_high():
    return analyze(load_scenario("kelly-static", TOO_HIGH), differences=False)


def claim(a, starting: str) -> dict:
    return next(c for c in claims(a) if c["claim"].startswith(starting))


@pytest.mark.slow
def test_a_gain_above_its_limit_is_reported_above_it(too_high):
    c = claim(too_high, "largest stable")
    limit = too_high.largest_gain[too_high.discretisation]
    assert c["holds"] is False and too_high.gain_unit > limit
    assert f"its limit is {limit / too_high.gain_unit:.3g} times it" in c["evidence"]
    assert "below its limit" not in c["evidence"]
    assert claim(too_high, "sampled at")["holds"] is False


def test_the_analysis_json_is_valid_json_with_infinite_margins_as_null(too_high):
    text = json.dumps(analysis_json(too_high), allow_nan=False)
    assert json.loads(text)["claims"]


def test_margins_do_not_hold_for_an_unstable_loop(too_high):
    assert too_high.sampled.spectral_radius > 1
    margins = claim(too_high, "loop broken at the vision input")
    assert margins["holds"] is False, margins
    # The crossing the gain is above is kept: a gain margin below 1, the reduction margin.
    assert all(m.gain_reduction_margin is not None and m.gain_reduction_margin < 1
               for m in too_high.margins), too_high.margins


@pytest.mark.slow
def test_the_inner_loop_claim_can_fail():
    """Kv = 900 at T_c = 2.5 ms: continuous stable, sampled not (Kv T_c > 2)."""
    a = analyze(load_scenario("kelly-static", ["inner_loop.Kv=[900, 900]"]), differences=False)
    inner = claims(a)[0]
    assert a.inner_spectral_radius > 1 and inner["holds"] is False
    assert "sampled at T_c = 2.5 ms" in inner["evidence"]


def test_the_report_text_follows_the_scenario():
    assert "100 1/s at 20 ms" in why_discretisations_differ(0.02)
    assert "40 1/s at 50 ms" in why_discretisations_differ(0.05)


def _ctrl_c_as_at_a_terminal():
    """SIGINT at its default in the child: a suite started in the background (``&``) has it
    ignored, and a child that inherits that never sees a Ctrl-C, as a shell intends."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("delay_s", [0.3, 1.0, 3.0])
@pytest.mark.slow
def test_ctrl_c_at_any_moment_is_one_line(tmp_path, delay_s):
    """Ctrl-C while importing, building or simulating: one line, exit 130, outputs kept.

    The run is ten minutes of simulated time (about 20 s here), so that it is still
    running when the signal comes on any machine.
    """
    process = subprocess.Popen(
        [sys.executable, "-m", "vservo.cli.main", "run", "kelly-circle", "--camera", "analytic",
         "--duration", "600", "--quiet", "--out", str(tmp_path / "run")],
        stderr=subprocess.PIPE, text=True, preexec_fn=_ctrl_c_as_at_a_terminal)
    time.sleep(delay_s)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=600)
    assert "Traceback" not in stderr, stderr
    assert process.returncode in (130, -signal.SIGINT), (process.returncode, stderr)
    if process.returncode == 130:
        last = stderr.strip().splitlines()[-1]
        assert last.startswith("vservo: ") and "interrupted" in last, stderr


def test_an_interrupt_a_compiled_call_turned_into_its_own_error_is_an_interruption(
        monkeypatch, capsys):
    """A Ctrl-C inside a pybind11 call can come out as that call's error, without its
    KeyboardInterrupt: the command still says interrupted and exits 130."""
    from vservo.cli import main as cli
    from vservo.cli import scenario_cmds

    def command(args):
        lost = False
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            lost = True
        if lost:   # raised outside the handler: no trace of the KeyboardInterrupt
            raise RuntimeError("set_value(): incompatible function arguments: [264.0, "
                               "204.1, 1.0]")
        return 0

    monkeypatch.setattr(scenario_cmds, "_scenarios", command)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal
    try:
        assert cli.main(["scenarios"]) == 130
    finally:
        signal.signal(signal.SIGINT, before)
    assert capsys.readouterr().err == "vservo: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is before
