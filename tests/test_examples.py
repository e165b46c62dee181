"""Every script in examples/ runs (fast settings), so that none of them can rot."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

FOLDER = Path(__file__).parents[1] / "examples"
EXAMPLES = ["calibrate_and_position.py", "composed_disturbance.py", "kelly_gains.py",
            "monte_carlo_camera_error.py", "proportional_law.py", "three_joint_arm.py",
            "tilted_camera.py", "vision_period_latency.py"]
"""Every script of examples/, by name: each is run below."""


def test_every_example_is_run():
    assert sorted(p.name for p in FOLDER.glob("*.py")) == EXAMPLES


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda name: name.removesuffix(".py"))
@pytest.mark.slow
def test_example_runs(script, tmp_path):
    result = subprocess.run([sys.executable, str(FOLDER / script), "--fast", "--out",
                             str(tmp_path)],
                            capture_output=True, text=True, timeout=900,
                            env=dict(os.environ, MPLBACKEND="Agg"))
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip(), "an example says what it found"


def test_the_readme_python_api_runs():
    text = (Path(__file__).parents[1] / "README.md").read_text()
    block = text.split("## Python API", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md (Python API)", "exec"), {})
