"""The fast form of Kelly's multirate loop: everything the controller does, in one block.

The reference diagram has one block per element of the loop -- target, camera, vision
hold, latency, encoders, the outer law, the command guard, the inner loop with its
integral -- and in pydrake a simulated step costs mostly the number of Python blocks
that run in it. This block does the same work at each control instant, calling the
elements' own equation functions in the same order and with the same sampling rule
(every hold samples the values from before the instant; the integral adds the velocity
error of the period just ended; the torque is computed from the fresh samples):

* the target (:class:`~vservo.systems.target.TargetTrajectory`);
* the image of the marker: the arm's tip (Kelly eq. 2) projected by the true camera
  (CH eq. 8), seen or not (:func:`~vservo.systems.analytic_camera.in_view`), held as
  :func:`~vservo.systems.vision_hold.hold_update` does, with the fault plan -- or, with
  the rendered camera, the render measured as the feature extractor does
  (:func:`~vservo.systems.feature_extractor.track_marker`, double only);
* the image's arrival (:func:`~vservo.systems.image_arrival.arrives_now`);
* the outer law (:func:`~vservo.systems.kelly_outer_loop.kelly_outer_law`) and the
  guard (:func:`~vservo.systems.command_guard.guarded_command`);
* the integral (Kelly eq. 9) and the torque (Kelly eq. 8,
  :func:`~vservo.systems.inner_loop.velocity_loop_torque`) with the controller's M, C, g
  in closed form (:func:`~vservo.systems.planar_dynamics.dynamics_terms`).

The equations are called in their scalar form, with ``math`` for floats (several times
faster than numpy on 2 x 2 arrays) and ``pydrake.math`` for AutoDiffXd.

Its discrete state is the reference diagram's (the integral, the encoders, the vision
hold, the latency and the held target or image-time samples) followed by the command
computed from it after each instant (the desired [qdot_d, qddot_d] and the torque), so
that no Python runs between two instants: the torque and the state reach the plant and
the logger through Drake's state output ports. The command is a function of the rest of
the state, so the lifted map of this block is the reference's on that state (the
command's own directions have eigenvalue 0; see :func:`reference_lifted_map`).
"""

import dataclasses as dc
import math

import numpy as np
import pydrake.math as drake_math
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem
from pydrake.systems.sensors import ImageRgba8U

from vservo.systems.analytic_camera import in_view
from vservo.systems.ch_projection import CHParameters, ch_project
from vservo.systems.command_guard import guarded_command
from vservo.systems.faults import FaultPlan
from vservo.systems.feature_extractor import (
    DiscSearch,
    camera_image,
    search_window,
    track_marker,
)
from vservo.systems.image_arrival import arrives_now, control_step
from vservo.systems.inner_loop import velocity_loop_torque
from vservo.systems.kelly_outer_loop import kelly_outer_law
from vservo.systems.planar_dynamics import dynamics_terms
from vservo.systems.planar_kinematics import jacobian_dot_terms, jacobian_terms, tip_terms
from vservo.systems.robots import PlanarArmParameters
from vservo.systems.scalars import documented_template, to_float
from vservo.systems.target import TargetTrajectory
from vservo.systems.vision_hold import first_hold, hold_update, image_seen

__all__ = ["KellyLoopPlan", "LAYOUT", "HELD", "KellyFastLoop", "KellyFastLoop_"]

LAYOUT = {"z": slice(0, 2), "encoders": slice(2, 6), "vision": slice(6, 10),
          "latency": slice(10, 12), "target": slice(12, 18), "image_state": slice(18, 22),
          "image_target": slice(22, 28), "desired": slice(28, 32), "torque": slice(32, 34)}
"""Where each value sits in the block's discrete state: the holds (up to 28), then the
command computed from them."""

HELD = 28
"""Size of the held part of the state (the reference diagram's state)."""


@dc.dataclass(frozen=True)
class KellyLoopPlan:
    """Everything the fast loop needs, fixed when it is built."""

    T_c: float
    """Control period (s)."""
    steps_per_image: int
    """T_v / T_c."""
    latency: int
    """Latency L (control periods)."""
    held_velocity: bool
    """The outer discretisation: held-velocity (True) or held-feature."""
    S: tuple
    """The controller's camera scale matrix (Kelly eq. 5), ((S11, S12), (S21, S22))."""
    controller: PlanarArmParameters
    """The controller's model of the arm (kinematics, M, C, g)."""
    truth: PlanarArmParameters
    """The simulated arm (what the camera sees)."""
    camera: CHParameters
    """The true camera (CH eq. 8)."""
    image_size: tuple
    """(width, height) of the image (px)."""
    marker_offset: float
    """z of the marker's face (m)."""
    K: tuple
    """Outer gain, diagonal."""
    Gamma: tuple
    """Slope of the tanh law, diagonal."""
    law: str
    """``tanh`` or ``linear``."""
    Kp: tuple
    """Inner-loop integral gain, diagonal."""
    Kv: tuple
    """Inner-loop velocity gain, diagonal."""
    target: TargetTrajectory
    """The desired feature and its derivatives as functions of time."""
    faults: FaultPlan
    """Images to lose or spoil, and the latency jitter."""
    timeout: float
    """Time without a feature after which the arm is stopped (s)."""
    search: DiscSearch | None = None
    """The rendered camera: what the extractor takes for the marker (None: analytic)."""
    initial_feature: tuple = (0.0, 0.0)
    """The rendered camera: the feature held before the first image is measured (px)."""


def _times(S, A):
    """The 2 x 2 product S A in scalars."""
    return ((S[0][0] * A[0][0] + S[0][1] * A[1][0], S[0][0] * A[0][1] + S[0][1] * A[1][1]),
            (S[1][0] * A[0][0] + S[1][1] * A[1][0], S[1][0] * A[0][1] + S[1][1] * A[1][1]))


def _values(vector) -> list:
    """A state or input vector as a list of scalars (floats, or AutoDiffXd)."""
    return vector.tolist()


@TemplateSystem.define("KellyFastLoop_")
def KellyFastLoop_(T):
    """Scalar-generic fast loop; see :class:`KellyFastLoop`."""

    class Impl(LeafSystem_[T]):
        """Kelly's whole controller at each control instant (the fast form of the loop).

        .. pydrake_system::

            name: KellyFastLoop
            input_ports:
            - plant_state
            - color_image (rendered camera only)
            output_ports:
            - torque
            - controller_state

        ``plant_state`` is the simulated arm's [q, qdot]; ``torque`` the inner loop's
        command; ``controller_state`` the block's whole state (``LAYOUT``), from which
        :meth:`log_columns` makes the reference diagram's logged signals.
        """

        def _construct(self, plan: KellyLoopPlan, converter=None):
            """Build the loop of ``plan`` (a :class:`KellyLoopPlan`)."""
            LeafSystem_[T].__init__(self, converter)
            self.plan = plan
            self._m = math if T is float else drake_math
            self._T_v = plan.T_c * plan.steps_per_image
            self._unused = ([] if plan.latency else [LAYOUT["latency"]]) + (
                [LAYOUT["target"]] if plan.held_velocity
                else [LAYOUT["image_state"], LAYOUT["image_target"]])
            self.state_input = self.DeclareVectorInputPort("plant_state", 4)
            self.image_input = None
            if plan.search is not None:
                self.image_input = self.DeclareAbstractInputPort(
                    "color_image", AbstractValue.Make(ImageRgba8U()))
                self._window = search_window(plan.search)
            self._held = self.DeclareDiscreteState(BasicVector_[T](np.zeros(HELD + 4)))
            self._torque = self.DeclareDiscreteState(BasicVector_[T](np.zeros(2)))
            self.DeclarePeriodicDiscreteUpdateEvent(plan.T_c, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._start)
            self.torque_output = self.DeclareStateOutputPort("torque", self._torque)
            self.state_output = self.DeclareStateOutputPort("controller_state", self._held)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.plan, converter=converter)

        def set_z(self, context, z) -> None:
            """Set the inner loop's integral z (prime the block afterwards)."""
            held = context.get_discrete_state(self._held).CopyToVector()
            held[LAYOUT["z"]] = z
            context.SetDiscreteState(self._held, held)

        # -- the elements, in order ------------------------------------------------
        def _image(self, x):
            """The marker's world point, its true image and whether it is seen."""
            p = self.plan
            tip = tip_terms(x[0], x[1], p.truth.links[0].length, p.truth.links[1].length,
                            self._m)
            point = np.array([tip[0], tip[1], p.marker_offset + 0.0 * tip[0]])
            feature = ch_project(point, p.camera)
            return point, feature, in_view(point, feature, p.camera, p.image_size)

        def _law_feature(self, held):
            return held[10:12] if self.plan.latency else held[6:8]

        def _command_from(self, held):
            """[qdot_d, qddot_d, tau]: the law, the guard and the torque from held values."""
            p, m = self.plan, self._m
            state = held[18:22] if p.held_velocity else held[2:6]
            target = held[22:28] if p.held_velocity else held[12:18]
            l1, l2 = p.controller.links[0].length, p.controller.links[1].length
            JA = jacobian_terms(state[0], state[1], l1, l2, m)
            JAdot = jacobian_dot_terms(state[0], state[1], state[2], state[3], l1, l2, m)
            qdot_d, qddot_d = kelly_outer_law(_times(p.S, JA), _times(p.S, JAdot), target,
                                              self._law_feature(held), state[2:4], p.K,
                                              p.Gamma, p.law, m)
            age = self._T_v * to_float(held[9])
            desired = guarded_command([*qdot_d, *qddot_d], age, p.timeout, p.held_velocity)
            enc = held[2:6]
            M, Cqdot, g = dynamics_terms(enc[0], enc[1], enc[2], enc[3], p.controller, m)
            tau = velocity_loop_torque(M, Cqdot, g, desired[2:], [desired[0] - enc[2],
                                                                 desired[1] - enc[3]],
                                       held[0:2], p.Kp, p.Kv)
            return [*desired, *tau]

        # -- events and outputs ------------------------------------------------------
        def _vision(self, context, held, x, t, first: bool) -> list:
            """The vision hold after an image: [u, v, visible, images missed]."""
            p = self.plan
            if p.search is not None:
                last = [*p.initial_feature, 0.0, 0.0] if first else held[6:10]
                image = camera_image(self.image_input.Eval(context).data, t, self._T_v,
                                     p.faults)
                return track_marker(image, last, p.search, self._window)
            point, feature, seen = self._image(x)
            seen = image_seen(seen, feature, p.faults, t, self._T_v)
            return first_hold(feature, seen) if first else hold_update(held[6:10], feature,
                                                                       seen)

        def _sampled(self, context, held, x, t, step, first: bool):
            """The holds after the instant t = step T_c (from the values before it)."""
            p = self.plan
            new = list(held)
            offset = step % p.steps_per_image
            new[2:6] = x
            if offset == 0:
                new[6:10] = self._vision(context, held, x, t, first)
            arrival = first or arrives_now(step, p.steps_per_image, p.latency, p.faults)
            if p.latency and arrival:
                new[10:12] = (new if first else held)[6:8]
            target = p.target(t)
            if p.held_velocity:
                if arrival:
                    new[18:22] = x
                    new[22:28] = target
            else:
                new[12:18] = target
            for unused in self._unused:     # kept at 0: no spurious eigenvalue 1 in Phi
                new[unused] = [0.0 * x[0]] * (unused.stop - unused.start)
            return new

        def _store(self, discrete_state, new) -> None:
            """The holds, and the command computed from them after the instant."""
            command = self._command_from(new)
            discrete_state.set_value(self._held, [*new[:HELD], *command[:4]])
            discrete_state.set_value(self._torque, command[4:6])

        def _update(self, context, discrete_state):
            t = to_float(context.get_time())
            held = _values(context.get_discrete_state(self._held).CopyToVector())
            new = self._sampled(context, held, _values(self.state_input.Eval(context)), t,
                                control_step(t, self.plan.T_c), first=False)
            T_c = self.plan.T_c
            new[0] = held[0] + T_c * (held[28] - held[4])                       # Kelly eq. 9
            new[1] = held[1] + T_c * (held[29] - held[5])
            self._store(discrete_state, new)

        def _start(self, context, discrete_state):
            """Prime the holds as if at rest before t = 0 (the reference's priming)."""
            held = _values(context.get_discrete_state(self._held).CopyToVector())
            x = _values(self.state_input.Eval(context))
            new = self._sampled(context, held, x, to_float(context.get_time()), 0, first=True)
            new[0:2] = held[0:2]
            self._store(discrete_state, new)

        def log_columns(self, raw: dict) -> dict:
            """The reference diagram's logged signals from this form's logged ports.

            Parameters
            ----------
            raw : dict
                ``time``, ``plant_state``, ``controller_state`` (this block's state),
                ``torque_commanded`` and ``torque`` (the plant's applied torque) as logged.

            """
            p, held = self.plan, raw["controller_state"]
            feature = held[:, 10:12] if p.latency else held[:, 6:8]
            out = {"time": raw["time"], "plant_state": raw["plant_state"], "feature": feature,
                   "visible": held[:, 8:9], "feature_age": self._T_v * held[:, 9:10],
                   "torque_commanded": raw["torque_commanded"], "torque": raw["torque"],
                   "desired": held[:, 28:32]}
            out.update(self.derived(raw["time"], raw["plant_state"]))
            return out

        def derived(self, time, plant_state) -> dict:
            """``feature_true``, ``tool_position`` and ``target`` at logged samples.

            Parameters
            ----------
            time : (N,) array
                Sample times (s).
            plant_state : (N, 4) array
                The logged [q, qdot].

            """
            p = self.plan
            x, y = tip_terms(plant_state[:, 0], plant_state[:, 1], p.truth.links[0].length,
                             p.truth.links[1].length, np)
            point = np.column_stack([x, y, np.full_like(x, p.marker_offset)])
            target = np.array([p.target(t) for t in time]).reshape(len(time), 6)
            return {"feature_true": ch_project(point, p.camera).T.reshape(-1, 2),
                    "tool_position": point, "target": target}

    return Impl


KellyFastLoop = documented_template(KellyFastLoop_[None])
"""The fast loop in double; ``KellyFastLoop_[T]`` for other scalar types."""
