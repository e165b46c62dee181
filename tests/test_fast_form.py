"""The fast form of Kelly's loop: the reference diagram's trajectory and lifted map."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff

import vservo
from vservo.analysis.lifted import analysis_integrator, lifted_map_autodiff, state_labels
from vservo.analysis.stability import setup
from vservo.diagrams.kelly import MakeFastKellyDiagram, MakeKellyDiagram
from vservo.diagrams.scenario import load_scenario
from vservo.systems.kelly_fast_loop import HELD, LAYOUT, KellyFastLoop_


def both(overrides, duration):
    scenario = load_scenario("kelly-circle", ["simulation.camera=analytic", *overrides])
    reference = vservo.simulate(MakeKellyDiagram(scenario, form="reference"), duration)
    fast = vservo.simulate(MakeKellyDiagram(scenario, form="fast"), duration)
    return reference, fast


def test_fast_and_reference_agree_over_ten_seconds_of_kelly_circle():
    reference, fast = both([], 10.0)
    assert fast.completed and reference.completed
    assert set(fast.signals) == set(reference.signals)
    for name, value in reference.signals.items():
        np.testing.assert_allclose(fast.signals[name], value, rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("overrides", [
    ["controller.outer_loop=held-velocity", "timing.latency_steps=3",
     "faults.latency_jitter_steps=4", "faults.seed=2"],
    ["controller.law=linear", "controller.K=[4, 4]", "timing.latency_steps=2",
     "faults.occlusions=[[0.4, 1.2]]", "faults.dropped_frame_rate=0.2"],
])
def test_fast_and_reference_agree_with_latency_and_faults(overrides):
    reference, fast = both(overrides, 2.5)
    for name, value in reference.signals.items():
        np.testing.assert_allclose(fast.signals[name], value, rtol=0, atol=1e-9, err_msg=name)


def _embedding(reference_labels, handle):
    """Rows of the fast form's state for each reference label (plant, then the holds)."""
    names = {handle.plant.get_name(): 0}
    offset = 4
    where = {"inner_loop": LAYOUT["z"].start, "encoders": LAYOUT["encoders"].start,
             "vision_hold": LAYOUT["vision"].start, "target_hold": LAYOUT["target"].start,
             "vision_latency": LAYOUT["latency"].start,
             "image_time": LAYOUT["image_state"].start}
    rows = []
    for label in reference_labels:
        block, index = label[:-1].split("[")
        rows.append(names[block] + int(index) if block in names
                    else offset + where[block] + int(index))
    return rows


@pytest.mark.parametrize("overrides", [[], ["controller.outer_loop=held-velocity",
                                            "timing.latency_steps=2"]])
def test_fast_form_has_the_reference_lifted_map(overrides):
    s = setup(load_scenario("kelly-static", overrides))
    reference_handle, reference_context = s.at_equilibrium("multirate")
    timing = s.scenario.timing
    config = analysis_integrator(timing.T_c)
    reference = lifted_map_autodiff(reference_handle.diagram, reference_context, timing.T_v,
                                    config)
    fast = MakeFastKellyDiagram(s.scenario)
    context = fast.diagram.CreateDefaultContext()
    fast.set_equilibrium(context, s.equilibrium)
    lifted = lifted_map_autodiff(fast.diagram, context, timing.T_v, config)
    assert len(state_labels(fast.diagram)) == 4 + HELD + 4 + 2
    # The reference state r embeds as e = (E r, command(E r)): Phi_ref = R Phi_fast [E; G E].
    rows = _embedding(reference.labels, fast)
    n = lifted.Phi.shape[0]
    E = np.zeros((n, len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    # G: the command's derivative with respect to the holds, by AutoDiffXd.
    loop = KellyFastLoop_[AutoDiffXd](fast.fast_loop.plan)
    held0 = context.get_discrete_state(0).CopyToVector()[:HELD]
    G = ExtractGradient(np.array(loop._command_from(list(InitializeAutoDiff(held0).flatten()))))
    command = list(range(4 + HELD, n))
    for j, row in enumerate(rows):
        if row >= 4:
            E[command, j] = G[:, row - 4]
    mapped = lifted.Phi[rows] @ E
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
    fast = MakeFastKellyDiagram(load_scenario("kelly-static"))
    assert advance_in_autodiff(fast) == pytest.approx(0.01)


@pytest.mark.parametrize("overrides, why", [
    (["simulation.camera=analytic", "simulation.sampling=continuous"], "multirate"),
    (["simulation.camera=analytic", "faults.encoder_noise_rad=1e-4"], "encoder noise")])
def test_the_reference_form_stands_in_and_says_why(overrides, why):
    handle = MakeKellyDiagram(load_scenario("kelly-circle", overrides))
    assert handle.form == "reference" and why in handle.form_note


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
    for name, value in reference.signals.items():
        np.testing.assert_allclose(fast.signals[name], value, rtol=0, atol=1e-9, err_msg=name)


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
