"""A camera that does not look along the normal to the arm's plane: tilted, then analysed.

    python examples/tilted_camera.py [--out DIR] [--fast]

Kelly eq. 5 assumes the optical axis normal to the arm's plane. Tilted, the camera's
image Jacobian is the general one (the projection Jacobian times the marker's frame
Jacobian), which vservo's law uses; the script turns the paper's camera about its own
x axis, keeps it aimed at the marker, and prints the lifted spectral radius at each tilt
with the exact camera model -- J(q) cancels in the linearised loop, so it does not move
-- and with the controller's camera 25% too far (``depth_scale``), which a tilted
camera sees differently across its image.
"""

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.math import RollPitchYaw, RotationMatrix  # noqa: E402

import vservo  # noqa: E402


def tilted(degrees: float, depth_scale: float = 1.0):
    """kelly-static with the camera turned by ``degrees`` about its x axis, still aimed."""
    camera = vservo.load_scenario("kelly-static").camera
    R = RotationMatrix(camera.R_WC) @ RotationMatrix.MakeXRotation(math.radians(degrees))
    rpy = np.degrees(RollPitchYaw(R).vector()).tolist()
    return vservo.load_scenario("kelly-static", [
        f"camera.rpy_deg={rpy}", "camera.aim_distance_m=0.62",
        f"controller.camera_error.depth_scale={depth_scale}", "controller.K=[900, 900]"])


def main(out: Path, fast: bool) -> dict:
    """The lifted spectral radius at a few tilts, exact and with a depth error."""
    tilts = [0.0, 15.0] if fast else [0.0, 5.0, 10.0, 15.0, 20.0, 30.0]
    figures = {}
    for tilt in tilts:
        figures[tilt] = tuple(round(float(vservo.analyze(
            tilted(tilt, depth), differences=False).sampled.spectral_radius), 4)
            for depth in (1.0, 1.25))
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(tilts, [figures[t][0] for t in tilts], "o-", label="exact camera model")
    ax.plot(tilts, [figures[t][1] for t in tilts], "s-", label="controller's camera 25% far")
    ax.set(xlabel="camera tilt about its x axis (deg)", ylabel="spectral radius",
           title="Held-feature loop at T_v = 50 ms, K Gamma = 36 1/s")
    ax.legend()
    fig.savefig(out / "tilted_camera.png", dpi=100)
    print({f"{t:g} deg": {"rho exact": a, "rho depth error": b}
           for t, (a, b) in figures.items()})
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--fast", action="store_true", help="two tilts (for the tests)")
    args = parser.parse_args()
    main(args.out, args.fast)
