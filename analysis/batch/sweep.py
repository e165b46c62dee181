"""Sweeps on Dask distributed: one code path from a laptop's LocalCluster to a cluster.

The sweep's samples (:mod:`vservo.analysis.batch.spec`) are mapped onto Dask workers as
plain data, in chunks (:mod:`vservo.analysis.batch.chunks`: a chunk's runs simulated as
one ensemble where they can, :func:`vservo.analysis.batch.worker.run_samples`); rows are
collected as their chunks finish and the Parquet file is rewritten atomically every few
seconds, so Ctrl-C, a killed client or a crash keeps every row written so far (a chunk
cut short gives no row: its samples run again when the sweep is resumed). A re-run with
the same file skips the samples it already holds (the file records which sweep it
belongs to -- its scenario, options and samples, and the contents of the files the runs
read -- and a different sweep is refused, naming a file that changed; a basin's earlier
rows are replaced instead, with a warning when a file changed; rows of the same command
written before vservo recorded the files cannot be resumed, and the message says so). A
worker that dies has its tasks redone by Dask's scheduler; each sample's row is written
once, when its chunk's result arrives.

SIGINT (Ctrl-C) and SIGTERM stop a sweep cleanly: the handlers only note the signal, so
it cannot land inside a write or a shutdown; the sweep cancels what is left, writes
every row it has, shuts the cluster down quietly and reports the signal
(:attr:`SweepResult.signum`). The workers of the local cluster ignore both signals, so
that a terminal's Ctrl-C, which reaches the whole process group, stops only the client.
"""

import asyncio
import dataclasses as dc
import hashlib
import json
import logging
import os
import shlex
import signal
import threading
import time
import warnings
from pathlib import Path

import dask
import pyarrow as pa
import pyarrow.parquet as pq
from dask.distributed import Client, LocalCluster, WorkerPlugin, as_completed
from dask.utils import parse_timedelta
from distributed.comm import connect
from distributed.utils import silence_logging_cmgr
from tqdm import tqdm

from vservo.analysis.batch.chunks import chunk_size, chunked
from vservo.analysis.batch.inputs import changed_inputs, input_digests
from vservo.analysis.batch.processes import (
    METHOD,
    STOP_SIGNALS,
    start_worker_server,
    stop_signals_handled_by,
)
from vservo.analysis.batch.spec import SweepSpec, check_keys, overrides_between, overrides_for
from vservo.analysis.batch.worker import ALONE, run_overrides, run_samples
from vservo.analysis.schemes import SCHEMES, plugin_files
from vservo.diagrams.health import STATUSES
from vservo.diagrams.scenario import load_scenario, scenario_to_data
from vservo.diagrams.scenario_types import Scenario
from vservo.support.files import atomic_output, check_output_file, claim_file

__all__ = ["SweepResult", "run_sweep", "read_rows", "worst_row", "rerun_command",
           "status_counts", "form_counts", "not_ok", "SampleFailedError", "METADATA_KEY",
           "SWEEP_FILE", "STOP_SIGNALS"]


class SampleFailedError(RuntimeError):
    """A sample whose worker raised what is not a refusal of its values (a bug).

    The sweep stops, its finished rows written; the message names the sample and the error.
    """

METADATA_KEY = b"vservo_sweep"
"""Parquet schema metadata: the sweep's fingerprint and description."""

SWEEP_FILE = {"suffixes": (".parquet",), "kind": "a sweep is a Parquet file"}
"""What a sweep's file is (:func:`vservo.support.files.check_output_file`)."""


@dc.dataclass
class SweepResult:
    """How a sweep went."""

    path: Path
    """The Parquet file."""
    rows: list[dict]
    """Every row in the file, sorted by sample."""
    total: int
    """Samples in the sweep."""
    skipped: int
    """Samples already in the file from an earlier run."""
    interrupted: bool
    """Whether the sweep stopped before every sample was done."""
    signum: int | None = None
    """The signal that stopped it (``signal.SIGINT``, ``signal.SIGTERM``), or None."""


def read_rows(path) -> tuple[list[dict], dict]:
    """Rows and sweep metadata of a sweep's Parquet file ([], {} when absent)."""
    path = Path(path)
    if not path.exists():
        return [], {}
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise ValueError(f"{path}: not a readable Parquet file ({e})") from None
    meta = table.schema.metadata or {}
    info = json.loads(meta[METADATA_KEY]) if METADATA_KEY in meta else {}
    return table.to_pylist(), info


def _earlier_rows(out: Path) -> tuple[list[dict], dict]:
    """The rows and metadata of a sweep's file, to resume; refuses a file that is not one."""
    try:
        rows, info = read_rows(out)
    except ValueError:   # not Parquet
        rows, info = [], {}
    if out.exists() and not info:
        raise ValueError(f"--out {out}: the file exists and is not a vservo sweep file (a "
                         "sweep resumes its file); give another --out, or remove it")
    return rows, info


def _write(path: Path, rows: list[dict], info: dict) -> None:
    rows = sorted(rows, key=lambda r: r["sample_id"])
    table = pa.Table.from_pylist(rows)
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(info).encode()})
    with atomic_output(path) as handle:
        pq.write_table(table, handle)


_POLL_S = 0.1
"""How often the client looks for finished samples and signals (s)."""


class _Stop:
    """A signal handler that only notes the first stop signal."""

    def __init__(self):
        self.signum = None

    def __call__(self, signum, frame):
        if self.signum is None:
            self.signum = signum


def _local_cluster(workers: int) -> LocalCluster:
    """A local cluster whose worker processes ignore SIGINT and SIGTERM from birth.

    Its workers are forked from the worker server (:mod:`~vservo.analysis.batch.processes`:
    started here unless the command line started it first), which has their imports done
    and ignores both signals, as what it forks does. A worker restarted after a loss is
    spawned as Dask spawns one (:class:`_WorkersIgnoreStopSignals` makes it deaf too).

    Its processes log only what is critical: a stopped sweep shuts the cluster down while
    a worker may be heartbeating, which Dask logs as an error with a traceback on the
    terminal; a sample's own failure is in its row, and a lost worker reaches the client
    as the task's error.
    """
    start_worker_server()
    with dask.config.set({"distributed.worker.multiprocessing-method": METHOD}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=None,
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.CRITICAL)


class _WorkersIgnoreStopSignals(WorkerPlugin):
    """Local workers ignore SIGINT and SIGTERM: only the client handles them.

    A terminal's Ctrl-C, or a batch system ending a job, signals every process of the
    group; the client then shuts the cluster down through the nannies, which stop their
    workers without signals (SIGKILL if they hang). The workers of
    :func:`_local_cluster` ignore both from birth; registered with the scheduler, the
    plugin also reaches those restarted after a loss.
    """

    def setup(self, worker):
        """Ignore the stop signals in this worker process."""
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                signal.signal(signum, signal.SIG_IGN)


def _check_scheduler(address: str) -> None:
    """Raise OSError, naming ``address``, unless a Dask scheduler answers there in time.

    It is asked who it is, within Dask's connect timeout
    (``distributed.comm.timeouts.connect``, e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT
    =5s``): a service that is not Dask (one that answers something else, or nothing) is
    refused, rather than read as Dask's messages or waited on. The question runs in a
    daemon thread, so that a signal stops the caller while it waits, and the process
    then ends at once rather than at the timeout.
    """
    timeout = parse_timedelta(dask.config.get("distributed.comm.timeouts.connect"), "s")
    try:
        reply = _in_daemon_thread(asyncio.run, _identity(address, timeout))
    except asyncio.TimeoutError:
        raise OSError(f"--scheduler {address}: no answer within {timeout:g} s; is a Dask "
                      "scheduler running there? (the wait is Dask's "
                      "distributed.comm.timeouts.connect)") from None
    except OSError as error:
        raise OSError(f"--scheduler {address}: cannot connect ({error})") from None
    except Exception:   # what answered does not speak Dask's protocol
        reply = None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise OSError(f"--scheduler {address}: not a Dask scheduler (what answers there does "
                      "not answer as one)")


def _in_daemon_thread(function, *args):
    """``function(*args)``'s result (or its exception), computed in a daemon thread.

    The caller waits for it, and a signal stops the wait; the thread, if it is still
    waiting, does not keep the process alive (a pool's thread would, until it ended).
    """
    outcome = {}

    def run():
        try:
            outcome["value"] = function(*args)
        except BaseException as error:   # raised in the caller
            outcome["error"] = error

    thread = threading.Thread(target=run, name="vservo-check-scheduler", daemon=True)
    thread.start()
    thread.join()
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


async def _identity(address: str, timeout: float):
    """What a Dask server at ``address`` says it is, within ``timeout`` s."""
    async def ask():
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    return await asyncio.wait_for(ask(), timeout)   # connect's handshake waits without end


def _client(workers: int | None, scheduler: str | None):
    if scheduler:
        return Client(scheduler), None
    cluster = _local_cluster(workers or os.cpu_count() or 1)
    client = Client(cluster)
    client.register_plugin(_WorkersIgnoreStopSignals(), name="vservo-ignore-stop-signals")
    return client, cluster


def _collect(pending: dict, finished, rows: list[dict], write, stop: _Stop, bar,
             write_every_s: float) -> None:
    """Move finished chunks' rows from ``pending`` (key -> future) into ``rows``.

    Writes when rows wait and ``write_every_s`` has passed since the last write; returns
    when nothing is pending or a stop signal came. A collected future is dropped, so its
    result leaves the worker and is not recomputed if that worker dies.
    """
    unwritten, last_write = 0, -float("inf")

    def keep(future, chunk):
        del pending[future.key]
        rows.extend(chunk)
        bar.update(len(chunk))

    while pending and stop.signum is None:
        batch = finished.next_batch(block=False)
        for future, chunk in batch:
            if future.status != "error":   # an error's ``chunk`` is its exception
                keep(future, chunk)
                unwritten += len(chunk)
        failed = next((future for future, _ in batch if future.status == "error"), None)
        if failed is not None:
            _keep_finished(pending, keep)
            error = failed.exception()
            raise SampleFailedError(
                f"{_chunk_name(failed.key)} failed in its worker: "
                f"{type(error).__name__}: {error}") from error
        if unwritten and time.monotonic() - last_write >= write_every_s:
            write()
            unwritten, last_write = 0, time.monotonic()
        if pending:
            time.sleep(_POLL_S)


def _chunk_key(fingerprint: str, chunk: list) -> str:
    """The Dask key of a chunk of samples: the sweep's, its first and last sample's.

    A chunk of more than one sample also has its samples' digest: a resumed sweep's
    chunk lacks those already done, and a scheduler shared with another client maps a
    key to one result.
    """
    first, last = chunk[0].index, chunk[-1].index
    if last == first:
        return f"vservo-{fingerprint}-{first}"
    digest = hashlib.sha256(",".join(str(s.index) for s in chunk).encode()).hexdigest()[:8]
    return f"vservo-{fingerprint}-{first}-{last}-{digest}"


def _chunk_name(key: str) -> str:
    """A chunk's samples in words, from its key (:func:`_chunk_key`)."""
    parts = key.split("-")[2:4]
    return f"sample {parts[0]}" if len(parts) == 1 else f"samples {parts[0]} to {parts[1]}"


def _keep_finished(pending: dict, keep) -> None:
    """``keep`` each pending chunk that has finished but whose rows have not come yet.

    A worker's error reaches the client with its status, a finished chunk's rows only
    once they are fetched, so an error can come first though its chunk ran later.
    """
    for future in [f for f in pending.values() if f.status == "finished"]:
        keep(future, future.result())


def _close(client, cluster, pending) -> None:
    """Cancel what is left and shut down, with distributed's logs held back."""
    with silence_logging_cmgr(logging.CRITICAL):
        if pending:
            client.cancel(list(pending.values()))
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(scenario: Scenario, spec: SweepSpec, out, *, options: dict,
              scenario_ref: str, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, write_every_s: float = 2.0,
              worker=None, ensemble: bool = True, replace_other: bool = False) -> SweepResult:
    """Run every sample of ``spec`` not yet in ``out`` on Dask; write rows as they finish.

    Parameters
    ----------
    scenario : Scenario
        The scenario every sample starts from.
    spec : SweepSpec
        Grid, draws and seed.
    out : path
        Parquet file (resumed when it holds rows of the same sweep).
    options : dict
        ``camera``, ``sampling``, ``duration`` of the runs and ``analysis`` (bool).
    scenario_ref : str
        How the user named the scenario (for the re-run command).
    workers : int, optional
        Worker processes of the LocalCluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``) instead.
    progress : bool
        Show a progress bar over samples (when stderr is a terminal).
    write_every_s : float
        Least time between two writes of the file (s); a finished row waits at most this
        long (and the first is written at once).
    worker : callable, optional
        ``worker(scenario_data, samples, options) -> rows``, a module-level function run
        on each chunk of samples (:func:`~vservo.analysis.batch.chunks.chunk_size`), one
        row per sample; by default :func:`~vservo.analysis.batch.worker.run_samples`,
        whose sample values are scenario keys, checked here first (another worker reads
        its values its own way and checks them itself). ``options["ensemble"]`` tells it
        whether to run a chunk as one ensemble (``ensemble``).
    ensemble : bool
        Run each chunk's runs as one ensemble where they can be (the rows are the same as
        one at a time: not part of the sweep's fingerprint, so a sweep resumes either way).
    replace_other : bool
        Rows of a different sweep of the same kind in ``out`` (a basin's, when this is a
        basin: ``options["basin"]``) are replaced rather than refused: a result that
        lives in its own folder (a basin) replaces its earlier one there, as the folder's
        other files are. Another kind's rows (a user's sweep) are always refused.

    Returns
    -------
    SweepResult
        Interrupted (with the signal) when SIGINT or SIGTERM stopped it; every row
        finished by then is in the file.

    """
    out = check_output_file(out, "--out", **SWEEP_FILE)
    rows, old = _earlier_rows(out)
    if worker is None:
        check_keys(scenario, spec)
    inputs = input_digests(scenario)
    fingerprint = spec.fingerprint(scenario, options, inputs)
    info = {"fingerprint": fingerprint, "scenario": scenario_ref, "kind": scenario.kind,
            "options": options, "grid": [p.key for p in spec.grid],
            "random": [r.key for r in spec.randoms], "inputs": inputs}
    if rows and old.get("fingerprint") != fingerprint:
        same_kind = ("basin" in old.get("options", {})) == ("basin" in options)
        unrecorded = ("inputs" not in old and bool(inputs) and   # the command's alone
                      old.get("fingerprint") == spec.fingerprint(scenario, options, files={}))
        _refuse_or_replace(out, old, len(rows), inputs, replace=replace_other and same_kind,
                           unrecorded=unrecorded)
        rows = []
    if scheduler:   # before anything is written, and the stop signals stop it
        _check_scheduler(scheduler)
    claim_file(out, "sweep")
    done = {row["sample_id"] for row in rows}
    samples = [s for s in spec.samples_list() if s.index not in done]
    total = len(done) + len(samples)
    signum = None
    if samples:
        stop = _Stop()
        with stop_signals_handled_by(stop):
            _run(scenario, samples, {**options, "ensemble": ensemble}, fingerprint, rows,
                 lambda: _write(out, rows, info), stop, workers=workers, scheduler=scheduler,
                 progress=progress, write_every_s=write_every_s, total=total,
                 worker=worker or run_samples)
            signum = stop.signum
    elif not out.exists():
        _write(out, rows, info)
    return SweepResult(path=out, rows=sorted(rows, key=lambda r: r["sample_id"]), total=total,
                       skipped=len(done), interrupted=len(rows) < total, signum=signum)


def _refuse_or_replace(out: Path, old: dict, count: int, inputs: dict, *, replace: bool,
                       unrecorded: bool) -> None:
    """Refuse the ``count`` rows of another sweep in ``out``, or warn why they are replaced.

    ``replace``: they are a basin's, replaced by this one's (a different command's rows
    silently). ``unrecorded``: they are of this command, written by an earlier vservo,
    which did not record the files its runs read, so they cannot be resumed.
    """
    what = "basin" if "basin" in old.get("options", {}) else "sweep"
    if unrecorded:
        why = (f"holds rows of this {what} written by an earlier vservo, which did not "
               f"record the files its runs read ({', '.join(inputs)})")
        if not replace:
            raise ValueError(f"{out} {why}: whether they are of these files as they are now "
                             f"cannot be told; remove it to run the {what} again, or give "
                             "another --out")
        warnings.warn(f"{out} {why}; its {count} rows are replaced", stacklevel=3)
        return
    changed = changed_inputs(old["inputs"], inputs) if "inputs" in old else []
    if not replace:
        why = f" ({'; '.join(changed)} since they were written)" if changed else ""
        raise ValueError(f"{out} holds the rows of a different {what}{why}; give another "
                         "--out or remove it")
    if changed:   # the user changed a file, not the command: say why it starts again
        warnings.warn(f"{out} held the rows of this basin as it was before: "
                      f"{'; '.join(changed)}; its {count} rows are replaced", stacklevel=3)


def _run(scenario, samples, options, fingerprint, rows, write, stop, *, workers, scheduler,
         progress, write_every_s, total, worker) -> None:
    """Run ``samples`` on a cluster into ``rows``, writing them; stop on ``stop``'s signal."""
    client, cluster = _client(workers, scheduler)
    pending = {}
    bar = tqdm(total=total, initial=total - len(samples), unit="sample", desc="sweep",
               disable=None if progress else True, mininterval=0.5, leave=False)
    try:
        if stop.signum is None:
            data = scenario_to_data(scenario)
            sent = {**options, "plugins": plugin_files()}   # schemes of the user's own
            chunks = chunked(samples, chunk_size(len(samples), _worker_count(client)))
            futures = client.map(worker, [data] * len(chunks),
                                 [[dc.asdict(s) for s in chunk] for chunk in chunks],
                                 [sent] * len(chunks),
                                 key=[_chunk_key(fingerprint, chunk) for chunk in chunks])
            pending.update((future.key, future) for future in futures)
            finished = as_completed(futures, with_results=True)
            del futures
            _collect(pending, finished, rows, write, stop, bar, write_every_s)
    finally:
        bar.close()
        try:
            write()
        finally:
            _close(client, cluster, pending)


def _worker_count(client) -> int:
    """How many samples the cluster runs at once: its workers' threads (1 when none yet)."""
    return max(1, sum(client.nthreads().values()))


def worst_row(rows: list[dict], kind: str) -> dict | None:
    """The row that went worst: a failed or diverged run, else the largest primary metric."""
    if not rows:
        return None
    metric = SCHEMES[kind].primary_metric

    def badness(row):
        failed = bool(row.get("error")) or row.get("status") not in (None, "ok")
        value = row.get(metric)
        return (failed, float("-inf") if value is None else value)

    return max(rows, key=badness)


def form_counts(rows: list[dict]) -> dict[str, int]:
    """How the rows' runs ran: ``ensemble``, or one start at a time (and why not together).

    Read from each row's ``form_note``; a row without a run (a start out of reach) is
    not counted.
    """
    def how(note: str) -> str:
        if note.startswith("ensemble form"):
            return "ensemble"
        if note.startswith(f"{ALONE}: "):
            return f"{ALONE}: {note[len(ALONE) + 2:].split(' -- ')[0]}"
        return ALONE

    names = [how(row["form_note"]) for row in rows if row.get("form_note")]
    return {name: names.count(name) for name in sorted(set(names), key=names.index)}


def status_counts(rows: list[dict]) -> dict[str, int]:
    """How many rows have each status (``error``: the run could not be made), worst last."""
    names = [("error" if row.get("error") else row.get("status")) or "error" for row in rows]
    order = [*STATUSES, "error"]
    return {name: names.count(name) for name in sorted(set(names), key=order.index)}


def not_ok(rows: list[dict]) -> int:
    """How many rows are not ``ok``: failed, diverged, unhealthy or interrupted."""
    return sum(count for name, count in status_counts(rows).items() if name != "ok")


def rerun_command(row: dict, scenario: Scenario, info: dict) -> str:
    """The ``vservo run`` command that re-runs one row on its own, exactly.

    Its ``--set`` are every value in which the sweep's scenario differs from the one it
    names (the sweep's own ``--set``, or changes made in Python), then the row's swept
    values and the sweep's run options (camera, sampling, duration); quoted for a shell.
    """
    named = scenario_to_data(load_scenario(info["scenario"]))
    values = {key: row[key] for key in info["grid"] + info["random"]}
    sets = (overrides_between(named, scenario_to_data(scenario))
            + overrides_for(scenario, values) + run_overrides(info["options"]))
    return shlex.join(["vservo", "run", info["scenario"],
                       *(word for text in sets for word in ("--set", text))])
