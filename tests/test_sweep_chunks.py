"""A sweep's chunk of samples of several loop structures: one ensemble per structure.

A key that changes the loop's structure (here the control period) splits the chunk:
each group of two or more samples of one structure is one ensemble, a sample alone in
its structure runs by itself; every row is the one the sample gives run by itself.
"""

import pytest
from ensemble_checks import ENSEMBLE, same_rows

from vservo.analysis.batch.chunks import ONLY_ONE
from vservo.analysis.batch.worker import ALONE, run_samples
from vservo.diagrams.ensemble import ENSEMBLE_KINDS, kelly_ensemble_run
from vservo.diagrams.scenario import load_scenario, scenario_to_data

pytest.importorskip("numba", reason="the ensemble's step is compiled (numba)")

MIXED = [(0.0025, 100.0), (0.005, 120.0), (0.0025, 140.0), (0.005, 160.0), (0.002, 130.0)]
"""Per sample, (T_c, gain): two samples of each of two control periods, one of a third."""


def _rows(ensemble: bool) -> list[dict]:
    data = scenario_to_data(load_scenario("kelly-static", ["camera.feature_noise_px=0.3"]))
    samples = [{"index": i, "seed": i, "values": {"timing.T_c": T_c, "controller.K": K,
                                                   "faults.seed": i}}
               for i, (T_c, K) in enumerate(MIXED)]
    return run_samples(data, samples, {"camera": "analytic", "duration": 0.5,
                                       "ensemble": ensemble})


def test_a_chunk_of_two_loop_structures_runs_as_two_ensembles_each_row_as_alone():
    together, alone = _rows(True), _rows(False)
    same_rows(alone, together)
    assert all(row["error"] is None and row["status"] == "ok" for row in together)
    notes = [row["form_note"] for row in together]
    for note in notes[:4]:
        assert note.startswith(ENSEMBLE) and "(2 of its " in note, note
        assert "its chunk split into its 3 loop structures" in note, note
    assert notes[0] == notes[2] and notes[1] == notes[3]
    assert notes[4].startswith(f"{ALONE}: {ONLY_ONE} -- "), notes[4]


def test_a_chunk_split_by_structure_makes_the_loop_of_each_start_once(monkeypatch):
    made = []

    def counted(scenario, outer_loop=None):
        made.append(scenario.controller.K)
        return kelly_ensemble_run(scenario, outer_loop)

    monkeypatch.setitem(ENSEMBLE_KINDS, "kelly", counted)
    rows = _rows(True)
    assert all(row["form_note"].startswith(ENSEMBLE) for row in rows[:4])
    assert sorted(made) == sorted([K, K] for _, K in MIXED)


def test_a_chunk_split_by_structure_compares_each_starts_structure_once(monkeypatch):
    from vservo.diagrams import ensemble

    described = []
    real = ensemble._structure
    monkeypatch.setattr(ensemble, "_structure", lambda run: described.append(run) or real(run))
    rows = _rows(True)
    assert all(row["form_note"].startswith(ENSEMBLE) for row in rows[:4])
    assert len(described) == len({id(run) for run in described}) == len(MIXED)
