"""The render engine: GL on an X display (a private Xvfb if need be), else VTK, and why.

What happens without a display is process-wide, so those checks run in subprocesses
with the environment they need.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from vservo.diagrams.scenario import ScenarioError, load_scenario
from vservo.systems.rendered_camera import engine_choice

BIN = Path(sys.executable).parent
XVFB_EXIT_WAIT_S = 30.0

needs_xvfb = pytest.mark.skipif(
    shutil.which("Xvfb") is None,
    reason="Xvfb is not installed (make syslibs installs the Debian package xvfb)")

CHOICES = """
import json, sys
from pydrake.systems.framework import DiagramBuilder
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.scene import AddScene
from vservo.systems.rendered_camera import engine_choice, registered_engine
from vservo.support.display import x_display

out = {"display": str(x_display()), "registered": {}}
for requested in ("auto", "vtk"):
    out[requested] = vars(engine_choice(requested))
    scenario = load_scenario("kelly-circle", [f"simulation.renderer={requested}"])
    scene = AddScene(DiagramBuilder(), scenario, rendered=True)
    out["registered"][requested] = registered_engine(scene.scene_graph)
print(json.dumps(out))
"""

RENDER_AND_WAIT = """
import json, os, sys
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.snapshot import take_snapshot
from vservo.support.display import x_display
from vservo.systems.rendered_camera import engine_choice

scenario = load_scenario("kelly-circle")
snap = take_snapshot(scenario, resolve(scenario).q0)
print(json.dumps({"display": os.environ["DISPLAY"], "engine": engine_choice().engine,
                  "visible": snap.detected is not None, "xvfb": x_display().pid}), flush=True)
sys.stdin.read()
"""


BOTH_ALIVE = """
import dataclasses as dc, json
from vservo.diagrams.resolve import resolve
from vservo.diagrams.scenario import load_scenario
from vservo.diagrams.snapshot import Snapshotter

scenario = load_scenario("kelly-circle")
q = resolve(scenario).q0
snaps = [Snapshotter(dc.replace(scenario, simulation=dc.replace(scenario.simulation,
                                                                  renderer=engine)))
         for engine in ("vtk", "gl")]
print(json.dumps([(s.scene.renderer.engine, s(q).detected is not None)
                  for s in snaps + snaps]))
"""


def environment(**changes):
    """This process's environment without DISPLAY, with ``changes`` (None removes)."""
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env.update(changes)
    return {k: v for k, v in env.items() if v is not None}


def run_python(code, env):
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@needs_xvfb
def test_auto_takes_gl_on_a_private_xvfb_and_vtk_when_forced():
    out = run_python(CHOICES, environment())
    assert "private Xvfb" in out["display"]
    assert out["auto"]["engine"] == "gl"
    assert out["auto"]["reason"] == out["display"]
    assert out["vtk"] == {"engine": "vtk", "reason": "requested"}
    assert out["registered"] == {"auto": "gl", "vtk": "vtk"}


@needs_xvfb
def test_gl_and_vtk_engines_alive_in_one_process_both_render():
    out = run_python(BOTH_ALIVE, environment())
    assert out == [["vtk", True], ["gl", True]] * 2


@pytest.mark.parametrize("changes, problem", [
    ({"PATH": str(BIN)}, "DISPLAY is not set and Xvfb is not installed"),
    ({"DISPLAY": ":31999"}, "DISPLAY=:31999 cannot be opened"),
], ids=["no-xvfb", "dead-display"])
def test_without_a_display_auto_falls_back_to_vtk_and_saying_why(changes, problem):
    out = run_python(CHOICES, environment(**changes))
    assert out["auto"]["engine"] == "vtk"
    assert problem in out["auto"]["reason"]
    assert out["registered"] == {"auto": "vtk", "vtk": "vtk"}


def test_an_xvfb_that_fails_to_start_is_reported(tmp_path):
    fake = tmp_path / "Xvfb"
    fake.write_text("#!/bin/sh\necho 'Fatal server error: no screens found' >&2\nexit 1\n")
    fake.chmod(0o755)
    out = run_python(CHOICES, environment(PATH=f"{tmp_path}:{BIN}"))
    assert out["auto"]["engine"] == "vtk"
    assert out["auto"]["reason"].endswith(
        "Xvfb did not start: Fatal server error: no screens found")


def test_forced_gl_without_a_display_is_one_line(tmp_path):
    result = subprocess.run(
        [BIN / "vservo", "snapshot", "kelly-circle", "--set", "simulation.renderer=gl",
         "--out", tmp_path / "view.png"],
        capture_output=True, text=True, env=environment(PATH=str(BIN)), timeout=300)
    assert result.returncode == 1
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith("vservo: error: renderer 'gl' cannot run here: ")
    assert "Xvfb is not installed" in result.stderr
    assert not (tmp_path / "view.png").exists()


def running(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie waiting for its reaper has ended)."""
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@needs_xvfb
def test_processes_at_once_get_their_own_xvfb_which_ends_with_them():
    processes = [subprocess.Popen([sys.executable, "-c", RENDER_AND_WAIT], text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  env=environment())
                 for _ in range(3)]
    try:
        reports = [json.loads(p.stdout.readline()) for p in processes]
        displays = [r["display"] for r in reports]
        assert len(set(displays)) == len(displays), displays
        assert all(r["engine"] == "gl" and r["visible"] for r in reports)
        sockets = [Path(f"/tmp/.X11-unix/X{d.lstrip(':')}") for d in displays]
        assert all(socket.exists() for socket in sockets)
        servers = [r["xvfb"] for r in reports]
        assert all(running(pid) for pid in servers)
    finally:
        for p in processes:
            p.communicate("")
    assert all(p.returncode == 0 for p in processes)
    # Each Xvfb's own process, not its socket: a display number it freed may be taken at
    # once by another process's Xvfb (the suite runs in several processes).
    deadline = time.monotonic() + XVFB_EXIT_WAIT_S
    while any(running(pid) for pid in servers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(running(pid) for pid in servers), "an Xvfb outlived its process"


def test_unknown_renderer_is_named():
    with pytest.raises(ScenarioError, match=r"simulation\.renderer: must be one of auto, gl"):
        load_scenario("kelly-circle", ["simulation.renderer=opengl"])
    with pytest.raises(ValueError, match="renderer must be one of auto, gl, vtk, got 'ogl'"):
        engine_choice("ogl")


@pytest.mark.rendering
@pytest.mark.parametrize("requested", ["vtk", "gl"])
def test_a_run_says_which_renderer_it_used_in_its_json_and_log(requested, vservo_json,
                                                               tmp_path):
    if requested == "gl" and engine_choice("auto").engine != "gl":
        pytest.skip(f"GL cannot run here: {engine_choice('auto').reason}")
    out = tmp_path / requested
    summary = vservo_json("run", "kelly-circle", "--renderer", requested, "--duration", "0.1",
                          "--quiet", "--out", out)
    assert summary["renderer"] == requested and summary["renderer_reason"]
    logged = str(np.load(out / "log.npz")["renderer"])
    assert logged == f"{requested} ({summary['renderer_reason']})"


@pytest.mark.slow
def test_an_analytic_run_names_no_renderer(vservo_json, tmp_path):
    summary = vservo_json("run", "kelly-circle", "--camera", "analytic", "--duration", "0.1",
                          "--quiet", "--out", tmp_path / "run")
    assert "renderer" not in summary
    assert str(np.load(tmp_path / "run" / "log.npz")["renderer"]) == ""
