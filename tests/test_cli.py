"""Smoke tests of the ``vservo`` entry point, run as a subprocess, including error exits."""

import numpy as np
import pytest


def test_scenarios_lists_builtins(vservo, vservo_json):
    result = vservo("scenarios")
    assert result.returncode == 0
    for name in ("kelly-circle", "kelly-static", "puma-calibration", "puma-hybrid"):
        assert name in result.stdout
    assert {row["name"] for row in vservo_json("scenarios")} >= {"kelly-circle"}


def test_show_resolves_presets_and_overrides(vservo, vservo_json):
    data = vservo_json("show", "kelly-circle", "--set", "timing.T_v=0.01")
    assert data["timing"]["T_v"] == 0.01
    assert data["camera"]["width"] == 640
    text = vservo("show", "puma-hybrid").stdout
    assert "kind: puma-hybrid" in text and "fx: 1600.0" in text


def test_model_json_has_exactly_the_keys(vservo_json):
    data = vservo_json("model", "puma560", "--q", "qn")
    assert set(data) == {"model", "preset", "q", "flange_position_m", "tool_position_m",
                         "mass_matrix", "gravity_torque"}
    # Robotics Toolbox: fkine(qn) = [0.5963, -0.1501, -0.0144] above the pedestal.
    np.testing.assert_allclose(data["flange_position_m"], [0.5963, -0.15005, 0.65748],
                               atol=1e-4)
    assert np.array(data["mass_matrix"]).shape == (6, 6)
    planar = vservo_json("model", "cicese", "--preset", "pelican", "--q", "0.1,0.2")
    assert planar["preset"] == "pelican" and len(planar["gravity_torque"]) == 2


def test_model_table_without_configuration(vservo):
    result = vservo("model", "cicese")
    assert result.returncode == 0
    assert "23.902" in result.stdout and "Reyes & Kelly" in result.stdout


@pytest.mark.parametrize("args, message", [
    (("model", "ur5"), "unknown model 'ur5'"),
    (("model", "cicese", "--preset", "big"), "unknown preset 'big' of model 'cicese'"),
    (("model", "puma560", "--q", "0,zero"), "malformed configuration '0,zero'"),
    (("model", "puma560", "--q", "0,0,0"), "has 3 joint values; puma560 has 6 joints"),
    (("model", "puma560", "--q", "0,4,0,0,0,0"), "joint 2 = 4 rad"),
    (("show", "nope"), "unknown scenario 'nope'"),
    (("show", "kelly-circle", "--set", "timing.Tv=1"), "unknown key 'timing.Tv'"),
    (("frobnicate",), "invalid choice: 'frobnicate'"),
])
def test_bad_input_is_one_line_and_nonzero(vservo, args, message):
    result = vservo(*args)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("vservo: error: ") and message in lines[0]
    assert "Traceback" not in result.stderr


def test_help_imports_no_command_module():
    """``vservo --help`` lists every command without importing Drake or any command."""
    import subprocess
    import sys

    code = ("import sys\nfrom vservo.cli.main import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith(('pydrake', 'vservo.cli.'))))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "run" in result.stdout and "sweep-plot" in result.stdout
    assert result.stdout.strip().splitlines()[-1] == "['vservo.cli.main']"


@pytest.mark.parametrize("argv, starts", [
    (["basin", "no-such-scenario", "--over", "image"], True),
    (["sweep", "no-such-scenario", "--param", "controller.K=80:240:2"], True),
    (["basin", "no-such-scenario", "--over", "image", "--scheduler", "tcp://127.0.0.1:1"], False),
    (["basin", "no-such-scenario", "--scheduler=tcp://127.0.0.1:1"], False),
    (["basin", "--help"], False),
    (["run", "no-such-scenario"], False),
])
def test_a_command_on_a_local_cluster_starts_its_worker_server_before_drake(argv, starts):
    """The server the local workers are forked from starts first, importing while it does."""
    import subprocess
    import sys

    code = ("import sys, multiprocessing.forkserver as f\nseen = []\n"
            "f.ensure_running = lambda: seen.append('pydrake' in sys.modules)\n"
            "from vservo.cli.main import main\ntry:\n"
            f"    main({argv!r})\nexcept SystemExit:\n    pass\nprint(seen)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip().splitlines()[-1] == ("[False]" if starts else "[]"), \
        result.stderr


def test_a_worker_imports_no_plotting_library():
    """The worker server imports what a run needs: matplotlib only once a figure is drawn."""
    import subprocess
    import sys

    code = ("import sys\nimport vservo.analysis.basin.worker, vservo.analysis.batch.worker\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip().splitlines()[-1] == "[]", result.stderr
