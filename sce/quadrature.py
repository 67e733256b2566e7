r"""Quadrature and interpolation rules of the finite cut-off continuum SCSA
(`sce.screened_continuum_finite`): Gauss–Legendre panels with end substitutions, Lagrange
interpolation on uniform nodes, graded panel edges toward a singular radius, exact order-12
Gregory end corrections of the trapezoid rule, and the split of the k-polar angle into arcs
where the integrand is smooth.
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["GREGORY", "gl01", "panel", "lag_uniform", "lag_nodes", "graded_edges", "n_req", "arc_groups"]

#: Exact order-12 Gregory end corrections c_r (r = 0..11 from the end) of the trapezoid rule:
#: Σ_r c_r r^m = B_{m+1}/(m+1) for odd m and 0 for even m < 12 (Euler–Maclaurin), so the corrected
#: rule is exact for polynomials of degree < 12 at that end.
GREGORY = np.array([-604070113643, 2005806735343, -4610614222085, 8855160034425, -12992378005470,
                  14353492692966, -11850851772186, 7207333880610, -3137377914375, 925949948795,
                  -166147043473, 13695779093]) / 2615348736000.0


@functools.lru_cache(maxsize=None)
def gl01(n):
    """n-point Gauss–Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1), 0.5 * w


def panel(a, b, fa, fb, n):
    """n-point Gauss–Legendre on the intervals [a, b] (arrays (M,)) -> nodes, weights (M, n).

    An end flagged non-analytic gets a t² substitution (smoothstep if both are): a singular term
    (x − a)^β becomes t^{2β+1}, so a one-sided power or a tangency end costs no extra points."""
    t, wt = gl01(n)
    a = np.asarray(a, float)[:, None]
    L = np.asarray(b, float)[:, None] - a
    fa = np.asarray(fa, bool)[:, None]
    fb = np.asarray(fb, bool)[:, None]
    W = np.where(fa & fb, t * t * (3 - 2 * t), np.where(fa, t * t, np.where(fb, 1 - (1 - t) ** 2, t)))
    D = np.where(fa & fb, 6 * t * (1 - t), np.where(fa, 2 * t, np.where(fb, 2 * (1 - t), 1.0)))
    return a + L * W, L * D * wt


def lag_uniform(t, N, p):
    """Clamped p-point Lagrange stencil (indices, coefficients (M, p)) at fractional index t on
    nodes 0..N-1 (one-sided at the ends).  Prefix/suffix products: exact at the nodes."""
    base = np.clip(np.floor(t).astype(np.int64) - (p // 2 - 1), 0, N - p)
    xi = t - base
    d = np.empty((p, xi.size))  # rows contiguous: the products run over whole rows
    for r in range(p):
        np.subtract(xi, r, out=d[r])
    c = np.empty((p, xi.size))
    c[0] = 1.0
    for s in range(1, p):
        np.multiply(c[s - 1], d[s - 1], out=c[s])
    suf = np.ones(xi.size)
    for s in range(p - 1, -1, -1):
        c[s] *= suf / ((-1) ** (p - 1 - s) * math.factorial(s) * math.factorial(p - 1 - s))
        suf *= d[s]
    return base[:, None] + np.arange(p), c.T


def lag_nodes(z, zn):
    """Lagrange coefficients (M, k) at z (M,) on the fixed nodes zn (k,)."""
    k = len(zn)
    c = np.ones((len(z), k))
    for s in range(k):
        for r in range(k):
            if r != s:
                c[:, s] *= (z - zn[r]) / (zn[s] - zn[r])
    return c


def graded_edges(u0, u1, f0, f1, hs, w0=1.0, wmax=10.0):
    """Panel edges on [u0, u1] and per-panel end flags: geometric (ratio 2, first width w0·hs)
    away from a flagged (non-analytic) end, then uniform panels of width <= wmax·hs."""
    L = u1 - u0
    if L <= 0:
        return np.zeros(0), np.zeros(0, bool), np.zeros(0, bool)

    def grade(flag, room):
        out, w = [], w0 * hs
        while flag and sum(out) + w < room and w < wmax * hs:
            out.append(w)
            w *= 2
        return out

    g0 = grade(f0, L / 2 if f1 else L)
    g1 = grade(f1, L / 2 if f0 else L)
    mid = L - sum(g0) - sum(g1)
    n_mid = max(1, int(math.ceil(mid / (wmax * hs) - 1e-9))) if mid > 1e-14 * max(1.0, abs(u0)) else 0
    e = u0 + np.concatenate([[0.0], np.cumsum(g0 + [mid / max(n_mid, 1)] * n_mid + g1[::-1])])
    e[-1] = u1
    n = len(e) - 1
    fl0, fl1 = np.zeros(n, bool), np.zeros(n, bool)
    fl0[0], fl1[-1] = f0, f1
    return e, fl0, fl1


def n_req(lr, nmax):
    """Angular points for a pair with |ln(r/q)| = lr: the partition's structure near the diagonal
    needs nmax; far pairs are smooth (checked against 400-point rules: < 1e-13)."""
    return np.where(lr < 1.0, nmax, np.where(lr < 1.5, nmax // 2, np.where(lr < 3.0, max(12, nmax // 3), 12)))


def arc_groups(a, b, fa, fb, nreq, full):
    """Angular rules for arcs [a, b], grouped by point count: yields (sel, θ (M, n), w (M, n)).
    Full circles [0, π] (periodic integrand) use the midpoint rule with 3/4 of the points, arcs
    Gauss–Legendre with end substitutions where flagged."""
    n = np.where(full, np.ceil(0.75 * nreq), nreq)
    n = np.where(b > a, (4 * np.ceil(n / 4)).astype(np.int64), 0)
    for nv in np.unique(n):
        if nv == 0:
            continue
        for fl in (True, False):
            sel = np.nonzero((n == nv) & (full == fl))[0]
            if sel.size == 0:
                continue
            if fl:
                th = np.broadcast_to((np.arange(nv) + 0.5) * math.pi / nv, (sel.size, nv))
                w = np.full((sel.size, nv), math.pi / nv)
            else:
                th, w = panel(a[sel], b[sel], fa[sel], fb[sel], int(nv))
            yield sel, th, w
