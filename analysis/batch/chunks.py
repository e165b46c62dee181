"""A sweep's samples in chunks, each chunk's runs simulated as one ensemble where they can.

A worker of a sweep, a Monte-Carlo or a basin is handed a chunk of samples at a time
(:func:`chunk_size`, :func:`chunked`); the runs of a chunk are simulated together as
one ensemble (:func:`simulated_together`: the ensemble form of
:mod:`vservo.diagrams.ensemble`, each run's log the one it gives alone), and a run whose
outcome a rule decides (a basin's early stop, the runner's ``stop_when``) stops being
stepped while the others go on. A chunk whose samples are of several loop structures (a
sweep over the law, the sampling, the camera) is split by structure, each group of two or
more runs one ensemble. Runs that cannot be one ensemble -- a rendered camera, a user's
Drake law, a scheme the ensemble does not run yet, the only one of its structure in its
chunk -- are simulated one at a time, and the reason is returned for their rows.

The chunk size is a trade (``benchmarks/sweep_chunks.py``, ``benchmarks/basin_ensemble.py``):
larger ensembles simulate more starts per CPU second -- measured on 128 starts of the
40 x 40 basin of kelly-static, 2.2x single runs in chunks of 32 and 64, 2.6x in chunks of
128 --, but a chunk is one Dask task, whose rows arrive when it ends, so an interruption
loses at most one chunk per worker of work (never a row: an unfinished chunk's samples
run again on resuming; at 64, about 2 CPU seconds), and the last chunks decide how long
the workers wait for each other. The whole basin on two workers took 25.8 s in chunks
of at most 32, 20.9 s of 64 and 21.8 s of 128; so a chunk is a share of the samples,
:data:`TASKS_PER_WORKER` chunks per worker at least, and at most :data:`CHUNK_MAX`.
"""

import math

from vservo.diagrams.ensemble import (
    EnsembleDiagram,
    MakeEnsembleDiagram,
    ensemble_run,
    loop_structure,
    simulate_ensemble,
)
from vservo.diagrams.loop_diagram import compiled_choice

__all__ = ["CHUNK_MAX", "TASKS_PER_WORKER", "KEPT_ENSEMBLES", "IDLE_PLACES", "ONLY_ONE",
           "chunk_size", "chunked", "simulated_together", "one_line"]

CHUNK_MAX = 64
"""The most samples in one chunk: past it, a larger ensemble gains little and an
interruption loses more (the module docstring's figures)."""

TASKS_PER_WORKER = 4
"""The fewest chunks per worker: the last ones balance the workers' ends."""


def chunk_size(samples: int, workers: int) -> int:
    """The samples per chunk of a sweep of ``samples`` on ``workers`` (module docstring)."""
    return max(1, min(CHUNK_MAX, math.ceil(samples / (max(1, workers) * TASKS_PER_WORKER))))


def chunked(items: list, size: int) -> list[list]:
    """``items`` in consecutive chunks of ``size`` (the last one shorter)."""
    return [items[i:i + size] for i in range(0, len(items), size)]


_BUILT: dict = {}
"""The ensembles this process has built, by whether their step is compiled: the last
:data:`KEPT_ENSEMBLES` of each, the most recently used last."""

KEPT_ENSEMBLES = 4
"""How many built ensembles (structures, sizes) a worker keeps, compiled or not."""

IDLE_PLACES = 1.5
"""The most places a kept ensemble may have, as a multiple of the runs it is given."""


def _ensemble_of(starts: list, compiled: bool) -> EnsembleDiagram:
    """An ensemble running ``starts``: one built before, given them, or one built for them.

    One diagram per loop structure (:meth:`EnsembleDiagram.set_runs`: nothing built or
    parsed again): the kept one with the fewest places that holds them, unless it has
    more than :data:`IDLE_PLACES` times as many (an idle place's robot is integrated all
    the same). Another structure or robot, or too few or too many places, is built anew
    (:func:`MakeEnsembleDiagram`, which refuses what cannot be an ensemble).
    """
    kept = _BUILT.setdefault(compiled, [])
    fitting = sorted((e for e in kept if len(starts) <= e.places <= IDLE_PLACES * len(starts)),
                     key=lambda e: e.places)
    for ensemble in fitting:
        try:
            ensemble.set_runs(starts)
        except ValueError:   # another structure or robot than this one's
            continue
        kept.remove(ensemble)
        kept.append(ensemble)
        return ensemble
    ensemble = MakeEnsembleDiagram(starts, compiled=compiled)
    kept.append(ensemble)
    del kept[:-KEPT_ENSEMBLES]
    return ensemble


ONLY_ONE = "no other start of its chunk has its loop structure"
"""Why a start of a chunk split by loop structure runs by itself."""


def simulated_together(starts: list, stop_when: list | None = None) -> list[tuple]:
    """Simulate the scenarios ``starts`` as ensembles: per start (handle, log, note).

    Each start's run is made once (:func:`~vservo.diagrams.ensemble.ensemble_run`) and
    the runs grouped by loop structure: a chunk of one structure is one ensemble, one of
    several is split, each group of two or more one ensemble and a group of one by
    itself. An ensemble is one this process built before for its loop structure, given
    these runs, or one built for them (kept for the next chunks).

    Parameters
    ----------
    starts : list of Scenario or EnsembleRun
        The chunk's runs (other starts, constants, seeds; loop structures): scenarios,
        or runs made already (:func:`~vservo.diagrams.ensemble.ensemble_run`).
    stop_when : list, optional
        Per start, the runner's ``stop_when`` rule (or None): a run it decides stops
        there, its log the one :func:`~vservo.diagrams.runner.simulate` gives with it.

    Returns
    -------
    list of (handle, RunLog, str)
        Per start, its handle (on its ensemble's diagram), its :class:`RunLog` and its
        form note (the ensemble's, and whether and why it is compiled); (None, None, why)
        for a start that runs by itself, saying why it is not in an ensemble.

    """
    rules = list(stop_when or [None] * len(starts))
    out, groups = [None] * len(starts), {}
    for k, start in enumerate(starts):
        try:
            run = ensemble_run(start)
        except ValueError as error:   # no ensemble runs it
            out[k] = (None, None, one_line(error))
            continue
        groups.setdefault(loop_structure(run), []).append((k, run))
    for members in groups.values():
        ran = ([(None, None, ONLY_ONE)] if len(members) == 1 else
               _together([run for _, run in members], [rules[k] for k, _ in members],
                         structures=len(groups)))
        for (k, _), result in zip(members, ran, strict=True):
            out[k] = result
    return out


def _together(runs: list, rules: list, structures: int) -> list[tuple]:
    """Per run (handle, log, note) of ``runs`` (of one structure) simulated as one ensemble.

    ``structures``: how many loop structures their chunk has. Runs refused as one
    ensemble, or whose ensemble failed, give every run (None, None, why): each run alone
    says why.
    """
    compiled, why = compiled_choice(runs[0].setup.scenario.simulation.compiled)
    try:
        ensemble = _ensemble_of(runs, compiled)
    except ValueError as error:
        return [(None, None, one_line(error))] * len(runs)
    try:
        logs = simulate_ensemble(ensemble, stop_when=rules)
    except (RuntimeError, ValueError) as error:
        return [(None, None, f"the ensemble failed ({one_line(error)})")] * len(runs)
    used = f"{len(runs)} of its {ensemble.places} places" + (
        f", its chunk split into its {structures} loop structures" if structures > 1 else "")
    note = f"{ensemble.form_note} ({used}" + (f"; {why})" if why else ")")
    return [(handle, log, note) for handle, log in zip(ensemble.runs, logs.runs, strict=True)]


def one_line(error: Exception) -> str:
    """An error's message on one line."""
    return " ".join(str(error).split())
