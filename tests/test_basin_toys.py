"""The basin machinery on small systems whose basins are known exactly.

x' = -x + x^3 has the basin |x| < 1; x' = (1 - x'Qx) A x (A Hurwitz with QA + A'Q < 0)
has the ellipse x'Qx < 1: inside, x'Qx decreases to 0; its boundary is a set of
equilibria; outside, x'Qx grows without bound.
"""

import math

import numpy as np
import pytest
from pydrake.symbolic import Variable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import SymbolicVectorSystem

from vservo.analysis.basin.region import (
    basin_area,
    boundary_rows,
    largest_disc,
    nearest_failure,
    spacing,
)
from vservo.analysis.basin.system import region_of_attraction, system_starts

Q = np.array([[1.0, 0.3], [0.3, 2.0]])
A = np.array([[-1.0, 2.0], [-2.0, -1.0]])


def _diagram(system):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    return builder.Build()


def _cubic():
    x = Variable("x")
    return _diagram(SymbolicVectorSystem(state=[x], dynamics=[-x + x**3], output=[x]))


def _ellipse():
    x1, x2 = Variable("x1"), Variable("x2")
    level = Q[0, 0] * x1 * x1 + 2 * Q[0, 1] * x1 * x2 + Q[1, 1] * x2 * x2
    dynamics = [(1 - level) * (A[0, 0] * x1 + A[0, 1] * x2),
                (1 - level) * (A[1, 0] * x1 + A[1, 1] * x2)]
    return _diagram(SymbolicVectorSystem(state=[x1, x2], dynamics=dynamics, output=[x1, x2]))


def test_the_cubic_basin_boundary_is_found_within_the_grid():
    grid = np.linspace(-2.0, 2.0, 41)
    rows = system_starts(_cubic(), grid[:, None], duration=8.0, tolerance=1e-3, bound=10.0)
    h = spacing(rows, "x0")
    for row in rows:
        inside = abs(row["x0"]) < 1 - 1e-9
        outside = abs(row["x0"]) > 1 + 1e-9
        assert row["outcome"] == ("converged" if inside else
                                  "diverged" if outside else row["outcome"]), row
    radius = largest_disc(rows, ["x0"], [0.0])
    assert 1.0 <= radius <= 1.0 + h
    assert basin_area(rows, ["x0"]) == pytest.approx(2.0, abs=2 * h)
    assert nearest_failure(rows, ["x0"], [0.0])["outcome"] in ("diverged", "not_converged")


def test_the_cubic_certified_set_is_inside_the_basin_and_not_empty():
    certified = region_of_attraction(_cubic(), [0.0])
    assert certified.proved
    # Where V(x) = 1 along the axis: the edge of the certified interval.
    edge = 1.0 / math.sqrt(certified.value(np.array([1.0])))
    assert 0.5 < edge <= 1.0 + 1e-6
    assert certified.contains([0.9 * edge]) and not certified.contains([1.01])


def _circle(n):
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(angles), np.sin(angles)])


@pytest.mark.slow
def test_the_ellipse_basin_boundary_is_found_within_the_grid():
    axis = np.linspace(-1.5, 1.5, 15)
    starts = np.array([[a, b] for b in axis for a in axis])
    rows = system_starts(_ellipse(), starts, duration=6.0, tolerance=1e-2, bound=20.0)
    h = spacing(rows, "x0")
    level = np.array([[r["x0"], r["x1"]] @ Q @ [r["x0"], r["x1"]] for r in rows])
    outcomes = np.array([r["outcome"] for r in rows])
    # Within a cell of the boundary either outcome is right; elsewhere the true one.
    far_inside, far_outside = level < (1 - 3 * h) ** 2, level > (1 + 3 * h) ** 2
    assert np.all(outcomes[far_inside] == "converged")
    assert np.all(outcomes[far_outside] == "diverged")
    for row in boundary_rows(rows, ["x0", "x1"]):
        x = np.array([row["x0"], row["x1"]])
        assert abs(math.sqrt(x @ Q @ x) - 1.0) < 2 * h * math.sqrt(np.linalg.eigvalsh(Q)[-1])
    semi_minor = 1 / math.sqrt(np.linalg.eigvalsh(Q)[-1])
    # Near its edge a start converges slowly (the edge is a set of equilibria).
    assert largest_disc(rows, ["x0", "x1"], [0, 0]) == pytest.approx(semi_minor, abs=2 * h)
    true_area = math.pi / math.sqrt(np.linalg.det(Q))
    perimeter = 2 * math.pi / math.sqrt(np.linalg.eigvalsh(Q)[0])
    assert basin_area(rows, ["x0", "x1"]) == pytest.approx(true_area, abs=perimeter * h)


def test_the_ellipse_certified_set_is_inside_the_basin_and_not_empty():
    certified = region_of_attraction(_ellipse(), [0.0, 0.0])
    for direction in _circle(72):
        # The edge of the certified set along this direction, V(r d) = 1 (V quadratic).
        r = 1.0 / math.sqrt(certified.value(direction))
        assert r > 0.3
        assert direction @ Q @ direction * r * r <= 1.0 + 1e-6
