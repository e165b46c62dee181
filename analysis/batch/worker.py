"""One sample of a sweep, run where Dask puts it: plain data in, one row out.

Workers receive the scenario as plain data and build their own diagrams; nothing Drake
crosses the wire. A run that fails (an unreachable drawn target, say) is a row with its
error, not a failed sweep.
"""

import dataclasses as dc
import importlib.util
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vservo.analysis.batch.chunks import one_line, simulated_together
from vservo.analysis.batch.spec import overrides_for
from vservo.analysis.scheme import SchemeRun
from vservo.analysis.schemes import scheme_for
from vservo.analysis.stability import largest_gain_scale, sampled_analysis, setup
from vservo.diagrams.loop_diagram import many_runs
from vservo.diagrams.scenario import scenario_from_data

__all__ = ["run_sample", "run_samples", "run_overrides", "sample_row", "chunk_rows", "Staged",
           "EachSample", "ALONE"]


def run_overrides(options: dict) -> list[str]:
    """The ``--set`` strings of a sweep's run options (camera, sampling, duration)."""
    out = []
    for name in ("camera", "sampling"):
        if options.get(name):
            out.append(f"simulation.{name}={options[name]}")
    if options.get("duration") is not None:
        out.append(f"simulation.duration={options['duration']}")
    return out


def _flatten(summary: dict) -> dict:
    row = {}
    for key, value in summary.items():
        if isinstance(value, list | tuple | np.ndarray):
            for i, item in enumerate(np.ravel(value)):
                row[f"{key}_{i}"] = float(item)
        elif isinstance(value, bool | int | float | np.floating | np.integer):
            row[key] = float(value)
        elif value is None or isinstance(value, str):
            row[key] = value
    return row


def _metrics(scenario) -> dict:
    """The row's figures of a sample's scenario run by its scheme alone."""
    scheme = scheme_for(scenario)
    return _summary_row(scheme, scheme.run(scenario))


def _summary_row(scheme, run: SchemeRun) -> dict:
    """The row's figures of a run: its summary flattened, with its health's fractions."""
    summary = scheme.summarise(run)
    summary.pop("scenario", None)
    health = summary.pop("health")
    return {**_flatten(summary), "marker_lost_fraction": health["marker_lost_fraction"],
            "saturated_fraction": health["saturated_fraction"]}


def load_plugins(files) -> None:
    """Import the modules that register schemes of their own (once per process).

    A sweep's worker is another process: it knows a user's scheme only once the module
    that registered it (``options["plugins"]``, their files) is imported there too.
    """
    for path in files:
        name = f"vservo_plugin_{Path(path).stem}"
        if name in sys.modules or any(getattr(m, "__file__", None) == path
                                      for m in list(sys.modules.values())):
            continue
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)


ALONE = "one start at a time"
"""How the ``form_note`` of a row whose chunk could not be one ensemble begins (then why,
and `` -- `` its run's own note)."""


@dc.dataclass
class Staged:
    """A sample made ready to run: its start, and how its row is made from the run.

    ``start`` None: the row is known without a run (``row``, its figures).
    """

    row: dict
    """The figures known before the run (the whole row's, when there is no run)."""
    start: object = None
    """The scenario to simulate (or its run made already, an
    :class:`~vservo.diagrams.ensemble.EnsembleRun`), or None."""
    finish: Callable = None
    """``finish(handle, log, note)``: the row's figures from its run (its handle, its
    :class:`~vservo.diagrams.runner.RunLog` and how it ran)."""
    alone: Callable = None
    """``alone()``: the row's figures, the start simulated by itself."""
    stop_when: object = None
    """The runner's ``stop_when`` rule of its run, or None."""


def chunk_rows(scenario_data: dict, samples: list[dict], options: dict, overrides,
               prepare, failed, *, together: bool = True) -> list[dict]:
    """The rows of a chunk of samples: their values and seeds, what they measured, errors.

    The modules of the schemes a user registered (``options["plugins"]``) are imported
    first. Each sample's scenario (the data with ``overrides(sample)``) is made ready by
    ``prepare(scenario, sample)`` (a :class:`Staged`); with ``together``, the chunk's
    starts are simulated as ensembles, one per loop structure
    (:func:`~vservo.analysis.batch.chunks.simulated_together`), and else -- or where
    they cannot be, the row's ``form_note`` then saying why -- one at a time. A scenario
    or a run refused with ValueError or RuntimeError gives ``failed(message)``'s columns
    instead. ``error`` is the message, or None; ``sample_wall_time_s`` the sample's time,
    its share of the ensemble's.
    """
    rows, staged, times, read = [], [], [], {}
    for sample in samples:
        began = time.perf_counter()
        row = {"sample_id": sample["index"], "seed": sample["seed"], **sample["values"]}
        stage = None
        try:
            load_plugins(options.get("plugins", ()))
            scenario = _read(read, scenario_data, tuple(overrides(sample)))
            stage = prepare(scenario, sample)
            row.update(stage.row)
        except (ValueError, RuntimeError) as e:
            _refused(row, failed, e)
        rows.append(row)
        staged.append(stage if stage is not None and stage.start is not None else None)
        times.append(time.perf_counter() - began)
    runs = [k for k, stage in enumerate(staged) if stage is not None]
    whys = {}
    if together and len(runs) > 1:
        began = time.perf_counter()
        ran = dict(zip(runs, simulated_together([staged[k].start for k in runs],
                                                [staged[k].stop_when for k in runs]),
                       strict=True))
        whys = {k: note for k, (handle, _, note) in ran.items() if handle is None}
        done = [k for k in runs if k not in whys]
        for k in done:
            handle, log, note = ran[k]
            _measured(rows[k], failed, lambda k=k, h=handle, g=log, n=note:
                      staged[k].finish(h, g, n))
        share = (time.perf_counter() - began) / max(1, len(done))
        for k in done:
            times[k] += share
        runs = list(whys)
    for k in runs:   # one at a time
        began = time.perf_counter()
        _measured(rows[k], failed, staged[k].alone)
        why = whys.get(k)
        if why is not None and rows[k].get("form_note"):
            rows[k]["form_note"] = f"{ALONE}: {why} -- {rows[k]['form_note']}"
        times[k] += time.perf_counter() - began
    for row, spent in zip(rows, times, strict=True):
        row.setdefault("error", None)
        row["sample_wall_time_s"] = spent
    return rows


def _read(read: dict, scenario_data: dict, overrides: tuple):
    """The scenario of ``scenario_data`` with ``overrides``, read once per chunk (``read``)."""
    if overrides not in read:
        read[overrides] = scenario_from_data(
            scenario_data, overrides, source=f"scenario '{scenario_data.get('name', '')}'")
    return read[overrides]


def _measured(row: dict, failed, measure) -> None:
    """``row`` with ``measure()``'s figures, or with ``failed``'s and the refusal."""
    try:
        row.update(measure())
    except (ValueError, RuntimeError) as e:
        _refused(row, failed, e)


def _refused(row: dict, failed, error: Exception) -> None:
    """``row`` with ``failed(message)``'s columns and the refusal's message as ``error``."""
    message = one_line(error)
    row.update(failed(message), error=message)


@dc.dataclass(frozen=True)
class EachSample:
    """A worker of chunks made of a worker of one sample: each sample run by itself.

    ``EachSample(worker)(scenario_data, samples, options)`` is the rows of
    ``worker(scenario_data, sample, options)``, sample after sample (what
    :func:`~vservo.analysis.batch.sweep.run_sweep` takes as ``worker``).
    """

    worker: Callable
    """``worker(scenario_data, sample, options) -> row``, a module-level function."""

    def __call__(self, scenario_data: dict, samples: list[dict], options: dict) -> list[dict]:
        """The rows of ``samples``, one at a time."""
        return [self.worker(scenario_data, sample, options) for sample in samples]


def sample_row(scenario_data: dict, sample: dict, options: dict, overrides: list[str],
               measure, failed) -> dict:
    """The row of one sample run by itself (:func:`chunk_rows` of one sample).

    ``measure(scenario)`` gives the row's figures for the sample's scenario (the data with
    ``overrides``); a refusal gives ``failed(message)``'s columns.
    """
    return chunk_rows(scenario_data, [sample], options, lambda _: overrides,
                      lambda scenario, _: Staged(row=measure(scenario)), failed,
                      together=False)[0]


def _analysis(scenario) -> dict:
    """The sampled analysis of a sample's loop: its spectral radius, largest stable gain."""
    s = setup(scenario)
    sampled = sampled_analysis(s, differences=False)
    return {"spectral_radius": sampled.spectral_radius,
            "largest_stable_gain": float(np.max(s.scheme.nominal_gain(s.scenario))) * (
                largest_gain_scale(s, sampled))}


def _staged_sample(scenario, options: dict) -> Staged:
    """A sweep's sample ready to run: its scheme's run, and the analysis if asked."""
    scheme = scheme_for(scenario)

    def analysis() -> dict:
        return _analysis(scenario) if options.get("analysis") else {}

    def finish(handle, log, note) -> dict:
        run = SchemeRun(scenario=scenario, log=log, logs=[log], form=handle.form,
                        form_note=note, handle=handle)
        return {**_summary_row(scheme, run), **analysis()}

    return Staged(row={}, start=scenario, finish=finish,
                  alone=lambda: {**_metrics(scenario), **analysis()})


def _sample_overrides(scenario_data: dict, options: dict):
    """``overrides(sample)``: a sweep's sample's ``--set`` strings (its values, the options)."""
    return lambda sample: (overrides_for(scenario_data, sample["values"])
                           + run_overrides(options))


def run_samples(scenario_data: dict, samples: list[dict], options: dict) -> list[dict]:
    """Run a chunk of a sweep's samples; their rows (as :func:`run_sample`'s).

    Their runs are one ensemble where they can be (``options["ensemble"]``, True by
    default), else one at a time; compiled unless the scenario says otherwise.
    """
    with many_runs("a sweep's worker"):
        return chunk_rows(scenario_data, samples, options,
                          _sample_overrides(scenario_data, options),
                          lambda scenario, _: _staged_sample(scenario, options),
                          failed=lambda message: {}, together=options.get("ensemble", True))


def run_sample(scenario_data: dict, sample: dict, options: dict) -> dict:
    """Run one sample; return its row (the sample's values, seed, metrics, analysis)."""
    with many_runs("a sweep's worker"):
        return chunk_rows(scenario_data, [sample], options,
                          _sample_overrides(scenario_data, options),
                          lambda scenario, _: _staged_sample(scenario, options),
                          failed=lambda message: {}, together=False)[0]
