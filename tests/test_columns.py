"""A run's log columns are declared once, with their meaning and unit."""

import pytest

import vservo
from vservo.diagrams.columns import COLUMNS, KELLY_COLUMNS, SERVO_COLUMNS
from vservo.diagrams.puma import MakePumaCalibrationDiagram
from vservo.diagrams.puma_hybrid import MakeHybridDiagram, plan_hybrid_task
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario


def _hybrid(scenario):
    return MakeHybridDiagram(scenario, plan_hybrid_task(scenario, resolve(scenario).truth))


@pytest.mark.parametrize("name, overrides, factory", [
    ("kelly-circle", ["simulation.camera=analytic"], vservo.MakeKellyDiagram),
    ("kelly-circle", ["simulation.camera=analytic", "controller.outer_loop=held-velocity"],
     vservo.MakeKellyDiagram),
    ("kelly-static", ["simulation.sampling=continuous"], vservo.MakeKellyDiagram),
    ("puma-calibration", ["simulation.camera=analytic"], MakePumaCalibrationDiagram),
    ("puma-hybrid", ["simulation.camera=analytic"], _hybrid),
])
def test_every_column_a_stock_loop_logs_is_declared(name, overrides, factory):
    handle = factory(load_scenario(name, overrides))
    undeclared = [column for column in handle.outputs if column not in COLUMNS]
    assert undeclared == []
    assert set(SERVO_COLUMNS) <= set(handle.outputs)


def test_a_kelly_loop_has_the_kelly_columns_and_each_has_its_unit():
    handle = vservo.MakeKellyDiagram(load_scenario("kelly-circle", ["simulation.camera=analytic"]))
    assert handle.outputs == KELLY_COLUMNS
    assert all("(" in meaning or "1 " in meaning for meaning in COLUMNS.values())
