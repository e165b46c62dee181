"""One ensemble diagram per loop structure: new starts set in it, nothing built again.

A worker running chunk after chunk of starts builds one diagram (the robot file parsed
for it) and gives it each chunk (:meth:`EnsembleDiagram.set_runs`); each chunk's logs are
those a diagram built for it gives.
"""

import pytest
from ensemble_checks import same_run
from example_modules import example

import vservo.systems.robot_file as robot_file
import vservo.systems.robots as robots
from vservo.diagrams.ensemble import MakeEnsembleDiagram, simulate_ensemble
from vservo.diagrams.scenario import load_scenario

FIRST = [   # (start, gains, seed)
    (["robot.q0_deg=[10.0, 70.0]"], 1),
    (["robot.q0_deg=[20.0, 60.0]", "controller.K=[200.0, 150.0]"], 2),
    (["robot.q0_deg=[-10.0, 80.0]"], 3),
]
SECOND = [   # other starts, gains and seeds; one diverging, one singular
    (["robot.q0_deg=[15.0, 55.0]", "controller.K=[100.0, 120.0]"], 7),
    (["robot.q0_deg=[10.0, 70.0]", "controller.K=[100000.0, 100000.0]"], 5),
    (["robot.q0_deg=[41.0, 0.0]", "controller.law=linear", "controller.K=[2.0, 2.0]"], 6),
]
LAST = [(["robot.q0_deg=[5.0, 75.0]", "controller.K=[90.0, 90.0]"], 9),
        (["robot.q0_deg=[30.0, 50.0]"], 4)]
"""A last chunk smaller than the ensemble: its third place idle."""


def _chunk(runs, compiled: bool, extra=()) -> list:
    return [load_scenario("kelly-static", [
        "simulation.form=fused", f"simulation.compiled={str(compiled).lower()}",
        "simulation.duration=2.0", "camera.feature_noise_px=0.5", *extra, *overrides,
        f"faults.seed={seed}"]) for overrides, seed in runs]


@pytest.mark.parametrize("compiled", [True, False])
def test_an_ensemble_given_new_starts_runs_them_as_one_built_for_them(compiled):
    ensemble = MakeEnsembleDiagram(_chunk(FIRST, compiled), compiled=compiled)
    simulate_ensemble(ensemble)
    for runs in (SECOND, LAST, FIRST):
        chunk = _chunk(runs, compiled)
        ensemble.set_runs(chunk)
        logs = simulate_ensemble(ensemble)
        fresh = simulate_ensemble(MakeEnsembleDiagram(chunk, compiled=compiled))
        assert len(logs) == len(chunk) == len(fresh)
        assert ensemble.form_note.startswith(f"ensemble form: {len(chunk)} runs,")
        assert {run.form_note for run in ensemble.runs} == {ensemble.form_note}
        for again, built in zip(logs.runs, fresh.runs, strict=True):
            same_run(built, again)
    assert [log.status for log in simulate_ensemble(
        _given(ensemble, _chunk(SECOND, compiled))).runs] == ["ok", "diverged", "singular"]


def _given(ensemble, chunk):
    ensemble.set_runs(chunk)
    return ensemble


class _CountingParser(robots.Parser):
    """Drake's parser, counting the robot descriptions it parses."""

    parsed = 0

    def AddModels(self, *args, **kwargs):
        type(self).parsed += 1
        return super().AddModels(*args, **kwargs)

    def AddModelsFromString(self, *args, **kwargs):
        type(self).parsed += 1
        return super().AddModelsFromString(*args, **kwargs)


def _arm_chunk(tmp_path, starts) -> list:
    """kelly-static on the three-joint arm of the examples' file, from ``starts`` (q1)."""
    arm = example("three_joint_arm")
    urdf = tmp_path / "arm3.urdf"
    if not urdf.exists():
        urdf.write_text(arm.URDF)
    return [arm.scenario_of(urdf, "kelly-static", [
        "simulation.form=fused", "simulation.duration=0.2", f"robot.q0_deg=[{q1}, 40, 30]",
        "controller.posture_deg=[10, 40, 30]", f"controller.K=[{k}, {k}]"])
        for q1, k in starts]


@pytest.mark.parametrize("robot", ["the paper's arm", "an arm from a file"])
def test_the_robot_file_is_parsed_for_the_build_and_never_for_a_new_chunk(robot, monkeypatch,
                                                                          tmp_path):
    monkeypatch.setattr(robots, "Parser", _CountingParser)
    monkeypatch.setattr(robot_file, "Parser", _CountingParser)
    if robot == "an arm from a file":
        chunks = [_arm_chunk(tmp_path, [(q1 + 2 * k, 100.0 + 10 * k) for q1 in (8.0, 10.0, 12.0)])
                  for k in range(3)]
    else:
        chunks = [_chunk(runs, True, ["simulation.duration=0.2"])
                  for runs in (FIRST, SECOND, LAST)]
    _CountingParser.parsed = 0
    ensemble = MakeEnsembleDiagram(chunks[0])
    built = _CountingParser.parsed
    assert ensemble.places <= built <= ensemble.places + 2   # each place's robot, the models
    for chunk in chunks[1:]:
        ensemble.set_runs(chunk)
        assert len(simulate_ensemble(ensemble)) == len(chunk)
    assert _CountingParser.parsed == built
    MakeEnsembleDiagram(chunks[1])
    assert _CountingParser.parsed == built + ensemble.places   # a build of its own parses


@pytest.mark.parametrize(("other", "why"), [
    (["timing.T_c=0.005"], "run 1 differs from the ensemble in its control period T_c: "
                           "'0.005 s' where the ensemble has '0.0025 s'"),
    (["robot.viscous_friction=true"], "run 1's robot is not the one built in its place: "
                                       "its viscous friction is True, the built one's False"),
])
def test_a_chunk_of_another_structure_is_refused_naming_the_difference(other, why):
    ensemble = MakeEnsembleDiagram(_chunk(FIRST, True))
    chunk = _chunk(FIRST, True)
    chunk[1] = _chunk(FIRST[1:2], True, other)[0]
    with pytest.raises(ValueError, match=why):
        ensemble.set_runs(chunk)


def test_a_chunk_of_no_run_or_too_many_is_refused_before_any_is_made(monkeypatch):
    import vservo.diagrams.ensemble as ensemble_module

    ensemble = MakeEnsembleDiagram(_chunk(FIRST, True))
    made = []
    monkeypatch.setattr(ensemble_module, "ensemble_run",
                        lambda scenario, outer_loop=None: made.append(scenario))
    with pytest.raises(ValueError, match="runs 1 to 3 scenarios at once, got 0$"):
        ensemble.set_runs([])
    with pytest.raises(ValueError, match="runs 1 to 3 scenarios at once, got 4: build an "
                                         "ensemble of 4 places"):
        ensemble.set_runs(_chunk(FIRST + LAST[:1], True))
    assert made == []
