"""Tests of the continuous SCE solver (eq:cont integ eq) against exact solutions, quad and mpmath."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sce import ConvergenceError
from sce.continuous import GAMMA_C, Y_STAR, solve_continuous, solve_continuous_mp

CASES = [(0.0, 20), (0.01, 20), (0.1, 20), (0.5, 20), (1.0, 20), (5.0, 20), (0.02, 128), (0.3, 1),
         (1e3, 10), (2.0, 1000), (1e-4, 5), (0.1, math.inf), (2.0, math.inf), (1e-3, math.inf)]


def quad_residual(sol, n):
    """Relative residual of eq:cont integ eq at n, integrals by scipy quad in ln k (independent of the solver)."""
    g, nmax = sol.g, sol.nmax
    G = sol.gamma
    lo = math.log(n) - 60.0  # k^6/Γ ~ k^3: the neglected part is e^{-180}
    J = quad(lambda t: math.exp(6 * t) / G(math.exp(t)), lo, math.log(n), epsabs=0, epsrel=1e-13, limit=400)[0]
    top = math.log(nmax) if math.isfinite(nmax) else math.log(n) + 60.0 + (math.log(1 / g) if g > 0 else 0)
    I = quad(lambda t: math.exp(2 * t) / G(math.exp(t)), math.log(n), top, epsabs=0, epsrel=1e-13, limit=400)[0]
    rhs = g * n**4 + 3 * math.pi / 8 * (J + n**4 * I)
    return abs(G(n) - rhs) / G(n)


@pytest.mark.parametrize("g,nmax", CASES)
def test_quad_residual_at_random_n(g, nmax, rng):
    sol = solve_continuous(g, nmax)
    top = nmax if math.isfinite(nmax) else 1e4 / max(g, 1e-2)
    for n in np.exp(rng.uniform(math.log(1e-3), math.log(top), 4)):
        assert quad_residual(sol, float(n)) <= 1e-10, n
    assert sol.residual <= 1e-11


@pytest.mark.parametrize("nmax", [1, 3, 7, 20, 64, 1000])
def test_critical_gamma_exact_solution(nmax):
    """At γ = 3√(2π)/8 the exact solution is Γ = √(π/2) n³ (float γ may be off γ_c by an ulp)."""
    for gam in (GAMMA_C, GAMMA_C * (1 + 1e-13), GAMMA_C * (1 - 1e-13)):
        sol = solve_continuous(gam / nmax, nmax)
        n = np.geomspace(1e-3, nmax, 50)
        assert np.max(np.abs(sol.gamma(n) / (Y_STAR * n**3) - 1)) <= 1e-10


def test_no_cutoff_g0_exact():
    sol = solve_continuous(0.0, math.inf)
    n = np.geomspace(1e-3, 1e4, 30)
    np.testing.assert_allclose(sol.gamma(n), Y_STAR * n**3, rtol=1e-15)
    assert quad_residual(sol, 3.0) <= 1e-10  # and it really solves the equation


@pytest.mark.parametrize("gam", [0.0, 0.2, 0.9, 1.0, 3.0, 100.0, 1e6])
def test_small_n_limit(gam):
    """Γ/n³ -> √(π/2) as n -> 0 for every γ, approaching like a power of n."""
    sol = solve_continuous(gam / 20, 20)
    n = np.array([1e-2, 1e-4, 1e-6]) / max(gam, 1)
    dev = np.abs(sol.gamma(n) / n**3 / Y_STAR - 1)
    assert dev[-1] <= 1e-5
    assert np.all(np.diff(dev) <= 0)


def test_large_gamma_A_infinity():
    """Γ(n_max)/n_max⁴ -> A_∞ = (g/2)[1 + √(1 − 3π/(4γ²))] (eq:A>) with relative gap O(γ⁻²)."""
    nmax = 50
    gaps = []
    for gam in (10.0, 20.0, 40.0, 80.0):
        g = gam / nmax
        A_inf = g / 2 * (1 + math.sqrt(1 - 3 * math.pi / (4 * gam**2)))
        gaps.append(abs(solve_continuous(g, nmax).gamma(nmax) / nmax**4 / A_inf - 1))
    gaps = np.array(gaps)
    assert gaps[0] < 2 / 10.0**2
    np.testing.assert_allclose(gaps[:-1] / gaps[1:], 4.0, rtol=0.05)  # ∝ γ⁻²


def test_large_g_first_order_linear():
    """For g >> 1, Γ = g n⁴ [1 + ε(1 − n²/(2n_max²))], ε = 3π/(8g²n²) (eq:lin stat 2 pt w cutoff), to the
    order it claims: the remainder is second order, O(ε² ln(g n)) — the log comes from k ≲ 1/g in
    ∫₀ⁿ k⁵/Γ, where the 1/g² expansion breaks down."""
    nmax = 20
    n = np.arange(1, nmax + 1, dtype=float)
    ratios = []
    for g in (5.0, 20.0, 80.0):
        lin = g * n**4 * (1 + 3 * math.pi / (8 * g**2 * n**2) * (1 - 0.5 * (n / nmax) ** 2))
        rel = np.abs(solve_continuous(g, nmax).gamma(n) / lin - 1)
        eps = 3 * math.pi / (8 * g**2 * n**2)
        assert np.all(rel < eps), "the first-order result is not even first-order accurate"
        ratios.append(rel / (eps**2 * (1 + np.log(g * n))))
    ratios = np.array(ratios)
    assert np.all(ratios < 1.0)
    assert np.all(np.abs(ratios[2] / ratios[1] - 1) < 0.15)  # the remainder has the stated form


@pytest.mark.parametrize("g,nmax", [(0.0, 20), (0.1, 20), (0.05, 8), (1.0, 20), (40.0, 25), (0.1, math.inf),
                                    (GAMMA_C * 1.001, 1), (GAMMA_C * 0.999, 1)])
def test_float_matches_mpmath(g, nmax, rng):
    ref = solve_continuous_mp(g, nmax, dps=30)
    sol = solve_continuous(g, nmax)
    top = nmax if math.isfinite(nmax) else 1e5
    n = np.concatenate([np.exp(rng.uniform(math.log(1e-4), math.log(top), 6)), [top]])
    exact = np.array([float(v) for v in ref.gamma(list(n))])
    np.testing.assert_allclose(sol.gamma(n), exact, rtol=1e-10, atol=0)


def test_mpmath_path_residual():
    """The mpmath solution satisfies the integral equation to ~25 digits (mpmath.quad)."""
    import mpmath

    ref = solve_continuous_mp("0.1", 20, dps=30)
    with mpmath.workdps(30):
        n = mpmath.mpf("3.7")
        G = ref.gamma
        J = mpmath.quad(lambda k: k**5 / G(k), [0, 1, n])
        I = mpmath.quad(lambda k: k / G(k), [n, 10, 20])
        rhs = mpmath.mpf("0.1") * n**4 + 3 * mpmath.pi / 8 * (J + n**4 * I)
        assert abs(G(n) / rhs - 1) < mpmath.mpf(10) ** -25


def test_scalings():
    """Finite n_max: Γ depends on γ only, Γ(n) = n_max³ G(n/n_max); n_max = ∞: Γ(n) = g⁻³ G̃(g n)."""
    a, b = solve_continuous(0.1, 20), solve_continuous(0.01, 200)
    x = np.geomspace(1e-3, 1, 20)
    np.testing.assert_allclose(a.gamma(20 * x) / 20**3, b.gamma(200 * x) / 200**3, rtol=1e-12)
    a, b = solve_continuous(0.1, math.inf), solve_continuous(0.4, math.inf)
    s = np.geomspace(1e-3, 1e3, 20)
    np.testing.assert_allclose(0.1**3 * a.gamma(s / 0.1), 0.4**3 * b.gamma(s / 0.4), rtol=1e-12)


def test_large_nmax_approaches_no_cutoff():
    """At fixed g and n, n_max -> ∞ converges to the n_max = ∞ solution."""
    g, n = 0.1, np.array([1.0, 5.0, 20.0])
    ref = solve_continuous(g, math.inf).gamma(n)
    d = [np.max(np.abs(solve_continuous(g, nm).gamma(n) / ref - 1)) for nm in (200, 2000, 20000)]
    assert d[0] > d[1] > d[2]
    assert d[2] < 1e-6


def test_refinement_convergence():
    """Coarser trajectories (low Taylor order, loose per-step tolerance) converge to the reference
    as the tolerance is refined."""
    ref = solve_continuous_mp(0.1, 20, dps=25)
    n = np.array([0.3, 1.0, 4.0, 11.0, 20.0])
    exact = np.array([float(v) for v in ref.gamma(list(n))])
    errs = []
    for rtol in (1e-4, 1e-6, 1e-8, 1e-10):
        sol = solve_continuous(0.1, 20, taylor_order=8, rtol=rtol, tol=1.0)
        errs.append(np.max(np.abs(sol.gamma(n) / exact - 1)))
    errs = np.array(errs)
    assert np.all(errs[1:] < errs[:-1] / 10)
    assert errs[-1] < 1e-9


def test_nonconvergence_raises():
    with pytest.raises(ConvergenceError) as e:
        solve_continuous(0.1, 20, taylor_order=4, rtol=1e-2)
    assert e.value.residual > 1e-11


def test_local_exponent_matches_finite_difference():
    sol = solve_continuous(0.05, 100)
    n = np.array([0.5, 3.0, 30.0, 90.0])
    h = 1e-5
    fd = (np.log(sol.gamma(n * (1 + h))) - np.log(sol.gamma(n * (1 - h)))) / (np.log1p(h) - np.log1p(-h))
    np.testing.assert_allclose(sol.local_exponent(n), fd, rtol=1e-7)


def test_derivative_identity_at_cutoff():
    """Γ'(n_max) = 4 g n_max³ (the paper's derivative identity)."""
    for g, nmax in [(0.01, 20), (0.5, 20), (3.0, 7)]:
        sol = solve_continuous(g, nmax)
        dG = sol.local_exponent(nmax) * sol.gamma(nmax) / nmax
        assert abs(dG / (4 * g * nmax**3) - 1) < 1e-10


@pytest.mark.parametrize("g,nmax", [(-0.1, 20), (float("nan"), 20), (float("inf"), 20), (0.1, 0.5), (0.1, float("nan")),
                                    ("x", 20)])
def test_bad_input(g, nmax):
    with pytest.raises(ValueError):
        solve_continuous(g, nmax)


def test_gamma_domain():
    sol = solve_continuous(0.1, 20)
    for bad in (0.0, -1.0, 21.0, float("nan")):
        with pytest.raises(ValueError):
            sol.gamma(bad)
