"""The picture of a basin: each start's outcome, and what bounds the basin, drawn over it.

Image plane (Kelly): the image border, the stretched-out arm q2 = 0 (the edge of its
reach, where J(q) is singular), the region where the torque commanded at the start
exceeds a limit, the target, and the certified (proved, continuous loop) and sampled
(multirate loop) estimates as their slices at rest. Joint space: the lines q2 = 0 and
q2 = +-180 deg (singular), where the marker leaves the image, the torque region, the
estimates. CH's offsets: the open-loop miss the error budget predicts.
"""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from vservo.analysis.basin.region import OUTCOMES, outcome_grid  # noqa: E402
from vservo.analysis.basin.starts import UNITS, centre  # noqa: E402
from vservo.diagrams.scene import marker_image  # noqa: E402

__all__ = ["plot_basin", "COLOURS"]

COLOURS = {"converged": "#4daf4a", "not_converged": "#a6d96a", "saturated": "#ff7f00",
           "marker_lost": "#984ea3", "outside_image": "#c2a5cf", "singular": "#e41a1c",
           "diverged": "#377eb8", "unreachable": "#d9d9d9", "failed": "#000000",
           "error": "#666666"}
"""The colour of each outcome."""


def _image_of(scenario):
    """The function (q1, q2) -> the marker's image (px) by the true camera, any arm."""
    image = marker_image(scenario)
    return lambda q1, q2: image([q1, q2])


def _field(rows, axes, values, key):
    """A row value on the grid (NaN where absent), indexed [i_y, i_x]."""
    out = np.full((len(values[1]), len(values[0])), np.nan)
    for row in rows:
        if row.get(key) is not None:
            i = int(np.searchsorted(values[1], float(row[axes[1]])))
            j = int(np.searchsorted(values[0], float(row[axes[0]])))
            out[i, j] = float(row[key])
    return out


def plot_basin(rows: list[dict], scenario, spec, path, *, estimates=(), budget=None):
    """Draw the basin of ``rows`` into ``path`` (PNG); return the path.

    ``estimates`` are (label, ratio) pairs: ``ratio(row)`` is V / level at the row's start
    (drawn where it is 1); ``budget`` the largest open-loop miss (px) of CH's budget.
    """
    axes = spec.axes
    values, grid = outcome_grid(rows, axes)
    present = [name for name in OUTCOMES if np.any(grid == name)]
    codes = np.vectorize(lambda name: OUTCOMES.index(name) if name in OUTCOMES else -1)(grid)
    cmap = ListedColormap([COLOURS[name] for name in OUTCOMES])
    fig, ax = plt.subplots(figsize=(7.5, 6.0))
    dx = [np.min(np.diff(v)) if len(v) > 1 else 1.0 for v in values]
    extent = [values[0][0] - dx[0] / 2, values[0][-1] + dx[0] / 2,
              values[1][0] - dx[1] / 2, values[1][-1] + dx[1] / 2]
    ax.imshow(np.ma.masked_less(codes, 0), origin="lower", extent=extent, cmap=cmap,
              vmin=-0.5, vmax=len(OUTCOMES) - 0.5, aspect="auto", interpolation="nearest")
    handles = [Patch(color=COLOURS[name], label=name.replace("_", " ")) for name in present]
    X, Y = np.meshgrid(values[0], values[1])
    torque = _field(rows, axes, values, "initial_torque_ratio")
    if np.nanmax(np.nan_to_num(torque, nan=0.0)) > 1:
        ax.contourf(X, Y, np.nan_to_num(torque, nan=0.0), levels=[1, np.inf], colors="none",
                    hatches=["//"])
        handles.append(Patch(facecolor="none", hatch="//", label="torque at start > limit"))
    for (label, ratio), style in zip(estimates, ("-", "--"), strict=False):
        field = np.full(X.shape, np.nan)
        for row in rows:
            if row.get("q1_deg") is not None:
                i = int(np.searchsorted(values[1], float(row[axes[1]])))
                j = int(np.searchsorted(values[0], float(row[axes[0]])))
                field[i, j] = ratio(row)
        if np.nanmin(field) < 1 < np.nanmax(field):
            ax.contour(X, Y, field, levels=[1.0], colors="black", linestyles=style)
        handles.append(Line2D([], [], color="black", linestyle=style, label=label))
    _bounds(ax, scenario, spec, handles, budget)
    target = centre(scenario, spec.over)
    ax.plot(*target, marker="+", color="black", markersize=12, mew=2)
    ax.set_xlim(extent[:2])
    ax.set_ylim(extent[2:])
    units = UNITS[spec.over]
    ax.set_xlabel(f"{axes[0]} ({units[0]})")
    ax.set_ylabel(f"{axes[1]} ({units[1]})")
    if spec.over == "image":
        ax.invert_yaxis()
    law = getattr(getattr(scenario, "controller", None), "law", "")
    ax.set_title(f"basin of {scenario.name} over {spec.over}" + (f", {law} law" if law else ""))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _bounds(ax, scenario, spec, handles, budget) -> None:
    """The image border, the singular configurations, the budget's miss."""
    if spec.over == "image":
        W, H = scenario.camera.width, scenario.camera.height
        ax.plot([0, W - 1, W - 1, 0, 0], [0, 0, H - 1, H - 1, 0], color="black", lw=1.5)
        image = _image_of(scenario)
        ring = np.array([image(a, 0.0) for a in np.linspace(-math.pi, math.pi, 721)])
        ax.plot(ring[:, 0], ring[:, 1], color="#e41a1c", lw=1.5)
        handles += [Line2D([], [], color="black", label="image border"),
                    Line2D([], [], color="#e41a1c", label="q2 = 0 (singular, edge of reach)")]
    elif spec.over == "joints":
        for q2 in (-180.0, 0.0, 180.0):
            ax.axhline(q2, color="#e41a1c", lw=1.5)
        image = _image_of(scenario)
        q1, q2 = np.meshgrid(np.linspace(-180, 180, 181), np.linspace(-180, 180, 181))
        inside = np.zeros(q1.shape)
        W, H = scenario.camera.width, scenario.camera.height
        for index in np.ndindex(q1.shape):
            u, v = image(math.radians(q1[index]), math.radians(q2[index]))
            inside[index] = float(0 <= u <= W - 1 and 0 <= v <= H - 1)
        ax.contour(q1, q2, inside, levels=[0.5], colors="black")
        handles += [Line2D([], [], color="black", label="image border"),
                    Line2D([], [], color="#e41a1c", label="q2 = 0, +-180 deg (singular)")]
    elif spec.over == "offset" and budget:
        for sign in (-1, 1):
            ax.axvline(sign * budget, color="black", linestyle=":")
        handles.append(Line2D([], [], color="black", linestyle=":",
                              label=f"open-loop miss (budget p95 {budget:.2g} px)"))
