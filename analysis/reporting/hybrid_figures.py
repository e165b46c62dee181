"""Figures of a hybrid run (CH §5): errors against time by phase, the image path, the 3-D path."""

import numpy as np

from vservo.analysis.reporting.run_figures import mark_status, new_figure, save_figure
from vservo.diagrams.puma_hybrid import HybridRun, image_rows, true_depth
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario_types import PumaHybridScenario

__all__ = ["save_hybrid_figures", "depth_errors", "TRUE_DEPTH", "LAW_DEPTH"]


def _mark_phases(ax, run: HybridRun, ray_duration: float) -> None:
    task = run.task
    spans = ((0.0, task.t_close, "open loop", "0.92"),
             (task.t_close, task.t_ray, "closed loop", "1.0"),
             (task.t_ray, task.t_ray + ray_duration, "along the ray", "0.85"))
    for start, end, label, shade in spans:
        ax.axvspan(start, end, color=shade, zorder=0)
        ax.text(0.5 * (start + end), 1.0, label, transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=8)


TRUE_DEPTH = "true depth - d_I* (the true camera)"
"""The depth panel's line of the true tool's depth error."""

LAW_DEPTH = "d_I - d_I* at each image (encoders)"
"""The depth panel's points of the error the law acted on."""


def depth_errors(run: HybridRun, scenario: PumaHybridScenario) -> dict:
    """The depth panel's series, label -> (time, error in m), at the control instants.

    The true tool's depth against d_I* at every control instant, and the law's d_I (the
    encoders', CH eq. 14) against the d_I* sampled with it, at the instants an image
    reached the law (between them d_I is held while d_I* moves: their difference there
    is a saw-tooth of the sampling, not an error of the loop). A law without a ``task``
    output has no measured d_I.
    """
    c, setup = run.log.control, resolve(scenario)
    out = {TRUE_DEPTH: (c["time"], true_depth(c["tool_position"], setup) - c["target"][:, 2])}
    if "task" in c:
        # A row holds the values before its instant's update: the d_I measured with the
        # image arriving at row r is logged from row r + 1 on, its target at row r.
        rows = image_rows(c["time"][:-1], setup)
        out[LAW_DEPTH] = (c["time"][rows], c["task"][rows + 1, 2] - c["target"][rows, 2])
    return out


def save_hybrid_figures(run: HybridRun, out_dir, scenario: PumaHybridScenario) -> list[str]:
    """Write ``errors.png``, ``image_path.png`` and ``path_3d.png``; return the paths.

    The depth panel shows :func:`depth_errors`: the error the law acted on and the true
    tool's depth error, which no image sees (CH §4's visual constraint surface).
    """
    s, t = run.log.signals, run.log.signals["time"]
    target = np.asarray(scenario.hybrid.target_px)
    ray_duration = scenario.hybrid.ray_duration_s
    paths = []

    fig = new_figure((8, 5.2))
    ax_px, ax_d = fig.subplots(2, 1, sharex=True)
    ax_px.plot(t, s["feature"][:, 0] - target[0], label="I - I* (measured)")
    ax_px.plot(t, s["feature"][:, 1] - target[1], label="J - J* (measured)")
    ax_px.set_ylabel("image error (px)")
    ax_px.legend(loc="upper right", fontsize=8)
    for label, (time, error) in depth_errors(run, scenario).items():
        style = dict(color="C3") if label == TRUE_DEPTH else dict(ls="", marker=".", ms=2)
        ax_d.plot(time, 1e3 * error, label=label, **style)
    ax_d.set(xlabel="t (s)", ylabel="depth error (mm)")
    ax_d.legend(loc="upper right", fontsize=8)
    for ax in (ax_px, ax_d):
        _mark_phases(ax, run, ray_duration)
    mark_status(fig, run.log)
    fig.tight_layout()
    paths.append(out_dir / "errors.png")
    save_figure(fig, paths[-1])

    fig = new_figure((6, 5.4))
    ax = fig.subplots()
    ax.plot(s["feature_true"][:, 0], s["feature_true"][:, 1], lw=1, label="tool centre")
    ax.plot(*s["feature_true"][0], "o", color="C0")
    ax.plot(*target, "+", color="r", ms=14, label="target (I*, J*)")
    ax.set(xlim=(0, scenario.camera.width), ylim=(scenario.camera.height, 0), xlabel="I (px)",
           ylabel="J (px)",
           aspect="equal", title="Tool centre in the image")
    ax.legend(fontsize=8)
    mark_status(fig, run.log)
    fig.tight_layout()
    paths.append(out_dir / "image_path.png")
    save_figure(fig, paths[-1])

    fig = new_figure((6, 5.4))
    ax = fig.add_subplot(projection="3d")
    p = s["tool_position"]
    ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1)
    ax.scatter(*p[0], color="C0", label="start")
    ax.scatter(*run.task.point, color="r", marker="+", s=80, label="open-loop target (eq. 15)")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Tool centre in the world")
    ax.legend(fontsize=8)
    mark_status(fig, run.log)
    fig.tight_layout()
    paths.append(out_dir / "path_3d.png")
    save_figure(fig, paths[-1])
    return [str(p) for p in paths]
