"""sce.checks: one rule and one message per input, and every solver applies them."""
import math

import numpy as np
import pytest

from sce.checks import (MAX_G_NMAX4, check_g, check_lattice_kind, check_maxiter, check_nmax, check_scale,
                        check_tol)
from sce.continuous import solve_continuous
from sce.lattice import solve_lattice
from sce.screened import solve_screened_continuous, solve_screened_lattice


def test_g():
    assert check_g(0) == 0.0 and check_g("0.5") == 0.5 and check_g(np.float32(2)) == 2.0
    for bad in (-1e-300, math.nan, math.inf, "x", None, True):
        with pytest.raises(ValueError, match="g must be a finite real number >= 0"):
            check_g(bad)


def test_nmax():
    assert check_nmax(20) == 20 and check_nmax(20.0) == 20 and check_nmax(np.int64(3)) == 3
    assert check_nmax(math.inf) == math.inf and check_nmax(float("inf")) == math.inf
    assert isinstance(check_nmax(7.0), int)
    for bad in (0, 0.5, 2.5, -math.inf, math.nan, "20", None, True):
        with pytest.raises(ValueError, match=r"nmax must be a finite integer >= 1 or inf"):
            check_nmax(bad)
    with pytest.raises(ValueError, match=r"nmax must be a finite integer >= 1, got inf"):
        check_nmax(math.inf, lattice=True)


def test_kind_tol_maxiter():
    assert check_lattice_kind("disk") == "disk"
    with pytest.raises(ValueError, match="lattice must be one of"):
        check_lattice_kind("hex")
    assert check_tol(1e-12) == 1e-12 and check_tol(1) == 1.0
    for bad in (0, -1e-3, 1.5, math.nan, "1e-3"):
        with pytest.raises(ValueError, match=r"tol must be a real number in \(0, 1\]"):
            check_tol(bad)
    assert check_maxiter(np.int32(5)) == 5
    for bad in (0, 2.0, True):
        with pytest.raises(ValueError, match="maxiter must be an integer >= 1"):
            check_maxiter(bad)


def test_scale():
    check_scale(0.0, 1e100)  # g = 0: Γ(n_max) ~ n_max³ bounds n_max
    with pytest.raises(ValueError, match="n_max\\^3 = 1e\\+101\\^3 is too large: the largest representable is 1e"):
        check_scale(0.0, 1e101)
    check_scale(MAX_G_NMAX4 / 20**4 * (1 - 1e-12), 20)
    with pytest.raises(ValueError, match="largest representable is 1e"):
        check_scale(MAX_G_NMAX4 / 20**4 * 1.01, 20)


@pytest.mark.parametrize("solve", [
    lambda g, nmax: solve_continuous(g, nmax),
    lambda g, nmax: solve_lattice(g, nmax),
    lambda g, nmax: solve_screened_lattice(g, nmax),
    lambda g, nmax: solve_screened_continuous(g, nmax),
])
def test_every_solver_applies_the_rules(solve):
    for g, nmax, msg in ((-1, 4, "g must be"), (0.1, 2.5, "nmax must be"), (0.1, 0, "nmax must be"),
                         (1e308, 4, "largest representable")):
        with pytest.raises(ValueError, match=msg):
            solve(g, nmax)


def test_integers_beyond_float64_are_value_errors():
    """A Python int too large for float64 (float() raises OverflowError) is bad input, not a crash."""
    from sce.checks import check_g, check_nmax
    with pytest.raises(ValueError, match="g must be"):
        check_g(10**400)
    with pytest.raises(ValueError, match="nmax must be"):
        check_nmax(10**400)
