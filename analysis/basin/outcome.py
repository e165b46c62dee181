"""How a start of a basin ended: its outcome, the figures behind it, and its cause.

A start's run is read at every control instant (the runner's control log): the run's
health first (:mod:`vservo.diagrams.health`), then whether the true image error stayed
within ``simulation.basin.tolerance_px`` (and, for CH's loop, the measured depth error
within ``tolerance_m``) from ``simulation.basin.settle_s`` to the end -- or, when
``simulation.basin.hold_s`` is set, for ``hold_s`` seconds after ``settle_s``: the start
converged at the instant it had held that long (:func:`held_at`), and is judged (its
health and every figure) on its run up to that instant, whatever the run did afterwards.

A start's run may stop as soon as its outcome is decided (:class:`EarlyStop`, the
runner's ``stop_when``; :data:`STOP_RULES`): when it has held (``hold_s``); when, in
the continuous loop of the paper's arm with exact models, its state lies in the
certified sublevel set of :mod:`~vservo.analysis.basin.certificate` so deep that the
image error bound there is within the tolerance (a run there cannot leave it, cannot
lose the marker, saturate or diverge: converged under today's definition); or when it
has lost the marker for more than the health's fraction of the whole run and stands
still, blind, held by the command guard (marker lost). A run that diverges, turns
singular or fails stops there in any case (:mod:`vservo.diagrams.health`: those are
its final statuses; ``marker_lost`` and ``saturated`` are fractions of the whole run,
and the torque limits are never fatal). Its row is the one the whole run gives (its
fractions of marker lost and saturation too: the rule knows the rest of the run), but
for ``stopped_at_s``, ``stop_rule``, ``simulated_s`` and, for a start stopped as
certified or marker lost, the figures of the part of the run it did not simulate:
``final_error_px`` (still within the tolerance, or, the arm standing still, within
1e-6 px of the whole run's), ``max_error_px``, ``peak_torque_ratio``, ``peak_torque_Nm``
and ``min_abs_sin_q2`` (those of the part simulated).
"""

import dataclasses as dc
import math

import numpy as np

from vservo.diagrams.health import verdict
from vservo.diagrams.resolve import resolve

__all__ = ["classify", "cause", "ran_row", "not_run", "held_at", "within_tolerance",
           "EarlyStop", "stop_rules", "certified_set", "STOP_RULES", "CAUSES", "COLUMNS",
           "FIGURES", "start_columns", "padded", "instants", "NEAR_SINGULAR", "REST_SPEED"]

NEAR_SINGULAR = 0.05
"""|sin q2| below which a diverged run of the planar arm counts as stopped by its singularity
(the stretched-out arm; |det J_A| = l1 l2 |sin q2|)."""

FIGURES = ("outcome", "cause", "status", "stop_reason", "settled", "settle_time_s",
           "final_error_px", "max_error_px", "final_depth_error_m", "initial_torque_ratio",
           "peak_torque_ratio", "peak_torque_Nm", "saturated_fraction", "marker_lost_fraction",
           "min_abs_sin_q2", "simulated_s", "stopped_at_s", "stop_rule", "error", "form_note")
"""How a start ended: the columns of every row of a basin after its start (``form_note``:
how its run ran -- an ensemble's, or one at a time and why)."""

COLUMNS = ("q1_deg", "q2_deg", *FIGURES)
"""The columns every row of a basin of a two-joint arm (and of CH's offsets) has (None
where a start has no value), besides its values, ``sample_id``, ``seed`` and
``sample_wall_time_s``: a Parquet table takes its columns from its first row. An arm of
n joints has :func:`start_columns` in place of q1_deg, q2_deg."""


def start_columns(joints: int, over: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(leading, trailing): the columns of a Kelly start of an arm of ``joints`` joints.

    Leading: its q(0), one column per joint (``q1_deg`` ... ``qn_deg``; the arm placed,
    for an image start); trailing, over ``velocity``: its qdot(0) likewise (the two
    varied are the start's values, which come first when they are these columns).
    """
    positions = tuple(f"q{k}_deg" for k in range(1, joints + 1))
    rates = tuple(f"qdot{k}_deg" for k in range(1, joints + 1)) if over == "velocity" else ()
    return positions, rates


def padded(row: dict, joints: int, over: str) -> dict:
    """``row`` with every column of a basin's row (None where it has no value).

    The start's columns (:func:`start_columns`) and :data:`FIGURES` lead, as
    :data:`COLUMNS` does for two joints; a velocity start's rates not among its values
    follow the row's own columns.
    """
    leading, trailing = start_columns(joints, over)
    out = {**dict.fromkeys((*leading, *FIGURES)), **row}
    return {**out, **{name: None for name in trailing if name not in out}}


def classify(log, scenario) -> dict:
    """A start's outcome and figures from its run's log (every control instant).

    ``outside_image`` when the first image lacks the marker; else the run's unhealthy
    status (``diverged``, ``singular``, ``marker_lost``, ``saturated``, ``failed``); else
    ``converged`` when the start settled (:func:`_errors`), ``not_converged`` otherwise.
    With ``simulation.basin.hold_s`` a start that held the tolerance that long is judged
    on its run up to the instant it had (:func:`held_at`). The fractions of marker lost
    and of saturation are of the whole run, also for a run stopped early by a rule that
    knows the rest of it (:func:`_whole_run`).
    """
    c = log.control
    t = c["time"]
    if not len(t):
        return {"outcome": log.status, "status": log.status, "stop_reason": log.stop_reason,
                "settled": False, "simulated_s": float(log.duration_s)}
    limits = np.asarray(resolve(scenario).params.torque_limits, float)
    status, stop_reason, health = log.status, log.stop_reason, log.health
    held = held_at(c, scenario.simulation.basin)
    if held is not None:
        c = {name: value[:held + 1] for name, value in c.items()}
        stop_reason = None
        status, health = verdict(scenario, limits, c, stop_reason)
    settled, settle_time, figures = _errors(log, c, scenario, held is not None)
    torque = np.abs(c["torque_commanded"])
    if c["visible"][0, 0] < 0.5:
        outcome = "outside_image"
    elif status == "ok":
        outcome = "converged" if settled else "not_converged"
    else:
        outcome = status
    planar = c["plant_state"].shape[1] == 4
    return {
        "outcome": outcome, "status": status, "stop_reason": stop_reason,
        "settled": settled, "settle_time_s": settle_time, **figures,
        "initial_torque_ratio": float(np.max(torque[0] / limits)),
        "peak_torque_ratio": float(np.max(torque / limits)),
        "peak_torque_Nm": np.max(torque, axis=0).tolist(),
        **_whole_run(log, c, scenario, limits, health),
        "min_abs_sin_q2": (float(np.min(np.abs(np.sin(c["plant_state"][:, 1]))))
                           if planar else None),
        "simulated_s": float(log.duration_s), **_stop(log),
    }


def _whole_run(log, c: dict, scenario, limits, health: dict) -> dict:
    """``marker_lost_fraction`` and ``saturated_fraction`` of the whole run.

    Those of ``health`` (of the control log ``c``), but for a run stopped early by a rule
    that knows the rest of its run (:data:`STOP_RULES`): one stopped still, blind
    (``marker_lost``), is at every instant to come as at its last; one in the certified
    set (``certified``) sees the marker and is not clipped at any.
    """
    lost, saturated = health.get("marker_lost_fraction"), health.get("saturated_fraction")
    if log.stop_rule not in ("marker_lost", "certified"):
        return {"marker_lost_fraction": lost, "saturated_fraction": saturated}
    n, whole = len(c["time"]), instants(scenario)
    rest = whole - n if log.stop_rule == "marker_lost" else 0
    last = verdict(scenario, limits, {name: value[-1:] for name, value in c.items()}, None)[1]
    lost = (round(lost * n) + rest * round(last["marker_lost_fraction"])) / whole
    if saturated is not None:
        saturated = (round(saturated * n) + rest * round(last["saturated_fraction"])) / whole
    return {"marker_lost_fraction": lost, "saturated_fraction": saturated}


def instants(scenario) -> int:
    """The control instants of a whole run of ``scenario``: its control log's rows."""
    return math.floor(scenario.simulation.duration / scenario.timing.T_c + 1e-9) + 1


def _stop(log) -> dict:
    """When and why the run stopped before its end (None, None when it did not).

    ``stop_rule`` is the rule that decided it (:data:`STOP_RULES`), or the run's final
    status (``diverged``, ``singular``, ``failed``, ``interrupted``).
    """
    if log.completed:
        return {"stopped_at_s": None, "stop_rule": None}
    return {"stopped_at_s": float(log.duration_s), "stop_rule": log.stop_rule or log.status}


def within_tolerance(control: dict, criteria) -> np.ndarray:
    """At each control instant, whether the start is within ``simulation.basin``'s tolerance.

    The true image error below ``tolerance_px`` and (CH, whose log has ``task``) the
    measured depth error below ``tolerance_m``.
    """
    inside = _image_error(control) < criteria.tolerance_px
    if "task" in control:
        inside &= _depth_error(control) < criteria.tolerance_m
    return inside


def held_at(control: dict, criteria) -> int | None:
    """The control instant at which the start had held the tolerance for ``hold_s``.

    The first instant k at which every instant from some t_j >= ``settle_s`` to t_k =
    t_j + ``hold_s`` was within the tolerance (:func:`within_tolerance`); None when
    ``hold_s`` is unset or the log holds no such instant.
    """
    if criteria.hold_s is None or not len(control["time"]):
        return None
    t = control["time"]
    inside = within_tolerance(control, criteria) & (t >= criteria.settle_s - 1e-9)
    entered = inside & ~np.concatenate([[False], inside[:-1]])
    since = t[np.maximum.accumulate(np.where(entered, np.arange(len(t)), 0))]
    held = np.flatnonzero(inside & (t - since >= criteria.hold_s - 1e-9))
    return int(held[0]) if len(held) else None


def _image_error(control: dict) -> np.ndarray:
    """The true image error at every control instant (px)."""
    return np.linalg.norm(control["target"][:, :2] - control["feature_true"], axis=1)


def _depth_error(control: dict) -> np.ndarray:
    """CH: the measured depth error at every control instant (m)."""
    return np.abs(control["task"][:, 2] - control["target"][:, 2])


def _errors(log, c: dict, scenario, held: bool):
    """(settled, from when, figures): the errors of the control log ``c``, by the basin's.

    Settled: the start held the tolerance (``held``, ``c`` ending when it had), or the
    run reached its end -- or stopped where the certified set proves that it stays within
    the tolerance (``certified``) -- and was within the tolerance
    (:func:`within_tolerance`) at every control instant from ``settle_s`` on. From when:
    the first instant of the stretch within the tolerance that ends the log.
    """
    criteria = scenario.simulation.basin
    t = c["time"]
    image = _image_error(c)
    inside = within_tolerance(c, criteria)
    figures = {"final_error_px": float(image[-1]), "max_error_px": float(np.max(image))}
    if "task" in c:
        figures["final_depth_error_m"] = float(_depth_error(c)[-1])
    late = t >= criteria.settle_s - 1e-9
    proved = log.stop_rule == "certified"
    settled = held or bool((log.completed and late.any() or proved) and np.all(inside[late]))
    outside = np.flatnonzero(~inside)
    settle_time = (float(t[outside[-1] + 1]) if len(outside) else 0.0) if settled else None
    return settled, settle_time, figures


CAUSES = {"converged": None, "outside_image": "image border", "marker_lost": "image border",
           "singular": "singularity", "saturated": "torque limits", "unreachable": "workspace",
           "not_converged": "slow: not settled by simulation.basin.settle_s",
           "failed": "a block failed", "error": "the start could not be run"}


def cause(row: dict, scenario) -> str | None:
    """What stopped a start that did not converge (None for one that did).

    A diverged run is blamed on the singularity when the arm came within
    :data:`NEAR_SINGULAR` of it, on the image border when it lost the marker too often,
    on the torque limits when they clipped too often, on the joint limits when it passed
    them, and is plain ``divergence`` otherwise.
    """
    outcome = row["outcome"]
    if outcome != "diverged":
        return CAUSES[outcome]
    limits = scenario.simulation.health
    if row.get("min_abs_sin_q2") is not None and row["min_abs_sin_q2"] < NEAR_SINGULAR:
        return "singularity"
    if (row.get("marker_lost_fraction") or 0.0) > limits.marker_lost_fraction:
        return "image border"
    if (row.get("saturated_fraction") or 0.0) > limits.saturated_fraction:
        return "torque limits"
    if "past its limits" in (row.get("stop_reason") or ""):
        return "joint limits"
    return "divergence"


def ran_row(log, start, note: str, known: dict | None = None) -> dict:
    """The row of a start that ran (its scenario ``start``), from its log.

    ``known`` (its start's columns), its outcome and figures (:func:`classify`), how it
    ran (``note``, its ``form_note``) and why it did not converge (:func:`cause`).
    """
    row = {**(known or {}), **classify(log, start), "form_note": note}
    row["cause"] = cause(row, start)
    return row


def not_run(outcome: str, error: Exception, known: dict | None = None) -> dict:
    """The row of a start not run (``unreachable``, ``outside_image``): ``known``, why."""
    return {**(known or {}), "outcome": outcome, "cause": CAUSES[outcome],
            "stop_reason": str(error)}


STOP_RULES = {
    "held": "converged: within the tolerance for simulation.basin.hold_s after settle_s",
    "certified": "converged: inside the certified sublevel set of the continuous loop, where "
                 "the image error stays within the tolerance",
    "marker_lost": "marker lost for good: lost for more than the health's fraction of the "
                   "whole run, the arm still and blind, held by the command guard",
}
"""The rules by which a basin's start stops before its end, its outcome decided."""

REST_SPEED = 1e-6
"""The speed (rad/s) below which every joint must stay for a blind arm to count as still."""

REST_WINDOW_S = 0.1
"""How long (s) a blind arm must have been still, blind and held by the guard."""


@dc.dataclass
class EarlyStop:
    """The rules that stop a start of a basin once its outcome is decided.

    Called as the runner's ``stop_when`` (:func:`~vservo.diagrams.runner.simulate`);
    returns the name of the rule (:data:`STOP_RULES`) that decides the run, or None.
    """

    scenario: object
    """The start's scenario (its duration, criteria, health thresholds, faults)."""
    certificate: object = None
    """The certified set of the basin's loop, when it covers the simulated loop
    (:func:`certified_set`)."""

    def __call__(self, handle, context, control) -> str | None:
        """The rule deciding the run at ``context`` (``control()``: its control log so far).

        Each rule looks at the state now first, and at the log only when the state
        allows it to decide.
        """
        criteria = self.scenario.simulation.basin
        if (criteria.hold_s is not None
                and context.get_time() >= criteria.settle_s + criteria.hold_s - 1e-9
                and _inside_now(handle, context, criteria)
                and held_at(control(), criteria) is not None):
            return "held"
        if self.certificate is not None and _certified(self, handle, context, control):
            return "certified"
        if _lost_for_good(self.scenario, handle, context, control):
            return "marker_lost"
        return None


def stop_rules(scenario, start) -> EarlyStop:
    """The early stop of a start (its scenario ``start``) of the basin of ``scenario``.

    With ``simulation.basin.hold_s`` a converged start stops once it has held; without,
    once it is in the certified set, where :func:`certified_set` covers the basin's loop.
    """
    criteria = scenario.simulation.basin
    return EarlyStop(start, certified_set(scenario) if criteria.hold_s is None else None)


def _certified(stop: EarlyStop, handle, context, control) -> bool:
    """Whether the run at ``context`` is converged by the certified set (module docstring).

    Its state (q, qdot and the inner loop's integral z) lies in the set, on the branch of
    configurations the set was proved for, with V so small that the image error is within
    the tolerance wherever V is no larger (V does not grow there); the run was within the
    tolerance from ``settle_s`` so far and is healthy so far (marker seen and torque
    clipped no more than the health allows: the set adds neither).
    """
    certificate, scenario = stop.certificate, stop.scenario
    q, qdot = _arm(handle, context)
    inner = handle.inner_loop
    z = np.asarray(inner.state(handle.context_of(inner, context)), float)
    if not all(i.lo <= value <= i.hi for i, value in zip(certificate.bounds["q"], q,
                                                           strict=True)):
        return False
    value = certificate.value(certificate.loop.reduced(q, qdot, z))
    criteria = scenario.simulation.basin
    if not (value <= certificate.level
            and math.sqrt(value * _error_gain(certificate)) < criteria.tolerance_px):
        return False
    rows = control()
    late = rows["time"] >= criteria.settle_s - 1e-9
    limits = handle.params.torque_limits
    return bool(np.all(within_tolerance(rows, criteria)[late])
                and verdict(scenario, limits, rows, None)[0] == "ok")


def _inside_now(handle, context, criteria) -> bool:
    """Whether the true image error at ``context`` is within the tolerance (px).

    A run that held earlier but is outside now is stopped later, or runs to its end:
    its row is the same.
    """
    now = handle.signals_now(context, ["target", "feature_true"])
    return bool(np.linalg.norm(now["target"][:2] - now["feature_true"])
                < criteria.tolerance_px)


def _arm(handle, context) -> tuple[np.ndarray, np.ndarray]:
    """(q, qdot) of the arm at ``context`` (rad, rad/s)."""
    plant = handle.plant
    plant_context = handle.context_of(plant, context)
    x = (plant.GetPositionsAndVelocities(plant_context) if handle.robot is None
         else plant.GetPositionsAndVelocities(plant_context, handle.robot))
    n = len(x) // 2
    return x[:n], x[n:]


def _error_gain(certificate) -> float:
    """The largest |e|^2 / V on the set's ellipsoids: |e| <= sqrt(V times this)."""
    return float(np.max(np.linalg.eigvalsh(np.linalg.inv(certificate.P)[4:, 4:])))


def _lost_for_good(scenario, handle, context, control) -> bool:
    """Whether the run has lost the marker for good (module docstring).

    Lost at more control instants than the health's fraction of the whole run allows
    (the status can only be ``marker_lost`` or worse), and, for the last
    :data:`REST_WINDOW_S`, blind past the guard's timeout with every joint slower than
    :data:`REST_SPEED`, no fault able to show the marker again (no dropped images,
    occlusion or garbage image to come, no feature noise): the loop stands still, out of
    view, and stays so, so that nothing worse can come. The log is read only when the
    arm is still and blind now.
    """
    timeout = scenario.faults.feature_timeout_s
    if not (np.all(np.abs(_arm(handle, context)[1]) <= REST_SPEED)
            and handle.signal("feature_age", context)[0] > timeout):
        return False
    rows = control()
    t = rows["time"]
    lost = rows["visible"][:, 0] < 0.5
    limit = scenario.simulation.health.marker_lost_fraction * instants(scenario)
    if not (len(t) and lost.sum() > limit):
        return False
    window = t >= t[-1] - REST_WINDOW_S - 1e-9
    n = rows["plant_state"].shape[1] // 2
    still = np.abs(rows["plant_state"][window, n:]) <= REST_SPEED
    blind = rows["feature_age"][window, 0] > timeout
    return bool(t[-1] - t[0] >= REST_WINDOW_S and np.all(lost[window]) and np.all(blind)
                and np.all(still) and not _can_show_again(scenario, t[-1] - REST_WINDOW_S))


def _can_show_again(scenario, since: float) -> bool:
    """Whether a fault could hide the marker in view, or show it, after ``since`` (s)."""
    faults = scenario.faults
    return bool(faults.dropped_frame_rate or scenario.camera.feature_noise_px
                or any(end >= since for _, end in faults.occlusions)
                or any(frame.time_s >= since for frame in faults.garbage_frames))


_CERTIFIED: dict = {}
"""The certified sets of the basins' loops this process has met, by scenario value."""


def certified_set(scenario):
    """The certified set of the basin's loop, when it covers the simulated runs; else None.

    The certificate (:func:`~vservo.analysis.basin.certificate.certify`, once per loop and
    process) is of the continuous loop with exact models, analytic camera and a static
    target, without faults or feature noise; it covers the simulated loop when the
    scenario is that loop and the set proves more than the health needs: a level above
    0, its configurations inside the joint limits (and their margin), its joint speeds
    below the health's bound, and the target with the tolerance about it inside the
    image (the marker seen wherever the error is within the tolerance).
    """
    key = repr(scenario)   # every value of the scenario
    if key not in _CERTIFIED:
        _CERTIFIED[key] = _covering_certificate(scenario)
    return _CERTIFIED[key]


def _covering_certificate(scenario):
    """:func:`certified_set`, computed."""
    from vservo.analysis.basin.certificate import certify

    s, faults = scenario.simulation, scenario.faults
    if (s.sampling != "continuous" or s.camera != "analytic" or scenario.kind != "kelly"
            or scenario.target.kind != "static" or scenario.camera.feature_noise_px
            or faults.occlusions or faults.dropped_frame_rate or faults.latency_jitter_steps
            or faults.encoder_noise_rad or faults.garbage_frames):
        return None
    try:
        certificate = certify(scenario)
    except ValueError:   # not the paper's arm, or not exact models: no certificate
        return None
    if not (certificate.level > 0 and _within_health(certificate, scenario)):
        return None
    return certificate


def _within_health(certificate, scenario) -> bool:
    """Whether no state of the certified set is unhealthy (:func:`certified_set`)."""
    from vservo.analysis.basin.interval import INTERVAL_MATH, Interval

    health, criteria, camera = scenario.simulation.health, scenario.simulation.basin, \
        scenario.camera
    bounds, loop = certificate.bounds, certificate.loop
    lower, upper = resolve(scenario).params.joint_limits
    margin = math.radians(health.joint_limit_margin_deg)
    inside_limits = all(lo - margin <= i.lo and i.hi <= hi + margin
                        for i, lo, hi in zip(bounds["q"], lower, upper, strict=True))
    box = [Interval(-x, x) for x in bounds["e_max_px"]]
    qdot_d, _ = loop.law(bounds["q"], box, [0.0, 0.0], INTERVAL_MATH)
    slow = all((qdot_d[i] - Interval(-w, w)).magnitude < health.max_joint_speed
               for i, w in enumerate(bounds["w_max"]))
    u, v = loop.target
    r = criteria.tolerance_px
    seen = (-0.5 <= u - r and u + r <= camera.width - 0.5 and -0.5 <= v - r
            and v + r <= camera.height - 0.5)
    return bool(inside_limits and slow and seen and r < health.max_feature_error_px)
