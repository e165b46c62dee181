"""A scenario's loop as a Drake diagram, in either form: the scene, the loop, the handle.

:func:`MakeLoopDiagram` puts the scenario's robot (and camera) into a builder
(:func:`~vservo.diagrams.scene.AddScene`), gives the loop its inputs -- the rendered
image through the lens, the noise draws, the continuous loop's zero feature age -- and
adds the loop (:class:`~vservo.systems.loop.Loop`) in the asked form
(:mod:`vservo.diagrams.loop_builder`): the reference diagram, one block per element, or
the fused block. A loop the fused form cannot run is built as the reference, and the
handle's ``form_note`` says why (:meth:`~vservo.systems.loop.Loop.fused_refusal`).
"""

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from vservo.diagrams.handle import FusedRole, ServoDiagram
from vservo.diagrams.loop_builder import (
    AddFusedLoop,
    AddReferenceLoop,
    fused_raw_ports,
    loop_columns,
    reference_port,
)
from vservo.diagrams.scene import AddScene, initial_positions, lens_image, robot_parameters
from vservo.systems.loop import Loop
from vservo.systems.noise import AddDraws

__all__ = ["MakeLoopDiagram", "FORMS"]

FORMS = ("reference", "fast")
"""The forms of a loop: one block per element, or the whole loop in one fused block."""


def MakeLoopDiagram(scenario, loop: Loop, *, form: str, camera: str, sampling: str,
                    discretisation: str, name: str, meshcat=None, record_images: bool = False,
                    **handle) -> ServoDiagram:
    """The diagram of ``loop`` closed on the scenario's robot, and its handle.

    Parameters
    ----------
    scenario : Scenario
        The (validated) scenario: its robot, camera and timing.
    loop : Loop
        The loop's elements and wiring (its inputs among ``color_image``,
        ``feature_noise``, ``calibration_noise``, ``encoder_noise``, ``no_feature_age``:
        standard normal draws at T_v, T_v and T_c).
    form : {"reference", "fast"}
        One block per element, or the fused block (the reference stands in, and says
        why, when the fused form cannot run the loop).
    camera, sampling, discretisation : str
        What the handle reports (``rendered`` renders the scene's camera).
    name : str
        The diagram's name when the scenario has none.
    meshcat, record_images :
        Show the scene in Meshcat; keep the rendered images (for the camera's video).
    **handle
        Further fields of the :class:`ServoDiagram` (``plan``, ``task``,
        ``random_seed``).

    """
    if form not in FORMS:
        raise ValueError(f"form must be 'reference' or 'fast', got '{form}'")
    note = "reference form: asked for"
    if form == "fast":
        why = loop.fused_refusal()
        form, note = ("fast", "fast form: the loop in one fused block") if why is None else \
            ("reference", f"reference form: {why}")
    builder = DiagramBuilder()
    scene = AddScene(builder, scenario, rendered=camera == "rendered", meshcat=meshcat,
                     record_images=record_images)
    plant = scene.plant
    plant.SetDefaultPositions(initial_positions(scenario))
    robot = {"state": plant.get_state_output_port(),
             "net_actuation": plant.get_net_actuation_output_port()}
    inputs = _loop_inputs(builder, loop, scenario, scene)
    actuation = plant.get_actuation_input_port()
    if form == "fast":
        block = AddFusedLoop(builder, loop, plant=robot, inputs=inputs, actuation=actuation)
        for port_name, port in fused_raw_ports(loop, block, robot, inputs).items():
            builder.ExportOutput(port, port_name)
        blocks = {e.name: FusedRole(e, block) for e in loop.elements}
    else:
        block = None
        blocks = AddReferenceLoop(builder, loop, plant=robot, inputs=inputs,
                                  actuation=actuation)
        for column, source in loop.exports.items():
            builder.ExportOutput(reference_port(blocks, source, robot, inputs), column)
    diagram = builder.Build()
    diagram.set_name(scenario.name or name)
    return ServoDiagram(
        diagram=diagram, scenario=scenario, camera=camera, sampling=sampling,
        discretisation=discretisation, plant=plant, scene_graph=scene.scene_graph,
        params=robot_parameters(scenario), blocks=blocks, loop=loop, sensor=scene.sensor,
        form=form, form_note=note, fast_loop=block,
        derive=None if block is None else (
            lambda raw, names=None: loop_columns(loop, raw, names)),
        visualizer=scene.visualizer, image_recorder=scene.recorder, renderer=scene.renderer,
        **handle)


def _loop_inputs(builder, loop: Loop, scenario, scene) -> dict:
    """The sources of the loop's inputs: the rendered image, the noise draws, a zero."""
    timing, inputs = scenario.timing, {}
    if "color_image" in loop.inputs:
        inputs["color_image"] = lens_image(builder, scenario, scene.sensor)
    for name, period, source in (("feature_noise", timing.T_v, "pixel_draws"),
                                 ("calibration_noise", timing.T_v, "calibration_draws"),
                                 ("encoder_noise", timing.T_c, "encoder_draws")):
        if name in loop.inputs:
            inputs[name] = AddDraws(builder, loop.inputs[name], period, name=source)
    if "no_feature_age" in loop.inputs:
        zero = builder.AddSystem(ConstantVectorSource([0.0]))
        zero.set_name("no_feature_age")
        inputs["no_feature_age"] = zero.get_output_port()
    return inputs
