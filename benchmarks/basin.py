"""What a simulated basin costs: a 40 x 40 image-plane basin of kelly-static on Dask.

5 s per start, analytic camera, two local workers (``run_basin``, the path of ``vservo
basin``): the wall time, the starts per second per worker, and its cost against single
runs of the fused form in this process (the same starts' configurations, timed on a
tenth of them -- every 10th start that the arm can reach -- and scaled to all 1600).
A start out of the arm's reach is classified without a run; the counts are printed.
"""

import tempfile
import time
from pathlib import Path

import vservo
from vservo.analysis.basin.starts import BasinSpec, default_spec, run_basin, summarise
from vservo.diagrams.scenario import load_scenario

N = 40
DURATION = 5.0
WORKERS = 2


def main() -> None:
    scenario = load_scenario("kelly-static", [f"simulation.duration={DURATION}",
                                              "simulation.camera=analytic"])
    spec = BasinSpec(over="image", ranges=default_spec(scenario, "image").ranges, n=(N, N))
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "basin.parquet"
        start = time.perf_counter()
        result = run_basin(scenario, spec, out, scenario_ref="kelly-static", workers=WORKERS,
                           progress=False)
        wall = time.perf_counter() - start
    rows = result.rows
    summary = summarise(rows, scenario, spec)
    ran = [r for r in rows if r["status"] is not None]   # simulated (not out of reach/view)
    print(f"{N} x {N} image-plane basin of kelly-static, {DURATION:g} s per start, "
          f"{WORKERS} workers: {wall:.1f} s wall; {len(rows) / wall / WORKERS:.2f} starts/s "
          f"per worker ({len(ran)} simulated, {len(rows) - len(ran)} out of reach or view)")
    print(f"outcomes: {summary['outcomes']}; area {summary['area']:.0f} px^2, largest disc "
          f"{summary['largest_disc']['radius']} px")
    chosen = ran[::10]
    single = 0.0
    for row in chosen:   # placed where the basin placed it
        one = vservo.replace(scenario, {"robot.q0_deg": [row["q1_deg"], row["q2_deg"]]})
        began = time.perf_counter()
        vservo.simulate(vservo.MakeKellyDiagram(one, form="fused"), DURATION)
        single += time.perf_counter() - began
    per_run = single / len(chosen)
    serial = per_run * len(ran)
    print(f"single fast-form runs here: {per_run:.3f} s each (build + 5 s simulated), "
          f"{serial:.0f} s for the {len(ran)} simulated starts one after the other; the "
          f"basin's worker time ({wall * WORKERS:.0f} s on {WORKERS} workers) is "
          f"{wall * WORKERS / serial:.2f}x that")


if __name__ == "__main__":
    main()
