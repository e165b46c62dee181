"""The figures of the stability report, drawn from an analysis and its maps.

Every figure has units on its axes and the scenario's name and key numbers in its
title; limits (the stability boundary, the scenario's own point) are drawn where they
matter, and the same signal has the same colour in every figure (:data:`COLOURS`).
"""

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap, TwoSlopeNorm
from matplotlib.figure import Figure

from vservo.analysis.analyze import Analysis
from vservo.analysis.lifted import to_continuous
from vservo.analysis.reporting.maps import ReportMaps

__all__ = ["COLOURS", "RHO_COLOURS", "RHO_CLIP", "caption", "spectral_radius_norm",
           "eigenvalue_figure", "discretisation_figure", "gain_period_figure",
           "gain_latency_figure", "camera_error_figure", "step_figure"]

COLOURS = {"u": "C0", "v": "C1", "held-feature": "C2", "held-velocity": "C3",
           "continuous": "C0", "sampled": "C1", "scenario": "0.4", "limit": "r"}
"""One colour per signal, the same in every figure."""
RHO_COLOURS = ListedColormap(np.vstack([
    matplotlib.colormaps["RdBu_r"](np.linspace(0.0, 0.35, 128)),
    matplotlib.colormaps["RdBu_r"](np.linspace(0.65, 1.0, 128))]), name="spectral_radius")
"""Colour map of the spectral-radius maps: diverging, blues (stable) below its centre and
reds (unstable) above, without the diverging map's pale middle, so the two sides of the
boundary never look alike."""
RHO_CLIP = 2.0
"""The spectral-radius maps show values up to this (larger ones in its colour)."""


def caption(a: Analysis) -> str:
    """The scenario's name and key numbers, for titles."""
    t = a.scenario.timing
    return (f"{a.scenario.name}: T_c {1e3 * t.T_c:g} ms, T_v {1e3 * t.T_v:g} ms, L "
            f"{t.latency_steps}, gain {a.gain_unit:.3g}")


def eigenvalue_figure(a: Analysis) -> Figure:
    """Continuous eigenvalues (Linearize), the closed form, and the sampled ones mapped."""
    fig = Figure(figsize=(6.5, 4.8))
    ax = fig.subplots()
    eig = a.continuous.eigenvalues
    ax.plot(eig.real, eig.imag, "x", ms=9, color=COLOURS["continuous"],
            label="continuous, Drake Linearize")
    if a.continuous.predicted is not None:
        ax.plot(a.continuous.predicted.real, a.continuous.predicted.imag, "o", mfc="none",
                ms=11, color="k", label="closed form")
    mapped = to_continuous(a.sampled.lifted.eigenvalues, a.scenario.timing.T_v)
    ax.plot(mapped.real, mapped.imag, "+", ms=10, color=COLOURS["sampled"],
            label=f"sampled, log(mu) / T_v ({a.discretisation})")
    ax.axvline(0, color="k", lw=0.5)
    reach = max(1.0, 1.2 * float(np.max(np.abs(np.concatenate([eig.imag, mapped.imag])))))
    ax.set(xlabel="Re (1/s)", ylabel="Im (rad/s)", ylim=(-reach, reach),
           title=f"Closed-loop eigenvalues\n{caption(a)}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def discretisation_figure(a: Analysis, maps: ReportMaps) -> Figure:
    """Spectral radius against the gain for each discretisation at the scenario's T_v."""
    fig = Figure(figsize=(6.5, 4.2))
    ax = fig.subplots()
    for name, rho in maps.discretisations.items():
        ax.plot(maps.gains, rho, color=COLOURS.get(name), label=name)
    ax.axhline(1.0, color=COLOURS["limit"], lw=0.8, ls=":", label="stability boundary")
    ax.axvline(a.gain_unit, color=COLOURS["scenario"], lw=0.8, ls="--",
               label="scenario's gain")
    ax.set(xscale="log", xlabel=a.gain_label, ylabel="spectral radius of the lifted map",
           ylim=(0, 2), title=f"Discretisations at T_v = {1e3 * a.scenario.timing.T_v:g} ms"
           f"\n{caption(a)}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def spectral_radius_norm() -> TwoSlopeNorm:
    """The colour scale of a spectral-radius map: 0 to 2, centred on the boundary rho = 1.

    With :data:`RHO_COLOURS` (diverging), stable is blue and unstable red, so 0.9 and 1.2
    are told apart at a glance.
    """
    return TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=RHO_CLIP)


def _heat_map(a: Analysis, x, y, rho, *, y_label, title, limit=None, point=None) -> Figure:
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    mesh = ax.pcolormesh(x, y, np.clip(rho, 0, RHO_CLIP), shading="nearest", cmap=RHO_COLOURS,
                         norm=spectral_radius_norm())
    ax.contour(x, y, rho, levels=[1.0], colors="k", linewidths=1.5)
    if limit is not None:
        inside = np.asarray(limit) <= np.max(x)
        ax.plot(np.asarray(limit)[inside], np.asarray(y)[inside], "--",
                color=COLOURS["limit"], lw=1, label="largest stable gain")
    if point is not None:
        ax.plot(*point, "*", ms=14, color="w", mec="k", label="scenario")
    ax.legend(loc="lower left", fontsize=8)
    ax.set(xscale="log", xlabel=a.gain_label, ylabel=y_label, title=f"{title}\n{caption(a)}")
    fig.colorbar(mesh, ax=ax, extend="max",
                 label=f"spectral radius (clipped at {RHO_CLIP:g}); 1: the black line")
    fig.tight_layout()
    return fig


def gain_period_figure(a: Analysis, maps: ReportMaps) -> Figure:
    """Spectral radius over gain and vision period, the boundary and the scenario marked."""
    t = a.scenario.timing
    return _heat_map(a, maps.gains, 1e3 * maps.periods, maps.gain_period,
                     y_label="vision period T_v (ms)", title="Spectral radius: gain x T_v",
                     limit=maps.period_limit, point=(a.gain_unit, 1e3 * t.T_v))


def gain_latency_figure(a: Analysis, maps: ReportMaps) -> Figure:
    """Spectral radius over gain and latency, the scenario marked."""
    t = a.scenario.timing
    return _heat_map(a, maps.gains, np.arange(t.steps_per_image), maps.gain_latency,
                     y_label="latency L (control periods)",
                     title=f"Spectral radius: gain x latency at T_v = {1e3 * t.T_v:g} ms",
                     point=(a.gain_unit, t.latency_steps))


def camera_error_figure(a: Analysis, maps: ReportMaps) -> Figure:
    """Continuous max real part and sampled spectral radius against each camera error."""
    kinds = list(maps.camera_errors)
    fig = Figure(figsize=(11, 3.8))
    axes = np.atleast_1d(fig.subplots(1, len(kinds)))
    for ax, kind in zip(axes, kinds, strict=True):
        sweep = maps.camera_errors[kind]
        ax.plot(sweep.values, sweep.continuous_max_real, color=COLOURS["continuous"],
                label="continuous: largest Re (1/s)")
        ax.axhline(0, color=COLOURS["continuous"], lw=0.5)
        twin = ax.twinx()
        twin.plot(sweep.values, sweep.sampled_rho, color=COLOURS["sampled"],
                  label="sampled: spectral radius")
        twin.axhline(1, color=COLOURS["limit"], lw=0.6, ls=":")
        ax.set(xlabel=a.setup.scheme.camera_errors[kind][1],
               xscale="linear" if kind == "rotation" else "log",
               ylabel="largest Re, continuous (1/s)")
        twin.set_ylabel("spectral radius, sampled")
        ax.tick_params(axis="y", colors=COLOURS["continuous"])
        twin.tick_params(axis="y", colors=COLOURS["sampled"])
    axes[0].set_title(f"camera-model error: continuous (blue), sampled (orange)\n{caption(a)}",
                      fontsize=9)
    fig.tight_layout()
    return fig


def step_figure(a: Analysis, maps: ReportMaps) -> Figure:
    """The continuous idealisation's step response (python-control)."""
    response = maps.step
    fig = Figure(figsize=(6.5, 3.8))
    ax = fig.subplots()
    axes = a.setup.scheme.claim_labels(a.scenario)["axes"]
    for i in range(min(response.outputs.shape[0], 2)):
        ax.plot(response.time, response.outputs[i, i], color=COLOURS.get("uv"[i]),
                label=f"{axes[i]} to a unit target step")
    if a.setup.closed_form_known:
        nominal = a.gain_unit
        ax.plot(response.time, 1 - np.exp(-nominal * response.time), "k:",
                label=f"1 - exp(-{nominal:.3g} t)")
    ax.set(xlabel="t (s)", ylabel="feature (px)",
           title=f"Step response of the continuous idealisation\n{caption(a)}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
