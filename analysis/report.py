"""The stability report: maps and figures of an analysis, in a Markdown file with them."""

import control
import numpy as np
from matplotlib.figure import Figure

from vservo.analysis.analyze import OTHER, Analysis, analysis_json
from vservo.analysis.lifted import to_continuous
from vservo.analysis.lti import continuous_lti
from vservo.analysis.maps import (
    CAMERA_ERRORS,
    camera_error_sweep,
    composed_loop,
    gain_latency_map,
    gain_period_map,
    gain_sweep,
    largest_stable_gains,
)
from vservo.analysis.run_figures import save_figure
from vservo.analysis.stability import nominal_gain, setup
from vservo.diagrams.files import atomic_output
from vservo.diagrams.scenario import apply_overrides
from vservo.diagrams.scenario_types import KellyScenario

__all__ = ["write_report", "WHY_DISCRETISATIONS_DIFFER"]

WHY_DISCRETISATIONS_DIFFER = """\
*held-velocity* evaluates Kelly eq. 14 once per image and holds its desired velocity,
with zero desired acceleration: between two images the arm runs at a constant commanded
velocity computed from an error up to T_v old. To first order that is a sampled
integrator, e_{k+1} = (1 - K Gamma T_v) e_k, which an ideal velocity loop would keep
stable up to K Gamma T_v = 2 (40 1/s at 50 ms); the inner loop's lag moves the limit.
*held-feature* evaluates eq. 14-15 every T_c on the held image but with the fresh
encoders: the desired acceleration of eq. 15 uses the feature rate J(q) qdot (eq. 10),
so between images the inner loop is told how the image is moving -- a prediction from the
encoders that brakes the arm before the next image arrives. The error term still uses the
stale image, so this loop too loses stability, but later."""


def _gain_axis(nominal: float) -> np.ndarray:
    return nominal * np.geomspace(0.05, 200.0, 50)


def _heat_map(x, y, rho, *, x_label, y_label, title, limit_x=None, limit_y=None) -> Figure:
    fig = Figure(figsize=(7, 4.8))
    ax = fig.subplots()
    mesh = ax.pcolormesh(x, y, np.clip(rho, 0, 2), shading="nearest", cmap="viridis",
                         vmin=0, vmax=2)
    ax.contour(x, y, rho, levels=[1.0], colors="w", linewidths=1.5)
    if limit_x is not None:
        inside = np.asarray(limit_x) <= np.max(x)
        ax.plot(np.asarray(limit_x)[inside], np.asarray(limit_y)[inside], "r--", lw=1,
                label="largest stable gain")
        ax.legend(loc="lower left", fontsize=8)
    ax.set(xscale="log", xlabel=x_label, ylabel=y_label, title=title)
    fig.colorbar(mesh, ax=ax, label="spectral radius (clipped at 2); white: 1")
    fig.tight_layout()
    return fig


def write_report(a: Analysis, out_dir) -> list[str]:
    """Compute the maps, draw the figures, write ``report.md``; return the written paths."""
    scenario, timing = a.scenario, a.scenario.timing
    kelly = isinstance(scenario, KellyScenario)
    steps = timing.steps_per_image
    nominal = float(np.max(nominal_gain(scenario)))
    gains = _gain_axis(nominal)
    scales = gains / nominal
    paths, sections = [], []

    def save(fig, name):
        paths.append(str(out_dir / name))
        save_figure(fig, out_dir / name)
        return name

    fig = Figure(figsize=(6.5, 4.8))
    ax = fig.subplots()
    ax.plot(a.continuous.eigenvalues.real, a.continuous.eigenvalues.imag, "x", ms=9,
            label="continuous, Drake Linearize")
    ax.plot(a.continuous.predicted.real, a.continuous.predicted.imag, "o", mfc="none", ms=11,
            label="closed form")
    mapped = to_continuous(a.sampled.lifted.eigenvalues, timing.T_v)
    ax.plot(mapped.real, mapped.imag, "+", ms=10,
            label=f"sampled, log(mu) / T_v ({a.discretisation})")
    ax.axvline(0, color="k", lw=0.5)
    reach = max(1.0, 1.2 * float(np.max(np.abs(np.concatenate(
        [a.continuous.eigenvalues.imag, mapped.imag])))))
    ax.set(xlabel="Re (1/s)", ylabel="Im (rad/s)", title="Closed-loop eigenvalues",
           ylim=(-reach, reach))
    ax.legend(fontsize=8)
    fig.tight_layout()
    eig_png = save(fig, "eigenvalues.png")

    data = analysis_json(a)
    sections.append(f"# Stability of `{scenario.name}`\n\n"
                    f"T_c = {1e3 * timing.T_c:g} ms, T_v = {1e3 * timing.T_v:g} ms, latency "
                    f"{timing.latency_steps} control periods; outer gain {nominal:.4g} 1/s "
                    f"({a.discretisation}).\n\n## Claims\n\n| claim | holds | evidence |\n"
                    "|---|---|---|\n" + "\n".join(
                        f"| {c['claim']} | {'yes' if c['holds'] else '**no**'} | "
                        f"{c['evidence']} |" for c in data["claims"]))
    sections.append(
        "## Continuous idealisation and sampled loop\n\n"
        f"Largest relative difference between the linearised diagram and the closed form: "
        f"{a.continuous.max_rel_error:.3g} (exact models: {a.exact.max_rel_error:.3g}). "
        f"Lifted map: spectral radius {a.sampled.spectral_radius:.4f}; AutoDiff against "
        f"differences {a.sampled.fd_agreement if a.sampled.fd_agreement is not None else 'n/a'}"
        f", against the composed blocks {a.sampled.composed_agreement:.3g}.\n\n"
        f"![eigenvalues]({eig_png})")

    if kelly:
        fig = Figure(figsize=(6.5, 4.2))
        ax = fig.subplots()
        for name in ("held-feature", "held-velocity"):
            loop = a.composed if name == a.discretisation else composed_loop(setup(
                apply_overrides(scenario, [f"controller.outer_loop={OTHER[a.discretisation]}"])))
            ax.plot(gains, gain_sweep(loop, scales, steps, timing.latency_steps), label=name)
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.axvline(nominal, color="0.5", lw=0.8, ls="--", label="scenario's gain")
        ax.set(xscale="log", xlabel="outer gain K Gamma (1/s)", ylabel="spectral radius",
               title=f"Two discretisations at T_v = {1e3 * timing.T_v:g} ms", ylim=(0, 2))
        ax.legend(fontsize=8)
        fig.tight_layout()
        disc_png = save(fig, "discretisations.png")
        limits = ", ".join(f"{k}: {v:.4g} 1/s" for k, v in a.largest_gain.items())
        sections.append(f"## Held feature or held velocity\n\nLargest stable gain: {limits}."
                        f"\n\n![discretisations]({disc_png})\n\n{WHY_DISCRETISATIONS_DIFFER}")

    max_steps = 50
    rho = gain_period_map(a.composed, scales, max_steps)
    periods = timing.T_c * np.arange(1, max_steps + 1)
    limit = nominal * largest_stable_gains(a.composed, range(1, max_steps + 1))
    fig = _heat_map(gains, 1e3 * periods, rho, x_label="outer gain (1/s)",
                    y_label="vision period T_v (ms)", title="Spectral radius: gain x T_v",
                    limit_x=limit, limit_y=1e3 * periods)
    map_png = save(fig, "gain_period_map.png")
    table = "\n".join(f"| {1e3 * T:g} | {g:.4g} |" for T, g in
                      zip(periods[::5], limit[::5], strict=True))
    sections.append("## Gain and vision period\n\n"
                    f"![gain x T_v]({map_png})\n\n| T_v (ms) | largest stable gain (1/s) |\n"
                    f"|---|---|\n{table}")

    rho = gain_latency_map(a.composed, scales, steps)
    fig = _heat_map(gains, np.arange(steps), rho, x_label="outer gain (1/s)",
                    y_label="latency (control periods)",
                    title=f"Spectral radius: gain x latency at T_v = {1e3 * timing.T_v:g} ms")
    lat_png = save(fig, "gain_latency_map.png")
    sections.append(f"## Gain and latency\n\n![gain x latency]({lat_png})")

    if kelly:
        fig = Figure(figsize=(11, 3.6))
        axes = fig.subplots(1, 3)
        values = {"rotation": np.linspace(-120, 120, 25),
                  "scale": np.geomspace(0.02, 5.0, 20),
                  "depth": np.geomspace(0.02, 5.0, 20)}
        for ax, (kind, vals) in zip(axes, values.items(), strict=True):
            sweep = camera_error_sweep(a.setup, kind, vals)
            ax.plot(vals, sweep.continuous_max_real, "C0", label="continuous max Re (1/s)")
            ax.axhline(0, color="C0", lw=0.5)
            twin = ax.twinx()
            twin.plot(vals, sweep.sampled_rho, "C1", label="sampled spectral radius")
            twin.axhline(1, color="C1", lw=0.5, ls=":")
            ax.set(xlabel=CAMERA_ERRORS[kind][1], xscale="linear" if kind == "rotation"
                   else "log")
            ax.tick_params(axis="y", colors="C0")
            twin.tick_params(axis="y", colors="C1")
        axes[0].set_title("continuous (blue) and sampled (orange)", fontsize=9)
        fig.tight_layout()
        err_png = save(fig, "camera_error.png")
        r = a.rotation_margin_deg
        sections.append(
            "## Camera-model error\n\nRotation error theta~ about the optical axis: the "
            f"continuous idealisation is stable up to {r['continuous']:.1f} deg (the classical "
            "result, 90 deg, assumes ideal velocity tracking), the loop sampled at "
            f"{1e3 * timing.T_v:g} ms up to {r['sampled']:.1f} deg. A scale or depth error "
            "multiplies the loop gain; it is lost only when the effective gain passes the "
            f"sampled limit.\n\n![camera error]({err_png})")

    system = continuous_lti(a.composed)
    t = np.linspace(0, max(2.0, 6.0 / nominal), 400)
    response = control.step_response(system, T=t)
    fig = Figure(figsize=(6.5, 3.8))
    ax = fig.subplots()
    for i in range(min(system.ninputs, 2)):
        ax.plot(response.time, response.outputs[i, i], label=f"axis {i} to a unit target step")
    ax.plot(t, 1 - np.exp(-nominal * t), "k:", label=f"1 - exp(-{nominal:.3g} t)")
    ax.set(xlabel="t (s)", ylabel="feature (px)",
           title="Step response of the continuous idealisation (python-control)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    step_png = save(fig, "step_response.png")
    wn, zeta, _ = a.damping
    frequencies = ", ".join(f"{w:.3g}" for w in sorted(set(np.round(wn, 6))))
    sections.append(
        "## Classical view (python-control)\n\n"
        f"Continuous poles: natural frequencies {frequencies} rad/s, smallest damping ratio "
        f"{np.min(zeta):.3g}. Loop broken at the vision input, "
        "loop at a time: " + "; ".join(
            f"axis {m.axis}: gain margin {m.gain_margin:.3g}, phase margin "
            f"{m.phase_margin_deg:.1f} deg" for m in a.margins)
        + f".\n\n![step response]({step_png})")

    report = out_dir / "report.md"
    with atomic_output(report, "w") as handle:
        handle.write("\n\n".join(sections) + "\n")
    paths.append(str(report))
    return paths
