"""The compiled steps kept on disk are checked before they run, never run as they are.

A step file (``$VSERVO_CACHE/step_<key>.py``) is what vservo wrote for its key, or it is
written again: an entry edited by hand, cut short mid-token or empty is a miss, compiled
again, and a warning names it. numba's own cache files beside it are pickles that numba
loads by the step file's content alone, so a folder that others can write is not used
to keep anything: the step is compiled for the process only, and a warning says why.
"""

import os
import pickle
import sys
import types
import warnings

import pytest
from test_compiled_step import TWO_LAWS, _module, _step_result, _toy_loop

from vservo.systems import compiled_step

pytest.importorskip("numba", reason="the compiled step needs numba (pip install "
                    "'vservo[compiled]'; `make test` installs it)")

EXPECTED = -2.0 * (1.0 + 0.5 * 2.0) - 3.0
"""The toy law's torque after one instant (see test_compiled_step._step_result)."""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache folder of the test's own; nothing compiled yet in this process."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("VSERVO_CACHE", str(folder))
    monkeypatch.setattr(compiled_step, "_STEPS", {})
    return folder


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy law's loop, its module imported from a file of the test."""
    return _toy_loop(_module(tmp_path, monkeypatch, "cached_law", TWO_LAWS))


def entry(folder):
    """The one step file in ``folder``."""
    (path,) = folder.glob("step_*.py")
    return path


def again(loop, monkeypatch) -> tuple[float, list[str]]:
    """The torque of ``loop`` compiled as in a new process, and the warnings said."""
    monkeypatch.setattr(compiled_step, "_STEPS", {})
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        torque = _step_result(loop)
    return torque, [str(w.message) for w in said]


NEGATED = "    A[0] = -A[0]\n"
"""A last line of the step that negates its torque: a hand edit that runs."""


def edited(text: str) -> str:
    """The step with its torque negated (the step is the file's last function)."""
    assert text.endswith(")\n") and text.splitlines()[-1].startswith("    _store(A, 0, ")
    return text + NEGATED


@pytest.mark.parametrize("damage", ["edited", "cut short", "empty", "not text"])
def test_a_damaged_cache_entry_is_compiled_again_and_said(damage, cache, toy, monkeypatch):
    assert _step_result(toy) == EXPECTED
    path = entry(cache)
    written = path.read_text()
    path.write_bytes({"edited": edited(written).encode(),
                      "cut short": written[:len(written) // 2].encode(),
                      "empty": b"", "not text": b"\xff\xfe\x00step"}[damage])
    torque, said = again(toy, monkeypatch)
    assert torque == EXPECTED, "the damaged entry ran"
    assert len(said) == 1 and str(path) in said[0] and "compiled again" in said[0], said
    assert path.read_text() == written, "the entry is what vservo writes for its key"
    assert again(toy, monkeypatch) == (EXPECTED, []), "a good entry is used without a word"


def test_an_entry_of_another_key_is_not_run_under_this_one(cache, toy, tmp_path,
                                                           monkeypatch):
    """Another step's file renamed to this key (its code well formed) is a miss."""
    assert _step_result(toy) == EXPECTED
    other = _toy_loop(_module(tmp_path, monkeypatch, "other_law", TWO_LAWS.replace(
        "def torque(", "def unused(").replace("def other_torque(", "def torque(")))
    assert _step_result(other) != EXPECTED
    mine, theirs = sorted(cache.glob("step_*.py"), key=lambda p: "cached_law" in p.read_text())
    os.replace(mine, theirs)   # the other law's step under the toy law's key
    torque, said = again(toy, monkeypatch)
    assert torque == EXPECTED and len(said) == 1 and str(theirs) in said[0]


@pytest.mark.parametrize("who", ["group", "others"])
def test_a_cache_folder_others_can_write_keeps_nothing_and_runs_nothing_of_it(
        who, cache, toy, monkeypatch):
    """Nothing of it runs, nothing is written there, and the folder is left as it is (it
    may be the user's own, named by VSERVO_CACHE)."""
    assert _step_result(toy) == EXPECTED
    path = entry(cache)
    path.write_text(edited(path.read_text()))   # planted by whoever can write there
    mode = 0o770 if who == "group" else 0o707
    cache.chmod(mode)
    torque, said = again(toy, monkeypatch)
    assert torque == EXPECTED, "a file of a folder others can write ran"
    assert len(said) == 1 and f"{cache} can be written by others" in said[0], said
    assert "for this process only" in said[0]
    assert cache.stat().st_mode & 0o777 == mode, "the folder was changed"
    cache.chmod(0o700)
    assert path.read_text().endswith(NEGATED), "nothing was written there"


def test_a_new_cache_folder_is_the_users_alone(cache, toy):
    assert _step_result(toy) == EXPECTED
    assert cache.stat().st_mode & 0o777 == 0o700


def test_the_command_says_a_warning_in_one_line(monkeypatch, capsys):
    """A warning (a cache entry compiled again, say) is one ``vservo: warning:`` line."""
    from vservo.cli import scenario_cmds
    from vservo.cli.main import main

    def warns(args):
        warnings.warn("step_x.py: not the step vservo writes\nwritten again", stacklevel=1)
        return 0

    monkeypatch.setattr(scenario_cmds, "_scenarios", warns)
    assert main(["scenarios"]) == 0
    assert capsys.readouterr().err == ("vservo: warning: step_x.py: not the step vservo "
                                       "writes written again\n")


class Gone:
    """An object of a module that a later process cannot import."""


def _unreadable_index(damage: str) -> bytes:
    """numba's index data that cannot be loaded: not a pickle, or a pickle of an object
    of a module that is not there (an index written where the law's module was
    importable by name, read where it is not: CI's ``proportional_law``)."""
    if damage == "not a pickle":
        return b"not a pickle"
    module = types.ModuleType("vservo_test_gone_module")
    module.Gone, Gone.__module__ = Gone, module.__name__
    sys.modules[module.__name__] = module
    try:
        return pickle.dumps((0.0, {"overload": Gone()}))
    finally:
        del sys.modules[module.__name__]
        Gone.__module__ = __name__


@pytest.mark.parametrize("damage", ["not a pickle", "a module gone"])
def test_an_index_numba_cannot_read_is_compiled_again_for_the_process_and_said(
        damage, cache, toy, monkeypatch):
    assert _step_result(toy) == EXPECTED
    (index,) = (cache / "__pycache__").glob("*.nbi")
    with open(index, "rb") as handle:
        version = pickle.load(handle)
    with open(index, "wb") as handle:
        pickle.dump(version, handle)
        handle.write(_unreadable_index(damage))
    torque, said = again(toy, monkeypatch)
    assert torque == EXPECTED
    assert len(said) == 1 and "cannot be read" in said[0] and str(cache) in said[0], said


def test_an_ensembles_step_is_kept_on_disk_and_loaded_by_a_later_process(cache, monkeypatch):
    from vservo.diagrams.ensemble import MakeEnsembleDiagram
    from vservo.diagrams.scenario import load_scenario

    def ensemble_step():
        starts = [load_scenario("kelly-static", [f"robot.q0_deg=[{q1}, 70.0]",
                                                 "simulation.compiled=true"])
                  for q1 in (10.0, 12.0)]
        return MakeEnsembleDiagram(starts, compiled=True).block._step._wrapper

    first = ensemble_step()
    (kept,) = cache.glob("ensemble_*.py")
    assert first.stats.cache_misses and not first.stats.cache_hits, "compiled, then kept"
    assert any((cache / "__pycache__").glob(f"{kept.stem}*.nbi"))
    monkeypatch.setattr(compiled_step, "_STEPS", {})   # as a new process
    later = ensemble_step()
    assert later is not first
    assert later.stats.cache_hits and not later.stats.cache_misses, "loaded, not compiled"
