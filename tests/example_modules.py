"""The examples' own modules, for tests that use what an example defines (its arm, its law)."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).parents[1] / "examples"
"""The project's examples folder."""


def example(name: str):
    """The module of ``examples/NAME.py``, loaded (not run as a script)."""
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
