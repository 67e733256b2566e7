r"""The continuum SCSA (``sce.screened_continuous``) without a cut-off, n_max = ∞.

Grid: uniform in u = ln x (x = g n, spacing h, default ln2/8), y = Γ/x³ interpolated as ln y by
local Lagrange interpolation of order ``interp_order``; radial variables on the nodes (trapezoid
rule), angles on midpoint rules (the integrands are even and periodic in the angle).  All geometry
depends only on the index offset (Toeplitz): the quadrature is precomputed once per grid.  The
discrete equations are solved by ``scipy.optimize.newton_krylov`` (LGMRES) on ln y, started from
the bare continuum solution (eq:cont integ eq).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import NoConvergence, newton_krylov

from .continuous import solve_continuous
from .errors import ConvergenceError
from .screened_continuous import ScreenedContinuousSolution, _chi_m, _chi_p

__all__ = ["NoCutoffSolution", "solve_no_cutoff"]


def _lagrange(t, p, base_range=None):
    """Offsets (int) and p-point Lagrange coefficients for interpolation at grid position t (units of h).

    base_range = (lo, hi): clip the stencil start to [lo, hi] (one-sided stencils at the grid ends)."""
    t = np.asarray(t, float)
    base = np.floor(t).astype(np.int64) - (p // 2 - 1)
    if base_range is not None:
        base = np.clip(base, *base_range)
    xi = t - base
    c = np.ones(t.shape + (p,))
    for s in range(p):
        for r in range(p):
            if r != s:
                c[..., s] *= (xi - r) / (s - r)
    return base, c



def _angles(n):
    """Midpoint rule on [0, π] (the integrands are even, 2π-periodic in the angle)."""
    th = (np.arange(n) + 0.5) * math.pi / n
    return th, np.full(n, math.pi / n)


def _n_ang(d, h, base):
    a = abs(d * h)
    return np.where(a < 1.0, base, np.where(a < 2.5, base // 2, np.where(a < 5, base // 4, max(8, base // 8))))


@dataclass
class _Part:
    """A Toeplitz quadrature: points (d, log-offset λ of the off-grid distance, weight)."""

    d: np.ndarray
    o: np.ndarray
    c: np.ndarray
    w: np.ndarray
    lam: np.ndarray      # λ = ln(other/target)
    lnr: np.ndarray      # ln(radial/target) = d h



class _Disc:
    """n_max = ∞: uniform grid in u = ln x, all geometry Toeplitz in the index offset."""

    def __init__(self, u0, N, h, s=6, order=8, n_ang=32, dmin=-140):
        self.h, self.N, self.s, self.p = h, N, s, order
        self.u = u0 + h * np.arange(N)
        self.x = np.exp(self.u)
        self.pad = N + 2 * order + 8  # window starts i + o: o spans the whole grid (|d| <= N)
        self._cache = {}
        p = order
        # ---- part A: k-polar (radial k on nodes, R(m) off grid), weight χ_K = 1 − χ_M
        # ---- part C: k-polar for the bubble, weight χ^P = μ^s/(κ^s+μ^s), doubled by symmetry
        dA, tA, wA, wC = [], [], [], []
        for d in range(dmin, N + 1):
            na = int(_n_ang(d, h, n_ang))
            th, om = _angles(na)
            kap = math.exp(d * h)
            mu = np.sqrt(1.0 + kap * kap - 2.0 * kap * np.cos(th))
            s4 = np.sin(th) ** 4
            chiK = 1.0 - _chi_m(kap, mu, s)
            dA.append(np.full(na, d))
            tA.append(np.log(mu))
            wA.append(h * om * kap**3 * s4 * chiK / mu**4)
            wC.append(h * om * kap**3 * s4 * _chi_p(kap, mu, s) / mu**3)
        d_ = np.concatenate(dA)
        lam = np.concatenate(tA)
        o, c = _lagrange(lam / h, p)
        self.A = _Part(d_, o, c, np.concatenate(wA), lam, d_ * h)
        self.C = _Part(d_, o, c, np.concatenate(wC), lam, d_ * h)
        # ---- part B: m-polar around q (radial m on nodes, y(k) off grid), weight χ_M (local: μ <~ e^4)
        dB, tB, wB = [], [], []
        for d in range(dmin, int(round(4.5 / h)) + 1):
            na = int(_n_ang(d, h, n_ang))
            th, om = _angles(na)
            mu = math.exp(d * h)
            kap = np.sqrt(1.0 + mu * mu - 2.0 * mu * np.cos(th))
            dB.append(np.full(na, d))
            tB.append(np.log(kap))
            wB.append(h * om * mu**2 * np.sin(th) ** 4 * _chi_m(kap, mu, s) / kap**3)
        d_ = np.concatenate(dB)
        lam = np.concatenate(tB)
        o, c = _lagrange(lam / h, p)
        self.B = _Part(d_, o, c, np.concatenate(wB), lam, d_ * h)

    def _pad(self, F, lo_mode, hi_mode):
        """F extended by self.pad values each side: 'lin' (linear extrapolation in u) or a constant."""
        P = self.pad
        out = np.empty(self.N + 2 * P)
        out[P:P + self.N] = F
        k = np.arange(1, P + 1)
        out[:P] = (F[0] + (F[0] - F[1]) * k)[::-1] if isinstance(lo_mode, str) else lo_mode
        out[P + self.N:] = F[-1] + (F[-1] - F[-2]) * k if isinstance(hi_mode, str) else hi_mode
        return out

    def _static(self, part):
        """Per-grid constants of a Toeplitz part: node index, window start, effective weights."""
        key = id(part)
        if key in self._cache:
            return self._cache[key]
        N, P = self.N, self.pad
        i = np.arange(N)[:, None]
        j = i + part.d[None, :]
        valid = (j >= 0) & (j <= N - 1)
        jc = np.clip(j, 0, N - 1)
        weff = np.where(valid, np.broadcast_to(part.w[None, :], valid.shape), 0.0)
        keep = np.any(valid, axis=0)  # drop points that are invalid for every target
        st = (np.ascontiguousarray(jc[:, keep]), part.o[keep] + P, part.c[keep], np.ascontiguousarray(weff[:, keep]))
        self._cache[key] = st
        return st

    def _toeplitz(self, part, node_vals, off_pad):
        """Σ_pts w · node_vals[i+d] · interp(off_pad at i + λ/h) for every target i (rows)."""
        N = self.N
        jc, ostart, c, weff = self._static(part)
        win = np.lib.stride_tricks.sliding_window_view(off_pad, N)  # win[k] = off_pad[k:k+N]
        hi = win.shape[0] - 1
        val = np.zeros((c.shape[0], N))
        for s_ in range(self.p):
            val += c[:, s_, None] * win[np.clip(ostart + s_, 0, hi)]
        return np.einsum("ik,ki->i", weff * node_vals[jc], val)

    def rhs(self, lny, forcing, screened=True):
        """y_new (= RHS/x³) and Q = P/x⁴ at the nodes, for ln y at the nodes."""
        inv_y = np.exp(-lny)
        lnyp = self._pad(lny, "lin", "lin")
        inv_y_off = np.exp(-np.clip(lnyp, -700.0, 700.0))
        Q = self._toeplitz(self.C, inv_y, inv_y_off) if screened else np.zeros(self.N)
        R = 1.0 / (1.0 + Q)
        Rp = self._pad(R, "lin", R[-1])
        Rp[: self.pad] = np.clip(Rp[: self.pad], 0.0, 1.0)
        SA = self._toeplitz(self.A, inv_y, Rp)
        SB = self._toeplitz(self.B, R, inv_y_off)
        return forcing * self.x + SA + SB, Q


@dataclass(frozen=True)
class NoCutoffSolution(ScreenedContinuousSolution):
    """A continuum SCSA solution without a cut-off: Lagrange interpolation in ln n on the uniform grid."""

    def _interp(self, arr_log, n, full=False):
        n = np.asarray(n, float)
        lo, hi = (self.n[0], self.n[-1]) if full else self.n_valid
        self._check_range(n, lo, hi)
        u = np.log(self.n)
        t = (np.log(n) - u[0]) / (u[1] - u[0])
        p = self.interp_order
        o, c = _lagrange(t, p, (0, len(u) - p))
        return np.sum(c * arr_log[o[..., None] + np.arange(p)], axis=-1)

    def gamma(self, n):
        """Γ(n) (vectorised) for n in ``n_valid``."""
        n_arr = np.asarray(n, float)
        out = n_arr**3 * np.exp(self._interp(np.log(self.values / self.n**3), n_arr))
        return out if out.ndim else float(out)

    def bubble(self, n):
        """P(n) (vectorised) for n in ``n_valid``."""
        n_arr = np.asarray(n, float)
        out = n_arr**4 * self._interp(self.bubble_values / self.n**4, n_arr)
        return out if out.ndim else float(out)

    def gamma_full(self, n):
        """Γ(n) anywhere on the solver's grid [n[0], n[-1]] (including the IR buffer below
        ``n_valid``), Γ ∝ n³ continued below it — for quadrature checks of the equations."""
        n_arr = np.asarray(n, float)
        ly = np.log(self.values / self.n**3)
        lo = n_arr < self.n[0]
        out = np.empty_like(n_arr)
        out[lo] = n_arr[lo] ** 3 * math.exp(ly[0])
        if np.any(~lo):
            m = n_arr[~lo]
            out[~lo] = m**3 * np.exp(self._interp(ly, m, True))
        return out if out.ndim else float(out)

    def _bubble_ratio(self, m):
        """P/n⁴ at n = m on the grid."""
        return self._interp(self.bubble_values / self.n**4, m, True)

    def local_exponent(self, n):
        """d ln Γ / d ln n (from the interpolant; 3 for the bare SCE's IR, 4 − η for a screened IR)."""
        n_arr = np.asarray(n, float)
        self._check_range(n_arr, *self.n_valid)
        e = 1e-3
        ly = np.log(self.values / self.n**3)
        d = (self._interp(ly, n_arr * math.exp(e), True) - self._interp(ly, n_arr * math.exp(-e), True)) / (2 * e)
        out = 3.0 + d
        return out if out.ndim else float(out)


def solve_no_cutoff(g, n_lo, n_hi, *, h, interp_order, tol, s, n_ang, screened, maxiter, decades_below, t0):
    """The n_max = ∞ solve (module docstring) for validated arguments; Γ wanted on [n_lo, n_hi].
    ``t0`` is the ``time.perf_counter()`` of the call (for ``elapsed``)."""
    nmax = math.inf
    scale = 1.0 / g
    x_lo = n_lo / scale * 10.0 ** (-decades_below)
    x_hi = max(n_hi / scale, 1.0) * 1e5  # UV truncation error ~ (x/x_hi)²
    u0 = math.log(x_lo)
    N = int(math.ceil((math.log(x_hi) - u0) / h)) + 1
    disc = _Disc(u0, N, h, s=s, order=interp_order, n_ang=n_ang, dmin=-int(round(14 / h)))
    x = disc.x
    # start: the bare SCE continuum solution (eq:cont integ eq)
    bare = solve_continuous(g, nmax)
    lny0 = np.log(np.asarray(bare.gamma(x * scale), float) / scale**3 / x**3)

    def F(lny):
        y, _ = disc.rhs(lny, 1.0, screened)
        return lny - np.log(y)

    valid = (x >= n_lo / scale * (1 - 1e-12)) & (x <= n_hi / scale * (1 + 1e-12))
    it = [0]

    def cb(xk, fk):
        it[0] += 1

    try:
        lny = newton_krylov(F, lny0, f_tol=tol * 0.1, maxiter=maxiter, method="lgmres", callback=cb,
                            inner_maxiter=40)
        ok = True
    except NoConvergence as e:
        lny = e.args[0]
        ok = False
    y, Q = disc.rhs(lny, 1.0, screened)
    res = float(np.max(np.abs(np.exp(lny) / y - 1)[valid]))
    if not ok or res > tol:
        raise ConvergenceError(f"solve_screened_continuous(g={g:g}, nmax={nmax:g}) missed tol={tol:g}",
                               residual=res, iterations=it[0])
    n_nodes = x * scale
    vals = np.exp(lny) * x**3 * scale**3
    bub = Q * x**4 * scale**4
    for a in (n_nodes, vals, bub):
        a.setflags(write=False)
    return NoCutoffSolution(
        g=g, nmax=nmax, n=n_nodes, values=vals, bubble_values=bub, n_valid=(n_lo, n_hi), residual=res,
        iterations=it[0],
        message=f"converged: max relative residual {res:.2e} on [{n_lo:g}, {n_hi:g}] ({N} nodes, h = {h:.4f})",
        elapsed=time.perf_counter() - t0, h=h, interp_order=interp_order, screened=bool(screened))
