"""The heat map of a sweep's metric over two swept parameters, with the lifted boundary."""

import numpy as np
from matplotlib.figure import Figure

from vservo.analysis.batch.sweep import read_rows
from vservo.analysis.reporting.run_figures import save_figure
from vservo.support.files import check_output_file

__all__ = ["plot_sweep", "metrics", "COMMON_METRICS", "metric_columns", "metrics_help",
           "MAP_FILE"]

MAP_FILE = {"suffixes": (".png",), "kind": "the map is a PNG file"}
"""What the map's file is (:func:`vservo.support.files.check_output_file`)."""

COMMON_METRICS = {
    "every kind": {
        "wall_time_s": "wall time of the simulation (s)",
        "sample_wall_time_s": "wall time of the whole sample (s)",
        "realtime_factor": "simulated time / wall time",
        "marker_lost_fraction": "fraction of the logged time the marker was not seen",
    },
    "with torque limits on": {
        "saturated_fraction": "fraction of the time the torque limits clipped the command",
    },
    "with --analysis": {
        "spectral_radius": "of the lifted sampled loop (< 1: stable)",
        "largest_stable_gain": "largest stable image gain (lifted loop)",
    },
}
"""The metric columns every scheme's rows have, with what they measure."""


def metrics() -> dict:
    """The metric columns of a sweep's rows, by scenario kind (each scheme's) and common."""
    from vservo.analysis.schemes import SCHEMES

    return {**{kind: scheme.metrics for kind, scheme in SCHEMES.items()}, **COMMON_METRICS}

BOOKKEEPING = ("sample_id", "seed")
"""Numeric columns of every row that are not metrics."""


def metrics_help() -> str:
    """The metric columns of :func:`metrics` as indented text, for ``--help``."""
    lines = ["metric columns (--metric), by scenario kind:"]
    for kind, columns in metrics().items():
        lines.append(f"  {kind}:")
        lines += [f"    {name} {'.' * max(2, 32 - len(name))} {text}"
                  for name, text in columns.items()]
    return "\n".join(lines)


def metric_columns(rows: list[dict], info: dict) -> list[str]:
    """The columns of ``rows`` that hold a metric: numbers, neither swept nor bookkeeping."""
    swept = set(info.get("grid", [])) | set(info.get("random", []))
    numeric = {key for row in rows for key, value in row.items()
               if isinstance(value, int | float) and not isinstance(value, bool)}
    return sorted(numeric - swept - set(BOOKKEEPING))


def plot_sweep(path, x: str, y: str, metric: str, out) -> dict:
    """Draw ``metric`` over the grid of ``x`` and ``y`` (mean over samples); save ``out``.

    Where the file has the lifted analysis, its stability boundary (spectral radius 1) is
    drawn over the map.

    Raises
    ------
    ValueError
        For a missing file, an ``x`` or ``y`` that is not swept, a ``metric`` the file
        does not hold (the message lists those it does), a sweep that is not a grid
        over x and y, or an ``out`` that is not a PNG file's name (checked first).
    OSError
        For an ``out`` that cannot be written (checked first).

    """
    out = check_output_file(out, "--out", **MAP_FILE)
    rows, info = read_rows(path)
    if not rows:
        raise ValueError(f"{path}: no such sweep file, or no rows in it")
    metrics = metric_columns(rows, info)
    swept = info.get("grid", []) + info.get("random", [])
    if not swept:  # not written by `vservo sweep`: any column that is not a metric
        swept = sorted(set().union(*(row.keys() for row in rows)) - set(metrics))
    for name, role in ((x, "--x"), (y, "--y")):
        if name not in swept:
            raise ValueError(f"{path}: {role} '{name}' is not a swept parameter (swept: "
                             f"{', '.join(swept)})")
    if metric not in metrics:
        raise ValueError(f"{path}: no metric '{metric}' (its metrics: {', '.join(metrics)}; "
                         "see vservo sweep-plot --help)")
    xs = np.unique([row[x] for row in rows])
    ys = np.unique([row[y] for row in rows])
    if len(xs) < 2 or len(ys) < 2:
        raise ValueError(f"{path}: '{x}' and '{y}' must each take at least two values")
    grid = np.full((len(ys), len(xs)), np.nan)
    rho = np.full_like(grid, np.nan)
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            cell = [r for r in rows if r[x] == xv and r[y] == yv]
            values = [r[metric] for r in cell if r.get(metric) is not None]
            grid[i, j] = np.mean(values) if values else np.nan
            radii = [r["spectral_radius"] for r in cell if r.get("spectral_radius") is not None]
            rho[i, j] = np.mean(radii) if radii else np.nan
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    mesh = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=metric)
    boundary = bool(np.isfinite(rho).any() and np.nanmin(rho) < 1 < np.nanmax(rho))
    if boundary:
        ax.contour(xs, ys, rho, levels=[1.0], colors="r", linewidths=1.5)
        ax.plot([], [], "r", label="lifted stability boundary (spectral radius 1)")
        ax.legend(fontsize=8)
    log_x = xs.min() > 0 and xs.max() / xs.min() > 20
    log_y = ys.min() > 0 and ys.max() / ys.min() > 20
    ax.set(xlabel=x, ylabel=y, xscale="log" if log_x else "linear",
           yscale="log" if log_y else "linear",
           title=f"{metric} over {len(rows)} runs of {info.get('scenario', 'the sweep')}")
    fig.tight_layout()
    save_figure(fig, out)
    return {"out": str(out), "boundary": boundary, "cells": int(grid.size)}
