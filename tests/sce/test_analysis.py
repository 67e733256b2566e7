import math

import numpy as np
import pytest

from sce.analysis import crossover, fit_cubic_quartic, heuristic_A, regime
from sce.continuous import GAMMA_C, Y_STAR, solve_continuous


def test_fit_recovers_exact_polynomial(rng):
    n = np.arange(1, 21, dtype=float)
    C, A = rng.uniform(0.5, 2), rng.uniform(-0.01, 0.5)
    f = fit_cubic_quartic(n, C * n**3 + A * n**4)
    assert f.C == pytest.approx(C, rel=1e-12) and f.A == pytest.approx(A, rel=1e-10, abs=1e-13)
    assert f.n_c == pytest.approx(abs(C / A), rel=1e-9)
    assert f.rms_rel < 1e-12


def test_fit_is_relative_least_squares():
    """Relative LS: the minimiser of Σ((model − Γ)/Γ)² — its normal equations hold."""
    n = np.arange(1, 11, dtype=float)
    gam = n**3 * (1 + 0.1 * np.sin(n)) + 0.05 * n**4
    f = fit_cubic_quartic(n, gam)
    r = (f(n) - gam) / gam
    np.testing.assert_allclose([np.sum(r * n**3 / gam), np.sum(r * n**4 / gam)], 0, atol=1e-12)


def test_fit_critical_solution_is_pure_cubic():
    sol = solve_continuous(GAMMA_C / 20, 20)
    n = np.arange(1, 21.0)
    f = fit_cubic_quartic(n, sol.gamma(n))
    assert f.C == pytest.approx(Y_STAR, rel=1e-9) and abs(f.A) < 1e-9


def test_heuristic_A():
    A, nc = heuristic_A(0.5, 20, 1.2)
    assert A == pytest.approx(0.5 - 3 * 1.2 / 80) and nc == pytest.approx(1.2 / A)
    assert heuristic_A(0.5, math.inf, 1.2)[0] == 0.5
    assert crossover(1.0, 0.0) == math.inf


@pytest.mark.parametrize("g,nmax,expected", [(5, 20, "linear"), (1, 20, "linear"), (0.5, 20, "intermediate"),
                                             (0.1, 20, "nonlinear"), (0.05, 20, "nonlinear"), (0.0, math.inf, "nonlinear"),
                                             (0.5, math.inf, "intermediate"), (1.5, 1, "linear"), (0.9, 1, "nonlinear")])
def test_regime(g, nmax, expected):
    assert regime(g, nmax) == expected


@pytest.mark.parametrize("args", [([1.0], [1.0]), ([1, 2], [1.0, np.nan]), ([0, 1], [1, 2]), ([1, 2], [1, 2, 3])])
def test_fit_bad_input(args):
    with pytest.raises(ValueError):
        fit_cubic_quartic(*args)


@pytest.mark.parametrize("g", [0.0, 1e-4, 0.1, 3.0])
def test_fit_integers_by_sums_matches_the_exact_sum(g):
    """Beyond exact_max the fit's least-squares sums are summed by Euler–Maclaurin: against the
    fit over every integer (an independent sum) at N = 2·10⁵."""
    from sce.analysis import fit_integers
    from sce.continuous import solve_continuous

    N = 200_000
    sol = solve_continuous(g, N)
    n = np.arange(1, N + 1, dtype=float)
    exact = fit_cubic_quartic(n, sol.gamma(n))
    fast = fit_integers(sol.gamma, N, exact_max=10**5)
    assert fast.A == pytest.approx(exact.A, rel=1e-12)
    assert fast.C == pytest.approx(exact.C, rel=1e-9)
    assert fast.rms_rel == pytest.approx(exact.rms_rel, rel=1e-8)
    small = fit_integers(sol.gamma, 500)
    ref = fit_cubic_quartic(n[:500], sol.gamma(n[:500]))
    assert (small.C, small.A) == (ref.C, ref.A)  # N <= exact_max: the same points, the same numbers
