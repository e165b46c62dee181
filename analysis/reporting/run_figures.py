"""Figures of a Kelly run, as the paper's: error (Fig. 3), image path (Fig. 4), torques."""

import typing

import numpy as np

from vservo.analysis.run_summary import feature_error
from vservo.diagrams.runner import RunLog
from vservo.support.files import atomic_output

if typing.TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["save_kelly_figures", "save_figure", "mark_status", "shade_blind", "new_figure"]


def new_figure(figsize: tuple[float, float]) -> "Figure":
    """A matplotlib Figure of that size (in), matplotlib imported only when one is drawn."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def save_figure(fig: "Figure", path) -> None:
    """Write a figure as PNG, atomically."""
    with atomic_output(path) as handle:
        fig.savefig(handle, format="png", dpi=110)


def mark_status(fig: "Figure", log: RunLog) -> None:
    """Say on a figure that its run is not ``ok`` (its status and why)."""
    if log.status != "ok":
        fig.suptitle(f"run {log.status}" + (f": {log.stop_reason}" if log.stop_reason else ""),
                     color="r", fontsize=9)


def shade_blind(ax, log: RunLog) -> None:
    """Shade where the last image did not show the marker (the feature held)."""
    s = log.signals
    blind = s["visible"][:, 0] < 0.5
    if blind.any():
        ax.fill_between(s["time"], 0, 1, where=blind, transform=ax.get_xaxis_transform(),
                        color="0.85", step="post", label="no marker (feature held)")


def save_kelly_figures(log: RunLog, out_dir, *, width: int, height: int,
                       torque_limits) -> list[str]:
    """Write ``feature_error.png``, ``image_path.png`` and ``torques.png``; return the paths."""
    s, t = log.signals, log.signals["time"]
    paths = []
    e = feature_error(s)
    fig = new_figure((7, 3.6))
    ax = fig.subplots()
    shade_blind(ax, log)
    ax.plot(t, e[:, 0], label=r"$\tilde u = u_d - u$")
    ax.plot(t, e[:, 1], label=r"$\tilde v = v_d - v$")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t (s)", ylabel="feature error (px)", title="Image feature error (Kelly Fig. 3)")
    ax.legend()
    mark_status(fig, log)
    fig.tight_layout()
    paths.append(out_dir / "feature_error.png")
    save_figure(fig, paths[-1])

    fig = new_figure((6, 4.8))
    ax = fig.subplots()
    ax.plot(s["target"][:, 0], s["target"][:, 1], "--", color="0.5", label="desired")
    ax.plot(s["feature_true"][:, 0], s["feature_true"][:, 1], label="tip")
    ax.plot(*s["feature_true"][0], "o", color="C0")
    ax.set(xlim=(0, width), ylim=(height, 0), xlabel="u (px)", ylabel="v (px)",
           title="Path of the tip in the image (Kelly Fig. 4)", aspect="equal")
    ax.legend()
    mark_status(fig, log)
    fig.tight_layout()
    paths.append(out_dir / "image_path.png")
    save_figure(fig, paths[-1])

    fig = new_figure((7, 4.8))
    axes = fig.subplots(len(torque_limits), 1, sharex=True)
    for i, (ax, limit) in enumerate(zip(np.atleast_1d(axes), torque_limits, strict=True)):
        ax.plot(t, s["torque"][:, i], label="applied")
        if np.isfinite(limit):
            ax.axhline(limit, color="r", ls=":", lw=1)
            ax.axhline(-limit, color="r", ls=":", lw=1)
        ax.set_ylabel(rf"$\tau_{i + 1}$ (N m)")
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    np.atleast_1d(axes)[0].set_title("Joint torques applied (dotted: limits)")
    mark_status(fig, log)
    fig.tight_layout()
    paths.append(out_dir / "torques.png")
    save_figure(fig, paths[-1])
    return [str(p) for p in paths]
