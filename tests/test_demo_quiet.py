"""`make demo` says only what is news: no installer's notes, no server of an offline page.

The editable install of vservo maps its top-level folders (api/, systems/, ...) onto the
``vservo`` package (pyproject.toml's package-dir), which setuptools serves with a meta
path finder and announces with a multi-line "Editable installation." warning about
folders named like the package (there is none: the import package is ``vservo``, its
folders are not); pip shows a local project's build warnings. The replay page of ``run
--html`` opens offline, yet Drake's Meshcat, which records it, logs that it listens on
a port.
"""

import argparse
import logging
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from vservo.cli import run_cmd

ROOT = Path(__file__).resolve().parent.parent

SETUPTOOLS_NOTE = ("Editable installation.\n!!\n\n        ****\n        Please be careful with "
                   "folders in your working directory with the same\n        name as your "
                   "package as they may take precedence during imports.\n")
"""The warning setuptools (>= 77, the build's) emits for an editable install like ours."""


def install_commands() -> list[list[str]]:
    """The Makefile's editable installs of vservo, as ``make -n`` would run them."""
    dry = subprocess.run(["make", "-n", "-B", "-C", str(ROOT), ".venv/.installed",
                          ".venv/.installed-test"], capture_output=True, text=True, check=True)
    return [shlex.split(line) for line in dry.stdout.splitlines()
            if "pip install" in line and " -e " in line]


def backend_warns(environment: dict) -> str:
    """What a build backend's warning of SETUPTOOLS_NOTE prints, under ``environment``."""
    emit = f"import warnings; warnings.warn({SETUPTOOLS_NOTE!r}, UserWarning)"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    return subprocess.run([sys.executable, "-c", emit], capture_output=True, text=True,
                          env={**env, **environment}, check=True).stderr


def test_the_editable_install_silences_setuptools_note_on_the_package_folders():
    commands = install_commands()
    assert len(commands) == 2, commands   # make demo's, and make test's
    assert "Editable installation." in backend_warns({}), "the check can see the warning"
    for words in commands:
        environment = dict(w.split("=", 1) for w in words[:words.index("-m") - 1])
        assert backend_warns(environment) == "", (words, "the warning still shows")


@pytest.mark.parametrize("live", [False, True])
def test_meshcat_for_an_offline_replay_does_not_announce_its_server(live, capfd, caplog):
    caplog.set_level(logging.INFO, logger="drake")   # Drake's log as a user's session has it
    meshcat = run_cmd._meshcat(argparse.Namespace(html=True, meshcat=live))
    err = capfd.readouterr().err
    assert not [r.message for r in caplog.records if "listening" in r.message]
    assert logging.getLogger("drake").level == logging.INFO, "Drake's log level is kept"
    if live:   # the live view: vservo's own line with the URL, and nothing else
        assert err == f"vservo: Meshcat at {meshcat.web_url()}\n"
    else:
        assert err == ""
