"""What each scenario field means is read from the docstrings under the fields."""

import ast
import dataclasses as dc

from vservo.diagrams import schema_docs
from vservo.diagrams.scenario_types import KellyScenario, SimulationConfig, TimingConfig


def test_each_module_is_parsed_once_for_all_its_schemas(monkeypatch):
    parsed = []
    real = ast.parse
    monkeypatch.setattr(schema_docs.ast, "parse", lambda text, *a, **k: parsed.append(1) or
                        real(text, *a, **k))
    schema_docs._module_tree.cache_clear()
    for schema in (KellyScenario, SimulationConfig, TimingConfig):   # one module
        schema_docs.field_docs.__wrapped__(schema)
    assert len(parsed) == 1


def test_a_field_has_the_docstring_written_under_it():
    docs = schema_docs.field_docs(TimingConfig)
    assert set(docs) == {f.name for f in dc.fields(TimingConfig)}
    assert docs["T_v"].startswith("Vision period") and all(docs.values())


def test_a_class_defined_without_a_source_file_has_no_docs():
    Made = dc.make_dataclass("Made", [("x", float)])
    assert schema_docs.field_docs(Made) == {"x": ""}
