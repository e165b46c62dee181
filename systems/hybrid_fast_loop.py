"""The fast form of CH's hybrid loop (steps 2-4): everything the controller does, in one block.

The reference diagram of the hybrid run has one block per element: the joint plan and
its hold, the phase and its hold, the phase switch, the ray reference, the analytic
camera, the pixel noise, the vision hold, the latency, the image-time holds, CH's law,
the command guard, the encoders and the inner loop. In pydrake a simulated step costs
mostly the number of Python blocks that run in it, so this block does the same work at
each control instant, calling the elements' own functions in the same order and with
the same sampling rule (every hold samples the values from before the instant; the
integral adds the velocity error of the period just ended; the torque is computed from
the fresh samples):

* the encoders (:func:`~vservo.systems.encoders.quantise`, positions only);
* the image of the marker through the real camera
  (:func:`~vservo.systems.analytic_camera.marker_pose`,
  :func:`~vservo.systems.analytic_camera.marker_feature`), plus the pixel noise drawn by
  Drake's RandomSource (an input, as in the reference), held as
  :func:`~vservo.systems.vision_hold.hold_update` does;
* the image's arrival (:func:`~vservo.systems.image_arrival.arrives_now`) with the
  state and the ray reference (:func:`~vservo.systems.ray_reference.ray_reference`)
  sampled with it;
* the phase and the joint plan as their holds sample them;
* CH's law (:func:`~vservo.systems.hybrid_control.hybrid_command`, once per arriving
  image) and the guard (:func:`~vservo.systems.command_guard.guarded_command`);
* the integral (Kelly eq. 9) and the torque (Kelly eq. 8,
  :func:`~vservo.systems.inner_loop.velocity_loop_torque`) with the controller's M, C, g.

Its discrete state is the reference diagram's holds followed by the law's output and
the command computed from them after each instant, so that no Python runs between two
instants. It converts to AutoDiffXd like the elements it calls (without pixel noise:
Drake's RandomSource is double only); the hybrid analysis uses the reference diagram.
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from vservo.systems.analytic_camera import in_view, marker_feature, marker_pose
from vservo.systems.ch_projection import CHParameters
from vservo.systems.command_guard import guarded_command
from vservo.systems.encoders import quantise
from vservo.systems.faults import NO_FAULTS
from vservo.systems.hybrid_control import HybridLaw, hybrid_command, measured_task
from vservo.systems.image_arrival import arrives_now, control_step
from vservo.systems.imaging import Imaging
from vservo.systems.inner_loop import velocity_loop_torque
from vservo.systems.ray_reference import ray_reference
from vservo.systems.robot_model import RobotModel
from vservo.systems.scalars import documented_template, to_float
from vservo.systems.vision_hold import first_hold, hold_update, image_seen

__all__ = ["HybridLoopPlan", "HybridFastLoop", "HybridFastLoop_"]


@dc.dataclass(frozen=True)
class HybridLoopPlan:
    """Everything the fast hybrid loop needs, fixed when it is built."""

    T_c: float
    """Control period (s)."""
    steps_per_image: int
    """T_v / T_c."""
    latency: int
    """Latency L (control periods)."""
    law: HybridLaw
    """CH's law: the controller's model, its calibration, the gains."""
    truth: RobotModel
    """The simulated robot (what the camera sees)."""
    camera: CHParameters
    """The true camera (CH eq. 8)."""
    imaging: Imaging | None
    """The real camera's silhouette and lens, or None for CH eq. 8."""
    image_size: tuple
    """(width, height) of the image (px)."""
    noise_px: float
    """Standard deviation of the pixel noise (px); 0 for none."""
    counts: np.ndarray | None
    """Encoder count size per joint (rad), or None for exact encoders."""
    Kp: tuple
    """Inner-loop integral gain, diagonal."""
    Kv: tuple
    """Inner-loop velocity gain, diagonal."""
    timeout: float
    """Time without a feature after which the arm is stopped (s)."""
    reference: tuple
    """The ray reference's (target_px, d0, travel, t0, duration)."""
    plan: object
    """The joint plan's velocity trajectory [qdot] (a PiecewisePolynomial)."""
    phase: object
    """The phase step (a PiecewisePolynomial: 0 open loop, 1 closed)."""


@TemplateSystem.define("HybridFastLoop_")
def HybridFastLoop_(T):
    """Scalar-generic fast hybrid loop; see :class:`HybridFastLoop`."""

    class Impl(LeafSystem_[T]):
        """CH's whole controller at each control instant (the fast form of the hybrid run).

        .. pydrake_system::

            name: HybridFastLoop
            input_ports:
            - plant_state
            - feature_noise (with pixel noise)
            output_ports:
            - torque
            - controller_state

        ``plant_state`` is the simulated robot's [q, qdot]; ``feature_noise`` the standard
        normal draws of the pixel noise (a RandomSource at T_v); ``torque`` the inner loop's
        command; ``controller_state`` the block's whole state (:meth:`layout`), from which
        :meth:`log_columns` makes the reference diagram's logged signals.
        """

        def _construct(self, plan: HybridLoopPlan, converter=None):
            """Build the loop of ``plan`` (a :class:`HybridLoopPlan`)."""
            LeafSystem_[T].__init__(self, converter)
            self.plan = plan
            self._law_model = plan.law.model.ToScalarType(T)
            self._truth = plan.truth.ToScalarType(T)
            n = self._n = plan.law.model.n
            self._T_v = plan.T_c * plan.steps_per_image
            self._acceleration = plan.plan.MakeDerivative()
            self._slices = {}
            start = 0
            for name, size in (("z", n), ("encoders", 2 * n), ("vision", 4), ("latency", 2),
                               ("image_state", 2 * n), ("image_target", 9), ("phase", 1),
                               ("plan", 2 * n), ("law", 2 * n), ("desired", 2 * n)):
                self._slices[name] = slice(start, start + size)
                start += size
            self._law_context = self._law_model.DeclareScratchContext(self)
            self._truth_context = self._truth.DeclareScratchContext(self)
            self.state_input = self.DeclareVectorInputPort("plant_state", 2 * n)
            self.noise_input = (self.DeclareVectorInputPort("feature_noise", 2)
                                if plan.noise_px > 0 else None)
            self._held = self.DeclareDiscreteState(BasicVector_[T](np.zeros(start)))
            self._torque = self.DeclareDiscreteState(BasicVector_[T](np.zeros(n)))
            self.DeclarePeriodicDiscreteUpdateEvent(plan.T_c, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._start)
            self.torque_output = self.DeclareStateOutputPort("torque", self._torque)
            self.state_output = self.DeclareStateOutputPort("controller_state", self._held)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.plan, converter=converter)

        @property
        def layout(self) -> dict:
            """Where each value sits in ``controller_state``: name -> slice."""
            return dict(self._slices)

        def set_z(self, context, z) -> None:
            """Set the inner loop's integral z (prime the block afterwards)."""
            held = context.get_discrete_state(self._held).CopyToVector()
            held[self._slices["z"]] = z
            context.SetDiscreteState(self._held, held)

        # -- the elements, in order ------------------------------------------------------
        def _encoders(self, x):
            n, counts = self._n, self.plan.counts
            q = x[:n] if counts is None else quantise(x[:n], counts)
            return np.concatenate([q, x[n:]])

        def _image(self, context, x, t):
            """The measured feature (noise included) and whether the image shows the marker."""
            p = self.plan
            marker = marker_pose(self._truth, self._truth_context.Eval(context),
                                 p.law.frame, p.imaging, x[: self._n])
            clean = marker_feature(marker, p.camera, p.imaging)
            feature = clean
            if self.noise_input is not None:
                draw = self.noise_input.Eval(context)
                feature = clean + np.array([p.noise_px * draw[0], p.noise_px * draw[1]])
            seen = image_seen(in_view(marker[:3], clean, p.camera, p.image_size), feature,
                              NO_FAULTS, t, self._T_v)
            return feature, seen

        def _plan_at(self, t):
            """The joint plan's hold input at t: [qdot, qddot] (qddot 0 past the plan's end)."""
            velocity = self.plan.plan.value(t).ravel()
            if self.plan.plan.start_time() <= t <= self.plan.plan.end_time():
                return np.concatenate([velocity, self._acceleration.value(t).ravel()])
            return np.concatenate([velocity, np.zeros_like(velocity)])

        def _sampled(self, context, held, x, t, step, first: bool):
            """The holds after the instant t = step T_c (from the values before it)."""
            p, s = self.plan, self._slices
            new = held.copy()
            new[s["encoders"]] = self._encoders(x)
            if first or step % p.steps_per_image == 0:
                feature, seen = self._image(context, x, t)
                new[s["vision"]] = (first_hold(feature, seen) if first
                                    else hold_update(held[s["vision"]], feature, seen))
            arrival = first or arrives_now(step, p.steps_per_image, p.latency, NO_FAULTS)
            if arrival:
                if p.latency:
                    new[s["latency"]] = (new if first else held)[s["vision"]][:2]
                new[s["image_state"]] = x
                new[s["image_target"]] = ray_reference(t, *p.reference)
                new[s["law"]] = hybrid_command(
                    p.law, self._law_model, self._law_context.Eval(context),
                    new[s["image_state"]], new[s["image_target"]], self._law_feature(new))
            new[s["phase"]] = p.phase.value(t)[0, 0]
            new[s["plan"]] = self._plan_at(t)
            age = self._T_v * to_float(new[s["vision"]][3])
            new[s["desired"]] = guarded_command(new[s["law"]], age, p.timeout, True)
            return new

        def _law_feature(self, held):
            s = self._slices
            return held[s["latency"]] if self.plan.latency else held[s["vision"]][:2]

        def _command(self, held):
            """What the inner loop gets: the plan before the switch, the guarded law after."""
            s = self._slices
            return held[s["desired"]] if to_float(held[s["phase"]][0]) > 0.5 else held[s["plan"]]

        def _torque_from(self, context, held):
            p, n = self.plan, self._n
            enc, command = held[self._slices["encoders"]], self._command(held)
            M, Cqdot, g = self._law_model.dynamics(enc[:n], enc[n:],
                                                   context=self._law_context.Eval(context))
            return velocity_loop_torque(M, Cqdot, g, command[n:], command[:n] - enc[n:],
                                        held[self._slices["z"]], p.Kp, p.Kv)

        # -- events --------------------------------------------------------------------
        def _update(self, context, discrete_state):
            t = to_float(context.get_time())
            held = context.get_discrete_state(self._held).CopyToVector()
            x = self.state_input.Eval(context)
            new = self._sampled(context, held, x, t, control_step(t, self.plan.T_c), first=False)
            n, s = self._n, self._slices
            new[s["z"]] = held[s["z"]] + self.plan.T_c * (                        # Kelly eq. 9
                self._command(held)[:n] - held[s["encoders"]][n:])
            discrete_state.set_value(self._held, new)
            discrete_state.set_value(self._torque, self._torque_from(context, new))

        def _start(self, context, discrete_state):
            """Prime the holds as if at rest before t = 0 (the reference's priming)."""
            held = context.get_discrete_state(self._held).CopyToVector()
            new = self._sampled(context, held, self.state_input.Eval(context),
                                to_float(context.get_time()), 0, first=True)
            discrete_state.set_value(self._held, new)
            discrete_state.set_value(self._torque, self._torque_from(context, new))

        # -- the log ---------------------------------------------------------------------
        def log_columns(self, raw: dict) -> dict:
            """The reference diagram's logged signals from this form's logged ports.

            Parameters
            ----------
            raw : dict
                ``time``, ``plant_state``, ``controller_state`` (this block's state),
                ``torque_commanded`` and ``torque`` (the plant's applied torque) as logged.

            """
            p, s, n = self.plan, self._slices, self._n
            held = raw["controller_state"]
            truth_context, law_context = p.truth.context.Clone(), p.law.model.context.Clone()
            markers = np.array([marker_pose(p.truth, truth_context, p.law.frame, p.imaging, x[:n])
                                for x in raw["plant_state"]]).reshape(-1, 6)
            feature_true = np.array([marker_feature(m, p.camera, p.imaging) for m in markers])
            feature = np.array([self._law_feature(h) for h in held]).reshape(-1, 2)
            task = np.array([measured_task(p.law, p.law.model, law_context,
                                           h[s["image_state"]][:n], f)
                             for h, f in zip(held, feature, strict=True)]).reshape(-1, 3)
            target = np.array([ray_reference(t, *p.reference) for t in raw["time"]]).reshape(-1, 9)
            vision = held[:, s["vision"]]
            return {"time": raw["time"], "plant_state": raw["plant_state"], "feature": feature,
                    "feature_true": feature_true.reshape(-1, 2), "visible": vision[:, 2:3],
                    "feature_age": self._T_v * vision[:, 3:4],
                    "torque_commanded": raw["torque_commanded"], "torque": raw["torque"],
                    "tool_position": markers[:, :3], "desired": held[:, s["desired"]],
                    "task": task, "target": target}

    return Impl


HybridFastLoop = documented_template(HybridFastLoop_[None])
"""The fast hybrid loop in double; ``HybridFastLoop_[T]`` for other scalar types."""
