"""Recorded runs of the stock diagrams, and the check that today's code reproduces them.

``data/recorded_runs.json`` holds, for a few short runs and lifted maps, every logged
signal at ``SAMPLES`` evenly spaced log samples (first and last included) and the whole
of Phi, as exact decimal text, with the SHA-256 of every whole signal and of Phi (as
float64, -0.0 counted as 0.0). It was recorded with vservo a9de43a (before the typed
handle) and re-recorded where a change of the model was meant (see ``recorded_with``).

The check compares within ``TOLERANCE`` (relative to each signal's largest recorded
magnitude, at least 1) on every machine: the last bits of a run depend on the
processor's vector instructions (FMA, AVX-512) as much as on Drake's release, so two
machines of one kind may differ by 1e-13 px. Bit-identity is reported (``bitwise``),
never required.
"""

import dataclasses as dc
import hashlib
import json
from importlib.metadata import version
from pathlib import Path

import numpy as np

from vservo.analysis.stability import sampled_analysis, setup
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.puma_hybrid import RunHybrid
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import load_scenario

RECORDED = Path(__file__).parent / "data" / "recorded_runs.json"

TOLERANCE = 1e-9
"""Largest difference from the record, relative to the signal's largest magnitude
(at least 1: px, rad, m, N m), and to the spectral radius. Phi is compared in the
record's order of its state labels (a diagram may list its blocks in another order)."""

SAMPLES = 21
"""Log samples of every signal kept in the record."""

KELLY_RUNS = {
    "kelly-circle/held-feature": ["simulation.camera=analytic", "simulation.duration=1.0"],
    "kelly-circle/held-velocity-L2": ["simulation.camera=analytic", "simulation.duration=1.0",
                                      "controller.outer_loop=held-velocity",
                                      "timing.latency_steps=2"],
    "kelly-circle/continuous": ["simulation.camera=analytic", "simulation.duration=0.5",
                                "simulation.sampling=continuous"],
}
"""The recorded Kelly runs: overrides of kelly-circle."""

RECORDED_PUMA = [
    "camera.distortion=[]", "camera.feature_noise_px=0", "camera.centroid_bias=false",
    "kinematic_error.dh_length_sd_m=0", "kinematic_error.dh_angle_sd_deg=0",
    "kinematic_error.encoder_count_scale=0",
    "kinematic_error.joint_offsets_deg=[0.3, -0.25, 0.3, 0.4, -0.3, 0.2]",
    "kinematic_error.joint_origin_offsets_m=[[0, 0, 0], [0, 0, 0], [0.002, 0, 0], "
    "[0, -0.002, 0], [0, 0, 0], [0, 0, 0]]",
    "hybrid.calibration_error.rotation_deg=[0.12, -0.1, 0.3]",
    "hybrid.calibration_error.translation_m=[0.002, -0.001, 0.01]"]
"""puma-hybrid as it was recorded: the controller's deliberate kinematic and calibration
errors, none of the physical causes that are its defaults today."""

LIFTED = (("kelly-static", []),
          ("kelly-static", ["controller.outer_loop=held-velocity", "timing.latency_steps=3"]),
          ("puma-hybrid", RECORDED_PUMA))
"""The recorded lifted maps."""


@dc.dataclass
class Comparison:
    """How today's runs compare with the record."""

    problems: list[str]
    """Every signal or map beyond the tolerance (empty: reproduced)."""
    bitwise: bool
    """Whether every signal and map is bit for bit the record's."""
    largest: float
    """The largest relative difference seen."""


def _digest(values) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(values, float) + 0.0).tobytes()
                          ).hexdigest()


def _sample_rows(length: int) -> np.ndarray:
    """The log rows kept in the record: SAMPLES evenly spaced, first and last included."""
    return np.unique(np.linspace(0, length - 1, min(SAMPLES, length)).round().astype(int))


def _runs() -> dict:
    """Today's runs and lifted maps of the recorded cases: {case: (signals | sampled)}."""
    out = {name: simulate(MakeKellyDiagram(load_scenario("kelly-circle", overrides),
                                           form="reference")).signals
           for name, overrides in KELLY_RUNS.items()}
    run = RunHybrid(load_scenario("puma-hybrid", ["simulation.camera=analytic",
                                                  "simulation.form=reference",
                                                  *RECORDED_PUMA]))
    out["puma-hybrid"] = run.log.signals
    out["puma-hybrid calibration"] = run.calibration.log.signals
    for scenario, overrides in LIFTED:
        name = "" if overrides is RECORDED_PUMA else "+".join(overrides)
        out[f"rho/{scenario}/{name}"] = sampled_analysis(
            setup(load_scenario(scenario, overrides)), differences=False)
    return out


def as_record(runs: dict) -> dict:
    """The record of runs (as :func:`_runs` gives them): samples, Phi, digests."""
    cases = {}
    for key, value in runs.items():
        if key.startswith("rho/"):
            cases[key] = {"spectral_radius": float(value.spectral_radius),
                          "Phi": np.asarray(value.lifted.Phi, float).tolist(),
                          "Phi_digest": _digest(value.lifted.Phi),
                          "labels": list(value.lifted.labels)}
            continue
        rows = _sample_rows(len(value["time"]))
        cases[key] = {"length": len(value["time"]), "rows": rows.tolist(),
                      "digest": {k: _digest(v) for k, v in value.items()},
                      "samples": {k: np.asarray(v, float)[rows].tolist()
                                  for k, v in value.items()}}
    return cases


def record(made_by: str) -> None:
    """Write today's runs as the record (``--record``)."""
    RECORDED.write_text(json.dumps({"drake": version("drake"), "recorded_with": made_by,
                                    "cases": as_record(_runs())}, separators=(",", ":")))


def _relative(today, recorded) -> float:
    """Largest difference of two arrays relative to the record's magnitude (at least 1)."""
    today, recorded = np.asarray(today, float), np.asarray(recorded, float)
    if today.shape != recorded.shape:
        return float("inf")
    if not np.all(np.isfinite(today)):
        return float("inf")
    scale = max(1.0, float(np.max(np.abs(recorded), initial=0.0)))
    return float(np.max(np.abs(today - recorded), initial=0.0)) / scale


def compare(runs: dict, cases: dict) -> Comparison:
    """Compare today's runs with the recorded ``cases``, within ``TOLERANCE``."""
    problems, bitwise, largest = [], True, 0.0

    def check(name: str, today, recorded) -> None:
        nonlocal largest
        difference = _relative(today, recorded)
        largest = max(largest, difference)
        if not difference <= TOLERANCE:
            problems.append(f"{name} differs from the record by {difference:.3g} "
                            f"(relative; tolerance {TOLERANCE:g})")

    for key, value in runs.items():
        recorded = cases[key]
        if key.startswith("rho/"):
            labels = list(value.lifted.labels)
            if sorted(labels) != sorted(recorded["labels"]):
                problems.append(f"{key}: the state labels differ")
                continue
            order = [labels.index(label) for label in recorded["labels"]]
            Phi = np.asarray(value.lifted.Phi)[np.ix_(order, order)]  # the record's order
            bitwise &= labels == recorded["labels"] and \
                _digest(value.lifted.Phi) == recorded["Phi_digest"]
            check(f"{key} Phi", Phi, recorded["Phi"])
            check(f"{key} spectral radius", value.spectral_radius,
                  recorded["spectral_radius"])
            continue
        if len(value["time"]) != recorded["length"]:
            problems.append(f"{key}: {len(value['time'])} log samples, the record has "
                            f"{recorded['length']}")
            continue
        rows = np.asarray(recorded["rows"])
        for signal, samples in recorded["samples"].items():
            bitwise &= _digest(value[signal]) == recorded["digest"][signal]
            check(f"{key}: {signal}", np.asarray(value[signal], float)[rows], samples)
    return Comparison(problems=problems, bitwise=bitwise and not problems, largest=largest)


def check_against_recorded() -> Comparison:
    """Raise AssertionError naming every signal that does not reproduce its record."""
    comparison = compare(_runs(), json.loads(RECORDED.read_text())["cases"])
    assert not comparison.problems, "; ".join(comparison.problems)
    return comparison


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--record"]:
        record(" ".join(sys.argv[2:]) or "vservo")
