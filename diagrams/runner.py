"""Simulate a scenario's diagram and log its exported outputs.

The diagram of a scenario is wrapped with one Drake VectorLogSink per exported output
port, simulated with the scenario's integrator settings in chunks of simulated time (so
that a progress bar can follow it and Ctrl-C stops it between two chunks), and checked
for divergence after every chunk: no NaN leaves a run. What was logged up to the stop is
always returned.
"""

import dataclasses as dc
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold
from tqdm import tqdm

__all__ = ["RunLog", "simulate", "prime_holds"]


@dc.dataclass
class RunLog:
    """Logged signals of a run and how it ended."""

    signals: dict[str, np.ndarray]
    """Per exported output port, its samples, shape (samples, size); ``time`` is (samples,)."""
    duration_s: float
    """Simulated time reached (s)."""
    requested_s: float
    """Simulated time asked for (s)."""
    wall_time_s: float
    """Wall-clock time of the simulation (s)."""
    stop_reason: str | None = None
    """None when the run reached its end; else why it stopped early."""
    result: object = None
    """What the ``finish`` callback of :func:`simulate` returned (None without one)."""

    @property
    def completed(self) -> bool:
        """Whether the run reached the requested time."""
        return self.stop_reason is None

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


def simulate(diagram, simulator_config, duration: float, *, log_period: float,
             initialize=None, finish=None, progress: bool = False, chunk: float = 0.1,
             description: str = "simulating") -> RunLog:
    """Simulate ``diagram`` for ``duration`` s, logging every exported output port.

    Parameters
    ----------
    diagram : Diagram
        The scenario's diagram (not yet part of another diagram).
    simulator_config : SimulatorConfig
        Integrator settings.
    duration : float
        Simulated time to reach (s).
    log_period : float
        Period of the logged samples (s).
    initialize : callable, optional
        ``initialize(diagram, diagram_context)`` sets initial conditions beyond the defaults.
    finish : callable, optional
        ``finish(diagram, diagram_context)`` reads what it needs from the final context
        of a run that reached its end; its value becomes ``RunLog.result``.
    progress : bool
        Show a progress bar over simulated time on stderr.
    chunk : float
        Simulated time between two checks (s).
    description : str
        Label of the progress bar.

    Returns
    -------
    RunLog

    """
    builder = DiagramBuilder()
    builder.AddSystem(diagram)
    names = [diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())]
    loggers = {name: LogVectorOutput(diagram.GetOutputPort(name), builder, log_period)
               for name in names}
    root = builder.Build()
    root.set_name(f"{diagram.get_name()}_logged")
    simulator = Simulator(root)
    ApplySimulatorConfig(simulator_config, simulator)
    context = simulator.get_mutable_context()
    if initialize is not None:
        initialize(diagram, diagram.GetMyMutableContextFromRoot(context))
    prime_holds(diagram, diagram.GetMyMutableContextFromRoot(context))
    stop_reason = None
    bar = tqdm(total=round(duration, 6), unit="s", desc=description, disable=not progress,
               mininterval=0.5, leave=False,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s simulated [{elapsed}<{remaining}]")
    start = time.perf_counter()
    try:
        simulator.Initialize()
        steps = max(1, int(np.ceil(duration / chunk - 1e-9))) if duration > 0 else 0
        for k in range(1, steps + 1):
            t = duration if k == steps else k * chunk
            simulator.AdvanceTo(t)
            if not np.all(np.isfinite(context.get_continuous_state_vector().CopyToVector())):
                stop_reason = f"diverged: the state is not finite at t = {t:.3f} s"
                break
            bar.update(t - bar.n)
    except KeyboardInterrupt:
        stop_reason = f"interrupted at t = {context.get_time():.3f} s"
    except RuntimeError as e:
        stop_reason = f"diverged at t = {context.get_time():.3f} s: {str(e).splitlines()[0]}"
    finally:
        bar.close()
    wall = time.perf_counter() - start
    signals = _collect(loggers, context)
    result = None
    if finish is not None and stop_reason is None:
        result = finish(diagram, diagram.GetMyContextFromRoot(context))
    return RunLog(signals=signals, duration_s=float(context.get_time()), requested_s=duration,
                  wall_time_s=wall, stop_reason=stop_reason, result=result)


def prime_holds(diagram, context) -> None:
    """Give every hold the value it will sample at the start, as if at rest before it.

    Drake handles the discrete updates due at t = 0 at the start of the first step,
    after the publishes of the initial time; without this, loggers would record the
    holds' zero defaults at t = 0. Holds are ZeroOrderHolds and systems with a
    ``Prime(context)`` method; two passes settle chains of holds.
    """
    holds = [s for s in diagram.GetSystems()
             if isinstance(s, ZeroOrderHold) or hasattr(s, "Prime")]
    for _ in range(2):
        for hold in holds:
            own = diagram.GetMutableSubsystemContext(hold, context)
            if isinstance(hold, ZeroOrderHold):
                hold.SetVectorState(own, hold.get_input_port().Eval(own))
            else:
                hold.Prime(own)


def _collect(loggers, context) -> dict[str, np.ndarray]:
    """Logged samples by port name, cut at the first non-finite sample of any signal."""
    signals, times = {}, None
    for name, logger in loggers.items():
        log = logger.FindLog(context)
        times = log.sample_times() if times is None else times
        signals[name] = log.data().T.copy()
    length = min(len(times), *(len(v) for v in signals.values()))
    finite = np.ones(length, dtype=bool)
    for value in signals.values():
        finite &= np.all(np.isfinite(value[:length]), axis=1)
    keep = int(np.argmin(finite)) if not finite.all() else length
    out = {"time": np.asarray(times[:keep]).copy()}
    out.update({name: value[:keep] for name, value in signals.items()})
    return out
