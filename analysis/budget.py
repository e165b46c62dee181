"""The error budget of CH's open-loop positioning: each cause's miss, and what closing removes.

CH §4 gives three reasons why open-loop positioning "rarely succeeds in precisely placing
the manipulator at the desired (I, J)": kinematic errors (encoder resolution, robot
calibration), camera calibration errors (noise in the imaging process) and camera-model
errors (the pin-hole approximation). Each is a physical model of the scenario
(:data:`CAUSES`); the budget runs the hybrid sequence with no cause, with each cause of
the scenario alone at its own size, and with all of them, over seeded draws of the
random ones (the robot as built, the noise), through the sweep machinery -- so it runs on
a laptop's cores or a Dask cluster alike.

For every run it records, against the truth (the real camera's image of the true tool,
without pixel noise, and the tool's true distance): the open-loop miss in the image and
off the true ray of (I*, J*), and, once the hybrid loop has settled, the image error and
the depth error. The closed loop drives the measured image to (I*, J*), so it removes
the image miss of every cause (down to the noise); the depth d_I it holds is measured by
the encoders through the controller's kinematic model and the calibrated pin-hole
camera, so an error in either moves the tool along the ray, where no image sees it (CH
§4's visual constraint surface).
"""

import dataclasses as dc
import json
from pathlib import Path

import numpy as np

from vservo.analysis.batch.spec import RandomParameter, SweepSpec
from vservo.analysis.batch.sweep import run_sweep
from vservo.diagrams.scenario import apply_overrides, scenario_to_data
from vservo.diagrams.scenario_types import PumaHybridScenario
from vservo.support.files import atomic_output

__all__ = ["Cause", "CAUSES", "METRICS", "without_causes", "causes_in", "Budget",
           "error_budget", "budget_table", "closing_text", "plot_budget", "write_budget"]

SEED_RANGE = 2**31 - 1
"""Seeds are drawn uniformly from [0, SEED_RANGE)."""

BUDGET_TASK = ("hybrid.ray_travel_m=0", "hybrid.ray_duration_s=0.5")
"""The budget's runs stop after the settling phase: the ray motion measures nothing here."""


@dc.dataclass(frozen=True)
class Cause:
    """One of CH §4's reasons for the open-loop miss, as scenario keys."""

    name: str
    """Short name (a row of the table)."""
    title: str
    """What it is, with CH's category."""
    off: tuple[str, ...]
    """``--set`` overrides that switch it off."""
    seeds: tuple[str, ...] = ()
    """Seed keys drawn per sample while it is on (none: the cause is deterministic)."""


CAUSES = (
    Cause("encoders", "encoder resolution (kinematic)",
          ("kinematic_error.encoder_count_scale=0",)),
    Cause("robot_calibration", "robot as built, DH errors (kinematic)",
          ("kinematic_error.dh_length_sd_m=0", "kinematic_error.dh_angle_sd_deg=0"),
          ("kinematic_error.dh_seed",)),
    Cause("controller_model", "controller's encoder offsets and link errors (kinematic)",
          ("kinematic_error.joint_offsets_deg=[]", "kinematic_error.joint_origin_offsets_m=[]")),
    Cause("imaging_noise", "pixel noise (camera calibration)",
          ("camera.feature_noise_px=0", "calibration.noise_px=0"), ("faults.seed",)),
    Cause("calibration_error", "deliberate calibration error (camera calibration)",
          ("hybrid.calibration_error.rotation_deg=[0, 0, 0]",
           "hybrid.calibration_error.translation_m=[0, 0, 0]")),
    Cause("centroid_bias", "silhouette centroid under perspective (camera model)",
          ("camera.centroid_bias=false",)),
    Cause("lens", "lens distortion (camera model)", ("camera.distortion=[]",)),
)
"""Every cause vservo models, in CH's order."""

METRICS = {
    "open_loop_true_image_error_px": ("open-loop miss", "px", 1.0),
    "open_loop_ray_miss_m": ("open-loop miss off the ray", "mm", 1e3),
    "open_loop_true_depth_error_m": ("open-loop depth error", "mm", 1e3),
    "final_true_image_error_px": ("closed-loop image error", "px", 1.0),
    "final_true_depth_error_m": ("closed-loop depth error", "mm", 1e3),
}
"""Budget metrics: run summary key -> (label, unit, scale from the key's unit)."""


def without_causes(scenario: PumaHybridScenario, causes=CAUSES) -> PumaHybridScenario:
    """The scenario with ``causes`` (all by default) switched off."""
    return apply_overrides(scenario, [o for cause in causes for o in cause.off])


def causes_in(scenario: PumaHybridScenario) -> list[Cause]:
    """The causes the scenario has switched on (those that switching off changes)."""
    data = scenario_to_data(scenario)
    return [c for c in CAUSES if scenario_to_data(without_causes(scenario, [c])) != data]


@dc.dataclass
class Budget:
    """The error budget of a scenario: per case (no cause, each cause, all), its rows."""

    scenario: str
    """How the scenario was named."""
    cases: dict[str, list[dict]]
    """Case name -> its rows (one per draw)."""
    titles: dict[str, str]
    """Case name -> what it is."""
    samples: int
    """Draws of each random case."""
    seed: int
    """Seed of the draws."""
    camera: str
    """The runs' camera."""
    interrupted: bool = False
    """Whether a sweep stopped before every draw was done."""

    def statistics(self) -> dict[str, dict]:
        """Case -> metric -> {mean, p95} (in the table's units), and the draws counted."""
        out = {}
        for case, rows in self.cases.items():
            good = [r for r in rows if not r.get("error") and r.get("status") in ("ok", None)]
            stats = {"draws": len(good), "failed": len(rows) - len(good)}
            for key, (_, _, scale) in METRICS.items():
                values = np.array([r[key] for r in good if r.get(key) is not None], float)
                stats[key] = ({"mean": float(scale * values.mean()),
                               "p95": float(scale * np.percentile(values, 95))}
                              if values.size else {"mean": None, "p95": None})
            out[case] = stats
        return out

    def as_dict(self) -> dict:
        """Everything the table and the figure show, as JSON data."""
        return {"scenario": self.scenario, "samples": self.samples, "seed": self.seed,
                "camera": self.camera, "interrupted": self.interrupted,
                "titles": self.titles, "statistics": self.statistics(),
                "metrics": {k: {"label": v[0], "unit": v[1]} for k, v in METRICS.items()},
                "closing": closing_text(self)}


def error_budget(scenario: PumaHybridScenario, out_dir, *, samples: int = 20, seed: int = 0,
                 camera: str = "analytic", workers: int | None = None,
                 scheduler: str | None = None, progress: bool = True,
                 scenario_ref: str = "") -> Budget:
    """Run the budget: no cause, each of the scenario's causes alone, all; seeded draws.

    Parameters
    ----------
    scenario : PumaHybridScenario
        The scenario whose causes (at their sizes) are budgeted.
    out_dir : path
        Folder of the per-case Parquet files (``<case>.parquet``; a re-run resumes them).
    samples : int
        Draws of each case with a random cause (a deterministic case runs once).
    seed : int
        Seed of the draws: the same seed gives the same budget.
    camera : {"analytic", "rendered"}
        The runs' camera.
    workers, scheduler :
        As for :func:`vservo.analysis.batch.sweep.run_sweep`.
    progress : bool
        Progress bars.
    scenario_ref : str
        How the user named the scenario.

    Raises
    ------
    ValueError
        For a scenario that is not ``puma-hybrid``, or one with no cause switched on.

    """
    if not isinstance(scenario, PumaHybridScenario):
        raise ValueError(f"the error budget is of CH's open-loop positioning: a puma-hybrid "
                         f"scenario, not '{scenario.kind}'")
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    present = causes_in(scenario)
    if not present:
        raise ValueError("the scenario has no cause of error switched on: nothing to budget")
    base = apply_overrides(scenario, list(BUDGET_TASK))
    cases = {"none": ([], "no cause: every model exact")}
    for cause in present:
        cases[cause.name] = ([cause], cause.title)
    if len(present) > 1:
        cases["all"] = (present, "all of the scenario's causes together")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, interrupted = {}, False
    for name, (on, _) in cases.items():
        variant = without_causes(base, [c for c in present if c not in on])
        seeds = [key for cause in on for key in cause.seeds]
        spec = SweepSpec(grid=[], randoms=[RandomParameter(key, "integers", 0, SEED_RANGE)
                                           for key in seeds],
                         samples=samples if seeds else 1, seed=seed)
        result = run_sweep(variant, spec, out_dir / f"{name}.parquet",
                           options={"camera": camera, "sampling": "multirate",
                                    "duration": None, "analysis": False},
                           scenario_ref=f"{scenario_ref} ({name})", workers=workers,
                           scheduler=scheduler, progress=progress)
        rows[name] = result.rows
        if result.interrupted:
            interrupted = True
            break
    return Budget(scenario=scenario_ref or scenario.name, cases=rows,
                  titles={name: title for name, (_, title) in cases.items()},
                  samples=samples, seed=seed, camera=camera, interrupted=interrupted)


def budget_table(budget: Budget) -> str:
    """The budget as a Markdown table: mean and 95th percentile of each metric per case."""
    stats = budget.statistics()
    head = ["case", "cause", "draws"] + [f"{label} ({unit}) mean / p95"
                                         for label, unit, _ in METRICS.values()]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for case, s in stats.items():
        cells = [case, budget.titles[case], str(s["draws"])]
        cells += [_cell(s[key]) for key in METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _cell(stat: dict) -> str:
    """``mean / p95`` of a metric, or a dash when no draw gave it."""
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:.3g} / {stat['p95']:.3g}"


def closing_text(budget: Budget) -> list[str]:
    """What closing the loop removed and what it could not, per case, from the numbers."""
    out = []
    for case, s in budget.statistics().items():
        if case == "none" or s["open_loop_true_image_error_px"]["mean"] is None:
            continue
        opened = s["open_loop_true_image_error_px"]["mean"]
        closed = s["final_true_image_error_px"]["mean"]
        depth_open = s["open_loop_true_depth_error_m"]["mean"]
        depth = s["final_true_depth_error_m"]["mean"]
        image = (f"image error {opened:.3g} -> {closed:.3g} px (removed)"
                 if closed <= 0.5 * opened else
                 f"image error {opened:.3g} -> {closed:.3g} px (not removed: the noise floor)")
        out.append(f"{case}: {image}; true depth error {depth_open:.3g} -> {depth:.3g} mm "
                   f"({'kept' if depth > 0.5 * depth_open else 'reduced'})")
    out.append("The closed loop drives the measured image to (I*, J*), so it removes the "
               "image miss of every cause but the pixel noise. It cannot remove the depth "
               "error: d_I is measured by the encoders through the controller's kinematic "
               "model and the calibrated pin-hole camera, and an error in either moves the "
               "tool along the ray, where no image sees it (CH section 4).")
    return out


def plot_budget(budget: Budget, path) -> Path:
    """Bar chart of the budget: image and depth errors, open and closed loop, per case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stats = budget.statistics()
    cases = [c for c in stats if stats[c]["open_loop_true_image_error_px"]["mean"] is not None]
    x = np.arange(len(cases))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    panels = [(axes[0], "image error (px)", ("open_loop_true_image_error_px",
                                             "final_true_image_error_px")),
              (axes[1], "true depth error (mm)", ("open_loop_true_depth_error_m",
                                                  "final_true_depth_error_m"))]
    for ax, ylabel, (opened, closed) in panels:
        for offset, key, label in ((-0.2, opened, "open loop"), (0.2, closed, "closed loop")):
            mean = np.array([stats[c][key]["mean"] for c in cases])
            p95 = np.array([stats[c][key]["p95"] for c in cases])
            ax.bar(x + offset, mean, 0.4, label=label)
            ax.errorbar(x + offset, mean, yerr=[np.zeros_like(mean), np.maximum(p95 - mean, 0)],
                        fmt="none", ecolor="k", capsize=3)
        ax.set_xticks(x, cases, rotation=30, ha="right")
        ax.set_ylabel(ylabel)
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend()
    fig.suptitle(f"Error budget of CH's open-loop positioning: {budget.scenario} "
                 f"({budget.samples} draws, seed {budget.seed}, {budget.camera} camera)\n"
                 "bars: mean; whiskers: 95th percentile")
    fig.tight_layout()
    path = Path(path)
    with atomic_output(path) as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)
    return path


def write_budget(budget: Budget, out_dir) -> list[Path]:
    """Write budget.json, budget.md (table and what closing removes) and budget.png."""
    out_dir = Path(out_dir)
    data = budget.as_dict()
    written = []
    with atomic_output(out_dir / "budget.json", "w") as handle:
        json.dump(data, handle, indent=2, allow_nan=False)
    written.append(out_dir / "budget.json")
    text = (f"# Error budget: {budget.scenario}\n\n{budget_table(budget)}\n\n"
            + "\n".join(f"- {line}" for line in data["closing"]) + "\n")
    with atomic_output(out_dir / "budget.md", "w") as handle:
        handle.write(text)
    written.append(out_dir / "budget.md")
    written.append(plot_budget(budget, out_dir / "budget.png"))
    return written

