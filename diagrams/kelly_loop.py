"""Kelly's two-loop visual servo as a list of elements (Kelly Fig. 1, §3).

    target --> outer law (eq. 11-15) --qdot_d, qddot_d--> guard --> inner loop (eq. 8-9)
    --tau--> robot --> camera --> vision hold (--> latency) --> outer law

Multirate: the encoders are sampled every T_c, the image every T_v, with the latency in
whole control periods; the outer law is discretised ``held-feature`` (it runs every T_c
on the held image, the encoders and a held target) or ``held-velocity`` (on the state
and target sampled when the image arrives; its qddot_d zeroed by the guard).
Continuous: no holds, a continuous integral -- the idealisation of Kelly eq. 13.

:func:`kelly_loop` returns the :class:`~vservo.systems.loop.Loop` both forms are built
from (:mod:`vservo.diagrams.loop_builder`).
"""

from vservo.diagrams.scene import (
    camera_imaging,
    fault_plan,
    marker_search,
    projection_at_start,
    robot_parameters,
    true_robot_model,
)
from vservo.systems.analytic_camera import camera_element
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.command_guard import guard_element
from vservo.systems.encoders import encoder_element
from vservo.systems.feature_extractor import extractor_element
from vservo.systems.image_arrival import image_arrival_element
from vservo.systems.inner_loop import inner_loop_element
from vservo.systems.loop import Loop
from vservo.systems.noise import noise_element
from vservo.systems.vision_hold import vision_hold_element
from vservo.systems.vision_sampling import sample_hold_element

__all__ = ["kelly_loop", "LOG_COLUMNS"]

LOG_COLUMNS = ("plant_state", "feature", "feature_true", "visible", "feature_age",
               "torque_commanded", "torque", "tool_position", "target", "desired")
"""The signals a Kelly loop exports (the columns of its log)."""


def kelly_loop(setting, *, law, target, sampling: str, camera: str = "analytic",
               camera_model=None, extractor=None) -> Loop:
    """The elements of a ``kelly`` scenario's loop and their wiring.

    Parameters
    ----------
    setting : LoopSetting
        The scenario, its discretisation and the controller's model.
    law : Element
        The outer law (inputs ``feature``, ``state``, ``target``; output ``desired``).
    target : Element or None
        The target (output ``target``); None: the loop's input ``target``, the caller's.
    sampling : {"multirate", "continuous"}
        The real loop, or its continuous idealisation.
    camera : {"analytic", "rendered"}
        The analytic projection, or the rendered image (the loop input ``color_image``)
        measured by ``extractor``.
    camera_model, extractor : Element, optional
        A user's analytic camera (input ``state``, outputs ``feature`` and, optionally,
        ``visible``) or feature extractor (input ``color_image``, outputs ``feature``,
        ``visible``, ``feature_age``); vservo's by default.

    The loop's inputs: ``target`` (the caller's, when ``target`` is None), ``color_image``
    (rendered), ``feature_noise`` (standard normal draws at T_v, with
    ``camera.feature_noise_px``), ``encoder_noise`` (at T_c, with
    ``faults.encoder_noise_rad``), ``no_feature_age`` (the continuous loop's zero).

    """
    scenario = setting.scenario
    timing, faults = scenario.timing, fault_plan(scenario)
    params = robot_parameters(scenario)
    n = setting.model.n
    truth = camera_element(true_robot_model(scenario), params.tool_frame,
                           ch_parameters_from_camera(scenario.camera),
                           (scenario.camera.width, scenario.camera.height),
                           camera_imaging(scenario), name="analytic_camera")
    multirate = sampling == "multirate"
    if camera == "rendered" and not multirate:
        raise ValueError("a rendered camera takes images at the vision period: use "
                         "--sampling multirate, or --camera analytic for the continuous loop")
    held_velocity = setting.discretisation == "held-velocity"
    inner = inner_loop_element(setting.model, scenario.inner_loop.Kp, scenario.inner_loop.Kv,
                               timing.T_c, continuous=not multirate)
    guard = guard_element(2 * n, scenario.faults.feature_timeout_s, held_velocity)
    elements, inputs = [truth], {}
    if target is None:   # the caller's own target, a loop input
        inputs["target"], goal = 6, "input.target"
    else:
        elements.insert(0, target)
        goal = "target.target"
    wires = {"analytic_camera.state": "plant.state"}
    measured, seen = "analytic_camera.feature", "analytic_camera.visible"
    if camera_model is not None:
        elements.append(camera_model)
        wires[f"{camera_model.name}.state"] = "plant.state"
        measured = f"{camera_model.name}.feature"
        if any(p.name == "visible" for p in camera_model.outputs):
            seen = f"{camera_model.name}.visible"
    if not multirate:
        _refuse_sampled_only(scenario)
        feature, visible, state_source = measured, seen, "plant.state"
        law_state, law_target, age = "plant.state", goal, "input.no_feature_age"
        inputs["no_feature_age"] = 1
    else:
        sigma = scenario.faults.encoder_noise_rad
        elements.append(encoder_element(n, noise_sd=sigma))
        wires["encoders.state"] = "plant.state"
        if sigma > 0:
            wires["encoders.noise"] = "input.encoder_noise"
            inputs["encoder_noise"] = 2 * n
        if camera == "rendered":
            vision = extractor or extractor_element(
                timing.T_c, timing.steps_per_image, marker_search(scenario),
                projection_at_start(scenario), faults)
            elements.append(vision)
            wires[f"{vision.name}.color_image"] = "input.color_image"
            inputs["color_image"] = vision.input("color_image")
        else:
            vision = vision_hold_element(timing.T_c, timing.steps_per_image, faults)
            elements.append(vision)
            wires["vision_hold.visible"] = seen
        sampled = f"{vision.name}.feature"
        if scenario.camera.feature_noise_px > 0:
            sigma = scenario.camera.feature_noise_px
            elements.append(noise_element("feature", [sigma, sigma], name="feature_noise"))
            wires.update({"feature_noise.feature": sampled if camera == "rendered" else measured,
                          "feature_noise.draws": "input.feature_noise"})
            inputs["feature_noise"] = 2
            if camera == "rendered":
                sampled = "feature_noise.feature"
        if camera != "rendered":
            wires["vision_hold.feature"] = ("feature_noise.feature"
                                            if "feature_noise.draws" in wires else measured)
        feature, visible = sampled, f"{vision.name}.visible"
        age, state_source = f"{vision.name}.feature_age", "encoders.state"
        if timing.latency_steps:
            elements.append(image_arrival_element(
                {"feature": 2}, steps_per_image=timing.steps_per_image,
                latency_steps=timing.latency_steps, faults=faults, name="vision_latency"))
            wires["vision_latency.feature"] = feature
            feature = "vision_latency.feature"
        if held_velocity:
            elements.append(image_arrival_element(
                {"state": 2 * n, "target": 6}, steps_per_image=timing.steps_per_image,
                latency_steps=timing.latency_steps, faults=faults, name="image_time"))
            wires.update({"image_time.state": "plant.state", "image_time.target": goal})
            law_state, law_target = "image_time.state", "image_time.target"
        else:
            elements.append(sample_hold_element("target", 6, name="target_hold"))
            wires["target_hold.target"] = goal
            law_state, law_target = "encoders.state", "target_hold.target"
    elements += [law, guard, inner]
    wires.update({f"{law.name}.feature": feature, f"{law.name}.state": law_state,
                  f"{law.name}.target": law_target, "command_guard.desired": f"{law.name}.desired",
                  "command_guard.feature_age": age, "inner_loop.state": state_source,
                  "inner_loop.desired": "command_guard.desired"})
    exports = {"plant_state": "plant.state", "feature": feature,
               "feature_true": "analytic_camera.feature", "visible": visible,
               "feature_age": age, "torque_commanded": "inner_loop.torque",
               "torque": "plant.net_actuation", "tool_position": "analytic_camera.position",
               "target": goal, "desired": "command_guard.desired"}
    if any(p.name == "limited" for p in law.outputs):   # the general law says when it limits
        exports["command_limited"] = f"{law.name}.limited"
    return Loop(elements, wires, actuation="inner_loop.torque", exports=exports,
                plant={"state": 2 * n, "net_actuation": n}, inputs=inputs, T_c=timing.T_c)


def _refuse_sampled_only(scenario) -> None:
    """Raise ValueError for a continuous loop asked for what only sampling has."""
    if scenario.camera.feature_noise_px > 0:
        raise ValueError("camera.feature_noise_px is a draw per image: the continuous loop "
                         "has no images (use the multirate loop, or set it to 0)")
    if scenario.faults.encoder_noise_rad > 0:
        raise ValueError("encoder noise is of sampled encoders: the continuous loop reads "
                         "exact angles (use the multirate loop)")
