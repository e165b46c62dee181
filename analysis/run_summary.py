"""Summary figures of an image-based run: the error, the torques, how well it tracks.

Feature errors are measured on the true image position of the tip (the analytic
projection of the simulated arm, ``feature_true``), not on the held feature the
controller saw: a held feature is up to T_v old, and its staleness is not tracking error.
The figures are taken at every control instant (``RunLog.control``), whatever the log
period.
"""

import numpy as np

from vservo.diagrams.runner import RunLog

__all__ = ["image_summary", "feature_error", "tail_rms", "tail_window", "TAIL_S"]

TAIL_S = 3.0
"""The RMS error is taken over the last this many seconds of a run."""


def feature_error(signals: dict) -> np.ndarray:
    """E = [u_d - u, v_d - v] at every sample of ``signals`` (Kelly eq. 7), true feature (px)."""
    return signals["target"][:, :2] - signals["feature_true"]


def tail_window(time, tail_s: float = TAIL_S) -> list[float]:
    """[start, end] of the last ``tail_s`` seconds of ``time`` (s): the whole of a shorter run."""
    return [float(max(time[0], time[-1] - tail_s)), float(time[-1])]


def tail_rms(error, time, tail_s: float = TAIL_S) -> float:
    """RMS of ``error`` (per sample) over the last ``tail_s`` seconds of ``time``."""
    tail = time >= tail_window(time, tail_s)[0]
    return float(np.sqrt(np.mean(np.asarray(error)[tail] ** 2)))


def image_summary(log: RunLog, torque_limits) -> dict:
    """Return the run's figures of merit (the numbers of ``vservo run --json``).

    ``rms_feature_error_px`` is taken over ``rms_window_s``, the last :data:`TAIL_S` s
    (the whole run when it is shorter, its transient included);
    ``max_abs_torque_Nm`` is of the torque the robot applied; a run that logged nothing
    (it diverged at once) has None for every figure.

    Parameters
    ----------
    log : RunLog
        The run.
    torque_limits : array-like
        Actuator limits (N m), for the saturated fraction.

    """
    s = log.control
    if len(s["time"]) == 0:
        return {"duration_s": log.duration_s, "initial_feature_px": None,
                "final_feature_error_px": None, "rms_feature_error_px": None,
                "rms_window_s": None, "max_abs_torque_Nm": None, "torque_saturated_fraction": None,
                "wall_time_s": log.wall_time_s, "realtime_factor": None}
    e = np.linalg.norm(feature_error(s), axis=1)
    commanded = np.abs(s["torque_commanded"])
    saturated = np.any(commanded > np.asarray(torque_limits) * (1 - 1e-9), axis=1)
    return {
        "duration_s": log.duration_s,
        "initial_feature_px": s["feature"][0],
        "final_feature_error_px": float(e[-1]),
        "rms_feature_error_px": tail_rms(e, s["time"]),
        "rms_window_s": tail_window(s["time"]),
        "max_abs_torque_Nm": np.max(np.abs(s["torque"]), axis=0),
        "torque_saturated_fraction": float(np.mean(saturated)),
        "wall_time_s": log.wall_time_s,
        "realtime_factor": log.realtime_factor if log.duration_s > 0 else None,
    }
