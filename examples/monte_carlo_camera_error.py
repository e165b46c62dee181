"""A Monte-Carlo over the camera-model error, through the sweep API.

    python examples/monte_carlo_camera_error.py [--out DIR] [--fast]

Draws the controller's camera rotation error theta~ and scale error of kelly-circle,
runs every sample on a local Dask cluster (one Parquet row per sample, resumable), and
prints the worst tracking error and the rows that went unstable.
"""

import argparse
from pathlib import Path

import vservo
from vservo.analysis.batch.spec import parse_random


def main(out: Path, fast: bool) -> list[dict]:
    """Run the draws; return the rows."""
    scenario = vservo.load_scenario("kelly-circle")
    spec = vservo.SweepSpec(grid=[], randoms=[
        parse_random("controller.camera_error.theta_deg=normal(0, 20)"),
        parse_random("controller.camera_error.alpha_scale=uniform(0.7, 1.3)")],
        samples=4 if fast else 64, seed=7)
    out.mkdir(parents=True, exist_ok=True)
    result = vservo.run_sweep(
        scenario, spec, out / "camera_error.parquet", scenario_ref="kelly-circle",
        options={"camera": "analytic", "sampling": None, "duration": 1.0 if fast else 10.0,
                 "analysis": False}, workers=1 if fast else None, progress=not fast)
    rows = result.rows
    worst = max(rows, key=lambda r: r["rms_feature_error_px"] or 0.0)
    print(f"{len(rows)} samples; worst RMS error {worst['rms_feature_error_px']:.2f} px at "
          f"theta~ = {worst['controller.camera_error.theta_deg']:.1f} deg")
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--fast", action="store_true", help="few short samples (the tests)")
    args = parser.parse_args()
    main(args.out, args.fast)
