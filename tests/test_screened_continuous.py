"""Tests of the continuum SCSA (sce.screened_continuous): P = 0 limit, quad re-evaluation, refinement."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sce.continuous import solve_continuous
from sce.errors import ConvergenceError
from sce.screened_continuous import ETA_SCSA, _Disc, solve_screened_continuous


H8 = math.log(2) / 8  # coarser than the default ln2/12: keeps the suite fast (Γ accuracy ~5e-6)


@pytest.fixture(scope="module")
def sol8():
    return solve_screened_continuous(0.05, 8, h=H8)


def test_bare_kernel_identity_exact():
    """With P = 0 and Γ = k³ the partitioned quadrature must give eq:cont integ eq's closed form
    (3π/8)[1/3 + (1/q − 1)] q³ /q³ (with the cut-off) — the angular integral eq:angular integral."""
    K = 12
    h = math.log(2) / K
    io = int(math.ceil(-math.log(1e-5) / h))
    d = _Disc(-io * h, io + 2 * K + 1, h, True, i_one=io, dmin=-int(14 / h))
    y, _ = d.rhs(np.zeros(d.N), 0.0, screened=False)
    q = d.x
    ex = np.where(q <= 1, 3 * math.pi / 8 * (4 / 3 - q), 3 * math.pi / 8 / 3 / q**3)
    # 4 decades above the grid bottom (IR truncation ~ (x_lo/q)² below that)
    sel = (q > 0.1) & (q <= 1.0)
    assert np.max(np.abs(y[sel] / ex[sel] - 1)) < 3e-7
    sel = (q > 1.0) & (q < 1.42)  # box corners, beyond the cut-off
    assert np.max(np.abs(y[sel] / ex[sel] - 1)) < 1e-6


@pytest.mark.parametrize("g,h,tol", [pytest.param(0.0, math.log(2) / 12, 5e-5, marks=pytest.mark.slow),
                                     pytest.param(0.05, H8, 3e-6, marks=pytest.mark.slow), (0.5, H8, 3e-6),
                                     pytest.param(3.0, H8, 3e-6, marks=pytest.mark.slow)])
def test_zero_bubble_is_the_bare_continuum_sce(g, h, tol):
    """P = 0 must give eq:cont integ eq (solve_continuous: an exact ODE method, 1e-10)."""
    b = solve_screened_continuous(g, 8, screened=False, h=h)
    c = solve_continuous(g, 8)
    n = np.array([1.0, 2.0, 3.5, 5.0, 7.0, 7.9, 8.0])
    assert np.max(np.abs(b.gamma(n) / c.gamma(n) - 1)) < tol


@pytest.mark.slow
def test_zero_bubble_no_cutoff():
    b = solve_screened_continuous(1.0, math.inf, screened=False, n_range=(1e-2, 1e2))
    c = solve_continuous(1.0, math.inf)
    n = np.geomspace(1e-2, 1e2, 9)
    assert np.max(np.abs(b.gamma(n) / c.gamma(n) - 1)) < 1e-8


class _Splines:
    """Independent interpolants of the solver's node values (degree-7 B-splines in ln n, split at
    the cut-off where Γ is only C¹) — so the quadrature check does not reuse the solver's Lagrange
    interpolation or its quadrature."""

    def __init__(self, sol):
        from scipy.interpolate import make_interp_spline

        u = np.log(sol.n)
        ly = np.log(sol.values / sol.n**3)
        qv = sol.bubble_values / sol.n**4
        self.nmax, self.g, self.n0 = sol.nmax, sol.g, sol.n[0]
        self.ly0, self.q0 = ly[0], qv[0]
        if math.isfinite(sol.nmax):
            i1 = int(np.argmin(np.abs(sol.n - sol.nmax)))
            i2 = int(np.argmin(np.abs(sol.n - 2 * sol.nmax)))
            self.sy = [make_interp_spline(u[: i1 + 1], ly[: i1 + 1], k=7), make_interp_spline(u[i1:], ly[i1:], k=7)]
            self.sq = make_interp_spline(u[: i2 + 1], qv[: i2 + 1], k=7)
        else:
            self.sy = [make_interp_spline(u, ly, k=7)]
            self.sq = make_interp_spline(u, qv, k=7)

    def G(self, k):
        if k < self.n0:
            return k**3 * math.exp(self.ly0)
        sp = self.sy[0] if (len(self.sy) == 1 or k <= self.nmax) else self.sy[1]
        return k**3 * math.exp(float(sp(math.log(k))))

    def P(self, m):
        if math.isfinite(self.nmax) and m >= 2 * self.nmax:
            return 0.0
        if m < self.n0:
            return m**4 * self.q0
        return m**4 * float(self.sq(math.log(m)))


def _gamma_rhs_quad(sol, q, rel=1e-10):
    """g q⁴ + ½∫_{|k|<=n_max} |q×k|⁴/(Γ(k)[|q−k|⁴+P(|q−k|)]) by nested adaptive quad (k-polar)."""
    sp = _Splines(sol)
    G, P, nm = sp.G, sp.P, sol.nmax

    def inner(k):
        def f(t):
            m2 = q * q + k * k - 2 * q * k * math.cos(t)
            m = math.sqrt(max(m2, 1e-300))
            return (q * k * math.sin(t)) ** 4 / (m2 * m2 + P(m))
        pts = [min(abs(1 - k / q), 0.5) * 2] if abs(k - q) < 0.5 * q else None
        v, _ = quad(f, 0, math.pi, points=pts, limit=200, epsabs=0, epsrel=rel)
        return k * v / G(k)

    top = nm if math.isfinite(nm) else 1e5 * q
    edges = sorted({0.0, q / 2, q, min(2 * q, top), top}) if q < top else [0.0, top]
    s = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            v, _ = quad(inner, a, b, limit=200, epsabs=0, epsrel=rel)
            s += v
    return sol.g * q**4 + s  # ½ · 2 (θ in [0, π])


def _bubble_quad(sol, p, rel=1e-10):
    """¼∫ |k×p|⁴/(Γ(k)Γ(|p−k|)) over |k| <= n_max, |p−k| <= n_max, nested quad (k-polar)."""
    sp = _Splines(sol)
    G, nm = sp.G, sol.nmax

    def inner(k):
        c = (p * p + k * k - nm * nm) / (2 * p * k)
        if c >= 1:
            return 0.0
        tb = math.acos(max(c, -1.0))

        def f(t):
            m = math.sqrt(max(p * p + k * k - 2 * p * k * math.cos(t), 1e-300))
            return (p * k * math.sin(t)) ** 4 / G(m)
        pts = [min(abs(1 - k / p), 0.5) * 2] if abs(k - p) < 0.5 * p and 2 * abs(1 - k / p) < tb else None
        v, _ = quad(f, 0, tb, points=pts, limit=200, epsabs=0, epsrel=rel)
        return k * v / G(k)

    edges = sorted({0.0, p / 2, min(p, nm), max(nm - p, 0.0), nm})
    s = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        if b > a:
            v, _ = quad(inner, a, b, limit=200, epsabs=0, epsrel=rel)
            s += v
    return 0.5 * s  # ¼ · 2


@pytest.mark.parametrize("q", [1.0, 5.3])
def test_residual_by_independent_quadrature(sol8, q):
    """Γ(q) from the solver vs the equation's right side by scipy quad (off-grid q)."""
    assert _gamma_rhs_quad(sol8, q) == pytest.approx(sol8.gamma(q), rel=3e-6)


@pytest.mark.parametrize("p", [1.3, 6.1])
def test_bubble_by_independent_quadrature(sol8, p):
    assert _bubble_quad(sol8, p) == pytest.approx(sol8.bubble(p), rel=3e-6)


def test_no_cutoff_quad_fast():
    s = solve_screened_continuous(1.0, math.inf, n_range=(0.1, 3.0), h=math.log(2) / 6, decades_below=3)
    assert _gamma_rhs_quad(s, 0.7) == pytest.approx(s.gamma(0.7), rel=1e-7)


def test_screening_lowers_gamma(sol8):
    c = solve_continuous(0.05, 8)
    n = np.arange(1, 9, dtype=float)
    r = sol8.gamma(n) / c.gamma(n)
    assert np.all(r < 1) and np.all(np.diff(r) > 0)  # strongest at small n


@pytest.mark.slow
def test_grid_refinement_and_quad_tight():
    """Default h = ln2/12 against ln2/16, and the fine solution against nested quad."""
    a = solve_screened_continuous(0.05, 8, h=math.log(2) / 12)
    b = solve_screened_continuous(0.05, 8, h=math.log(2) / 16)
    n = np.array([1.0, 2.0, 4.0, 8.0, 11.0])
    assert np.max(np.abs(a.gamma(n) / b.gamma(n) - 1)) < 3e-7
    for q in (1.0, 5.3, 11.0):
        assert _gamma_rhs_quad(b, q) == pytest.approx(b.gamma(q), rel=1e-7)
    # P near 2 n_max converges slowest (P is non-smooth at p = n_max and 2 n_max)
    assert _bubble_quad(b, 12.5) == pytest.approx(b.bubble(12.5), rel=1e-6)


@pytest.mark.slow
def test_no_cutoff_quad_and_ir_exponent():
    """n_max = ∞: residual by quad, and the IR exponent against the exact root of the
    scale-invariant SCSA equations, η = 4/(1+√15) (d_c = 1, D = 2)."""
    s = solve_screened_continuous(1.0, math.inf, n_range=(1e-6, 10.0), h=math.log(2) / 6)
    for q in (1e-3, 0.7, 5.0):
        assert _gamma_rhs_quad(s, q) == pytest.approx(s.gamma(q), rel=1e-7)
    assert 4 - s.local_exponent(1e-6) == pytest.approx(ETA_SCSA, rel=1e-6)
    # g-scaling Γ(n) = g⁻³ G̃(g n): a second g is the same curve
    s2 = solve_screened_continuous(0.25, math.inf, n_range=(4e-6, 40.0), h=math.log(2) / 6)
    assert s2.gamma(4.0) == pytest.approx(0.25**-3 * s.gamma(1.0), rel=1e-12)


def test_bad_input():
    with pytest.raises(ValueError):
        solve_screened_continuous(0.0, math.inf)
    with pytest.raises(ValueError):
        solve_screened_continuous(-1.0, 8)
    with pytest.raises(ValueError):
        solve_screened_continuous(0.1, 8, h=0.1)
    with pytest.raises(ValueError):
        solve_screened_continuous(0.1, 8, n_range=(1.0, 100.0))
    with pytest.raises(ConvergenceError):
        solve_screened_continuous(0.1, 8, maxiter=1, tol=1e-16, h=math.log(2) / 4)


@pytest.mark.slow
def test_scale_invariant_exponent_equation():
    """In the screened IR (P >> m⁴) Γ = A q^{4−η}, P = B p^{2+2η} solve the equations iff
    2 I₁(η) = I₂(η) with I₁ = ∫d²k |e×k|⁴ k^{η−4}|e−k|^{−2−2η}, I₂ = ∫d²k |e×k|⁴ (k|e−k|)^{η−4}
    (A cancels).  Its root, by nested quad, is the SCSA η = 4/(1+√15) for d_c = 1: this model's
    prefactors (½ and ¼) are Le Doussal–Radzihovsky's with d_c = 1."""
    from scipy.optimize import brentq

    def J(k, a):
        f = lambda t: math.sin(t) ** 4 * (1 + k * k - 2 * k * math.cos(t)) ** (-a)
        c = min(abs(1 - k), 1.0) if abs(1 - k) > 0 else 1e-3
        return 2 * (quad(f, 0, c, limit=200, epsrel=1e-12)[0] + quad(f, c, math.pi, limit=200, epsrel=1e-12)[0])

    def I(eta, a):
        h = lambda u: math.exp(u) ** (2 + eta) * J(math.exp(u), a)
        return sum(quad(h, lo, hi, limit=400, epsrel=1e-11)[0]
                   for lo, hi in [(-60, -5), (-5, -0.5), (-0.5, 0), (0, 0.5), (0.5, 5), (5, 80)])

    root = brentq(lambda e: 2 * I(e, 1 + e) - I(e, (4 - e) / 2), 0.78, 0.84, xtol=1e-10)
    assert root == pytest.approx(ETA_SCSA, rel=1e-8)
