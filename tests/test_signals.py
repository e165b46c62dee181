"""Stopping: Ctrl-C and SIGTERM keep what a run had, and stop a script's loop too.

``vservo run`` writes the partial log whichever of the two stopped it (a batch system
stops its jobs with SIGTERM) and exits 128 + the signal; ``vservo.simulate`` keeps the
log and raises :class:`~vservo.diagrams.runner.SimulationInterrupted` (a
KeyboardInterrupt) with it, so that a script's loop stops.
"""

import contextlib
import os
import signal

import numpy as np
import pytest

import vservo
from vservo.cli.main import main
from vservo.diagrams import runner
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scenario_types import MAX_LOG_SAMPLES

ANALYTIC = ["simulation.camera=analytic"]
RUN = ["run", "kelly-circle", "--camera", "analytic", "--duration", "1.0", "--quiet"]


def stop_at(monkeypatch, t_stop: float, stop) -> None:
    """Call ``stop()`` once a simulation has reached ``t_stop`` (its check after a chunk)."""
    real = runner.divergence

    def divergence(handle, context):
        if context.get_time() >= t_stop - 1e-9:
            stop()
        return real(handle, context)

    monkeypatch.setattr(runner, "divergence", divergence)


def ctrl_c():
    raise KeyboardInterrupt


def sigterm():
    """SIGTERM to this process, as a batch system sends it; only if vservo handles it."""
    if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        raise AssertionError("SIGTERM is not handled: it would end the process, log lost")
    os.kill(os.getpid(), signal.SIGTERM)


@contextlib.contextmanager
def signals_at_their_defaults():
    """SIGINT and SIGTERM as at a terminal, whatever the test runner set; restored after."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        yield
    finally:
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL, "the command's handler stays"
        for signum, handler in before.items():
            signal.signal(signum, handler)


def test_simulate_keeps_the_log_of_a_ctrl_c_and_raises_it(monkeypatch):
    loop = vservo.MakeKellyDiagram(load_scenario("kelly-circle", ANALYTIC))
    stop_at(monkeypatch, 0.3, ctrl_c)
    with pytest.raises(vservo.SimulationInterrupted) as stopped:
        vservo.simulate(loop, 1.0)
    assert isinstance(stopped.value, KeyboardInterrupt), "a script's loop stops at it"
    log = stopped.value.log
    assert log.status == "interrupted" and log.stop_reason == "interrupted at t = 0.300 s"
    assert log.signals["time"][-1] == pytest.approx(0.3)
    assert "interrupted at t = 0.300 s" in str(stopped.value)


@pytest.mark.parametrize("stop, code", [(ctrl_c, 130), (sigterm, 128 + signal.SIGTERM)],
                         ids=["ctrl-c", "sigterm"])
def test_the_run_command_writes_the_partial_log_on_ctrl_c_and_on_sigterm(
        stop, code, monkeypatch, tmp_path, capsys):
    stop_at(monkeypatch, 0.3, stop)
    with signals_at_their_defaults():
        assert main([*RUN, "--out", str(tmp_path / "run")]) == code
    err = capsys.readouterr().err
    assert "interrupted at t = 0.300 s" in err and "Traceback" not in err, err
    log = np.load(tmp_path / "run" / "log.npz")
    assert str(log["status"]) == "interrupted"
    assert log["time"][-1] == pytest.approx(0.3)


def test_simulate_refuses_a_duration_the_command_refuses(monkeypatch):
    scenario = load_scenario("kelly-circle", ANALYTIC)
    loop = vservo.MakeKellyDiagram(scenario)
    monkeypatch.setattr(runner, "prepared_simulator",
                        lambda *a, **k: pytest.fail("it started simulating"))
    too_long = 2 * MAX_LOG_SAMPLES * scenario.simulation.log_period
    with pytest.raises(ValueError) as refused:
        vservo.simulate(loop, too_long)
    message = str(refused.value)
    assert message.startswith(f"simulate: duration {too_long:g} s logs")
    assert f"at most {MAX_LOG_SAMPLES:g}" in message and "simulation.log_period" in message
    with pytest.raises(ValueError) as command:
        load_scenario("kelly-circle", [*ANALYTIC, f"simulation.duration={too_long}"])
    assert f"(at most {MAX_LOG_SAMPLES:g})" in str(command.value)
