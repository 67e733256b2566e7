"""The contract of sce.solution: every solution answers residual, iterations, grid, values,
gamma(...) and structure_factor(...) the same way."""
import dataclasses
import math

import numpy as np
import pytest

from sce.continuous import solve_continuous
from sce.lattice import solve_lattice
from sce.screened import solve_screened_continuous, solve_screened_lattice
from sce.solution import Solution


@pytest.fixture(scope="module")
def continuum():
    return [solve_continuous(0.1, 20), solve_continuous(0.1, math.inf),
            solve_screened_continuous(0.5, 4, n_range=(1.0, 5.0), h=0.25, decades_below=1.0)]


@pytest.fixture(scope="module")
def lattice():
    return [solve_lattice(0.1, 6, "box"), solve_lattice(0.1, 6, "disk"), solve_screened_lattice(0.1, 4)]


def _common(sol):
    assert isinstance(sol, Solution)
    assert 0 <= sol.residual <= 1e-10 and isinstance(sol.iterations, int)
    assert not hasattr(sol, "converged")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.residual = 0.0


def test_continuum_solutions(continuum):
    for sol in continuum:
        _common(sol)
        n = np.asarray(sol.grid)
        assert n is sol.n and n.shape == np.shape(sol.values)
        inside = (n >= 1.0) & (n <= 4.0)
        np.testing.assert_allclose(sol.gamma(n[inside]), np.asarray(sol.values)[inside], rtol=1e-12)
        assert isinstance(sol.gamma(2.0), float) and sol(2.0) == sol.gamma(2.0)
        assert sol.structure_factor(2.0) == 0.5 / sol.gamma(2.0)
        np.testing.assert_array_equal(sol.structure_factor(np.array([1.5, 3.0])), 0.5 / sol.gamma(np.array([1.5, 3.0])))
        with pytest.raises(ValueError):
            sol.gamma(-1.0)


def test_lattice_solutions(lattice):
    for sol in lattice:
        _common(sol)
        nx, ny = sol.grid
        assert nx.shape == ny.shape == sol.values.shape and nx[sol.nmax + 2, sol.nmax] == 2
        assert sol.gamma(2, -1) == sol.values[sol.nmax + 2, sol.nmax - 1] and sol(2, -1) == sol.gamma(2, -1)
        np.testing.assert_array_equal(sol.gamma(np.array([1, 2]), np.array([0, 1])),
                                      [sol.values[sol.nmax + 1, sol.nmax], sol.values[sol.nmax + 2, sol.nmax + 1]])
        assert sol.structure_factor(1, 1) == 0.5 / sol.gamma(1, 1)
        assert not sol.values.flags.writeable and not sol.axis.flags.writeable
        with pytest.raises(ValueError):
            sol.gamma(0, 0)


def test_screened_continuum_does_not_change_when_asked():
    """A cut-off solution's Γ above n_max is computed at construction: asking for it changes nothing."""
    sol = solve_screened_continuous(0.5, 4, n_range=(1.0, 5.0), h=0.25, decades_below=1.0)
    before = sol.ly.copy()
    v = sol.gamma(np.array([4.5, 5.0]))
    np.testing.assert_array_equal(sol.ly, before)
    assert np.all(np.isfinite(v)) and not sol.ly.flags.writeable
    with pytest.raises(ValueError):
        sol.gamma(5.5)
