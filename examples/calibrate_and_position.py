"""Calibrate a camera from numpy arrays (CH eq. 9-12) and position the PUMA open loop.

    python examples/calibrate_and_position.py [--out DIR] [--fast]

Points in the PUMA scenario's view are projected by the true camera with 0.3 px of
noise, calibrated by CH's linear method, and the tool is placed open loop (CH eq. 15
and inverse kinematics) on the projection ray of a pixel at a depth; the miss is what
CH's hybrid loop then removes.
"""

import argparse
from pathlib import Path

import numpy as np

import vservo
from vservo.diagrams.resolve import resolve
from vservo.systems.ch_projection import ch_parameters_from_camera, ch_project


def main(out: Path, fast: bool) -> dict:
    """Calibrate, position; return the open-loop miss (px) and the centre error (m)."""
    scenario = vservo.load_scenario("puma-hybrid")
    truth = ch_parameters_from_camera(scenario.camera)
    rng = np.random.default_rng(1)
    n = 30
    depth = rng.uniform(1.5, 1.8, n)
    pixels = rng.uniform([40, 40], [scenario.camera.width - 40, scenario.camera.height - 40],
                         (n, 2))
    P = np.array([vservo.open_loop_point(I, J, d, truth) for (I, J), d in zip(pixels, depth,
                                                                             strict=True)])
    IJ = ch_project(P, truth).T + rng.normal(0, 0.3, (n, 2))
    estimate = vservo.calibrate(P, IJ)
    centre = float(np.linalg.norm(estimate.params.C - truth.C))
    print(f"calibrated from {n} points: camera centre {1e3 * centre:.1f} mm off, "
          f"reprojection RMS {estimate.reprojection_rms_px:.3f} px")
    (I, J), d = scenario.hybrid.target_px, scenario.hybrid.distance_m
    task = vservo.plan_hybrid_task(scenario, estimate.params)
    model = resolve(scenario).controller_model
    reached = model.position(task.q_target, "tool")
    miss = float(np.linalg.norm(ch_project(reached, truth) - [I, J]))
    print(f"open-loop move to (I, J) = ({I:g}, {J:g}) px at d = {d:g} m: the true camera "
          f"sees the tool {miss:.2f} px off")
    return {"miss_px": miss, "centre_m": centre}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--fast", action="store_true", help="(nothing to shorten)")
    args = parser.parse_args()
    main(args.out, args.fast)
