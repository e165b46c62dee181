"""Kelly's design claim tested: the tanh law's basin against the linear law's (§3.4).

Kelly §3.4 prefers the tanh law (eq. 14) to the linear one (eq. 11) because the linear law
"produces large desired velocity when the image feature error is large", saturating the
actuators. At the same small-error gain K Gamma (so that both loops have the same
linearisation) and with the torque limits on, each law's image-plane basin is simulated
at the scenario's vision period and at one period above and below; per case: the basin's
area (converged, healthy), the area of the starts that settled whatever their health,
the largest disc, what bounds it, and the peak torques along the starts.
"""

import numpy as np

from vservo.analysis.basin.starts import run_basin, summarise, with_law
from vservo.diagrams.scenario import apply_overrides

__all__ = ["compare_laws", "claim_note", "case_file"]


def case_file(law: str, period: float) -> str:
    """The name of the rows of one case of :func:`compare_laws` (resumed by name)."""
    return f"{law}-Tv{1000 * period:g}ms.parquet"


def compare_laws(scenario, spec, folder, *, periods=None, workers=None, scheduler=None,
                 progress: bool = False) -> list[dict]:
    """One row per (vision period, law): the basin in numbers (rows in ``folder``).

    Raises
    ------
    KeyboardInterrupt
        When a case's run was interrupted (Ctrl-C): its rows, and those of the cases
        before it, stay in ``folder`` to be resumed; the cases after it are not run.

    """
    T_v = scenario.timing.T_v
    T_c = scenario.timing.T_c
    periods = periods or [max(T_c, round(T_v / 2 / T_c) * T_c), T_v, 2 * T_v]
    out = []
    for period in periods:
        for law in ("tanh", "linear"):
            case = apply_overrides(with_law(scenario, law), [f"timing.T_v={period!r}"])
            result = run_basin(case, spec, folder / case_file(law, period),
                               scenario_ref=scenario.name, workers=workers,
                               scheduler=scheduler, progress=progress)
            if result.interrupted:
                raise KeyboardInterrupt
            summary = summarise(result.rows, case, spec)
            peaks = [r["peak_torque_Nm"] for r in result.rows if r.get("peak_torque_Nm")]
            out.append({"law": law, "T_v": period, "area": summary["area"],
                        "settled_area": summary["settled_area"],
                        "largest_disc": summary["largest_disc"]["radius"],
                        "boundary_causes": summary["boundary_causes"],
                        "peak_torque_Nm": (np.max(peaks, axis=0).tolist() if peaks else None)})
    return out


def claim_note(rows: list[dict]) -> list[str]:
    """Per vision period: which law's basin is larger, by how much, and why."""
    lines = []
    for period in sorted({r["T_v"] for r in rows}):
        tanh = next(r for r in rows if r["T_v"] == period and r["law"] == "tanh")
        linear = next(r for r in rows if r["T_v"] == period and r["law"] == "linear")
        if not tanh["area"]:
            verdict = ("not tested: neither law has a basin" if not linear["area"] else
                       "fails here: only the linear law has a basin")
            areas = f"tanh basin empty, linear {linear['area']:.4g} px^2"
        else:
            verdict = ("holds: the linear law's basin is not larger" if linear["area"] <=
                       tanh["area"] else "fails here: the linear law's basin is larger")
            areas = f"linear/tanh basin area {linear['area'] / tanh['area']:.3f}"
        lines.append(f"T_v = {1000 * period:g} ms: {areas} ({verdict}); linear law "
                     f"bounded by {linear['boundary_causes']}, tanh by "
                     f"{tanh['boundary_causes']}; peak torques linear "
                     f"{linear['peak_torque_Nm']}, tanh {tanh['peak_torque_Nm']} N m")
    return lines
