"""The ensemble's constants are grouped by numba's type, found once per kind of value."""

import collections

import numpy as np
import pytest

numba = pytest.importorskip("numba", reason="the compiled ensemble needs numba (pip install "
                            "'vservo[compiled]'; `make test` installs it)")

from vservo.systems import ensemble_loop  # noqa: E402

Pair = collections.namedtuple("Pair", "a b")

VALUES = [
    1.5, 3, 2 ** 63, -2 ** 63, True, None, np.float64(2.0), np.int64(4), np.bool_(False),
    (), (1.0, 2.0), (1.0, 2), Pair(1.0, np.zeros(3)), Pair(np.zeros(3), (None, 1.0)),
    np.zeros((2, 3)), np.zeros((2, 3)).T, np.zeros((4, 4))[::2], np.zeros(3, np.int32),
    "text", (np.ones(2), [1.0, 2.0]),
]


def _readonly():
    x = np.zeros(3)
    x.flags.writeable = False
    return x


@pytest.mark.parametrize("value", [*VALUES, _readonly()], ids=repr)
def test_the_type_found_once_is_numbas_own(value, monkeypatch):
    monkeypatch.setattr(ensemble_loop, "_TYPES", {})
    try:
        expected = numba.typeof(value)
    except ValueError:
        with pytest.raises(ValueError):
            ensemble_loop._numba_type(value)
        return
    assert ensemble_loop._numba_type(value) == expected
    assert ensemble_loop._numba_type(value) == expected, "and from what was kept"


def _typed(values) -> list:
    """The values numba has a type for."""
    out = []
    for value in values:
        try:
            numba.typeof(value)
        except ValueError:
            continue
        out.append(value)
    return out


def test_values_of_one_key_are_of_one_type(monkeypatch):
    monkeypatch.setattr(ensemble_loop, "_TYPES", {})
    typed = _typed([*VALUES, _readonly()])
    assert [ensemble_loop._numba_type(v) for v in typed] == [numba.typeof(v) for v in typed]
    for a in typed:   # one key, one type
        for b in typed:
            if ensemble_loop._type_key(a) is not None and \
                    ensemble_loop._type_key(a) == ensemble_loop._type_key(b):
                assert numba.typeof(a) == numba.typeof(b), (a, b)
