"""Recording the calibration data of CH §3 while the robot dwells at its waypoints.

At every vision sample that falls in the settled part of a dwell, the recorder adds the
tool centre's position P_m -- forward kinematics of the measured joints in the
controller's model, as CH's system knows it -- and the measured image coordinates
(I_m, J_m) to the running sums of that waypoint; :func:`recorded_points` averages each
waypoint's samples for the solver of CH eq. 9-12.

It is a loop element (:func:`recorder_element`) on the control clock: it samples one
control period after each image reaches the controller (the image of k T_v, arrived at
k T_v + L T_c, and the encoders read then), from the values before that instant.
"""

import numpy as np

from vservo.systems.element import Element, Kernel, Port
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import to_float

__all__ = ["recorder_element", "recorded_points"]


class _RecorderKernel(Kernel):
    def __init__(self, model: RobotModel, frame: str, windows, T_c: float, steps: int,
                 first: int):
        self.models = (model,)
        self.frame, self.windows, self.n = frame, windows, model.n
        self.T_c, self.steps, self.first = T_c, steps, first

    def _waypoint(self, t: float) -> int:
        for k, (start, end) in enumerate(self.windows):
            if start <= t <= end:
                return k
        return -1

    def samples(self, step):
        return (step >= self.first and (step - self.first) % self.steps == 0
                and self._waypoint(step * self.T_c) >= 0)

    def update(self, instant, x, u, scratch):
        feature, visible, state = u
        if not self.samples(instant.step) or to_float(visible[0]) <= 0.5:
            return x
        k = self._waypoint(instant.t)
        P = self.models[0].position(state[: self.n], self.frame, context=scratch[0])
        sums = list(x)
        for j, value in enumerate([*P, feature[0], feature[1], 1.0]):
            sums[6 * k + j] = sums[6 * k + j] + value
        return sums

    def output(self, instant, x, u, scratch):
        return []    # read from its state when the run ends (:func:`recorded_points`)


def recorder_element(model: RobotModel, frame: str, windows, *, T_c: float,
                     steps_per_image: int, latency_steps: int,
                     name: str = "calibration_recorder") -> Element:
    """The recorder as a loop element: the sums of (P_m, I_m, J_m) per waypoint.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot (forward kinematics of P_m).
    frame : str
        The tool frame whose centre is the marker.
    windows : sequence of (start, end)
        Per waypoint, the time window in which samples count (s).
    T_c : float
        The control period (s).
    steps_per_image, latency_steps : int
        T_v / T_c, and the latency L: it samples at (L + 1 + k T_v / T_c) T_c.
    name : str
        The element's name.

    Its inputs are ``feature`` (the measured [I, J], px), ``visible`` (1 when the marker
    was found) and ``state`` (the measured [q, qdot]); its state, per waypoint, the sums
    of x, y, z, I, J and the number of samples.

    """
    windows = tuple((float(start), float(end)) for start, end in windows)
    labels = tuple(f"{k}.{what}" for k in range(len(windows))
                   for what in ("x", "y", "z", "I", "J", "count"))
    return Element(name, inputs=(Port("feature", 2), Port("visible", 1),
                                 Port("state", 2 * model.n)),
                   state=labels,
                   kernel=lambda T: _RecorderKernel(model.ToScalarType(T), frame, windows,
                                                    T_c, steps_per_image, latency_steps + 1),
                   doc="the calibration data (P_m, I_m, J_m), summed per dwell (CH §3)")


def recorded_points(sums) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean P_m (N, 3), mean [I_m, J_m] (N, 2) and sample counts (N,) per waypoint.

    ``sums`` is the recorder's state (:func:`recorder_element`).

    Raises
    ------
    ValueError
        If no image of the marker was recorded at some waypoint.

    """
    sums = np.asarray(sums, dtype=float).reshape(-1, 6)
    counts = sums[:, 5]
    if np.any(counts == 0):
        missing = [int(k) + 1 for k in np.flatnonzero(counts == 0)]
        raise ValueError(f"no image of the marker was recorded at waypoint(s) {missing}")
    means = sums[:, :5] / counts[:, None]
    return means[:, :3], means[:, 3:5], counts
