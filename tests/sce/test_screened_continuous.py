"""Tests of the continuum SCSA (sce.screened_continuous): quadrature identities, the P = 0 limit,
independent nested quadrature of both equations, grid refinement, n_max = ∞."""
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from sce.continuous import solve_continuous
from sce.errors import ConvergenceError
from sce.screened import ETA_SCSA, solve_screened_continuous
from sce.screened_continuum_finite import _CutDisc
from benchmarks.scsa_continuum_accuracy import _graded


@pytest.fixture(scope="module")
def sol8():
    """The default solve (h = 0.1 in the logit coordinate) at g = 0.05, n_max = 8."""
    return solve_screened_continuous(0.05, 8)


# ----------------------------------------------------------------------------- independent reference
_GX, _GW = np.polynomial.legendre.leggauss(8)


class _Ref:
    """Right-hand sides of both equations on a solution's own interpolants (``gamma_full``,
    ``bubble_full``), by nested quadrature that shares nothing with the solver: outer radial
    integral (polar around k = 0) by adaptive scipy quad with breakpoints at the special radii and
    at the Γ interpolant's nodes; inner angle by 8-point Gauss panels split at every angle where the
    other distance crosses an interpolation node (one polynomial piece per panel), at the crossings
    of n_max, 2 n_max, and graded toward θ = 0 (scale |q − k|)."""

    def __init__(self, sol, eps=1e-11, outer_nodes=True):
        self.s, self.nm, self.eps, self.outer_nodes = sol, sol.nmax, eps, outer_nodes
        self.fin = math.isfinite(sol.nmax)
        if hasattr(sol, "disc"):
            x = sol.disc.x
            self.np_, self.ng = np.sort(x[:-1] * sol.nmax), np.sort(x * sol.nmax)
        else:
            self.np_ = self.ng = np.asarray(sol.n)

    _grade = staticmethod(_graded)  # the benchmark's grading of the panels toward θ = 0

    def _rule(self, a, c, extra, top, nodes):
        """Panels on [0, top] for m(θ)² = a − 2c cos θ (node crossings, extra points)."""
        lo, hi = math.sqrt(max(a - 2 * c, 0.0)), math.sqrt(a - 2 * c * math.cos(top))
        mk = nodes[(nodes > lo) & (nodes < hi)]
        th = list(np.arccos(np.clip((a - mk * mk) / (2 * c), -1, 1))) + extra
        e = np.array(sorted(set([0.0, top] + [t for t in th if 0 < t < top])))
        t = 0.5 * (e[1:] - e[:-1])[:, None] * (_GX + 1) + e[:-1, None]
        return t.ravel(), (0.5 * (e[1:] - e[:-1])[:, None] * _GW).ravel()

    def _outer(self, f, lo, top, pts, c):
        if self.outer_nodes:  # the Γ interpolant's stencil changes at its nodes
            nd = self.ng[(self.ng > max(lo, 1e-3 * c)) & (self.ng < min(top, 1e3 * c))]
        else:  # a geometric net only (accuracy ~1e-9)
            nd = c * np.exp(np.arange(-20.0, 14.0))
            nd = nd[(nd > lo) & (nd < top)]
        if len(nd) > 200:
            nd = nd[np.linspace(0, len(nd) - 1, 200).astype(int)]
        e = sorted(set([lo, top] + [p for p in pts if lo < p < top] + list(nd)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return sum(quad(f, a, b, epsabs=0, epsrel=self.eps, limit=500)[0] for a, b in zip(e[:-1], e[1:]))

    def gamma(self, q):
        """g q⁴ + ∫ dk k/Γ(k) ∫_0^π dθ (q k sinθ)⁴ / (m⁴ + P(m))  (= ½ ∫ d²k over the disk)."""
        top = self.nm if self.fin else 0.5 * float(self.s.n[-1])

        def inner(k):
            ex = self._grade(abs(q - k) / math.sqrt(q * k), math.pi)
            for c in ((self.nm, 2 * self.nm) if self.fin else ()):
                cc = (q * q + k * k - c * c) / (2 * q * k)
                if -1 < cc < 1:
                    ex.append(math.acos(cc))
            th, w = self._rule(q * q + k * k, q * k, ex, math.pi, self.np_)
            m2 = (q - k) ** 2 + 4 * q * k * np.sin(0.5 * th) ** 2
            f = (q * k * np.sin(th)) ** 4 / (m2 * m2 + self.s.bubble_full(np.sqrt(m2)))
            return k * float(w @ f) / float(self.s.gamma_full(k))

        pts = [q] + ([abs(q - self.nm), abs(q - 2 * self.nm)] if self.fin else [])
        return self.s.g * q**4 + self._outer(inner, 0.0, top, pts, q)

    def bubble(self, p):
        """½ ∫ dk k/Γ(k) ∫_0^{θ_b} dθ (p k sinθ)⁴ / Γ(|p − k|) over the lens (= ¼ ∫ d²k)."""
        lo, top = (max(0.0, p - self.nm), self.nm) if self.fin else (0.0, 0.5 * float(self.s.n[-1]))

        def inner(k):
            tb = math.pi
            if self.fin:
                c = (p * p + k * k - self.nm**2) / (2 * p * k)
                if c >= 1:
                    return 0.0
                tb = math.acos(max(c, -1.0))
            th, w = self._rule(p * p + k * k, p * k, self._grade(abs(p - k) / math.sqrt(p * k), tb), tb, self.ng)
            m = np.sqrt((p - k) ** 2 + 4 * p * k * np.sin(0.5 * th) ** 2)
            m = np.minimum(m, self.nm) if self.fin else m
            return k * float(w @ ((p * k * np.sin(th)) ** 4 / self.s.gamma_full(m))) / float(self.s.gamma_full(k))

        return 0.5 * self._outer(inner, lo, top, [p] + ([self.nm - p] if self.fin else []), p)


# ----------------------------------------------------------------------------- the quadrature alone
def test_bare_kernel_identity_exact():
    """With P = 0 and Γ = k³ the partitioned quadrature must give eq:cont integ eq's closed form:
    y = (3π/8)(4/3 − q) for q <= 1 and (π/8)/q³ above (x units) — including q at and near the
    cut-off, where the quadrature splits at the tangencies."""
    d = _CutDisc(1e-7, 0.1)
    q = np.concatenate([np.geomspace(0.01, 0.9, 14), 1 - np.geomspace(1e-2, 1e-6, 5), [1.0],
                        1 + np.geomspace(1e-6, 0.9, 8), [1.37, 1.99, 2.0]])
    y = d.gamma_direct(q, np.ones(d.nr), np.ones(d.nr))
    ex = np.where(q <= 1, 3 * math.pi / 8 * (4 / 3 - q), math.pi / 8 / q**3)
    assert np.max(np.abs(y / ex - 1)) < 3e-10


def _syn_b(x):
    """A 1/y with the solution's structure: IR power x^{η−1}, one-sided |1 − x|^{2.36} at the cut-off."""
    return x ** (ETA_SCSA - 1) * (1 + 0.3 * x) + 0.2 * np.abs(1 - x) ** 2.36


def _syn_r(m):
    """An R = 1/(1 + P/m⁴) with P's structure: IR m^{2η−2}, |1 − m|^{2.82} kink, (1 − m²/4)^{7/2} edge."""
    m = np.asarray(m, float)
    q = np.where(m < 2, (0.3 * m ** (2 * ETA_SCSA - 2) + 0.4 * np.abs(1 - m) ** 2.82)
                 * np.clip(1 - m * m / 4, 0, None) ** 3.5, 0.0)
    return 1 / (1 + q)


def _syn_gamma_quad(q):
    """y(q) for b = _syn_b, R = _syn_r by nested scipy quad (k-polar, breakpoints at every kink)."""
    def inner(r):
        def f(t):
            m2 = (q - r) ** 2 + 4 * q * r * math.sin(t / 2) ** 2
            return q * r * r * math.sin(t) ** 4 * float(_syn_r(math.sqrt(m2))) / (m2 * m2)

        pts = [math.acos((q * q + r * r - c * c) / (2 * q * r)) for c in (1.0, 2.0)
               if -1 < (q * q + r * r - c * c) / (2 * q * r) < 1]
        d = abs(q - r) / q
        pts += [x for x in (d / 4, d, 4 * d) if 0 < x < math.pi]
        return float(_syn_b(r)) * quad(f, 0, math.pi, points=sorted(pts) or None, epsabs=0, epsrel=1e-13, limit=400)[0]

    e = [1e-12] + sorted(x for x in {q, abs(q - 1), abs(q - 2), q / 2, 2 * q, q / 8} if 0 < x < 1) + [1.0]
    return sum(quad(inner, a, b, epsabs=0, epsrel=1e-12, limit=400)[0] for a, b in zip(e[:-1], e[1:]))


@pytest.mark.parametrize("q", [pytest.param(0.97, marks=pytest.mark.slow), pytest.param(0.3, marks=pytest.mark.slow),
                               pytest.param(1.4, marks=pytest.mark.slow)])
def test_quadrature_of_nonanalytic_functions(q):
    """The Γ quadrature with interpolated b and R that carry the one-sided powers at 1 and 2 and the
    IR power laws (the reason for the logit grids) against nested scipy quad of the same functions."""
    d = _CutDisc(1.25e-5, 0.1)
    b = np.zeros(d.nr)
    b[:d.ny] = _syn_b(d.x[:d.ny])
    R = _syn_r(d.x)
    assert d.gamma_direct([q], b, R)[0] == pytest.approx(_syn_gamma_quad(q), rel=2e-10)


def test_bubble_quadrature_bare():
    """P/p⁴ for Γ = k³ (b = 1) against nested quad, across the lens regimes and up to the edge."""
    def ref(p):
        def inner(r):
            c = (p * p + r * r - 1) / (2 * p * r)
            if c >= 1:
                return 0.0
            tb = math.acos(max(-1.0, c))
            f = lambda t: math.sin(t) ** 4 / ((p - r) ** 2 + 4 * p * r * math.sin(t / 2) ** 2) ** 1.5
            d = abs(p - r) / p
            return r * r * quad(f, 0, tb, points=[x for x in (d, 4 * d) if 0 < x < tb] or None,
                                epsabs=0, epsrel=1e-13, limit=400)[0]
        lo = max(0.0, p - 1)
        e = [lo] + sorted(x for x in {p, 1 - p, p / 2, 1.5 * p} if lo < x < 1) + [1.0]
        return 0.5 * sum(quad(inner, a, b, epsabs=0, epsrel=1e-12, limit=400)[0] for a, b in zip(e[:-1], e[1:]))

    d = _CutDisc(1e-7, 0.1)
    ps = np.array([0.05, 0.5, 0.97, 1.0, 1.05, 1.5, 1.99])
    got = d.bubble_direct(ps, np.ones(d.nr))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ex = np.array([ref(p) for p in ps])
    assert np.max(np.abs(got / ex - 1)) < 1e-9


# ----------------------------------------------------------------------------- solutions
@pytest.mark.parametrize("g", [pytest.param(g, marks=pytest.mark.slow) for g in (0.0, 0.05, 0.5, 3.0)])
def test_zero_bubble_is_the_bare_continuum_sce(g):
    """P = 0 must give eq:cont integ eq (solve_continuous: an exact ODE method, 1e-10)."""
    b = solve_screened_continuous(g, 8, screened=False)
    c = solve_continuous(g, 8)
    n = np.array([1.0, 2.0, 3.5, 5.0, 7.0, 7.9, 7.9999, 8.0])
    assert np.max(np.abs(b.gamma(n) / c.gamma(n) - 1)) < 3e-10


@pytest.mark.slow
def test_zero_bubble_no_cutoff():
    b = solve_screened_continuous(1.0, math.inf, screened=False, n_range=(1e-2, 1e2))
    c = solve_continuous(1.0, math.inf)
    n = np.geomspace(1e-2, 1e2, 9)
    assert np.max(np.abs(b.gamma(n) / c.gamma(n) - 1)) < 1e-8


@pytest.mark.parametrize("q", [pytest.param(q, marks=pytest.mark.slow) for q in (1.0, 5.3, 7.99, 9.7)])
def test_gamma_by_independent_quadrature(sol8, q):
    """Γ(q) from the solver vs the equation's right side by the independent nested quadrature
    (off-grid q; 7.99 within 1e-3 of n_max, 9.7 above it)."""
    assert _Ref(sol8).gamma(q) == pytest.approx(sol8.gamma(q), rel=5e-10)


@pytest.mark.parametrize("p", [pytest.param(p, marks=pytest.mark.slow) for p in (1.3, 8.0, 12.5, 15.9984)])
def test_bubble_by_independent_quadrature(sol8, p):
    """P(p) vs its equation by nested quadrature: at n_max (where P is only C²) and 1e-4 below 2 n_max."""
    assert _Ref(sol8).bubble(p) == pytest.approx(sol8.bubble(p), rel=5e-10)


@pytest.mark.slow
def test_bubble_at_the_edge(sol8):
    """Within d_min of 2 n_max (beyond the last node) P comes from ln(P/ε^{7/2}) extrapolated to
    the edge: against the independent nested quadrature of P's equation at those p, and P(2 n_max) = 0."""
    ref = _Ref(sol8)
    p = 16 * (1 - np.array([3e-6, 1e-6, 1e-7]) / 2)
    quad_p = np.array([ref.bubble(x) for x in p])
    assert np.max(np.abs(sol8.bubble(p) / quad_p - 1)) < 5e-9
    assert sol8.bubble(16.0) == 0.0 and sol8.bubble_full(20.0) == 0.0


@pytest.mark.slow
def test_no_cutoff_quad_fast():
    s = solve_screened_continuous(1.0, math.inf, n_range=(0.1, 3.0), h=math.log(2) / 6, decades_below=3)
    assert _Ref(s, eps=1e-9, outer_nodes=False).gamma(0.7) == pytest.approx(s.gamma(0.7), rel=1e-7)


@pytest.mark.slow
def test_screening_lowers_gamma(sol8):
    c = solve_continuous(0.05, 8)
    n = np.arange(1, 9, dtype=float)
    r = sol8.gamma(n) / c.gamma(n)
    assert np.all(r < 1) and np.all(np.diff(r) > 0)  # strongest at small n


@pytest.mark.slow
def test_solution_api(sol8):
    """Node arrays, continuity at n_max (Γ C¹, P continuous), ranges, local exponent."""
    assert sol8.n[sol8.i_one] == 8.0 and sol8.residual < 1e-10
    e = 1e-9
    assert sol8.gamma(8 * (1 + e)) / sol8.gamma(8 * (1 - e)) == pytest.approx(1, abs=1e-7)
    assert sol8.bubble(8 * (1 + e)) / sol8.bubble(8 * (1 - e)) == pytest.approx(1, abs=1e-7)
    lo, hi = sol8.local_exponent(8 * (1 - 1e-2)), sol8.local_exponent(8 * (1 + 1e-2))
    assert abs(hi - lo) < 0.05  # C¹: the slope does not jump
    assert sol8.gamma_full(sol8.n[0] / 2) == pytest.approx(sol8.values[0] / 8, rel=1e-12)  # Γ ∝ n³ below
    with pytest.raises(ValueError):
        sol8.gamma(8 * math.sqrt(2) * 1.01)


@pytest.mark.slow
@pytest.mark.parametrize("g", [0.0, 0.5, 3.0])
def test_all_couplings_by_independent_quadrature(g):
    """γ = g n_max from 0 to 24: Γ and P against the nested quadrature, near n_max and 2 n_max too."""
    s = solve_screened_continuous(g, 8)
    r = _Ref(s)
    for q in (1.3, 4.1, 7.99, 8.0, 11.0):
        assert r.gamma(q) == pytest.approx(s.gamma(q), rel=5e-10)
    for p in (1.3, 7.99, 8.01, 14.0, 15.9984):
        assert r.bubble(p) == pytest.approx(s.bubble(p), rel=5e-10)


@pytest.mark.slow
def test_grid_refinement():
    """Default h = 0.1 against h = 0.07 over [1, n_max] (Γ, also above n_max) and (1, 2 n_max) (P)."""
    a = solve_screened_continuous(0.05, 8)
    b = solve_screened_continuous(0.05, 8, h=0.07)
    n = np.concatenate([np.geomspace(1.0, 11.3, 40), 8 * (1 - np.geomspace(1e-2, 1e-6, 5))])
    assert np.max(np.abs(a.gamma(n) / b.gamma(n) - 1)) < 4e-10
    p = np.concatenate([np.geomspace(1.0, 15.9, 40), 16 * (1 - np.geomspace(1e-2, 1e-4, 3))])
    assert np.max(np.abs(a.bubble(p) / b.bubble(p) - 1)) < 4e-10


@pytest.mark.slow
def test_no_cutoff_quad_and_ir_exponent():
    """n_max = ∞: residual by quad, and the IR exponent against the exact root of the
    scale-invariant SCSA equations, η = 4/(1+√15) (d_c = 1, D = 2)."""
    s = solve_screened_continuous(1.0, math.inf, n_range=(1e-6, 10.0), h=math.log(2) / 6)
    r = _Ref(s, eps=1e-9, outer_nodes=False)
    for q in (1e-3, 0.7, 5.0):
        assert r.gamma(q) == pytest.approx(s.gamma(q), rel=1e-7)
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
        solve_screened_continuous(0.1, 8, h=0.5)
    with pytest.raises(ValueError):
        solve_screened_continuous(0.1, 8, n_range=(1.0, 100.0))
    with pytest.raises(ConvergenceError):
        solve_screened_continuous(0.1, 8, maxiter=1, tol=1e-16, h=0.25)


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
