"""The 40 x 40 image-plane basin of kelly-static on two local workers, as ``vservo basin`` runs it.

5 s per start, analytic camera, early stopping as by default (``run_basin``, whose
LocalCluster has two single-thread worker processes), in chunks run as ensembles and
every start by itself (its floor), the two interleaved over ``--rounds`` rounds. Prints
per form the wall time, the starts per second per worker, the machine's CPU seconds
during the run (the workers' whole lives, start-up and compilation included, and the
client's: the workers are forked from the worker server, not this process's children, so
their own counts are not this process's to read; run it on a quiet machine) and the
starts per CPU second (medians), the ratios of the single runs' wall and CPU times to the
ensembles' (medians of each round's ratio), and the outcomes.
"""

import statistics
import tempfile
import time
from pathlib import Path

import psutil
from basin import DURATION, WORKERS, basin_arguments

from vservo.analysis.basin.starts import run_basin, summarise


def _machine_cpu() -> float:
    """The CPU seconds the machine has spent in user and system time so far."""
    times = psutil.cpu_times()
    return times.user + times.system


def _run(scenario, spec, ensemble: bool) -> tuple[float, float, list[dict]]:
    """(wall time, the machine's CPU seconds, rows) of the basin run afresh."""
    with tempfile.TemporaryDirectory() as folder:
        before = _machine_cpu()
        start = time.perf_counter()
        result = run_basin(scenario, spec, Path(folder) / "basin.parquet",
                           scenario_ref="kelly-static", workers=WORKERS, progress=False,
                           ensemble=ensemble)
        return time.perf_counter() - start, _machine_cpu() - before, result.rows


def main() -> None:
    args, scenario, spec = basin_arguments(__doc__.splitlines()[0])
    forms = {"ensembles": True, "one at a time": False}
    walls, cpus, rows = {f: [] for f in forms}, {f: [] for f in forms}, {}
    for _ in range(args.rounds):
        for form, ensemble in forms.items():   # interleaved: the same load for both
            wall, cpu, rows[form] = _run(scenario, spec, ensemble)
            walls[form].append(wall)
            cpus[form].append(cpu)
    print(f"{args.grid} x {args.grid} image-plane basin of kelly-static, {DURATION:g} s per "
          f"start, {WORKERS} workers, {args.rounds} interleaved rounds, medians")
    for form in forms:
        wall, cpu, count = (statistics.median(walls[form]), statistics.median(cpus[form]),
                            len(rows[form]))
        ran = [r for r in rows[form] if r["status"] is not None]
        notes = [r.get("form_note") for r in ran]
        in_ensembles = sum(bool(n) and n.startswith("ensemble") for n in notes)
        print(f"  {form:13s}: {wall:.1f} s wall, {count / wall / WORKERS:.2f} starts/s per "
              f"worker; the machine's CPU {cpu:.1f} s, {count / cpu:.2f} starts per CPU second "
              f"({len(ran)} simulated, {in_ensembles} in ensembles, {count - len(ran)} out "
              "of reach or view)")
    for name, times in (("wall", walls), ("CPU", cpus)):
        ratio = statistics.median(a / e for a, e in zip(times["one at a time"],
                                                         times["ensembles"], strict=True))
        print(f"  {name} time one at a time / in ensembles: {ratio:.2f}x (median of the "
              "rounds' ratios)")
    print(f"outcomes: {summarise(rows['ensembles'], scenario, spec)['outcomes']}")


if __name__ == "__main__":
    main()
