"""Accuracy of the continuum SCSA solver (sce.screened_continuous) against an independent reference.

The reference evaluates the right-hand sides of both equations (module docstring of
sce.screened_continuous) on the solver's *own* interpolated Γ(n) and P(n) (``gamma_full``,
``bubble_full``) by nested quadrature that shares nothing with the solver's discretisation: the
outer (radial, k in polar coordinates around k = 0) integral by ``scipy.integrate.quad``
(adaptive, with breakpoints at n, |n − n_max| and |n − 2 n_max|), the inner (angular) one by
Gauss–Legendre panels split at every angle where the other distance crosses an interpolation node
(so each panel sees one polynomial piece of the interpolant), at the crossings of n_max and
2 n_max, and graded toward the near-singular point. The relative difference RHS/Γ − 1 at off-grid
points is the residual of the continuous equations for the delivered functions; since the
equations are well conditioned it measures the error of Γ and P themselves (checked by
self-convergence in h, also reported here).

    python benchmarks/scsa_continuum_accuracy.py            # g = 0, 0.05, 0.5, 3 at n_max = 8, and n_max = ∞
    python benchmarks/scsa_continuum_accuracy.py --quick    # g = 0.05 only, fewer points

Prints per g the solve time, the max |relative error| of Γ over n in [1, n_max] and of P over
n in [1, 2 n_max) at the sample points, and (unless --quick) the self-convergence h = 0.1 vs 0.07
(Γ on [1, n_max], P on [1, 2 n_max(1 − 1e-6)]).  Single process; ~7 min in full (the n_max = ∞
reference is the slow part), ~15 s with --quick.
"""
import argparse
import math
import os
import sys
import time
import warnings

import numpy as np
from scipy.integrate import quad

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

_X, _W = np.polynomial.legendre.leggauss(8)


def _panels(edges):
    e = np.asarray(edges, float)
    lo, hi = e[:-1], e[1:]
    t = 0.5 * (hi - lo)[:, None] * (_X[None, :] + 1) + lo[:, None]
    return t.ravel(), (0.5 * (hi - lo)[:, None] * _W[None, :]).ravel()


def _graded(d, top):
    """Breakpoints d/16·3^j up to top: the structure of width d at θ = 0 (d = 0: from 1e-9)."""
    out, v = [], max(d, 1e-9) / 16
    while d < 4.0 and v < top:
        out.append(v)
        v *= 3
    return out


class Reference:
    """RHS of the Γ and P equations on a solution's interpolants (see the module docstring)."""

    def __init__(self, sol, epsrel=1e-11):
        self.s, self.nm, self.g, self.eps = sol, sol.nmax, sol.g, epsrel
        self.fin = math.isfinite(sol.nmax)
        if hasattr(sol, "disc"):  # the nodes of the interpolants (n units)
            x = sol.disc.x
            self.nodes_p = np.sort(x[:-1] * sol.nmax)
            self.nodes_g = np.sort(x * sol.nmax)
        else:
            self.nodes_p = self.nodes_g = np.asarray(sol.n)

    def G(self, k):
        return np.asarray(self.s.gamma_full(np.asarray(k, float)), float)

    def P(self, m):
        return np.asarray(self.s.bubble_full(np.asarray(m, float)), float)

    def _angles(self, a, c, extra, top, nodes):
        """Panel edges on [0, top] for m(θ)² = a − 2c cos θ: node crossings, extra points, grading."""
        m_lo, m_hi = math.sqrt(max(a - 2 * c, 0.0)), math.sqrt(a - 2 * c * math.cos(top))
        mk = nodes[(nodes > m_lo) & (nodes < m_hi)]
        th = list(np.arccos(np.clip((a - mk * mk) / (2 * c), -1, 1))) + extra
        return np.array(sorted(set([0.0, top] + [t for t in th if 0 < t < top])))

    def _outer_edges(self, lo, top, pts, center):
        """Outer breakpoints: the special points and the Γ interpolant's nodes (its stencil changes
        there) within (lo, top) and 1e-3..1e3 × center, thinned to <= 200 for quad's budget."""
        nodes = self.nodes_g[(self.nodes_g > max(lo, 1e-3 * center)) & (self.nodes_g < min(top, 1e3 * center))]
        if len(nodes) > 200:
            nodes = nodes[np.linspace(0, len(nodes) - 1, 200).astype(int)]
        return sorted(set([lo, top] + list(pts) + list(nodes)))

    # ---- Γ equation: Γ(q) = g q⁴ + ∫_0^top dk k/Γ(k) ∫_0^π dθ (q k sinθ)⁴ / (m⁴ + P(m))
    def _inner_gamma(self, q, k):
        d = abs(q - k) / math.sqrt(q * k)
        extra = _graded(d, math.pi)
        if self.fin:
            for cc in (self.nm, 2 * self.nm):
                c = (q * q + k * k - cc * cc) / (2 * q * k)
                if -1 < c < 1:
                    extra.append(math.acos(c))
        th, w = _panels(self._angles(q * q + k * k, q * k, extra, math.pi, self.nodes_p))
        m2 = (q - k) ** 2 + 4 * q * k * np.sin(0.5 * th) ** 2
        f = (q * k * np.sin(th)) ** 4 / (m2 * m2 + self.P(np.sqrt(m2)))
        return float(w @ f)

    def gamma_rhs(self, q):
        # n_max = ∞: the grid ends 1e5·n_hi above the range, the UV tail beyond half of it is ~(q/top)²
        top = self.nm if self.fin else 0.5 * float(self.s.n[-1])
        pts = sorted(p for p in ({q, abs(q - self.nm), abs(q - 2 * self.nm)} if self.fin else {q}) if 0 < p < top)
        f = lambda k: k * self._inner_gamma(q, k) / float(self.G(k))
        edges = self._outer_edges(0.0, top, pts, q)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return self.g * q**4 + sum(quad(f, a, b, epsabs=0, epsrel=self.eps, limit=500)[0]
                                       for a, b in zip(edges[:-1], edges[1:]))

    # ---- bubble: P(p) = ½ ∫ dk k/Γ(k) ∫_0^{θ_b} dθ (p k sinθ)⁴ / Γ(|p − k|) over the lens
    def _inner_bubble(self, p, k):
        tb = math.pi
        if self.fin:
            c = (p * p + k * k - self.nm * self.nm) / (2 * p * k)
            if c >= 1:
                return 0.0
            tb = math.acos(max(c, -1.0))
        d = abs(p - k) / math.sqrt(p * k)
        th, w = _panels(self._angles(p * p + k * k, p * k, _graded(d, tb), tb, self.nodes_g))
        m = np.sqrt((p - k) ** 2 + 4 * p * k * np.sin(0.5 * th) ** 2)
        if self.fin:
            m = np.minimum(m, self.nm)  # rounding at the arc end
        return float(w @ ((p * k * np.sin(th)) ** 4 / self.G(m)))

    def bubble(self, p):
        if self.fin:
            lo, top = max(0.0, p - self.nm), self.nm
            pts = sorted(x for x in {p, self.nm - p} if lo < x < top)
        else:
            lo, top, pts = 0.0, 0.5 * float(self.s.n[-1]), [p]
        f = lambda k: k * self._inner_bubble(p, k) / float(self.G(k))
        edges = self._outer_edges(lo, top, pts, p)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return 0.5 * sum(quad(f, a, b, epsabs=0, epsrel=self.eps, limit=500)[0]
                             for a, b in zip(edges[:-1], edges[1:]))


def sample_points(nmax, quick=False):
    """Off-grid sample n: log-spread plus clusters at n_max (Γ) and at n_max, 2 n_max (P)."""
    k = 5 if quick else 9
    qs = list(np.geomspace(1.0, nmax, k + 2)[1:-1] * 1.013) + [nmax * (1 - 1e-2), nmax * (1 - 1e-4), nmax]
    ps = (list(np.geomspace(1.0, 2 * nmax, k + 2)[1:-1] * 1.013)
          + [nmax * (1 - 1e-3), nmax, nmax * (1 + 1e-3), 2 * nmax * (1 - 1e-2), 2 * nmax * (1 - 1e-4)])
    return np.array(qs), np.array(ps)


def run(g, nmax, quick=False, selfconv=True):
    from sce.screened import solve_screened_continuous

    t = time.perf_counter()
    kw = {} if math.isfinite(nmax) else {"n_range": (0.1, 10.0)}
    sol = solve_screened_continuous(g, nmax, **kw)
    dt = time.perf_counter() - t
    ref = Reference(sol)
    if math.isfinite(nmax):
        qs, ps = sample_points(nmax, quick)
    else:
        qs = ps = np.array([0.13, 2.3, 7.1])
    eg = np.array([ref.gamma_rhs(q) / sol.gamma(q) - 1 for q in qs])
    ep = np.array([ref.bubble(p) / sol.bubble(p) - 1 for p in ps])
    ig, ip = np.argmax(np.abs(eg)), np.argmax(np.abs(ep))
    line = (f"g={g:<5} n_max={nmax:<4} solve {dt:5.1f} s  max|ΔΓ/Γ| {abs(eg[ig]):.1e} (at n={qs[ig]:.4g})  "
            f"max|ΔP/P| {abs(ep[ip]):.1e} (at n={ps[ip]:.5g})")
    if selfconv and math.isfinite(nmax):
        fine = solve_screened_continuous(g, nmax, h=0.07)
        nn = np.concatenate([np.geomspace(1.0, nmax, 40), nmax * (1 - np.geomspace(1e-1, 1e-6, 6))])
        pp = np.concatenate([np.geomspace(1.0, 2 * nmax, 40)[:-1], 2 * nmax * (1 - np.geomspace(1e-1, 1e-6, 6))])
        line += (f"  | h 0.1 vs 0.07: Γ {np.max(np.abs(sol.gamma(nn) / fine.gamma(nn) - 1)):.1e}, "
                 f"P {np.max(np.abs(sol.bubble(pp) / fine.bubble(pp) - 1)):.1e}")
    print(line, flush=True)
    return eg, ep


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="g = 0.05 only, fewer points, no self-convergence")
    a = ap.parse_args()
    gs = [0.05] if a.quick else [0.0, 0.05, 0.5, 3.0]
    for g in gs:
        run(g, 8.0, quick=a.quick, selfconv=not a.quick)
    if not a.quick:
        run(1.0, math.inf)


if __name__ == "__main__":
    main()
