"""The two forms of a loop, generated from one element list, agree: element by element at
random states, over whole runs, and in their lifted maps."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

import vservo
from vservo.analysis.lifted import (
    analysis_integrator,
    get_state,
    lifted_map_autodiff,
)
from vservo.analysis.stability import setup
from vservo.diagrams.handle import FusedRole
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.loop_builder import state_embedding
from vservo.diagrams.scenario import load_scenario
from vservo.systems.element import Element, Instant, Kernel, Port
from vservo.systems.loop import Loop

EVERY_CAUSE = ["camera.distortion=[-0.2, 0.05, 0.001, -0.001, 0]", "camera.centroid_bias=true",
               "camera.feature_noise_px=0.3", "faults.encoder_noise_rad=1e-4",
               "timing.latency_steps=2", "faults.dropped_frame_rate=0.1"]
"""Every option of Kelly's loop that changes its elements, at once."""


def both(overrides, duration):
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic", *overrides])
    reference = vservo.simulate(MakeKellyDiagram(scenario, form="reference"), duration)
    fast = vservo.simulate(MakeKellyDiagram(scenario, form="fast"), duration)
    assert reference.completed and fast.completed, (reference.stop_reason, fast.stop_reason)
    return reference, fast


def assert_same_log(reference, fast, tolerance=1e-9):
    assert set(fast.signals) == set(reference.signals)
    for name, value in reference.signals.items():
        np.testing.assert_allclose(fast.signals[name], value, rtol=0, atol=tolerance,
                                   err_msg=name)


class _Probe(Kernel):
    """A stateless element that notes the instants it is computed at."""

    def __init__(self, calls: list):
        self.calls = calls

    def output(self, instant, x, u, scratch):
        self.calls.append(instant.step)
        return [u[0], [2.0 * v for v in u[0]]]


class _EveryFourth(Kernel):
    """A hold that samples its input every fourth control instant."""

    def samples(self, step):
        return step % 4 == 0

    def update(self, instant, x, u, scratch):
        return u[0] if self.samples(instant.step) else x

    def start(self, instant, x, u, scratch):
        return u[0]

    def output(self, instant, x, u, scratch):
        return [x]


def _probed_loop(calls: dict) -> Loop:
    """plant -> probe -> hold (every fourth instant) -> law (two outputs) -> guard."""
    def probe(name):
        return Element(name, inputs=(Port("value", 1),),
                       outputs=(Port("value", 1), Port("double", 1)), direct=frozenset({"value"}),
                       kernel=lambda T: _Probe(calls.setdefault(name, [])))

    hold = Element("hold", inputs=(Port("value", 1),), outputs=(Port("value", 1),),
                   state=("v",), kernel=lambda T: _EveryFourth())
    return Loop([probe("camera"), hold, probe("law"), probe("guard")],
                {"camera.value": "plant.state", "hold.value": "camera.value",
                 "law.value": "hold.value", "guard.value": "law.double"},
                actuation="guard.value", exports={"task": "law.value"}, plant={"state": 1},
                T_c=0.01)


def test_an_element_that_samples_now_and_then_is_computed_only_then():
    """The fused form computes a sparse element's inputs only at its instants, and a law
    reading held values only when they change (its every output kept)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from vservo.diagrams.loop_builder import AddFusedLoop

    calls = {}
    loop = _probed_loop(calls)
    assert {str(s) for s in loop.kept()} == {"law.value", "law.double"}
    builder = DiagramBuilder()
    plant = builder.AddSystem(ConstantVectorSource([3.0]))
    block = AddFusedLoop(builder, loop, plant={"state": plant.get_output_port()})
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.195)       # the instants 0 (start and update), 1, ..., 19
    assert calls["camera"] == [0, 0, 4, 8, 12, 16], "only when the hold samples"
    assert calls["law"] == [0, 0, 4, 8, 12, 16], "only when the held value changes"
    assert len(calls["guard"]) == 1 + 20, "the guard reads the law's kept output"
    assert block.actuation_output.Eval(block.GetMyContextFromRoot(
        simulator.get_context()))[0] == 6.0


def test_fast_and_reference_agree_over_ten_seconds_of_kelly_circle():
    assert_same_log(*both([], 10.0))


@pytest.mark.parametrize("overrides", [
    ["controller.outer_loop=held-velocity", "timing.latency_steps=3",
     "faults.latency_jitter_steps=4", "faults.seed=2"],
    ["controller.law=linear", "controller.K=[4, 4]", "timing.latency_steps=2",
     "faults.occlusions=[[0.4, 1.2]]", "faults.dropped_frame_rate=0.2"],
    EVERY_CAUSE,
], ids=["held-velocity-jitter", "linear-faults", "every-cause"])
def test_fast_and_reference_agree_with_latency_faults_and_every_cause(overrides):
    assert_same_log(*both(overrides, 2.5))


def _random_elements(handle, rng):
    """Put every element of a reference diagram at a random state; return its context."""
    context = handle.CreateDefaultContext()
    x = get_state(context)
    plant = handle.context_of(handle.plant, context)
    q = handle.plant.GetPositions(plant)
    handle.plant.SetPositions(plant, q + rng.uniform(-0.2, 0.2, q.size))
    handle.plant.SetVelocities(plant, rng.uniform(-0.5, 0.5, q.size))
    for element in handle.loop.elements:
        block = handle.blocks[element.name]
        if element.state and element.system is None:
            own = handle.context_of(block, context)
            now = np.asarray(block.state(own))
            block.set_state(own, now + rng.uniform(-0.1, 0.1, now.size) * (1 + abs(now)))
    assert get_state(context).size == x.size
    return context


@pytest.mark.parametrize("overrides", [[], ["controller.outer_loop=held-velocity",
                                            "timing.latency_steps=2"], EVERY_CAUSE[:2]],
                         ids=["held-feature", "held-velocity", "lens"])
def test_each_element_updates_and_outputs_as_its_kernel_at_random_states(overrides):
    """Element by element: the reference block's update and outputs are its kernel's."""
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic", *overrides])
    handle = MakeKellyDiagram(scenario, form="reference")
    rng = np.random.default_rng(7)
    for trial in range(5):
        context = _random_elements(handle, rng)
        context.SetTime(trial * scenario.timing.T_v + (trial % 2) * scenario.timing.T_c)
        t = context.get_time()
        instant = Instant(t=t, step=round(t / scenario.timing.T_c))
        for element in handle.loop.elements:
            block = handle.blocks[element.name]
            own = handle.context_of(block, context)
            kernel = element.kernel(float)
            scratch = [m.context.Clone() for m in kernel.models]
            u = [block.get_input_port(i).Eval(own).tolist()
                 for i in range(block.num_input_ports())]
            x = block.state(own)
            outputs = kernel.output(instant, x, u, scratch)
            for k, port in enumerate(element.outputs):
                np.testing.assert_array_equal(block.GetOutputPort(port.name).Eval(own),
                                              outputs[k], err_msg=f"{element.name}.{port.name}")
            if element.state:
                update = block.EvalUniquePeriodicDiscreteUpdate(own).get_vector()
                np.testing.assert_array_equal(update.CopyToVector(),
                                              kernel.update(instant, x, u, scratch),
                                              err_msg=f"{element.name} update")


@pytest.mark.parametrize("overrides", [[], ["controller.outer_loop=held-velocity",
                                            "timing.latency_steps=2"]],
                         ids=["held-feature", "held-velocity"])
def test_the_fused_step_is_every_element_stepped_at_random_states(overrides):
    """The fused block's update at a state = every reference element's update at it."""
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic", *overrides])
    reference = MakeKellyDiagram(scenario, form="reference")
    fused = MakeKellyDiagram(scenario, form="fast")
    assert fused.form == "fast" and isinstance(fused.inner_loop, FusedRole)
    loop, block = fused.loop, fused.fast_loop
    layout = loop.layout()
    rng = np.random.default_rng(11)
    for trial in range(5):
        context = _random_elements(reference, rng)
        context.SetTime(trial * scenario.timing.T_v + scenario.timing.T_c * (trial % 3))
        fused_context = fused.diagram.CreateDefaultContext()
        fused_context.SetTime(context.get_time())
        plant = reference.context_of(reference.plant, context)
        fused_plant = fused.context_of(fused.plant, fused_context)
        fused.plant.SetPositionsAndVelocities(
            fused_plant, reference.plant.GetPositionsAndVelocities(plant))
        own = fused.context_of(block, fused_context)
        block.set_element_states(own, {
            e.name: reference.blocks[e.name].state(
                reference.context_of(reference.blocks[e.name], context))
            for e in loop.elements if e.state})
        block.refresh_kept(own)
        update = block.EvalUniquePeriodicDiscreteUpdate(own)
        new = update.get_vector(0).CopyToVector()
        for element in loop.elements:
            if element.state:
                ref_block = reference.blocks[element.name]
                expected = ref_block.EvalUniquePeriodicDiscreteUpdate(
                    reference.context_of(ref_block, context)).get_vector().CopyToVector()
                np.testing.assert_allclose(new[layout[element.name]], expected, rtol=1e-14,
                                           atol=1e-12, err_msg=element.name)


@pytest.mark.parametrize("overrides", [[], ["controller.outer_loop=held-velocity",
                                            "timing.latency_steps=2"]])
def test_fast_form_has_the_reference_lifted_map(overrides):
    """Phi_reference = R Phi_fused F, with F from the element list (state_embedding)."""
    s = setup(load_scenario("kelly-static", overrides))
    reference_handle, reference_context = s.at_equilibrium("multirate")
    timing = s.scenario.timing
    config = analysis_integrator(timing.T_c)
    reference = lifted_map_autodiff(reference_handle.diagram, reference_context, timing.T_v,
                                    config)
    fast = MakeKellyDiagram(s.scenario, form="fast")
    context = fast.diagram.CreateDefaultContext()
    fast.set_equilibrium(context, s.equilibrium)
    lifted = lifted_map_autodiff(fast.diagram, context, timing.T_v, config)
    block = fast.fast_loop
    x = block.GetMyContextFromRoot(context).get_discrete_state(0).CopyToVector()
    F, R = state_embedding(fast.loop, reference.labels, lifted.labels, block.get_name(),
                           x[:sum(len(e.state) for e in fast.loop.elements)])
    mapped = R @ lifted.Phi @ F
    scale = np.max(np.abs(reference.Phi))
    assert np.max(np.abs(mapped - reference.Phi)) / scale < 1e-9
    assert lifted.spectral_radius == pytest.approx(reference.spectral_radius, rel=1e-9)


def advance_in_autodiff(handle, duration: float = 0.01) -> float:
    """Convert a handle's diagram to AutoDiffXd, start it where the double one starts,
    simulate ``duration`` s; return the time reached."""
    from pydrake.systems.analysis import Simulator_

    ad = handle.diagram.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    context.SetTimeStateAndParametersFrom(handle.CreateDefaultContext())
    simulator = Simulator_[AutoDiffXd](ad, context)
    simulator.AdvanceTo(duration)
    return simulator.get_context().get_time()


def test_fast_form_converts_to_autodiff():
    fast = MakeKellyDiagram(load_scenario("kelly-static"), form="fast")
    assert fast.form == "fast" and advance_in_autodiff(fast) == pytest.approx(0.01)


def test_the_reference_form_stands_in_and_says_why():
    handle = MakeKellyDiagram(load_scenario("kelly-circle", [
        "simulation.camera=analytic", "simulation.sampling=continuous"]))
    assert handle.form == "reference" and "continuous" in handle.form_note
    fused = MakeKellyDiagram(load_scenario("kelly-circle", ["simulation.camera=analytic"]))
    assert fused.form == "fast" and "fused" in fused.form_note


def test_both_forms_have_the_same_roles_and_columns():
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic"])
    reference = MakeKellyDiagram(scenario, form="reference")
    fused = MakeKellyDiagram(scenario, form="fast")
    assert set(reference.blocks) == set(fused.blocks)
    assert reference.outputs == fused.outputs
    for role in ("inner_loop", "outer_loop", "truth", "target_source", "guard"):
        ref, fast = getattr(reference, role), getattr(fused, role)
        assert ref.get_name() == fast.get_name(), role
        assert "inside the fused block" in str(fast)


@pytest.mark.slow
def test_runs_use_the_fast_form_and_say_so(vservo_json, tmp_path):
    summary = vservo_json("run", "kelly-circle", "--camera", "analytic", "--duration", "0.5",
                          "--quiet", "--out", tmp_path / "run")
    assert summary["form"] == "fast" and summary["status"] == "ok"
    summary = vservo_json("run", "kelly-circle", "--camera", "analytic", "--duration", "0.5",
                          "--set", "simulation.form=reference", "--out", tmp_path / "ref")
    assert summary["form"] == "reference"


@pytest.mark.rendering
def test_fast_and_reference_agree_with_the_rendered_camera():
    scenario = load_scenario("kelly-circle", ["simulation.camera=rendered",
                                              "faults.garbage_frames=[{time_s: 0.5, kind: dark}]"])
    reference = vservo.simulate(MakeKellyDiagram(scenario, form="reference"), 1.5)
    fast = vservo.simulate(MakeKellyDiagram(scenario, form="fast"), 1.5)
    assert fast.signals["visible"].min() == 0.0, "the dark frame is lost in both"
    assert_same_log(reference, fast)


@pytest.fixture(scope="module")
def hybrid_task():
    """The default puma-hybrid (every cause of error on) and a task from its calibration."""
    from vservo.diagrams.puma_hybrid import RunHybrid, plan_hybrid_task

    scenario = load_scenario("puma-hybrid", ["simulation.camera=analytic"])
    calibration = RunHybrid(scenario).calibration
    return scenario, plan_hybrid_task(scenario, calibration.result.params)


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [[], ["timing.latency_steps=3"]],
                         ids=["every-cause", "latency"])
def test_fast_and_reference_hybrid_runs_agree(hybrid_task, overrides):
    from vservo.diagrams.puma_hybrid import MakeHybridDiagram

    scenario, task = hybrid_task   # the task does not depend on the latency
    scenario = load_scenario("puma-hybrid", ["simulation.camera=analytic", *overrides])
    fast = MakeHybridDiagram(scenario, task)
    reference = MakeHybridDiagram(scenario, task, form="reference")
    assert fast.form == "fast" and reference.form == "reference"
    a, b = vservo.simulate(reference, task.t_end), vservo.simulate(fast, task.t_end)
    assert a.completed and b.completed, (a.stop_reason, b.stop_reason)
    assert set(b.signals) == set(a.signals)
    for key in a.signals:   # feature, feature_true, task (px) among them
        np.testing.assert_allclose(b.signals[key], a.signals[key], rtol=0, atol=1e-9,
                                   err_msg=key)


@pytest.mark.parametrize("overrides, options, why", [
    (["faults.dropped_frame_rate=0.1"], {}, "no faults"),
    ([], {"phases": False}, "whole sequence")], ids=["faults", "no-phases"])
def test_the_hybrid_reference_form_stands_in_and_says_why(hybrid_task, overrides, options,
                                                           why):
    from vservo.diagrams.puma_hybrid import MakeHybridDiagram

    scenario, task = hybrid_task
    if overrides:
        scenario = load_scenario("puma-hybrid", ["simulation.camera=analytic", *overrides])
    handle = MakeHybridDiagram(scenario, task, **options)
    assert handle.form == "reference" and why in handle.form_note


def test_hybrid_fast_form_converts_to_autodiff(hybrid_task):
    from vservo.diagrams.puma_hybrid_fast import MakeFastHybridDiagram

    _, task = hybrid_task      # pixel noise off: Drake's RandomSource is double only
    quiet = load_scenario("puma-hybrid", ["simulation.camera=analytic",
                                          "camera.feature_noise_px=0"])
    assert advance_in_autodiff(MakeFastHybridDiagram(quiet, task)) == pytest.approx(0.01)
