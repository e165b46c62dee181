"""The ensemble form: N runs of one loop in one diagram, each as it runs alone."""

import importlib.util
import math
import typing

import pytest
from ensemble_checks import same_columns, same_run, same_values
from example_modules import example

from vservo.analysis.basin.outcome import classify
from vservo.analysis.run_summary import image_summary
from vservo.diagrams.ensemble import EnsembleInterrupted, MakeEnsembleDiagram, simulate_ensemble
from vservo.diagrams.kelly import MakeKellyDiagram
from vservo.diagrams.resolve import resolve
from vservo.diagrams.runner import simulate
from vservo.diagrams.scenario import load_scenario
from vservo.systems.element import Element, FunctionKernel, Port
from vservo.systems.errors import SingularJacobianError

FORMS = {"compiled": "true", "python": "false"}
"""The fused step compiled (where numba is) or in Python, alone and in the ensemble."""

SEVEN = [   # (start, gains, seed): four that converge, one diverging, one singular
    (["robot.q0_deg=[10.0, 70.0]"], 1),
    (["robot.q0_deg=[20.0, 60.0]", "controller.K=[200.0, 150.0]"], 2),
    (["robot.q0_deg=[-10.0, 80.0]", "controller.K=[80.0, 100.0]"], 3),
    (["robot.q0_deg=[30.0, 50.0]", "controller.law=linear", "controller.K=[3.0, 3.0]"], 4),
    (["robot.q0_deg=[10.0, 70.0]", "controller.K=[100000.0, 100000.0]"], 5),   # diverges
    (["robot.q0_deg=[41.0, 0.0]", "controller.law=linear", "controller.K=[2.0, 2.0]"], 6),
    (["robot.q0_deg=[15.0, 55.0]", "controller.K=[100.0, 120.0]"], 7),
]


def _scenarios(form: str, runs, name: str = "kelly-static", extra=()) -> list:
    return [load_scenario(name, ["simulation.form=fused", f"simulation.compiled={FORMS[form]}",
                                 *extra, *overrides, f"faults.seed={seed}"])
            for overrides, seed in runs]


def _runs_as_alone(scenarios, logs, **options) -> list[str]:
    """Check each run of ``logs`` against the same run simulated alone; the statuses."""
    statuses = []
    for scenario, together in zip(scenarios, logs.runs, strict=True):
        alone = simulate(MakeKellyDiagram(scenario, **options), scenario.simulation.duration)
        same_run(alone, together)
        same_values(classify(alone, scenario), classify(together, scenario))
        limits = resolve(scenario).params.torque_limits
        summaries = [{k: v for k, v in image_summary(log, limits).items()
                      if k not in ("wall_time_s", "realtime_factor")} for log in (alone, together)]
        same_values(*summaries)
        statuses.append(alone.status)
    return statuses


@pytest.mark.parametrize("form", sorted(FORMS))
def test_seven_starts_run_together_as_each_runs_alone(form):
    scenarios = _scenarios(form, SEVEN, extra=["camera.feature_noise_px=0.5"])
    ensemble = MakeEnsembleDiagram(scenarios, compiled=form == "compiled")
    numba = importlib.util.find_spec("numba") is not None
    assert ensemble.form_note.endswith("its step compiled (numba)") == \
        (form == "compiled" and numba)
    logs = simulate_ensemble(ensemble)
    statuses = _runs_as_alone(scenarios, logs)
    assert statuses == ["ok"] * 4 + ["diverged", "singular", "ok"]
    assert [log.status for log in logs.runs] == statuses


class _FaultyLaw(typing.NamedTuple):
    """A law that commands a slow motion, and fails at one instant as its run says."""

    failure: int
    """0 none, 1 a singular Jacobian, 2 a division by zero, 3 a NaN command, 4 Ctrl-C."""
    step: int
    """The control instant it fails at."""


def _faulty_output(t, step, x, feature, state, target, p, m):
    if step >= p.step:
        if p.failure == 1:
            raise SingularJacobianError("the test's Jacobian is singular")
        if p.failure == 2:
            raise ZeroDivisionError("the test's law divided by zero")
        if p.failure == 3:
            return ((math.nan, 0.0, 0.0, 0.0),)
        if p.failure == 4:
            raise KeyboardInterrupt
    return ((0.1, -0.1, 0.0, 0.0),)


def _faulty_law(setting):
    """The failure is the run's seed, at the instant 40 times its seed."""
    seed = setting.scenario.faults.seed
    return Element("outer_loop", inputs=(Port("feature", 2), Port("state", 4), Port("target", 6)),
                   outputs=(Port("desired", 4),),
                   direct=frozenset({"feature", "state", "target"}),
                   kernel=lambda T: FunctionKernel(T, _FaultyLaw(seed, 40 * seed),
                                                   output=_faulty_output))


@pytest.mark.parametrize("form", sorted(FORMS))
def test_a_run_whose_law_raises_or_commands_nan_stops_alone(form):
    scenarios = _scenarios(form, [([], seed) for seed in range(4)],   # logged at its own period
                           extra=["simulation.duration=1.0", "simulation.log_period=0.004"])
    ensemble = MakeEnsembleDiagram(scenarios, outer_loop=_faulty_law,
                                   compiled=form == "compiled")
    statuses = _runs_as_alone(scenarios, simulate_ensemble(ensemble), outer_loop=_faulty_law)
    assert statuses == ["ok", "singular", "diverged", "diverged"]


@pytest.mark.parametrize(("other", "aspect"), [
    (["timing.T_c=0.005"], "control period T_c"),
    (["target.kind=circle"], "kernels"),
    (["simulation.duration=2.0"], "duration"),
])
def test_runs_of_another_structure_are_refused_naming_what_differs(other, aspect):
    scenarios = [load_scenario("kelly-static"), load_scenario("kelly-static", other)]
    with pytest.raises(ValueError, match=f"run 1 differs from run 0 in its {aspect}: "):
        MakeEnsembleDiagram(scenarios)


def test_an_ensemble_of_nothing_is_refused():
    with pytest.raises(ValueError, match="at least one scenario"):
        MakeEnsembleDiagram([])


def test_ctrl_c_stops_every_run_still_going_and_keeps_their_logs():
    scenarios = _scenarios("python", [([], seed) for seed in (0, 1, 4)],
                           extra=["simulation.duration=1.0"])
    ensemble = MakeEnsembleDiagram(scenarios, outer_loop=_faulty_law, compiled=False)
    with pytest.raises(EnsembleInterrupted) as stopped:
        simulate_ensemble(ensemble)
    logs = stopped.value.log.runs
    assert [log.status for log in logs] == ["interrupted", "singular", "interrupted"]
    alone = simulate(MakeKellyDiagram(scenarios[0], outer_loop=_faulty_law), 1.0)
    at = 40 * 4 * scenarios[0].timing.T_c   # when run 2's law raises it
    for log in (logs[0], logs[2]):
        assert log.stop_reason == f"interrupted at t = {at:.3f} s"
        assert log.duration_s == pytest.approx(at) == log.control["time"][-1]
        same_columns({k: v[:len(log.control["time"])] for k, v in alone.control.items()},
                     log.control)


def test_robots_of_a_file_with_collision_geometry_do_not_touch_each_other(tmp_path):
    """Two arms at one place in one plant: contact between them would move them."""
    arm = example("three_joint_arm")
    inertia = '<inertia ixx="0.03" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial>'
    box = ('<collision><origin xyz="0 -0.1 0"/><geometry><box size="0.05 0.2 0.05"/>'
           '</geometry></collision>')
    assert inertia in arm.URDF
    urdf = tmp_path / "arm3.urdf"
    urdf.write_text(arm.URDF.replace(inertia, inertia + box))
    scenarios = [arm.scenario_of(urdf, "kelly-static", [
        "simulation.form=fused", "simulation.duration=0.3", f"robot.q0_deg=[{q1}, 40, 30]",
        "controller.posture_deg=[10, 40, 30]"]) for q1 in (10.0, 12.0)]
    ensemble = MakeEnsembleDiagram(scenarios)
    assert ensemble.plant.num_collision_geometries() == 2
    assert _runs_as_alone(scenarios, simulate_ensemble(ensemble)) == ["ok", "ok"]


class _Rule:
    """A ``stop_when`` rule deciding its run once the log reaches ``at_s``; what it was asked."""

    def __init__(self, at_s: float):
        self.at_s = at_s
        self.asked = []
        """Per ask, (time, the control log's rows so far, its last feature)."""

    def __call__(self, handle, context, control):
        log = control()
        self.asked.append((context.get_time(), len(log["time"]), log["feature"][-1].copy()))
        return "reached" if log["time"][-1] >= self.at_s - 1e-9 else None


RULED = [   # (start, seed, the time its rule decides at, or None for no rule)
    (["robot.q0_deg=[10.0, 70.0]"], 1, 0.35),
    (["robot.q0_deg=[20.0, 60.0]"], 2, math.inf),   # asked, never decides
    (["robot.q0_deg=[-10.0, 80.0]"], 3, None),
    (["robot.q0_deg=[10.0, 70.0]", "controller.K=[100000.0, 100000.0]"], 4, 0.8),  # diverges
    (["robot.q0_deg=[15.0, 55.0]"], 5, 0.95),   # after the last ask: never decides
]


def test_runs_stopped_by_their_rules_in_an_ensemble_are_each_run_stopped_so_alone():
    scenarios = _scenarios("compiled", [(o, seed) for o, seed, _ in RULED],
                           extra=["simulation.duration=1.0", "camera.feature_noise_px=0.5"])
    rules = [None if at is None else _Rule(at) for _, _, at in RULED]
    logs = simulate_ensemble(MakeEnsembleDiagram(scenarios), stop_when=rules)
    for scenario, rule, at, together in zip(scenarios, rules, [a for *_, a in RULED], logs.runs,
                                            strict=True):
        alone_rule = None if at is None else _Rule(at)
        alone = simulate(MakeKellyDiagram(scenario), stop_when=alone_rule)
        same_run(alone, together)
        assert together.stop_rule == alone.stop_rule
        if rule is not None:
            assert [a[:2] for a in rule.asked] == [a[:2] for a in alone_rule.asked]
            same_values([a[2] for a in alone_rule.asked], [a[2] for a in rule.asked])
    assert [log.stop_rule for log in logs.runs] == ["reached", None, None, None, None]
    assert logs.runs[0].duration_s == pytest.approx(0.4) and logs.runs[0].stop_reason is None
    assert logs.runs[3].status == "diverged" and rules[3].asked[-1][0] < 0.8
    assert rules[4].asked[-1][0] == pytest.approx(0.9)


def test_a_rule_per_run_or_none_nothing_else():
    ensemble = MakeEnsembleDiagram(_scenarios("python", [([], 1), ([], 2)]))
    with pytest.raises(ValueError, match="stop_when has 1 entries for 2 runs"):
        simulate_ensemble(ensemble, stop_when=[None])


def test_the_runs_cleared_at_once_are_never_runs_divergence_finds_diverged():
    """Every run is checked at once; only suspects go to divergence, whose words they get."""
    from vservo.diagrams.ensemble import _suspects
    from vservo.diagrams.health import divergence
    from vservo.diagrams.runner import prepared_simulator, start_simulator

    scenarios = _scenarios("compiled", [
        (["robot.q0_deg=[10.0, 70.0]"], 1),   # converges
        (["robot.q0_deg=[10.0, 70.0]", "controller.K=[100000.0, 100000.0]"], 2),
        (["robot.q0_deg=[20.0, 60.0]", "simulation.health.max_joint_speed=0.2"], 3),
        (["robot.q0_deg=[20.0, 60.0]", "simulation.health.max_feature_error_px=60.0"], 4),
        (["robot.q0_deg=[-10.0, 80.0]"], 5),   # converges
    ], extra=["simulation.duration=3.0"])
    ensemble = MakeEnsembleDiagram(scenarios)
    simulator = prepared_simulator(ensemble)
    context = simulator.get_mutable_context()
    start_simulator(ensemble, simulator)
    diverged, cleared = {}, 0
    for k in range(1, 31):
        simulator.AdvanceTo(0.1 * k)
        going = ensemble.running(context)
        now = {r: why for r in going if (why := divergence(ensemble.runs[r], context))}
        suspects = _suspects(ensemble, context, going)
        assert set(now) <= set(suspects), f"t = {0.1 * k:.1f} s"
        cleared += len(going) - len(suspects)
        for r, why in now.items():
            diverged[r] = why
            ensemble.block.stop(ensemble.block_context(context), r)
    assert sorted(diverged) == [1, 2, 3]
    assert "faster than 0.2 rad/s" in diverged[2] and "beyond 60 px" in diverged[3]
    assert cleared > 0
