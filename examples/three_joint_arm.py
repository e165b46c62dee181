"""Kelly's loop on an arm of your own: a three-joint planar arm from a URDF this script writes.

    python examples/three_joint_arm.py [--out DIR] [--fast]

The arm (three revolute joints in a vertical plane, masses, damping and effort limits in
its URDF) replaces the CICESE arm; the camera is aimed at its marker at q(0) from
0.64 m. With three joints and a 2-D image feature the law uses J(q)'s minimum-norm right
inverse and a null-space posture task (vservo's generalisation of Kelly eq. 11-15). The
script tracks the paper's circle, analyses the loop and plots the image error and the
joint angles.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vservo  # noqa: E402

URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 -0.15 0"/><mass value="3"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 -0.12 0"/><mass value="2"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0 -0.08 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="80"/>
    <dynamics damping="0.5"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 -0.3 0"/><axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="40"/>
    <dynamics damping="0.3"/></joint>
  <joint name="wrist" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 -0.25 0"/><axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="20"/>
    <dynamics damping="0.1"/></joint>
  <frame name="tool" link="l3" xyz="0 -0.16 0"/>
</robot>
"""


def scenario_of(urdf: Path, name: str, extra=()):
    """The paper's scenario ``name`` on the arm of ``urdf``, the camera aimed at its marker.

    ``extra`` are further ``--set`` overrides.
    """
    return vservo.load_scenario(name, [
        f"robot.model={urdf}", "robot.preset=", "robot.marker_frame=tool",
        "robot.marker_offset_m=[0, 0, 0.02]", "robot.gravity=[0, -9.81, 0]",
        "robot.q0_deg=[10, 40, 30]", "robot.coulomb_friction=false",
        "inner_loop.Kp=[900, 900, 900]", "inner_loop.Kv=[60, 60, 60]",
        "camera.aim_distance_m=0.64", "simulation.camera=analytic", *extra])


def main(out: Path, fast: bool) -> dict:
    """Track the circle and analyse the loop; return the figures."""
    out.mkdir(parents=True, exist_ok=True)
    urdf = out / "arm3.urdf"
    urdf.write_text(URDF)
    circle = scenario_of(urdf, "kelly-circle")
    log = vservo.simulate(vservo.MakeKellyDiagram(circle), 2.0 if fast else 10.0)
    s = log.control
    error = np.linalg.norm(s["target"][:, :2] - s["feature_true"], axis=1)
    analysis = vservo.analyze(scenario_of(urdf, "kelly-static"), differences=not fast)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.plot(s["time"], error)
    top.set(ylabel="|e| (px)", title="A three-joint arm of your own follows Kelly's circle")
    bottom.plot(s["time"], np.degrees(s["plant_state"][:, :3]),
                label=list(circle.robot.description().joint_names))
    bottom.set(xlabel="t (s)", ylabel="q (deg)")
    bottom.legend()
    fig.savefig(out / "three_joint_arm.png", dpi=100)
    figures = {"status": log.status, "final_error_px": round(float(error[-1]), 3),
               "spectral_radius": round(float(analysis.sampled.spectral_radius), 4),
               "eigenvalues_exact": np.round(np.sort(analysis.exact.eigenvalues.real), 3)
               .tolist()}
    print(figures)
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--fast", action="store_true", help="a short run (for the tests)")
    args = parser.parse_args()
    main(args.out, args.fast)
