"""A basin's results: its summary with the estimates beside it, the picture and the JSON.

For Kelly's loop over the image plane or the joints the summary carries both estimates
and says which is which: ``certified`` (proved, :mod:`vservo.analysis.basin.certificate`,
of the continuous loop) and ``sampled`` (not proved,
:mod:`vservo.analysis.basin.sampled`, of the multirate loop); each with the radius of
its slice at rest about the target and how many simulated starts inside that slice
converged.
"""

import json
import math

import numpy as np

from vservo.analysis.basin.figure import plot_basin
from vservo.analysis.basin.region import CONVERGED, largest_disc
from vservo.analysis.basin.starts import centre, summarise

__all__ = ["describe", "estimates_of", "basin_section"]


def _ratio(estimate):
    def ratio(row):
        q = np.radians([row["q1_deg"], row["q2_deg"]])
        return estimate.at_rest(q) / estimate.level if estimate.level > 0 else math.inf

    return ratio


def _slice(rows, scenario, spec, ratio) -> dict:
    """The estimate's slice at rest over the starts: its radius, the starts inside."""
    placed = [r for r in rows if r.get("q1_deg") is not None]
    marked = [{**r, "outcome": CONVERGED if ratio(r) <= 1 else "outside"} for r in placed]
    inside = [r for r, m in zip(placed, marked, strict=True) if m["outcome"] == CONVERGED]
    radius = largest_disc(marked, spec.axes, centre(scenario, spec.over))
    return {"radius_at_rest": None if math.isinf(radius) else radius,
            "starts_inside": len(inside),
            "starts_inside_converged": sum(r["outcome"] == CONVERGED for r in inside)}


def estimates_of(rows, scenario, spec, *, solver: str = "clarabel"):
    """[(label, ratio)] for the picture and {name: data} for the JSON, of Kelly's loop."""
    from vservo.analysis.basin.certificate import certify
    from vservo.analysis.basin.sampled import sampled_estimate

    pictures, data = [], {}
    try:
        certificate = certify(scenario, solver=solver)
    except ValueError as e:
        data["certified"] = {"proved": False, "note": f"not applicable: {e}"}
    else:
        ratio = _ratio(certificate)
        b = certificate.bounds
        data["certified"] = {
            "proved": True, "loop": "continuous", "method": certificate.method,
            "solver": certificate.solver, "level": certificate.level,
            "decay_per_s": certificate.decay,
            "e_max_px": None if not b else [float(x) for x in b["e_max_px"]],
            "torque_bound_Nm": None if not b else [t.magnitude for t in b["torque_Nm"]],
            **_slice(rows, scenario, spec, ratio)}
        data["certified"]["summary"] = (f"level {certificate.level:.4g}, |e| <= "
                                        f"{data['certified']['e_max_px']} px on it")
        pictures.append(("certified, continuous loop (proved)", ratio))
    estimate = sampled_estimate(scenario)
    ratio = _ratio(estimate)
    data["sampled"] = {
        "proved": False, "loop": "multirate", "method": estimate.method,
        "level": None if math.isinf(estimate.level) else estimate.level,
        "largest_sampled": estimate.largest_sampled, "samples": estimate.samples,
        "samples_below_level": estimate.inside, "spectral_radius": estimate.spectral_radius,
        **_slice(rows, scenario, spec, ratio)}
    data["sampled"]["summary"] = (
        f"level {data['sampled']['level']}, {estimate.inside} of {estimate.samples} samples "
        "below it, all decreasing" if estimate.spectral_radius < 1 else
        f"none: the lifted map is unstable (spectral radius {estimate.spectral_radius:.4g})")
    pictures.append(("sampled, multirate loop (not proved)", ratio))
    return pictures, data


def describe(rows, scenario, spec, folder, *, estimates: bool, solver: str = "clarabel",
             budget: dict | None = None) -> dict:
    """Write ``basin.png`` (when there are rows) and ``basin.json``; return the summary."""
    from vservo.analysis.basin.hybrid import budget_margin

    summary = summarise(rows, scenario, spec)
    pictures = []
    if estimates and spec.over in ("image", "joints"):
        pictures, summary["estimates"] = estimates_of(rows, scenario, spec, solver=solver)
    miss = None
    if budget is not None and spec.over == "offset":
        summary["budget"] = budget_margin(rows, budget)
        miss = summary["budget"]["largest_open_loop_miss_px"]
    if rows:   # none when Ctrl-C came before the first start ended: no picture
        plot_basin(rows, scenario, spec, folder / "basin.png", estimates=pictures,
                   budget=miss)
    with open(folder / "basin.json", "w") as handle:
        json.dump(summary, handle, indent=2, default=_plain)
    return summary


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON")


def basin_section(scenario, folder, out, n: int):
    """The report's "Basin of attraction" section and the files it wrote into ``folder``.

    The image-plane basin of the scenario's law (a Kelly scenario) on an n x n grid with
    both estimates (``basin.png``), and the tanh/linear comparison at the same K Gamma at
    the scenario's vision period (their rows, ``LAW-TvPERIODms.parquet``, kept in ``out``
    to resume; the scenario's own law's basin is that case's, simulated once). Ctrl-C
    during a basin raises KeyboardInterrupt, its rows kept.
    """
    from vservo.analysis.basin.compare import case_file, claim_note, compare_laws
    from vservo.analysis.basin.starts import BasinSpec, default_spec, run_basin
    from vservo.analysis.reporting.document import Figure, Paragraph, Section, Table

    spec = BasinSpec(over="image", ranges=default_spec(scenario, "image").ranges, n=(n, n))
    own = out / case_file(scenario.controller.law, scenario.timing.T_v)
    result = run_basin(scenario, spec, own, scenario_ref=scenario.name, progress=False)
    if result.interrupted:   # its rows stay in ``out``, to be resumed; no report
        raise KeyboardInterrupt
    rows = result.rows
    summary = describe(rows, scenario, spec, folder, estimates=True)
    laws = compare_laws(scenario, spec, out, periods=[scenario.timing.T_v])
    est = summary["estimates"]
    radius = {k: est[k].get("radius_at_rest") for k in ("certified", "sampled")}
    text = (f"{summary['starts']} starts at rest over the image plane ({n} x {n}): "
            f"{summary['outcomes']}; basin area {summary['area']:.4g} px^2, largest disc about "
            f"the target {summary['largest_disc']['radius']} px (grid "
            f"{summary['largest_disc']['resolution']:.3g} px), bounded by "
            f"{summary['boundary_causes']}. Proved (the continuous loop, sum of squares): "
            f"{est['certified'].get('summary', est['certified'].get('note'))}; its slice at "
            f"rest reaches {radius['certified']} px. Sampled, not proved (the multirate "
            f"loop's lifted map): {est['sampled']['summary']}; its slice at rest reaches "
            f"{radius['sampled']} px.")
    table = Table(("law", "T_v (ms)", "area (px^2)", "settled area (px^2)", "largest disc (px)",
                   "bounded by", "peak torques (N m)"),
                  tuple((r["law"], f"{1000 * r['T_v']:g}", f"{r['area']:.4g}",
                         f"{r['settled_area']:.4g}", str(r["largest_disc"]),
                         str(r["boundary_causes"]), str(r["peak_torque_Nm"])) for r in laws))
    section = Section("Basin of attraction", (
        Paragraph((text,)), Figure("basin over the image plane", "basin.png"), table,
        Paragraph((" ".join(claim_note(laws)),))))
    return section, ["basin.png", "basin.json"]
