r"""The continuum SCSA (``sce.screened_continuous``) with a finite cut-off n_max.

P is only C² at p = n_max (the singular point k = 0 crosses the edge of the lens), vanishes like
(1 − x²/4)^{7/2} at x = p/n_max = 2, and y, P have one-sided non-analytic terms at x = 1 (powers of
the distance times slowly varying functions of its logarithm, from the singular point m = 0 or
k = 0 meeting the edge |k| = 1 or |m| = 1): on a grid uniform in ln x these limit any stencil to
algebraic convergence.  So the nodes (``_CutGrid``) are uniform in the logit coordinate s (spacing
h, default 0.1) of (0, 1) and of (1, 2) — geometric toward x = 1 from both sides and toward 2,
≈ ln x in the IR — plus x = 1 and 2 themselves; every non-analytic term is a smooth function of s,
and interpolation in s (Lagrange of order ``interp_order``) never straddles 1 or 2.  The
quadrature (``_CutDisc``) puts every non-smooth locus on a rule boundary: the k-polar angle is
split where |m| = 1, 2 (Gauss arcs with end substitutions t² that absorb one-sided powers), the
cut-off circles |k| = 1, |m| = 1 end Gauss arcs, and the tangency radii get graded Gauss panels,
joined to the trapezoid rule by exact order-12 Gregory corrections kept clear of the singular
structure.  The discrete equations are bilinear in b = 1/y and R = 1/(1 + P/m⁴), so the
quadrature is assembled once into two tensors (y = γx + TG·b·R, P/x⁴ = TB·b·b; their size grows
like the cube of the node count, ~10 nodes per e-fold of n_range below n_max) and solved by the
damped Newton iteration of ``sce.newton`` with the exact Jacobian.  Γ above n_max (x in (1, 2]) is
the quadrature of its own equation at the X1 nodes up to n_range's top (Nyström, at
construction); P above n_max is interpolated as ln(P/(1 − x²/4)^{7/2}), which is smooth up to
2 n_max (relative accuracy right to the edge).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import expit

from .continuous import solve_continuous
from .errors import ConvergenceError
from .newton import damped_newton
from .quadrature import GREGORY, arc_groups, gl01, graded_edges, lag_nodes, lag_uniform, n_req, panel
from .screened_continuous import ScreenedContinuousSolution, _chi_m, _chi_p

__all__ = ["CutoffSolution", "solve_cutoff"]


class _CutGrid:
    r"""The nodes of the finite cut-off discretisation (x = n/n_max) and interpolation on them.

    Two logit grids, uniform in s with spacing ≈ h: X0 = expit(s) on (0, 1) (≈ uniform in ln x in the
    IR, geometric in 1 − x toward 1) and X1 = 1 + expit(s) on (1, 2) (geometric toward both ends),
    each ending d_min from its end points, plus the end points x = 1, 2 themselves.  The one-sided
    non-analytic terms of y and P at x = 1 and 2 (powers of the distance times functions of its
    logarithm) are smooth functions of s, so Lagrange interpolation in s never meets them.
    Node index space ("R nodes"): [X0 (N0) | 1 | X1 (N1) | 2]; y lives on the first N0 + 1."""

    def __init__(self, x_lo, h, d_min=1e-5, order=8):
        self.h, self.p, self.d_min = h, order, d_min
        s_top = math.log((1 - d_min) / d_min)
        N0 = int(math.ceil((s_top - math.log(x_lo / (1 - x_lo))) / h)) + 1
        self.s0 = s_top - h * np.arange(N0 - 1, -1, -1)
        N1 = int(round(2 * s_top / h)) + 1
        self.h1 = 2 * s_top / (N1 - 1)
        self.s1 = -s_top + self.h1 * np.arange(N1)
        self.N0, self.N1 = N0, N1
        self.X0 = expit(self.s0)
        self.D0 = expit(-self.s0)        # 1 − X0, without cancellation
        self.E1 = expit(self.s1)         # X1 − 1
        self.F1 = expit(-self.s1)        # 2 − X1
        self.X1 = 1 + self.E1
        self.I1, self.o1, self.I2 = N0, N0 + 1, N0 + N1 + 1
        self.x = np.concatenate([self.X0, [1.0], self.X1, [2.0]])
        self.nr, self.ny = N0 + N1 + 2, N0 + 1

    def stencil(self, x, P=None):
        """(idx, coef), shape (M, P), with Σ coef·f[idx] = f(x) for f on the R nodes: Lagrange of
        order p in s; in the last d_min on either side of 1 cubic in the distance through the end
        node, before 2 linear; constant below the grid (IR) and beyond 2 (R = 1 there)."""
        x = np.asarray(x, float).ravel()
        p, N0, N1, o1 = self.p, self.N0, self.N1, self.o1
        P = max(p, 4) if P is None else P
        idx = np.zeros((x.size, P), np.int64)
        c = np.zeros((x.size, P))
        c[x < self.X0[0], 0] = 1.0
        sel = (x >= self.X0[0]) & (x <= self.X0[-1])
        if sel.any():
            xs = x[sel]
            idx[sel, :p], c[sel, :p] = lag_uniform((np.log(xs / (1 - xs)) - self.s0[0]) / self.h, N0, p)
        sel = (x > self.X0[-1]) & (x <= 1.0)
        if sel.any():
            idx[sel, :4] = [N0 - 3, N0 - 2, N0 - 1, N0]
            c[sel, :4] = lag_nodes(1.0 - x[sel], np.array([self.D0[-3], self.D0[-2], self.D0[-1], 0.0]))
        sel = (x > 1.0) & (x < self.X1[0])
        if sel.any():
            idx[sel, :4] = [N0, o1, o1 + 1, o1 + 2]
            c[sel, :4] = lag_nodes(x[sel] - 1.0, np.array([0.0, self.E1[0], self.E1[1], self.E1[2]]))
        sel = (x >= self.X1[0]) & (x <= self.X1[-1])
        if sel.any():
            xs = x[sel]
            i_, c_ = lag_uniform((np.log((xs - 1) / (2 - xs)) - self.s1[0]) / self.h1, N1, p)
            idx[sel, :p], c[sel, :p] = i_ + o1, c_
        sel = (x > self.X1[-1]) & (x < 2.0)
        if sel.any():  # linear: a cubic through the clustered last nodes would amplify their rounding
            idx[sel, :2] = [o1 + N1 - 1, self.I2]
            c[sel, :2] = lag_nodes(2.0 - x[sel], np.array([self.F1[-1], 0.0]))
        sel = x >= 2.0
        idx[sel, 0] = self.I2
        c[sel, 0] = 1.0
        return idx, c

    def interp(self, f, x):
        """f (on the R nodes; NaN where unknown) at x, by ``stencil``."""
        idx, c = self.stencil(x)
        return np.sum(np.where(c != 0, c * f[idx], 0.0), axis=1)  # unused columns may point at NaN


class _CutDisc(_CutGrid):
    r"""Quadrature of the finite cut-off equations on the logit grids, as bilinear forms

        y(q) = γ q + Σ_{j,l} TG[q, j, l] b_j R_l,      Q(p) = Σ_{j,l} TB[p, j, l] b_j b_l,

    b = 1/y on the first N0 + 1 nodes, R = 1/(1 + Q) on all (R(2) = 1).  Each 2-D integral is split
    by the partition χ_M (``_chi_m``; ``_chi_p`` for P) into polar parts around k = 0 and m = 0:

    * A (k-polar, Γ): radial k on the X0 nodes (trapezoid in s, spectral: every factor is smooth in
      s, the cut-off k = 1 is a graded end); angle split where |m| = 1, 2 (R is non-analytic there)
      into Gauss arcs with end substitutions, midpoint rule if no crossing.
    * B (m-polar, Γ) and C (k-polar, P, doubled by k <-> m): regular zone (the circle inside the
      disk |other| <= 1, midpoint rule) and cut zone (Gauss arc ending on the circle |k| = 1 or
      |m| = 1, substituted end).  Radially: trapezoid in s on the nodes where the radial function
      is smooth, Gauss panels (graded toward a tangency radius, where it has a (r − r_t)^{5/2}
      term) near truncated ends; a Gregory junction (order 12) is kept >= ``gap`` (in s) from a
      tangency and >= ``sep`` from the singular structure of the other polar part (complex
      r ≈ q e^{±iψ}), where the Gregory rule would lose accuracy."""

    def __init__(self, x_lo, h, d_min=1e-5, order=8, s=6, n_ang=64, n_g=12, gap=3.0, sep=3.0):
        super().__init__(x_lo, h, d_min, order)
        self.s, self.n_ang, self.n_g, self.gap, self.sep = s, n_ang, n_g, gap, sep
        self.mu_max = 10.0 ** (17.0 / s)  # χ_M ~ μ^{−s}: the m-polar part is negligible beyond
        ia, wa, _, _ = self.radial(0.0, 1.0, False, False, 0)
        self.ruleA = (ia, wa)

    # ---- radial rules ---------------------------------------------------------------------
    def _piece(self, which):
        if which == 0:
            return self.s0, self.h, 0, lambda u: expit(u) * expit(-u), lambda u: expit(u)
        return self.s1, self.h1, self.o1, lambda u: expit(u) * expit(-u), lambda u: 1 + expit(u)

    def _tail(self, which, end):
        """Weights on 4 nodes of ∫ between the last logit node and the piece end (cubic in the
        distance to the end; the non-analytic terms there are < 1e-12 at d <= d_min·e^{2h})."""
        N0, N1, o1 = self.N0, self.N1, self.o1
        if which == 0:
            zn, idx = np.array([self.D0[-3], self.D0[-2], self.D0[-1], 0.0]), [N0 - 3, N0 - 2, N0 - 1, N0]
        elif end == "lo":
            zn, idx = np.array([self.E1[2], self.E1[1], self.E1[0], 0.0]), [o1 + 2, o1 + 1, o1, N0]
        else:
            zn = np.array([self.F1[-3], self.F1[-2], self.F1[-1], 0.0])
            idx = [o1 + N1 - 3, o1 + N1 - 2, o1 + N1 - 1, self.I2]
        t, w = gl01(4)
        return np.array(idx), (zn[2] * w) @ lag_nodes(zn[2] * t, zn)

    def radial(self, a, b, fa, fb, which, center=None, ir_tail=False):
        """Rule for ∫_a^b F(r) dr in piece ``which`` (0: [0, 1], 1: [1, 2]) -> (idx_on, w_on,
        r_off, w_off).  Ends at 0 (the IR bottom), 1, 2 are natural (graded grid + tail); other ends
        get Gauss panels in s (graded, substituted if flagged non-analytic) up to the trapezoid."""
        s, hs, off, dr, rx = self._piece(which)
        N, J, n_g = len(s), len(GREGORY), self.n_g
        hi_end = 1.0 if which == 0 else 2.0
        lo_nat = a <= (self.X0[0] if which == 0 else 1.0)
        hi_nat = b >= hi_end
        on_i, on_w, off_r, off_w = [], [], [], []

        def sof(x):
            return math.log(x / (1 - x)) if which == 0 else math.log((x - 1) / (2 - x))

        def gauss(u0, u1, f0, f1):
            e, fl0, fl1 = graded_edges(u0, u1, f0, f1, hs)
            if len(e) >= 2:
                uu, ww = panel(e[:-1], e[1:], fl0, fl1, n_g)
                off_r.append(rx(uu).ravel())
                off_w.append((ww * dr(uu)).ravel())

        sa = None if lo_nat else sof(a)
        sb = None if hi_nat else sof(b)
        jl = 0 if lo_nat else max(0, int(math.ceil((sa + (self.gap if fa else 0.0) - s[0]) / hs - 1e-9)))
        jh = N - 1 if hi_nat else min(N - 1, int(math.floor((sb - (self.gap if fb else 0.0) - s[0]) / hs + 1e-9)))
        if center is not None:
            zc = center * np.exp(0.4j)
            sc = np.log(zc / (1 - zc)) if which == 0 else np.log((zc - 1) / (2 - zc))
            ok = np.abs(s - sc) >= self.sep
            while not lo_nat and jl <= jh and not ok[jl]:
                jl += 1
            while not hi_nat and jh >= jl and not ok[jh]:
                jh -= 1
        if jh - jl + 1 >= J:
            w = hs * dr(s[jl:jh + 1])
            corr = np.zeros(jh - jl + 1)
            if not (lo_nat and which == 0):  # the IR bottom is a plain truncation
                corr[0] -= 0.5
                corr[:J] += GREGORY
            corr[-1] -= 0.5
            corr[::-1][:J] += GREGORY
            on_i.append(off + np.arange(jl, jh + 1))
            on_w.append(w * (1 + corr))
            if not lo_nat:
                gauss(sa, s[jl], fa, False)
            elif which == 1:
                i_, w_ = self._tail(1, "lo")
                on_i.append(i_)
                on_w.append(w_)
            if not hi_nat:
                gauss(s[jh], sb, False, fb)
            else:
                i_, w_ = self._tail(which, "hi")
                on_i.append(i_)
                on_w.append(w_)
        else:  # few nodes: Gauss in s (the logit map extends past the end nodes), Gauss in the
            # distance over a natural end's tail (non-analytic there: flagged)
            lo_s = s[0] if lo_nat else sa
            hi_s = s[-1] if hi_nat else sb
            if hi_s > lo_s:
                gauss(lo_s, hi_s, fa and not lo_nat, fb and not hi_nat)
            if lo_nat and which == 1:
                end_sing = bool(fb and b - 1.0 <= self.E1[0] * (1 + 1e-9))
                uu, ww = panel([0.0], [min(self.E1[0], b - 1.0)], [True], [end_sing], n_g)
                off_r.append(1.0 + uu[0])
                off_w.append(ww[0])
            if hi_nat:
                last = self.D0[-1] if which == 0 else self.F1[-1]
                end_sing = bool(fa and hi_end - a <= last * (1 + 1e-9))
                uu, ww = panel([0.0], [min(last, hi_end - a)], [True], [end_sing], n_g)
                off_r.append(hi_end - uu[0])
                off_w.append(ww[0])
        if ir_tail and lo_nat and which == 0:
            # below the grid (R, y held at their first node): the m-polar IR tail ~ (x_lo/q)²
            u0 = math.log(self.X0[0])
            uu, ww = panel(u0 - np.array([24.0, 12.0, 4.0]), u0 - np.array([12.0, 4.0, 0.0]),
                            np.zeros(3, bool), np.zeros(3, bool), n_g)
            off_r.append(np.exp(uu).ravel())
            off_w.append((ww * np.exp(uu)).ravel())
        cat = lambda L, dt: np.concatenate(L) if L else np.zeros(0, dt)
        return cat(on_i, np.int64), cat(on_w, float), cat(off_r, float), cat(off_w, float)

    # ---- radial pair lists ------------------------------------------------------------------
    def segs_gamma(self, t, q):
        """Radial segments (target, q, a, b, flag_a, flag_b, piece, cut) of the m-polar Γ part."""
        mm = self.mu_max * q
        out = []
        if q < 1.0:
            out.append((t, q, 0.0, min(1.0 - q, mm), False, False, 0, 0))
            if 1.0 - q < mm:
                out.append((t, q, 1.0 - q, min(1.0, mm), True, False, 0, 1))
                if mm > 1.0:
                    out.append((t, q, 1.0, min(1.0 + q, 2.0, mm), False, 1.0 + q < mm, 1, 1))
        elif q == 1.0:
            out += [(t, q, 0.0, 1.0, False, False, 0, 1), (t, q, 1.0, 2.0, False, False, 1, 1)]
        else:
            out += [(t, q, q - 1.0, 1.0, True, False, 0, 1), (t, q, 1.0, 2.0, False, False, 1, 1)]
            if q + 1.0 > 2.0:
                out.append((t, q, 2.0, q + 1.0, False, True, 2, 1))
        return out

    def segs_bubble(self, t, p):
        """Radial segments of the (k-polar, doubled) bubble: regular r < 1 − p, cut |1 − p| < r < 1."""
        if p < 1.0:
            return [(t, p, 0.0, 1.0 - p, False, False, 0, 0), (t, p, 1.0 - p, 1.0, True, False, 0, 1)]
        if p == 1.0:
            return [(t, p, 0.0, 1.0, False, False, 0, 1)]
        return [(t, p, p - 1.0, 1.0, True, False, 0, 1)]

    def pairs(self, segs, ir_tail=False):
        """(target, q, r, w_r, radial stencil idx, coef, cut) arrays for the segments; on-grid radial
        points get a one-column stencil."""
        out = {True: [], False: []}
        P = max(self.p, 4)
        for (t, q, a, b, fa, fb, piece, kind) in segs:
            if b <= a:
                continue
            if piece == 2:  # r > 2 (output targets q > 1 only): R = 1; Gauss in ln r
                e, f0, f1 = graded_edges(math.log(a), math.log(b), False, fb, 0.1, w0=0.5, wmax=1.0)
                uu, ww = panel(e[:-1], e[1:], f0, f1, self.n_g)
                io, wi, ro, wo = np.zeros(0, np.int64), np.zeros(0), np.exp(uu).ravel(), (ww * np.exp(uu)).ravel()
            else:
                io, wi, ro, wo = self.radial(a, b, fa, fb, piece, center=q, ir_tail=ir_tail and kind == 0)
            if io.size:
                out[True].append((t, q, self.x[io], wi, io[:, None], np.ones((io.size, 1)), kind))
            if ro.size:
                ri, rc = self.stencil(ro, P)
                on = np.all(rc[:, 1:] == 0, axis=1)  # below the grid: node 0 only
                if on.any():
                    out[True].append((t, q, ro[on], wo[on], ri[on, :1], rc[on, :1], kind))
                if (~on).any():
                    out[False].append((t, q, ro[~on], wo[~on], ri[~on], rc[~on], kind))
        res = []
        for key in (True, False):
            L = out[key]
            if not L:
                continue
            n = [len(v[2]) for v in L]
            res.append([np.repeat([v[0] for v in L], n), np.repeat([v[1] for v in L], n),
                        np.concatenate([v[2] for v in L]), np.concatenate([v[3] for v in L]),
                        np.concatenate([v[4] for v in L]), np.concatenate([v[5] for v in L]),
                        np.repeat([v[6] for v in L], n)])
        return res

    # ---- points --------------------------------------------------------------------------------
    def points_A(self, tg, qs):
        """k-polar Γ part: (target, radial b node j, R stencil (idx, coef·weight)) per angle."""
        ia, wa = self.ruleA
        M = len(qs) * len(ia)
        T = np.repeat(tg, len(ia))
        q = np.repeat(qs, len(ia))
        j = np.tile(ia, len(qs))
        r = self.x[j]
        wr = np.tile(wa, len(qs))
        c1 = (q * q + r * r - 1.0) / (2 * q * r)
        c2 = (q * q + r * r - 4.0) / (2 * q * r)
        x1 = (c1 > -1) & (c1 < 1)
        x2 = (c2 > -1) & (c2 < 1)
        t1 = np.arccos(np.clip(c1, -1, 1))
        t2 = np.arccos(np.clip(c2, -1, 1))
        nreq = n_req(np.abs(np.log(r / q)), self.n_ang)
        full = ~x1 & ~x2
        zero, F = np.zeros(M), np.zeros(M, bool)
        # no crossing of |m| = 1, 2: one full circle; else the arcs [0, θ1], [θ1, θ2], [θ2, π]
        arcs = [(zero, np.where(full, math.pi, t1), F, x1, full),
                (t1, np.where(full, t1, t2), x1, x2, F), (t2, np.where(full, t2, math.pi), x2, F, F)]
        out = []
        for (a, b, fa, fb, fl) in arcs:
            for sel, th, w in arc_groups(a, b, fa, fb, nreq, fl):
                qq, rr = q[sel][:, None], r[sel][:, None]
                m = np.sqrt((qq - rr) ** 2 + 4 * qq * rr * np.sin(0.5 * th) ** 2)
                chi_k = 1.0 - _chi_m(rr / qq, m / qq, self.s)
                wt = (wr[sel][:, None] * w) * qq * rr * rr * np.sin(th) ** 4 / m**4 * chi_k
                li, lc = self.stencil(m)
                n = th.shape[1]
                out.append((np.repeat(T[sel], n), np.repeat(j[sel], n), li, lc * wt.reshape(-1, 1)))
        return out

    def points_arc(self, pairs, part):
        """m-polar Γ part ("B": per-angle b(|k|), per-pair R(r)) or the bubble ("C": per-pair b(r),
        per-angle b(m)) -> (target, radial stencil idx, coef, angular stencil idx, coef·weight)."""
        T, q, r, wr, ri, rc, kind = pairs
        M = q.size
        cut = kind == 1
        tb = np.where(cut, np.arccos(np.clip((q * q + r * r - 1.0) / (2 * q * r), -1, 1)), math.pi)
        nreq = n_req(np.abs(np.log(r / q)), self.n_ang)
        out = []
        for sel, th, w in arc_groups(np.zeros(M), tb, np.zeros(M, bool), cut, nreq, ~cut):
            qq, rr = q[sel][:, None], r[sel][:, None]
            o = np.sqrt((qq - rr) ** 2 + 4 * qq * rr * np.sin(0.5 * th) ** 2)
            o = np.minimum(o, 1.0)  # |k| (B) and |m| (C) <= 1 by construction: only rounding can exceed it
            s4 = np.sin(th) ** 4
            if part == "B":
                wt = wr[sel][:, None] * w * qq * rr * s4 / o**3 * _chi_m(o / qq, rr / qq, self.s)
            else:
                wt = wr[sel][:, None] * w * rr * rr * s4 / o**3 * _chi_p(rr / qq, o / qq, self.s)
            li, lc = self.stencil(o)
            n = th.shape[1]
            out.append((np.repeat(T[sel], n), np.repeat(ri[sel], n, axis=0), np.repeat(rc[sel], n, axis=0), li,
                        lc * wt.reshape(-1, 1)))
        return out

    # ---- assembled forms -----------------------------------------------------------------------
    def tensors(self, screened=True, block=24):
        """TG (ny, ny, nr) and TB (nr − 1, ny, ny) (symmetric in its last two indices; None if not
        screened), accumulated per block of targets."""
        ny, nr = self.ny, self.nr
        yq = self.x[:ny]
        TG = np.zeros((ny, ny, nr))
        for i0 in range(0, ny, block):
            tg = np.arange(i0, min(ny, i0 + block))
            sub = np.zeros(len(tg) * ny * nr)
            for (T, j, li, lc) in self.points_A(tg - i0, yq[tg]):
                sub += np.bincount(((T[:, None] * ny + j[:, None]) * nr + li).ravel(), lc.ravel(), sub.size)
            segs = [sg for t in tg for sg in self.segs_gamma(int(t - i0), float(yq[t]))]
            for pr in self.pairs(segs, ir_tail=True):
                for (T, ri, rc, li, lw) in self.points_arc(pr, "B"):
                    flat = ((T[:, None, None] * ny + li[:, :, None]) * nr + ri[:, None, :]).ravel()
                    sub += np.bincount(flat, (lw[:, :, None] * rc[:, None, :]).ravel(), sub.size)
            TG[i0:i0 + len(tg)] = sub.reshape(len(tg), ny, nr)
        if not screened:
            return TG, None
        nq = nr - 1
        TB = np.zeros((nq, ny, ny))
        for i0 in range(0, nq, block):
            tg = np.arange(i0, min(nq, i0 + block))
            sub = np.zeros(len(tg) * ny * ny)
            segs = [sg for t in tg for sg in self.segs_bubble(int(t - i0), float(self.x[t]))]
            for pr in self.pairs(segs):
                for (T, ri, rc, li, lw) in self.points_arc(pr, "C"):
                    flat = ((T[:, None, None] * ny + ri[:, None, :]) * ny + li[:, :, None]).ravel()
                    sub += np.bincount(flat, (lw[:, :, None] * rc[:, None, :]).ravel(), sub.size)
            sub = sub.reshape(len(tg), ny, ny)
            TB[i0:i0 + len(tg)] = 0.5 * (sub + sub.transpose(0, 2, 1))
        return TG, TB

    def gamma_direct(self, qs, b, R):
        """y(q) − γq at arbitrary targets q (direct sums, no tensor): the Nyström evaluation of the
        Γ equation, used for the output nodes above the cut-off."""
        qs = np.asarray(qs, float)
        out = np.zeros(qs.size)
        tg = np.arange(qs.size)
        for (T, j, li, lc) in self.points_A(tg, qs):
            out += np.bincount(T, b[j] * np.sum(lc * R[li], axis=1), qs.size)
        segs = [sg for t in tg for sg in self.segs_gamma(int(t), float(qs[t]))]
        for pr in self.pairs(segs, ir_tail=True):
            for (T, ri, rc, li, lw) in self.points_arc(pr, "B"):
                out += np.bincount(T, np.sum(rc * R[ri], axis=1) * np.sum(lw * b[li], axis=1), qs.size)
        return out

    def bubble_direct(self, ps, b):
        """Q(p) at arbitrary p (direct sums)."""
        ps = np.asarray(ps, float)
        out = np.zeros(ps.size)
        segs = [sg for t in range(ps.size) for sg in self.segs_bubble(t, float(ps[t]))]
        for pr in self.pairs(segs):
            for (T, ri, rc, li, lw) in self.points_arc(pr, "C"):
                out += np.bincount(T, np.sum(rc * b[ri], axis=1) * np.sum(lw * b[li], axis=1), ps.size)
        return out


@dataclass(frozen=True)
class CutoffSolution(ScreenedContinuousSolution):
    """A continuum SCSA solution with a cut-off: interpolation in the logit coordinate of ``disc``.

    ``disc`` is the grid and quadrature (``_CutDisc``); ``ly``, ``lq``, ``la`` are ln(Γ/x³),
    ln(P/x⁴) and ln(P/(x⁴(1 − x²/4)^{7/2})) on its R nodes (NaN where not computed); ``i_one``
    the index of the node n = n_max.
    """

    i_one: int = 0
    disc: object = field(default=None, repr=False, compare=False)
    ly: np.ndarray = field(default=None, repr=False, compare=False)
    lq: np.ndarray = field(default=None, repr=False, compare=False)
    la: np.ndarray = field(default=None, repr=False, compare=False)

    def _ly_cut(self, n):
        """ln(Γ/n³) at n (array) from the logit-grid nodes."""
        return self.disc.interp(self.ly, np.asarray(n, float) / self.nmax)

    def _lq_cut(self, n):
        """ln(P/n⁴) at n < 2 n_max: ln Q below n_max, ln Q − 3.5 ln(1 − x²/4) interpolated above (P
        vanishes like (1 − x²/4)^{7/2} at x = n/n_max -> 2, so that ratio is smooth there)."""
        x = np.asarray(n, float) / self.nmax
        out = np.empty(x.shape)
        lo = x <= 1.0
        if lo.any():
            out[lo] = self.disc.interp(self.lq, x[lo])
        if (~lo).any():
            xs = x[~lo]
            out[~lo] = self.disc.interp(self.la, xs) + 3.5 * np.log1p(-xs * xs / 4)
        return out

    def gamma(self, n):
        """Γ(n) (vectorised) for n in ``n_valid``."""
        n_arr = np.asarray(n, float)
        self._check_range(n_arr, *self.n_valid)
        out = n_arr**3 * np.exp(self._ly_cut(n_arr.ravel()).reshape(n_arr.shape))
        return out if out.ndim else float(out)

    def bubble(self, n):
        """P(n) (vectorised) for n in ``n_valid`` (up to 2 n_max, P = 0 beyond)."""
        n_arr = np.asarray(n, float)
        if np.any(n_arr < self.n_valid[0] * (1 - 1e-12)):
            raise ValueError(f"n below the solved range {self.n_valid[0]:.3g}")
        return self.bubble_full(n_arr)

    def gamma_full(self, n):
        """Γ(n) anywhere on the solver's grid from n[0] to the top of ``n_valid`` (including the IR
        buffer below ``n_valid``), Γ ∝ n³ continued below it — for quadrature checks of the equations."""
        n_arr = np.asarray(n, float)
        lo = n_arr < self.n[0]
        out = np.empty_like(n_arr)
        out[lo] = n_arr[lo] ** 3 * math.exp(self.ly[0])
        if np.any(~lo):
            m = n_arr[~lo]
            self._check_range(m, self.n[0], self.n_valid[1])
            out[~lo] = m**3 * np.exp(self._ly_cut(m))
        return out if out.ndim else float(out)

    def _bubble_ratio(self, m):
        """P/n⁴ at n = m < 2 n_max."""
        return np.exp(self._lq_cut(m))

    def local_exponent(self, n):
        """d ln Γ / d ln n (from the interpolant; 3 for the bare SCE's IR, 4 − η for a screened IR)."""
        n_arr = np.asarray(n, float)
        self._check_range(n_arr, *self.n_valid)
        e = 1e-3
        d = (self._ly_cut(n_arr.ravel() * math.exp(e)) - self._ly_cut(n_arr.ravel() * math.exp(-e))) / (2 * e)
        out = 3.0 + d.reshape(n_arr.shape)
        return out if out.ndim else float(out)


def solve_cutoff(g, nmax, n_lo, n_hi, *, h, interp_order, tol, s, n_ang, screened, maxiter, decades_below, t0):
    """The finite cut-off solve (module docstring) for validated arguments, Γ wanted on [n_lo, n_hi]
    (n_hi <= 2 n_max): Newton with the exact Jacobian of the bilinear forms, u = ln y on the nodes
    x <= 1; then Γ on the nodes (1, n_hi] by the quadrature itself (Nyström) and P everywhere from
    the bubble form.  ``t0`` is the ``time.perf_counter()`` of the call (for ``elapsed``)."""
    gam = g * nmax
    disc = _CutDisc(n_lo / nmax * 10.0 ** (-decades_below), h, order=interp_order, s=s, n_ang=n_ang)
    TG, TB = disc.tensors(screened)
    ny, nr = disc.ny, disc.nr
    xy = disc.x[:ny]
    TG2 = TG.reshape(ny * ny, nr)
    TB2 = None if TB is None else TB.reshape((nr - 1) * ny, ny)

    def residual_fn(u):
        """F = u − ln y_new(e^{−u}), its max norm, and the pieces the Jacobian reuses."""
        b = np.exp(-u)
        if TB2 is None:
            Q, G = np.zeros(nr - 1), None
        else:
            G = (TB2 @ b).reshape(nr - 1, ny)  # ½ dQ/db
            Q = G @ b
        R = np.append(1.0 / (1.0 + Q), 1.0)
        M1 = (TG2 @ R).reshape(ny, ny)
        yn = gam * xy + M1 @ b
        F = u - np.log(yn)
        return F, np.max(np.abs(F)), (b, Q, R, M1, G, yn)

    def newton_step(_u, F, state, _eta):
        b, _, R, M1, G, yn = state
        # dy/db = M1 + (Σ_j b_j TG[:, j, l]) dR_l/db, dR/db = −R² dQ/db
        Jb = M1.copy()
        if G is not None:
            M2 = np.matmul(b, TG)[:, : nr - 1]
            Jb -= M2 @ ((R[:-1] ** 2)[:, None] * (2.0 * G))
        J = np.eye(ny) + Jb * (b[None, :] / yn[:, None])  # dF/du
        return np.linalg.solve(J, -F), 1

    u0 = np.log(np.asarray(solve_continuous(g, nmax).gamma(xy * nmax), float) / (xy * nmax) ** 3)
    name = f"solve_screened_continuous(g={g:g}, nmax={nmax:g})"
    sol = damped_newton(residual_fn, u0, newton_step, tol=0.1 * tol, maxiter=maxiter, name=name)
    u, (b, Q, R, _, _, yn) = sol.x, sol.state
    valid = (xy >= n_lo / nmax * (1 - 1e-12)) & (xy <= n_hi / nmax * (1 + 1e-12))
    res = float(np.max(np.abs(np.exp(u) / yn - 1)[valid]))
    if res > tol or not np.all(np.isfinite(u)):
        raise ConvergenceError(f"{name} missed tol={tol:g}", residual=res, iterations=sol.iterations)
    b_all = np.zeros(nr)
    b_all[:ny] = b
    ly = np.full(nr, np.nan)
    ly[:ny] = u
    # Γ above the cut-off, by the quadrature at the X1 nodes that interpolation up to n_hi uses
    x_top = n_hi / nmax
    need = min(disc.N1, int(np.sum(disc.X1 <= x_top)) + interp_order) if x_top > 1 else 0
    if need:
        xo = disc.X1[:need]
        ly[disc.o1:disc.o1 + need] = np.log(gam * xo + disc.gamma_direct(xo, b_all, R))
        if need == disc.N1:
            ly[disc.I2] = math.log(gam * 2.0 + disc.gamma_direct([2.0], b_all, R)[0])
    Qall = np.append(Q, 0.0)
    with np.errstate(divide="ignore"):
        lq = np.log(Qall)
    lq[-1] = np.nan
    # ln(P/ε^{7/2}), ε = 1 − x²/4, on [1, 2): smooth up to x = 2, where it is extrapolated by a
    # quadratic in 2 − x through nodes at 2 − x ≈ 1e-3, 5e-4, 2.5e-4 (the last nodes are too close
    # together: extrapolating from them would amplify their rounding ~100-fold)
    la = np.full(nr, np.nan)
    la[disc.I1:disc.I2] = lq[disc.I1:disc.I2] - 3.5 * np.log1p(-disc.x[disc.I1:disc.I2] ** 2 / 4)
    kx = [int(np.argmin(np.abs(np.log(disc.F1 / d_)))) for d_ in (1e-3, 5e-4, 2.5e-4)]
    edge = la[disc.o1 + np.array(kx)]
    # a bubble that underflows to 0 there (huge g: P ~ 1/Γ²) has ln P = −∞, and so has its edge value
    ok = screened and bool(np.all(np.isfinite(edge)))
    la[disc.I2] = float(lag_nodes(np.zeros(1), disc.F1[kx])[0] @ edge) if ok else -np.inf
    n_nodes = xy * nmax
    vals = np.exp(u) * n_nodes**3
    bub = Q[:ny] * n_nodes**4
    for a in (n_nodes, vals, bub, ly, lq, la):
        a.setflags(write=False)
    return CutoffSolution(
        g=g, nmax=nmax, n=n_nodes, values=vals, bubble_values=bub, n_valid=(n_lo, n_hi), residual=res,
        iterations=sol.iterations,
        message=(f"converged: max relative residual {res:.2e} on [{n_lo:g}, {min(n_hi, nmax):g}] "
                 f"({ny} + {disc.N1 + 1} logit nodes, h = {h:.4f})"),
        elapsed=time.perf_counter() - t0, h=h, interp_order=interp_order, screened=bool(screened),
        i_one=disc.N0, disc=disc, ly=ly, lq=lq, la=la)
