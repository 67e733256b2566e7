r"""The screened self-consistent theory (SCSA, issue 8) in the continuum.

In discrete-frequency units (q -> n), the continuum form of the screened lattice equations
(``sce.screened_lattice``) is

    Γ(q) = g q⁴ + ½ ∫_{|k|<=n_max} d²k |q×k|⁴ / (Γ(k) [|q−k|⁴ + P(|q−k|)]),
    P(p) = ¼ ∫_{|k|<=n_max, |p−k|<=n_max} d²k |k×p|⁴ / (Γ(k) Γ(|p−k|)).

The cut-off of P follows the lattice, where both a and m − a are lattice modes; so P(p) = 0 for
p >= 2 n_max.  With P ≡ 0 the angular integral eq:angular integral turns the first line into
eq:cont integ eq (3π/8 form).  Scaling: both screened terms scale like the bare ones
(P(n_max x) = n_max⁴ Π(x) like |m|⁴), so with a cut-off Γ(n) = n_max³ G(n/n_max; γ = g n_max),
and without one Γ(n) = g⁻³ G̃(g n).  For g = 0, n_max = ∞ there is no solution: Γ ~ n³ in the UV
makes the bubble diverge logarithmically (∫ dk/k), so g > 0 is required there.

Numerical method
----------------
Unknowns y = Γ/x³ on a uniform grid in u = ln x (x the scaled frequency), spacing h.
Each 2-D integral is split by a smooth partition of unity into a part in polar coordinates
around k = 0 and a part in polar coordinates around m = q − k = 0 (the two points where the
integrand is not smooth), with weights χ = μ^s(1+μ^s)/(κ^s + μ^s(1+μ^s)) and 1 − χ
(κ = k/q, μ = m/q): each part then has a smooth integrand in its own coordinates.  The radial
variable sits on the grid nodes (trapezoid rule in ln r — spectrally accurate for smooth
integrands; Gregory end corrections at the cut-off), the angular one on a midpoint rule
(periodic, spectrally accurate).  The third distance is off the grid: y (as ln y) or
R = 1/(1 + P/m⁴) there comes from local Lagrange interpolation of order ``order`` in ln x.
Because the grid is uniform in ln x, all geometry depends only on the index offset (Toeplitz):
the quadrature is precomputed once per grid.  With a cut-off, the constraints |k| <= 1, |m| <= 1
that cut a circle are handled by Gauss–Legendre rules on the allowed arc, pair by pair.
P is obtained from the symmetric form (k <-> m) with one polar part doubled.  Newton–Krylov on
ln y.

Accuracy (measured; see tests/test_screened_continuous.py and the issue-8 report):
n_max = ∞ — the bare (P = 0) limit matches ``solve_continuous`` to 1e-9 and the screened
solution matches nested scipy quad of the equations to < 1e-7 (h = ln2/6); the IR exponent
d ln Γ/d ln n → 4 − η with η = 0.820852385 = 4/(1+√15) to 6e-11.  With a cut-off, P is only C²
at p = n_max (the singular point k = 0 crosses the edge of the lens |p − k| <= n_max) and vanishes
non-analytically at 2 n_max, and Γ is C¹ at n_max; the convergence in h is then algebraic:
Γ to ~1e-7 and P to ~1e-6 (worst, near 2 n_max) at the default h = ln2/12, ~1e-8 / 3e-7 at ln2/16;
at γ = g n_max -> 0 the error near n_max is larger (1e-5 at ln2/12 for γ = 0).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import newton_krylov
from scipy.optimize import NoConvergence
from scipy.special import expit

from .errors import ConvergenceError, check_g

__all__ = ["ScreenedContinuousSolution", "solve_screened_continuous", "ETA_SCSA"]

#: The SCSA exponent for D = 2, d_c = 1 (Le Doussal & Radzihovsky 1992): 4/(1+√15).
ETA_SCSA = 4.0 / (1.0 + math.sqrt(15.0))


# ----------------------------------------------------------------------------- helpers
def _lagrange(t, p):
    """Offsets (int) and p-point Lagrange coefficients for interpolation at grid position t (units of h)."""
    t = np.asarray(t, float)
    base = np.floor(t).astype(np.int64) - (p // 2 - 1)
    xi = t - base
    c = np.ones(t.shape + (p,))
    for s in range(p):
        for r in range(p):
            if r != s:
                c[..., s] *= (xi - r) / (s - r)
    return base, c


def _gregory(J):
    """End-correction coefficients c_r (r = 0..J−1 from the end, spacing 1) of the trapezoid rule
    (Gregory): ∫ ≈ trapezoid + Σ_r c_r f_{end−r}, exact for polynomials of degree < J at that end.
    Computed from f = t^{J+k} on [0, 1] (these vanish to high order at the other end)."""
    L = 6 * J
    t = np.arange(L + 1, dtype=float) / L
    A = np.zeros((J, J))
    b = np.zeros(J)
    for k in range(J):
        e = J + k
        b[k] = L / (e + 1) - (np.sum(t**e) - 0.5 * t[-1] ** e)
        for r in range(J):
            A[k, r] = t[L - r] ** e
    return np.linalg.solve(A, b)


def _chi_m(kappa, mu, s):
    """Partition weight of the part around m = 0 (the k-polar part gets 1 − this).

    χ_M = κ^s / (κ^s + μ^s (1 + μ^s)): → 1 as μ → 0, → 0 as κ → 0, ~μ^{−s} for μ → ∞.
    Evaluated in logarithms (κ, μ span hundreds of e-folds)."""
    lk = np.log(kappa)
    lm = np.log(mu)
    z = s * (lm - lk) + np.logaddexp(0.0, s * lm)
    return expit(-z)


def _chi_p(kappa, mu, s):
    """Bubble partition μ^s/(κ^s + μ^s) (k-polar part; doubled by the k <-> m symmetry)."""
    return expit(s * (np.log(mu) - np.log(kappa)))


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


# ----------------------------------------------------------------------------- the discretisation
class _Disc:
    def __init__(self, u0, N, h, finite, s=6, order=8, n_ang=32, i_one=None, dmin=-140, dmax=None):
        self.h, self.N, self.finite, self.s, self.p = h, N, finite, s, order
        self.u = u0 + h * np.arange(N)
        self.x = np.exp(self.u)
        self.i_one = i_one  # index of x = 1 (finite cut-off)
        self.pad = N + 2 * order + 8  # window starts i + o: o spans the whole grid (|d| <= N)
        self._cache = {}
        dmax = N if dmax is None else dmax
        p = order
        # ---- part A: k-polar (radial k on nodes, R(m) off grid), weight χ_K = 1 − χ_M
        # ---- part C: k-polar for the bubble, weight χ^P = μ^s/(κ^s+μ^s), doubled by symmetry
        dA, tA, wA, dC, wC = [], [], [], [], []
        for d in range(dmin, dmax + 1):
            na = int(_n_ang(d, h, n_ang))
            th, om = _angles(na)
            kap = math.exp(d * h)
            mu = np.sqrt(1.0 + kap * kap - 2.0 * kap * np.cos(th))
            s4 = np.sin(th) ** 4
            chiK = 1.0 - _chi_m(kap, mu, s)
            wa = h * om * kap**3 * s4 * chiK / mu**4
            wc = h * om * kap**3 * s4 * _chi_p(kap, mu, s) / mu**3
            dA.append(np.full(na, d))
            tA.append(np.log(mu))
            wA.append(wa)
            wC.append(wc)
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
            wb = h * om * mu**2 * np.sin(th) ** 4 * _chi_m(kap, mu, s) / kap**3
            dB.append(np.full(na, d))
            tB.append(np.log(kap))
            wB.append(wb)
        d_ = np.concatenate(dB)
        lam = np.concatenate(tB)
        o, c = _lagrange(lam / h, p)
        self.B = _Part(d_, o, c, np.concatenate(wB), lam, d_ * h)
        if finite:
            self._setup_cutoff(n_ang)

    # -- cut-off bookkeeping -------------------------------------------------------------
    def _setup_cutoff(self, n_ang):
        """Cut-off n_max: the circles |k| = 1 (part B) and |m| = 1 (bubble part C) cut the polar
        integrals.  Per target x_i the radial range splits into a regular zone r <= 1 − x_i (on the
        grid, Gregory-corrected at its last node J_i, then one Gauss panel to 1 − x_i) and a cut
        zone (Gauss panels in ln r, Gauss–Legendre on the allowed arc), so that every radial
        non-analyticity (tangency at r = |1 ± x_i|) sits on a panel end."""
        N, h = self.N, self.h
        io = self.i_one
        self.gcoef = _gregory(8)
        greg = np.zeros(N)
        for r in range(8):
            greg[io - r] += self.gcoef[r]
        greg[io] -= 0.5
        self.greg = greg
        x = self.x
        with np.errstate(divide="ignore", invalid="ignore"):
            Jr = np.where(x < 1.0, np.floor((np.log1p(-np.minimum(x, 1 - 1e-300)) - self.u[0]) / h + 1e-9), -1)
        self.J = np.minimum(Jr.astype(np.int64), io)
        self.cutB = self._cut_points("B")
        self.cutC = self._cut_points("C")

    def _cut_points(self, kind, n_rad=10, n_arc=40, width=0.1):
        h, p, s, N = self.h, self.p, self.s, self.N
        x, u0 = self.x, self.u[0]
        xr, wr = np.polynomial.legendre.leggauss(n_rad)
        xa, wa = np.polynomial.legendre.leggauss(n_arc)
        I, LR, WR = [], [], []  # target, ln r, radial weight (in ln r)
        for i in range(N):
            t = x[i]
            top = 1.0 + t if kind == "B" else 1.0
            if kind == "C" and t >= 2.0:
                continue
            edges = []
            if t < 1.0:
                J = self.J[i]
                if J >= 0:
                    lo_reg = self.u[J]
                    edges.append((lo_reg, math.log1p(-t)))  # smooth tail of the regular zone
                    lo = math.log1p(-t)
                else:
                    lo = u0
            else:
                lo = math.log(t - 1.0) if t - 1.0 > x[0] else u0
            hi = math.log(top)
            if hi <= lo:
                continue
            n_p = max(1, int(math.ceil((hi - lo) / width)))
            bnd = np.linspace(lo, hi, n_p + 1)
            edges += list(zip(bnd[:-1], bnd[1:]))
            for a_, b_ in edges:
                if b_ <= a_:
                    continue
                I.append(np.full(n_rad, i))
                LR.append(0.5 * (b_ - a_) * (xr + 1) + a_)
                WR.append(0.5 * (b_ - a_) * wr)
        if not I:
            z = np.zeros(0, np.int64)
            return (z, z, np.zeros((0, p)), z, np.zeros((0, p)), np.zeros(0))
        I = np.concatenate(I)
        LR = np.concatenate(LR)
        WR = np.concatenate(WR)
        t = x[I]
        r = np.exp(LR)
        cb = (t * t + r * r - 1.0) / (2 * t * r)
        regular = cb <= -1.0  # whole circle allowed (the smooth tail of the regular zone)
        thb = np.where(regular, math.pi, np.arccos(np.clip(cb, -1.0, 1.0)))
        th = 0.5 * thb[:, None] * (xa[None, :] + 1.0)
        om = 0.5 * thb[:, None] * wa[None, :]
        rr = (r / t)[:, None]
        other = np.sqrt(np.maximum(1.0 + rr * rr - 2.0 * rr * np.cos(th), 1e-300))
        s4 = np.sin(th) ** 4
        if kind == "C":
            w = WR[:, None] * om * rr**3 * s4 * _chi_p(rr, other, s) / other**3
        else:
            w = WR[:, None] * om * rr**2 * s4 * _chi_m(other, rr, s) / other**3
        o1, c1 = _lagrange((LR - u0) / h, p)
        o2, c2 = _lagrange((np.log(t)[:, None] + np.log(other) - u0) / h, p)
        na = th.shape[1]
        keep = w.ravel() != 0
        return (np.repeat(I, na)[keep], np.repeat(o1, na)[keep], np.repeat(c1, na, axis=0)[keep],
                o2.ravel()[keep], c2.reshape(-1, p)[keep], w.ravel()[keep])

    # -- evaluation ------------------------------------------------------------------------
    def _pad(self, F, lo_mode, hi_mode):
        """F extended by self.pad values each side: 'lin' (linear extrapolation in u), 'poly' (cubic),
        or a constant."""
        P = self.pad
        out = np.empty(self.N + 2 * P)
        out[P:P + self.N] = F
        k = np.arange(1, P + 1)
        for side, mode in (("lo", lo_mode), ("hi", hi_mode)):
            if side == "lo":
                f0, f1 = F[0], F[0] - F[1]
                if isinstance(mode, str):
                    out[:P] = (f0 + f1 * k)[::-1]
                else:
                    out[:P] = mode
            else:
                f0, f1 = F[-1], F[-1] - F[-2]
                if isinstance(mode, str):
                    out[P + self.N:] = f0 + f1 * k
                else:
                    out[P + self.N:] = mode
        return out

    def _extend_top(self, F, io):
        """F[:io+1] continued above node io by the degree p−1 polynomial through its last p nodes
        for p/2 nodes (all an interpolation stencil of a point below the cut-off can reach), then
        constant: Γ is only C¹ at the cut-off, so values above it must not enter those stencils."""
        p = self.p
        out = np.array(F, float)
        last = F[io - p + 1: io + 1]
        m = min(p // 2, self.N - 1 - io)
        for e in range(1, m + 1):
            t = p - 1 + e  # position relative to the first of the last p nodes
            cs = np.ones(p)
            for a in range(p):
                for b in range(p):
                    if b != a:
                        cs[a] *= (t - b) / (a - b)
            out[io + e] = cs @ last
        out[io + m + 1:] = out[io + m]
        return out

    def _static(self, part, jmax, greg):
        """Per-grid constants of a Toeplitz part: node index, window start, effective weights."""
        key = (id(part), jmax, greg)
        if key in self._cache:
            return self._cache[key]
        N, P = self.N, self.pad
        i = np.arange(N)[:, None]
        j = i + part.d[None, :]
        valid = (j >= 0) & (j <= jmax)
        jc = np.clip(j, 0, N - 1)
        w = np.broadcast_to(part.w[None, :], valid.shape)
        if self.finite and part is not self.A:
            # regular zone only: nodes up to J_i, trapezoid end + Gregory corrections at J_i
            J = self.J[:, None]
            valid &= j <= J
            e = J - j
            corr = np.zeros(valid.shape)
            for r_ in range(8):
                corr += np.where(e == r_, self.gcoef[r_] - (0.5 if r_ == 0 else 0.0), 0.0)
            w = w * (1.0 + corr)
        elif greg:
            w = w * (1.0 + self.greg[jc])
        weff = np.where(valid, w, 0.0)
        # drop points that are invalid for every target
        keep = np.any(valid, axis=0)
        st = (np.ascontiguousarray(jc[:, keep]), part.o[keep] + P, part.c[keep], np.ascontiguousarray(weff[:, keep]),
              part.d[keep])
        self._cache[key] = st
        return st

    def _toeplitz(self, part, node_vals, off_pad, jmax, greg=False):
        """Σ_pts w · node_vals[i+d] · interp(off_pad at i + λ/h) for every target i (rows)."""
        N = self.N
        jc, ostart, c, weff, d = self._static(part, jmax, greg)
        win = np.lib.stride_tricks.sliding_window_view(off_pad, N)  # win[k] = off_pad[k:k+N]
        hi = win.shape[0] - 1
        val = np.zeros((c.shape[0], N))
        for s_ in range(self.p):
            val += c[:, s_, None] * win[np.clip(ostart + s_, 0, hi)]
        return np.einsum("ik,ki->i", weff * node_vals[jc], val)

    def _cut_sum(self, cut, f1_pad, f2_pad):
        """Σ w · interp(f1 at r) · interp(f2 at the other distance), summed per target."""
        I, o1, c1, o2, c2, w = cut
        if I.size == 0:
            return np.zeros(self.N)
        P, top = self.pad, self.N + 2 * self.pad - 1
        v1 = np.zeros(I.size)
        v2 = np.zeros(I.size)
        for s_ in range(self.p):
            v1 += c1[:, s_] * f1_pad[np.clip(o1 + P + s_, 0, top)]
            v2 += c2[:, s_] * f2_pad[np.clip(o2 + P + s_, 0, top)]
        return np.bincount(I, weights=w * v1 * v2, minlength=self.N)

    def rhs(self, lny, forcing, screened=True):
        """y_new (= RHS/x³) and Q = P/x⁴ at the nodes, for ln y at the nodes."""
        y = np.exp(lny)
        inv_y = 1.0 / y
        N = self.N
        if self.finite:
            io = self.i_one
            # y is only used at k <= 1 in the integrals; above, pad with the Lagrange-safe polynomial
            lnyp = self._pad(self._extend_top(lny, io), "lin", "lin")
        else:
            lnyp = self._pad(lny, "lin", "lin")
        inv_y_off = np.exp(-np.clip(lnyp, -700.0, 700.0))
        jmax = self.i_one if self.finite else N - 1
        if screened:
            if self.finite:
                Q = self._toeplitz(self.C, inv_y, inv_y_off, jmax)
                Q += self._cut_sum(self.cutC, inv_y_off, inv_y_off)
            else:
                Q = self._toeplitz(self.C, inv_y, inv_y_off, jmax)
        else:
            Q = np.zeros(N)
        R = 1.0 / (1.0 + Q)
        if self.finite:
            Rp = self._pad(R, "lin", 1.0)
        else:
            Rp = self._pad(R, "lin", R[-1])
        Rp[: self.pad] = np.clip(Rp[: self.pad], 0.0, 1.0)
        SA = self._toeplitz(self.A, inv_y, Rp, jmax, greg=self.finite)
        SB = self._toeplitz(self.B, R, inv_y_off, N - 1)
        if self.finite:
            SB += self._cut_sum(self.cutB, Rp, inv_y_off)
        return forcing * self.x + SA + SB, Q


# ----------------------------------------------------------------------------- public API
@dataclass(frozen=True)
class ScreenedContinuousSolution:
    r"""Continuum SCSA solution (module docstring).

    Attributes
    ----------
    g, nmax : the problem (nmax may be ``math.inf``).
    n, values : grid nodes (in n) and Γ there; ``bubble_values`` P(n) at the same nodes.
    n_valid : (lo, hi) range of n where ``gamma`` is reported (away from the grid ends).
    residual : max relative residual of the discrete equations over the valid range.
    iterations, converged, message, elapsed.
    h, order : grid spacing in ln n and interpolation order (for convergence studies).
    """

    g: float
    nmax: float
    n: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    bubble_values: np.ndarray = field(repr=False)
    n_valid: tuple
    residual: float
    iterations: int
    converged: bool
    message: str
    elapsed: float
    h: float
    order: int
    screened: bool
    i_one: int | None = None

    def _interp(self, arr_log, n, full=False, split=True):
        n = np.asarray(n, float)
        if np.any(~(n > 0)) or np.any(~np.isfinite(n)):
            raise ValueError("n must be positive and finite")
        lo, hi = (self.n[0], self.n[-1]) if full else self.n_valid
        if np.any(n < lo * (1 - 1e-12)) or np.any(n > hi * (1 + 1e-12)):
            raise ValueError(f"n outside the solved range [{lo:.3g}, {hi:.3g}] (pass n_range to the solver)")
        u = np.log(self.n)
        t = (np.log(n) - u[0]) / (u[1] - u[0])
        p = self.order
        o, _ = _lagrange(t, p)
        lo = np.zeros(o.shape, np.int64)
        hi = np.full(o.shape, len(u) - p)
        if self.i_one is not None and split:
            # Γ is only C¹ at n = n_max: never let a stencil straddle it
            below = t <= self.i_one + 1e-9
            hi = np.where(below, self.i_one - p + 1, hi)
            lo = np.where(below, 0, self.i_one)
        o = np.clip(o, lo, hi)
        xi = t - o
        c = np.ones(t.shape + (p,))
        for s in range(p):
            for r in range(p):
                if r != s:
                    c[..., s] *= (xi - r) / (s - r)
        return np.sum(c * arr_log[o[..., None] + np.arange(p)], axis=-1)

    def gamma(self, n):
        """Γ(n) (vectorised) for n in ``n_valid``."""
        n_arr = np.asarray(n, float)
        ly = self._interp(np.log(self.values / self.n**3), n_arr)
        out = n_arr**3 * np.exp(ly)
        return out if out.ndim else float(out)

    __call__ = gamma

    def bubble(self, n):
        """P(n) (vectorised) for n in ``n_valid`` (with a cut-off: up to 2 n_max, P = 0 beyond)."""
        n_arr = np.asarray(n, float)
        if self.i_one is not None:
            if np.any(n_arr < self.n_valid[0] * (1 - 1e-12)):
                raise ValueError(f"n below the solved range {self.n_valid[0]:.3g}")
            return self.bubble_full(n_arr)
        q = self._interp(self.bubble_values / self.n**4, n_arr, split=False)
        out = n_arr**4 * q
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
            out[~lo] = n_arr[~lo] ** 3 * np.exp(self._interp(ly, n_arr[~lo], True))
        return out if out.ndim else float(out)

    def bubble_full(self, n):
        """P(n) on the whole grid (0 at n >= 2 n_max with a cut-off), P ∝ n⁴·const below it."""
        n_arr = np.asarray(n, float)
        qv = self.bubble_values / self.n**4
        out = np.zeros_like(n_arr)
        lo = n_arr < self.n[0]
        out[lo] = n_arr[lo] ** 4 * qv[0]
        mid = (~lo) & (n_arr < (2 * self.nmax if math.isfinite(self.nmax) else np.inf))
        if np.any(mid):
            out[mid] = n_arr[mid] ** 4 * self._interp(qv, n_arr[mid], True, split=False)
        return out if out.ndim else float(out)

    def local_exponent(self, n):
        """d ln Γ / d ln n (from the interpolant; 3 for the bare SCE's IR, 4 − η for a screened IR)."""
        n_arr = np.asarray(n, float)
        self._interp(np.zeros(len(self.n)), n_arr)  # range check
        e = 1e-3
        ly = np.log(self.values / self.n**3)
        d = (self._interp(ly, n_arr * math.exp(e), True) - self._interp(ly, n_arr * math.exp(-e), True)) / (2 * e)
        return 3.0 + d


def _check(g, nmax):
    g = check_g(g)
    try:
        nmax = float(nmax)
    except (TypeError, ValueError):
        raise ValueError(f"nmax must be a number or inf, got {nmax!r}") from None
    if math.isnan(nmax) or nmax <= 0:
        raise ValueError(f"nmax must be > 0 (or inf), got {nmax!r}")
    if math.isinf(nmax) and g == 0:
        raise ValueError("g = 0 with nmax = inf has no screened solution (the bubble diverges "
                         "logarithmically in the UV); give g > 0 or a finite nmax")
    return g, nmax


def solve_screened_continuous(g, nmax=math.inf, *, n_range=None, h=None, order=8, tol=1e-10, s=6,
                              n_ang=32, screened=True, maxiter=60, decades_below=4.0):
    r"""Solve the continuum SCSA equations (module docstring) for Γ(n), P(n).

    Parameters
    ----------
    g : float >= 0.  nmax : float > 0 or ``math.inf`` (then g > 0).
    n_range : (n_lo, n_hi) where Γ is wanted; default (min(1, n_max/8), n_max·√2) with a cut-off
        (box-lattice corners included) and (1, 1e3) without.
    h : grid spacing in ln n (default ln2/12 ≈ 0.058 with a cut-off, ln2/8 without).  order : Lagrange order.
    tol : required max relative residual of the discretised equations (ConvergenceError otherwise).
    s : partition-of-unity exponent; n_ang : angular points near the diagonal.
    screened : False sets P ≡ 0 (then the equation is eq:cont integ eq — a check).
    decades_below : grid extends this many decades below n_lo (IR contributions truncated there).
    """
    t0 = time.perf_counter()
    g, nmax = _check(g, nmax)
    finite = math.isfinite(nmax)
    h = (math.log(2.0) / (12 if finite else 8)) if h is None else float(h)
    if finite:
        K2 = math.log(2.0) / h
        if abs(K2 - round(K2)) > 1e-9:
            raise ValueError("with a cut-off, h must be ln2/K for an integer K (x = 1 and 2 are nodes)")
    if n_range is None:
        n_range = (min(1.0, nmax / 8), nmax * math.sqrt(2)) if finite else (1.0, 1e3)
    n_lo, n_hi = map(float, n_range)
    if not (0 < n_lo < n_hi):
        raise ValueError("n_range must satisfy 0 < n_lo < n_hi")
    if finite:
        scale = nmax
        if n_hi > 2 * nmax:
            raise ValueError("with a cut-off, n_range may reach at most 2 n_max")
        x_lo = n_lo / scale * 10.0 ** (-decades_below)
        i_one = int(math.ceil(-math.log(x_lo) / h))
        u0 = -i_one * h
        N = i_one + 2 * int(round(math.log(2.0) / h)) + 1  # up to x = 4: R(m) = 1 nodes for m in (2, 3]
        forcing = g * nmax
    else:
        scale = 1.0 / g
        x_lo = n_lo / scale * 10.0 ** (-decades_below)
        x_hi = max(n_hi / scale, 1.0) * 1e5  # UV truncation error ~ (x/x_hi)²
        u0 = math.log(x_lo)
        N = int(math.ceil((math.log(x_hi) - u0) / h)) + 1
        i_one = None
        forcing = 1.0
    disc = _Disc(u0, N, h, finite, s=s, order=order, n_ang=n_ang, i_one=i_one, dmin=-int(round(14 / h)))
    x = disc.x
    # start: the bare SCE continuum solution (eq:cont integ eq)
    from .continuous import solve_continuous

    bare = solve_continuous(g, nmax)
    xx = np.minimum(x, 1.0) if finite else x
    G0 = np.asarray(bare.gamma(xx * scale), float) / scale**3
    if finite:
        G0 = G0 + forcing * (x**4 - xx**4)
    lny0 = np.log(G0 / x**3)

    def F(lny):
        y, _ = disc.rhs(lny, forcing, screened)
        return lny - np.log(y)

    valid = (x >= n_lo / scale * (1 - 1e-12)) & (x <= n_hi / scale * (1 + 1e-12))
    # Newton–Krylov on ln y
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
    y, Q = disc.rhs(lny, forcing, screened)
    res_all = np.abs(np.exp(lny) / y - 1)
    res = float(np.max(res_all[valid]))
    if not ok or res > tol:
        raise ConvergenceError(f"solve_screened_continuous(g={g:g}, nmax={nmax:g}) missed tol={tol:g}",
                               residual=res, iterations=it[0])
    G = np.exp(lny) * x**3
    n_nodes = x * scale
    vals = G * scale**3
    bub = Q * x**4 * scale**4
    xs_valid = (n_lo, n_hi)
    for a in (n_nodes, vals, bub):
        a.setflags(write=False)
    return ScreenedContinuousSolution(
        g=g, nmax=nmax, n=n_nodes, values=vals, bubble_values=bub, n_valid=xs_valid, residual=res,
        iterations=it[0], converged=True,
        message=f"converged: max relative residual {res:.2e} on [{n_lo:g}, {n_hi:g}] ({N} nodes, h = {h:.4f})",
        elapsed=time.perf_counter() - t0, h=h, order=order, screened=bool(screened), i_one=i_one)
