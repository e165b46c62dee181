"""A scenario is resolved once: its plants built once per model, its checks run once.

``resolve(scenario)`` builds the true and the controller's robot models (the same one
where they are the same model) and runs every check that needs a plant; the factories
take what it made instead of deriving it again, and ``validate`` changes nothing.
"""

import collections
import copy
import dataclasses as dc
import typing

import pytest

import vservo
import vservo.diagrams.scene as scene
import vservo.systems.robot_file as robot_file
import vservo.systems.robots as robots
from vservo.diagrams.puma_hybrid import MakeHybridDiagram, plan_hybrid_task
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import (
    check_scenario,
    dump_scenario,
    load_scenario,
    scenario_to_data,
)
from vservo.diagrams.scenario_types import SCENARIO_KINDS, KellyScenario, PumaHybridScenario
from vservo.models import MODELS_DIR


@pytest.fixture
def built(monkeypatch):
    """Counts of what is built from here on: plants by where, and validations by kind."""
    counts = collections.Counter()

    def counting(module, name, label):
        original = getattr(module, name)

        def wrapped(*args, **kwargs):
            counts[label] += 1
            return original(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapped)

    counting(robots, "MultibodyPlant", "model plants")
    counting(robot_file, "MultibodyPlant", "robot files read")
    counting(scene, "AddMultibodyPlantSceneGraph", "diagram plants")
    for schema in (KellyScenario, PumaHybridScenario):
        counting(schema, "validate", f"{schema.__name__}.validate")
    return counts


def _hybrid(scenario):
    task = plan_hybrid_task(scenario, resolve(scenario).truth)
    return MakeHybridDiagram(scenario, task)


CASES = {
    "kelly analytic": ("kelly-circle", ["simulation.camera=analytic"], vservo.MakeKellyDiagram),
    "kelly rendered": ("kelly-circle", [], vservo.MakeKellyDiagram),
    "puma hybrid": ("puma-hybrid", ["simulation.camera=analytic"], _hybrid),
}
"""The diagrams whose building is counted: (scenario, overrides, factory)."""


@pytest.mark.parametrize("case", CASES)
def test_a_diagram_builds_only_its_own_plant_once_the_robots_is_made(case, built):
    """A model's plant is the process's, made once per robot (``robot_plant``; a model's
    errors are in its own context): another value of the scenario builds no model plant,
    whether its true and controller models are one or two, and the diagram one plant."""
    name, overrides, factory = CASES[case]
    load_scenario(name, overrides)      # the process's own caches (a preset's check)
    built.clear()
    # Another value of the same scenario: resolved afresh, with every check.
    scenario = load_scenario(name, [*overrides, "simulation.duration=1.25"])
    setup = resolve(scenario)
    handle = factory(scenario)
    assert handle.setup is setup
    assert built["model plants"] == 0, built
    assert built["diagram plants"] == 1, built
    assert built["robot files read"] == 0, built
    assert built[f"{type(scenario).__name__}.validate"] == 1, "checked once, at load"


def test_the_pumas_true_and_controller_models_differ_and_kellys_are_one():
    kelly = resolve(load_scenario("kelly-circle"))
    assert kelly.controller_model is kelly.true_model
    puma = resolve(load_scenario("puma-hybrid"))   # a PUMA as built, a model with errors
    assert puma.controller_model is not puma.true_model
    assert puma.params is not puma.nominal


def test_a_robot_file_is_read_once_per_version(tmp_path, built):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((MODELS_DIR / "cicese" / "cicese_reyes_kelly.urdf").read_text())
    overrides = [f"robot.model={urdf}", "robot.preset=", "robot.marker_frame=marker",
                 "robot.gravity=[0, -9.81, 0]", "simulation.camera=analytic"]
    first = load_scenario("kelly-static", overrides)
    read = built["robot files read"]
    vservo.MakeKellyDiagram(first)
    load_scenario("kelly-static", [*overrides, "controller.K=[5, 5]"])   # another scenario
    assert built["robot files read"] == read == 1


def test_validate_changes_nothing_and_resolve_places_the_camera():
    aimed = load_scenario("kelly-static", ["camera.aim_distance_m=0.6"])
    assert aimed.camera.aim_distance_m == 0, "load_scenario gives the placed camera"
    raw = copy.deepcopy(aimed)
    raw.camera = dc.replace(raw.camera, aim_distance_m=0.6, position=[0.0, 0.0, 2.0])
    before = dump_scenario(raw)
    raw.validate()
    assert dump_scenario(raw) == before
    placed = resolve(raw).scenario
    assert placed.camera.aim_distance_m == 0
    assert placed.camera.position != raw.camera.position


def test_a_loaded_scenario_is_the_callers_to_change(built):
    first = load_scenario("kelly-static")
    first.controller.K = [1.0, 1.0]           # the caller's copy, not the set-up's
    again = load_scenario("kelly-static")
    assert again.controller.K != [1.0, 1.0]
    assert resolve(again).scenario.controller.K == again.controller.K
    assert check_scenario(first).scenario.controller.K == [1.0, 1.0], "another scenario"


def test_the_same_scenario_gives_the_same_setup():
    one, two = load_scenario("kelly-circle"), load_scenario("kelly-circle")
    assert one is not two
    assert resolve(one) is resolve(two) is check_scenario(one)
    assert resolve(resolve(one)) is resolve(one)


def test_the_marker_image_refuses_joint_positions_of_another_arm():
    """A q of the wrong length is an error naming both lengths, not an image of the rest."""
    setup = resolve(load_scenario("kelly-static"))
    image = setup.marker_image
    assert len(image(setup.q0)) == 2
    with pytest.raises(ValueError, match=f"of 3 joint positions: the arm has {len(setup.q0)}"):
        image([*setup.q0, 0.0])


@pytest.mark.parametrize("kind", sorted(SCENARIO_KINDS))
def test_every_field_of_a_scenario_is_in_the_value_resolve_keeps_it_by(kind):
    """A set-up is kept by its scenario's repr: a field left out of it could serve a stale one."""
    def fields(schema, path):
        for field in dc.fields(schema):
            yield f"{path}.{field.name}", field
            hint = typing.get_type_hints(schema)[field.name]
            for inner in (hint, *typing.get_args(hint)):
                if dc.is_dataclass(inner):
                    yield from fields(inner, f"{path}.{field.name}")

    assert [name for name, field in fields(SCENARIO_KINDS[kind], kind) if not field.repr] == []


def test_a_chunk_of_a_basins_starts_is_resolved_once_each(monkeypatch):
    """Staged, built, run and classified: each start is resolved (checked, placed) once."""
    import dataclasses

    from vservo.analysis.basin.starts import BasinSpec, default_spec
    from vservo.analysis.basin.worker import run_starts
    from vservo.analysis.batch.chunks import CHUNK_MAX
    from vservo.diagrams import resolve as resolving

    scenario = load_scenario("kelly-static", ["simulation.duration=0.05",
                                              "simulation.camera=analytic"])
    spec = BasinSpec(over="image", ranges=default_spec(scenario, "image").ranges, n=(16, 16))
    samples = [dataclasses.asdict(s) for s in spec.sweep_spec().samples_list()]
    chunk = samples[(len(samples) - CHUNK_MAX) // 2:][:CHUNK_MAX]   # the middle: most run
    options = {**spec.options(camera="analytic", sampling=None, duration=0.05,
                              early_stop=True), "ensemble": True, "plugins": []}
    resolving._KEPT.clear()
    made = collections.Counter()
    real = resolving._resolved
    monkeypatch.setattr(resolving, "_resolved",
                        lambda s: made.update([repr(s)]) or real(s))
    rows = run_starts(scenario_to_data(scenario), chunk, options)
    ran = [r for r in rows if r["status"] is not None]
    assert len(ran) > CHUNK_MAX // 2
    assert max(made.values()) == 1, "a scenario resolved twice"
