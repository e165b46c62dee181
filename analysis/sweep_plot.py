"""The heat map of a sweep's metric over two swept parameters, with the lifted boundary."""

import numpy as np
from matplotlib.figure import Figure

from vservo.analysis.run_figures import save_figure
from vservo.analysis.sweep import read_rows

__all__ = ["plot_sweep"]


def plot_sweep(path, x: str, y: str, metric: str, out) -> dict:
    """Draw ``metric`` over the grid of ``x`` and ``y`` (mean over samples); save ``out``.

    Where the file has the lifted analysis, its stability boundary (spectral radius 1) is
    drawn over the map.

    Raises
    ------
    ValueError
        For a missing file or column, or a sweep that is not a grid over x and y.

    """
    rows, info = read_rows(path)
    if not rows:
        raise ValueError(f"{path}: no such sweep file, or no rows in it")
    columns = set().union(*(row.keys() for row in rows))
    for name, role in ((x, "--x"), (y, "--y"), (metric, "--metric")):
        if name not in columns:
            raise ValueError(f"{path}: no column '{name}' for {role} (columns: "
                             f"{', '.join(sorted(columns))})")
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
