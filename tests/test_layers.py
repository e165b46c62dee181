"""The layers' dependencies point one way: models <- systems <- diagrams <- analysis <- cli.

``support`` (process plumbing) is below them all and imports none of them; ``vservo``
itself (api/) is the public face over every layer.
"""

import ast
import pathlib

import pytest

import vservo

ROOT = pathlib.Path(vservo.__file__).resolve().parent.parent
"""The project's folder (the layers' folders are beside api/)."""

ALLOWED = {
    "support": set(),
    "models": {"support"},
    "systems": {"models", "support"},
    "diagrams": {"models", "systems", "support"},
    "analysis": {"models", "systems", "diagrams", "support"},
    "cli": {"models", "systems", "diagrams", "analysis", "support"},
}
"""What each layer may import of vservo (besides itself)."""


def imported_layers(path: pathlib.Path) -> set[str]:
    """The vservo layers a module imports (at any depth of its code)."""
    layers = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                 else [])
        for name in names:
            parts = name.split(".")
            if parts[0] == "vservo":
                layers.add(parts[1] if len(parts) > 1 else "vservo")
    return layers


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_a_layer_imports_only_the_layers_below_it(layer):
    files = sorted((ROOT / layer).resolve().rglob("*.py"))
    assert files, f"no modules in {layer}/"
    wrong = {f"{path.name} imports vservo.{other}" for path in files
             for other in imported_layers(path) - ALLOWED[layer] - {layer}}
    assert not wrong, sorted(wrong)
