"""Checks the ensemble's tests share: a run of an ensemble is the same run alone."""

import numpy as np
import pytest


def same_columns(alone: dict, together: dict) -> None:
    """The same columns, of the same shapes, equal to 1e-9."""
    assert together.keys() == alone.keys()
    for name, value in alone.items():
        assert together[name].shape == value.shape, name
        if value.size:
            assert np.max(np.abs(together[name] - value)) < 1e-9, name


def same_values(alone, together) -> None:
    """Equal, numbers to 1e-9 (a row or a summary: dicts, lists, arrays, numbers, text)."""
    if isinstance(alone, dict):
        assert together.keys() == alone.keys()
        for key, value in alone.items():
            same_values(value, together[key])
    elif isinstance(alone, (list, tuple, np.ndarray)):
        np.testing.assert_allclose(np.asarray(together, float), np.asarray(alone, float),
                                   rtol=0, atol=1e-9)
    elif isinstance(alone, float):
        assert together == pytest.approx(alone, rel=0, abs=1e-9, nan_ok=True)
    else:
        assert together == alone


def same_run(alone, together) -> None:
    """A run's log in an ensemble is its log alone: status, stop, health, every column."""
    assert (together.status, together.stop_reason, together.duration_s) == \
        (alone.status, alone.stop_reason, alone.duration_s)
    assert together.health == alone.health
    same_columns(alone.control, together.control)
    same_columns(alone.signals, together.signals)


HOW_IT_RAN = {"form", "form_note", "sample_wall_time_s", "wall_time_s", "realtime_factor"}
"""The columns that say how and how fast a row's run ran, not what it gave."""

ENSEMBLE = "ensemble form: "
"""How the ``form_note`` of a run in an ensemble begins."""


def what(rows) -> list[dict]:
    """The rows by sample, without the columns that say how they ran."""
    return sorted(({k: v for k, v in r.items() if k not in HOW_IT_RAN} for r in rows),
                  key=lambda r: r["sample_id"])


def same_rows(alone, together) -> None:
    """The same rows but for how they ran, numbers to 1e-9 (an ensemble's arithmetic is
    not a single run's operation for operation: the compiled steps may differ in rounding)."""
    alone, together = what(alone), what(together)
    assert [r["sample_id"] for r in together] == [r["sample_id"] for r in alone]
    for a, t in zip(alone, together, strict=True):
        same_values(a, t)
