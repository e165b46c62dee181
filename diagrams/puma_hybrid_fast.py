"""The fast form of CH's hybrid run (steps 2-4): the PUMA and one block for the controller.

:func:`MakeFastHybridDiagram` builds the simulated PUMA (a MultibodyPlant), Drake's
RandomSource for the pixel noise when there is any, and
:class:`~vservo.systems.hybrid_fast_loop.HybridFastLoop`, which does at each control
instant what the reference diagram's blocks do (:func:`vservo.diagrams.puma_hybrid.
MakeHybridDiagram`). :func:`hybrid_fast_refusal` says when it cannot stand in.
"""

from pydrake.common import RandomDistribution
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import RandomSource

from vservo.diagrams.handle import ServoDiagram
from vservo.diagrams.puma import ch_law, puma_controller_model
from vservo.diagrams.scenario_types import PumaHybridScenario
from vservo.diagrams.scene import (
    AddScene,
    camera_imaging,
    initial_positions,
    noise_seed,
    robot_parameters,
    true_robot_model,
)
from vservo.diagrams.servo_loop import connect_fast_loop, encoder_counts
from vservo.systems.ch_projection import ch_parameters_from_camera
from vservo.systems.hybrid_fast_loop import HybridFastLoop, HybridLoopPlan
from vservo.systems.phase_switch import phase_step

__all__ = ["hybrid_fast_refusal", "hybrid_loop_plan", "MakeFastHybridDiagram"]


def hybrid_fast_refusal(scenario: PumaHybridScenario, camera: str, sampling: str) -> str | None:
    """Why the fast form cannot run this hybrid loop, or None when it can."""
    if camera != "analytic":
        return "the fast form of the hybrid loop has the analytic camera only"
    if sampling != "multirate":
        return "the fast form is of the multirate loop"
    f = scenario.faults
    if (f.encoder_noise_rad > 0 or f.occlusions or f.dropped_frame_rate > 0
            or f.garbage_frames or f.latency_jitter_steps > 0):
        return "the fast form of the hybrid loop has no faults"
    return None


def hybrid_loop_plan(scenario: PumaHybridScenario, task) -> HybridLoopPlan:
    """The constants of the fast form of a scenario's hybrid run for ``task``."""
    hybrid, timing, gains = scenario.hybrid, scenario.timing, scenario.inner_loop
    return HybridLoopPlan(
        T_c=timing.T_c, steps_per_image=timing.steps_per_image, latency=timing.latency_steps,
        law=ch_law(scenario, task, puma_controller_model(scenario)),
        truth=true_robot_model(scenario),
        camera=ch_parameters_from_camera(scenario.camera), imaging=camera_imaging(scenario),
        image_size=(scenario.camera.width, scenario.camera.height),
        noise_px=scenario.camera.feature_noise_px, counts=encoder_counts(scenario),
        Kp=tuple(gains.Kp), Kv=tuple(gains.Kv), timeout=scenario.faults.feature_timeout_s,
        reference=(tuple(hybrid.target_px), hybrid.distance_m, hybrid.ray_travel_m,
                   task.t_ray, hybrid.ray_duration_s),
        plan=task.plan.trajectory.derivative(1), phase=phase_step(task.t_close, task.t_end))


def MakeFastHybridDiagram(scenario: PumaHybridScenario, task, *, meshcat=None) -> ServoDiagram:
    """The fast form of a ``puma-hybrid`` scenario's steps 2-4 (analytic camera, multirate).

    It exports ``plant_state``, ``controller_state`` (the block's state),
    ``torque_commanded`` and ``torque`` (the plant's applied torque); the handle's
    ``derive`` turns their logs into the reference diagram's columns.
    """
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario, rendered=False, meshcat=meshcat)
    plant = scene.plant
    plant.SetDefaultPositions(initial_positions(scenario))
    plan = hybrid_loop_plan(scenario, task)
    loop = builder.AddSystem(HybridFastLoop(plan))
    loop.set_name("hybrid_fast_loop")
    if loop.noise_input is not None:
        draws = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, 2,
                                               scenario.timing.T_v))
        draws.set_name("feature_noise")
        builder.Connect(draws.get_output_port(), loop.noise_input)
    connect_fast_loop(builder, plant, loop)
    diagram = builder.Build()
    diagram.set_name(scenario.name or "puma-hybrid")
    return ServoDiagram(
        diagram=diagram, scenario=scenario, camera="analytic", sampling="multirate",
        discretisation="held-velocity", plant=plant, scene_graph=scene.scene_graph,
        params=robot_parameters(scenario), form="fast", fast_loop=loop,
        derive=loop.log_columns, visualizer=scene.visualizer,
        plan=task.plan, task=task, random_seed=noise_seed(scenario))
