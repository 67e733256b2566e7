r"""The universal trajectory of the continuous SCE equation (`sce.continuous`, method in its
docstring): the unstable manifold Y(τ) of the fixed point y* = √(π/2) of

    y'' + 2 y' - 3 y + (3π/2) / y = 0,

as a power series in z = ±e^{λτ} near y*, Taylor-series steps in τ, then the asymptotic form
Y = u + (3π/8)/u once Y is large. Built once per branch (cached), in float or mpmath
arithmetic, and evaluated vectorised.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .errors import ConvergenceError

# --------------------------------------------------------------------------------------
# arithmetic back-ends: the universal trajectory is built with either float or mpmath
# --------------------------------------------------------------------------------------
class FloatOps:
    """float64 arithmetic for the trajectory (the default; `MpOps` is its mpmath twin)."""

    name = "float64"
    sqrt, exp, log, pi = staticmethod(math.sqrt), staticmethod(math.exp), staticmethod(math.log), math.pi

    @staticmethod
    def num(x):
        return float(x)


class MpOps:
    """mpmath arithmetic at a fixed working precision (set by the caller's mp.workdps)."""

    def __init__(self, dps):
        import mpmath

        self.mp = mpmath
        self.dps = dps
        self.name = f"mpmath(dps={dps})"
        self.sqrt, self.exp, self.log = mpmath.sqrt, mpmath.exp, mpmath.log

    @property
    def pi(self):
        return +self.mp.pi

    def num(self, x):
        return self.mp.mpf(x)


@dataclass(frozen=True)
class Segment:
    """One Taylor step of the trajectory: its start, length and coefficients."""

    tau0: object  # start of the Taylor step
    h: object  # step length
    coef: tuple  # Taylor coefficients of Y about tau0


class Branch:
    """One branch (sign = +1 upper, -1 lower) of the unstable manifold of y* of (ODE).

    Parametrised by τ with Y(τ) = P(sign·e^{λτ}) near the fixed point, P(z) = y* + z + a₂z² + …
    """

    def __init__(self, ops, sign, order, rtol, z_series=0.3):
        self.ops, self.sign, self.order, self.rtol = ops, sign, order, rtol
        o = ops
        self.lam = o.sqrt(o.num(7)) - 1
        self.ystar = o.sqrt(o.pi / 2)
        self.c3 = 3 * o.pi / 2
        # power series of the manifold: a0 a_k (φ(k) − 3) = −Σ_{j=1}^{k−1} a_{k−j} a_j φ(j),
        # φ(j) = j²λ² + 2jλ − 3 (from y y'' + 2 y y' − 3y² + 3π/2 = 0 with d/dτ z^k = kλ z^k)
        eps = float(rtol)
        nser = int(math.ceil(math.log(eps) / math.log(z_series / 0.9))) + 4
        lam = self.lam
        phi = [j * j * lam * lam + 2 * j * lam - 3 for j in range(nser + 1)]
        a = [self.ystar, o.num(1)]
        for k in range(2, nser + 1):
            s = sum(a[k - j] * a[j] * phi[j] for j in range(1, k))
            a.append(-s / (self.ystar * (phi[k] - 3)))
        self.series = a
        self.z_a = o.num(z_series)  # |z| up to which the series is used
        self.tau_a = o.log(self.z_a) / lam
        self.segments = []
        self._integrate()

    # ---- series region --------------------------------------------------------------
    def series_y(self, z):
        """Y and dY/dτ at z = sign·e^{λτ} from the power series."""
        y = dy = 0
        a, lam = self.series, self.lam
        for k in range(len(a) - 1, -1, -1):
            y = y * z + a[k]
            dy = dy * z + k * lam * a[k]
        return y, dy

    def series_h(self, z):
        """h = Y' + 3Y and dh/dz in the series region."""
        h = dh = 0
        a, lam = self.series, self.lam
        n = len(a) - 1
        for k in range(n, -1, -1):
            h = h * z + (k * lam + 3) * a[k]
        for k in range(n, 0, -1):
            dh = dh * z + k * (k * lam + 3) * a[k]
        return h, dh

    # ---- Taylor continuation --------------------------------------------------------
    def _taylor(self, y0, y1):
        """Taylor coefficients Y_k of Y about a point where Y = y0, Y' = y1."""
        K = self.order
        Y = [y0, y1] + [0] * (K - 1)
        R = [0] * (K + 1)
        for k in range(K - 1):
            R[k] = ((1 if k == 0 else 0) - sum(R[i] * Y[k - i] for i in range(k))) / y0
            Y[k + 2] = (-2 * (k + 1) * Y[k + 1] + 3 * Y[k] - self.c3 * R[k]) / ((k + 1) * (k + 2))
        return Y

    def _integrate(self):
        o = self.ops
        z = self.sign * self.z_a
        y, dy = self.series_y(z)
        tau = self.tau_a
        K = self.order
        rtol = self.rtol
        max_steps = 400
        for _ in range(max_steps):
            Y = self._taylor(y, dy)
            # step from the last two coefficients (Jorba & Zou): |Y_k| h^k <= rtol·|Y_0|
            scale = abs(y)
            rho = min(abs(rtol * scale / Y[K]) ** (1.0 / K) if Y[K] != 0 else float("inf"),
                      abs(rtol * scale / Y[K - 1]) ** (1.0 / (K - 1)) if Y[K - 1] != 0 else float("inf"))
            h = o.num(min(float(rho) * 0.7, 1.0))
            self.segments.append(Segment(tau, h, tuple(Y)))
            y, dy = self._eval_poly(Y, h)
            tau = tau + h
            if self.sign > 0:
                # asymptotic region: neglected relative terms ~ (3π/(8Y²))² ln Y
                if (3 * o.pi / (8 * y * y)) ** 2 * (1 + abs(o.log(y))) < 1e-3 * rtol:
                    break
            else:
                if dy + 3 * y < 0:  # h = 4γ passed 0: every γ >= 0 is covered
                    break
        else:  # pragma: no cover - the manifold is smooth; this would be a bug
            raise ConvergenceError("manifold integration did not reach its end", float("nan"), max_steps)
        self.tau_b = tau
        self.y_b, self.dy_b = y, dy
        if self.sign > 0:
            # Y = u + (3π/8)/u, u = c e^τ: fit c at τ_b from Y(τ_b)
            u = (y + o.sqrt(y * y - 3 * o.pi / 2)) / 2
            self.log_c = o.log(u) - tau
        self.starts = [s.tau0 for s in self.segments]
        self._h_ends = [self._eval_h(s.coef, 0) for s in self.segments] + [dy + 3 * y]

    @staticmethod
    def _eval_poly(Y, u):
        y = dy = 0
        K = len(Y) - 1
        for k in range(K, -1, -1):
            y = y * u + Y[k]
        for k in range(K, 0, -1):
            dy = dy * u + k * Y[k]
        return y, dy

    def _eval_h(self, Y, u):
        y, dy = self._eval_poly(Y, u)
        return dy + 3 * y

    # ---- evaluation -----------------------------------------------------------------
    def y_dy(self, tau):
        """Y(τ), dY/dτ at a scalar τ (generic arithmetic)."""
        o = self.ops
        if tau <= self.tau_a:
            return self.series_y(self.sign * o.exp(self.lam * tau))
        if tau >= self.tau_b:
            if self.sign < 0:
                raise ValueError("τ beyond the lower branch")
            u = o.exp(self.log_c + tau)
            a = 3 * o.pi / 8
            return u + a / u, u - a / u
        i = bisect(self.starts, tau)
        s = self.segments[i]
        return self._eval_poly(s.coef, tau - s.tau0)

    def find_tau(self, target):
        """τ with Y' + 3Y = target (target on this branch's side of 3y*). Returns (τ, z or None, iterations)."""
        o = self.ops
        tol = 2.0**-50 if self.ops is FloatOps else o.num(10) ** (-self.ops.dps)
        h_a = self._h_ends[0]
        it = 0
        if (target - 3 * self.ystar) * self.sign <= (h_a - 3 * self.ystar) * self.sign:
            # series region: Newton in z, started from the linearisation h ≈ 3y* + (λ+3) z
            z = (target - 3 * self.ystar) / (self.lam + 3)
            for it in range(1, 60):
                h, dh = self.series_h(z)
                dz = (h - target) / dh
                z -= dz
                if abs(dz) <= tol * max(abs(z), tol):
                    break
            if z == 0:
                return None, z, it
            return o.log(abs(z)) / self.lam, z, it
        if self.sign > 0 and target >= self._h_ends[-1]:
            # asymptotic region: 4u + (3π/4)/u = target  ->  u = (γ/2)[1 + √(1 − 3π/(4γ²))] (eq:A>)
            gam = target / 4
            u = gam / 2 * (1 + o.sqrt(1 - 3 * o.pi / (4 * gam * gam)))
            return o.log(u) - self.log_c, None, 1
        # Taylor region: h is monotone along the branch; locate the segment, Newton inside it
        ends = self._h_ends
        lo, hi = 0, len(self.segments) - 1
        while lo < hi:  # first segment whose end value passes the target
            mid = (lo + hi) // 2
            if (ends[mid + 1] - target) * self.sign >= 0:
                hi = mid
            else:
                lo = mid + 1
        s = self.segments[lo]
        Y = s.coef
        # derivative coefficients of h(u) = Y'(u) + 3Y(u)
        K = len(Y) - 1
        hc = [(k + 1) * Y[k + 1] + 3 * Y[k] for k in range(K)] + [3 * Y[K]]
        u = s.h * (target - ends[lo]) / (ends[lo + 1] - ends[lo])
        for it in range(1, 60):
            hv, dhv = self._eval_poly(hc, u)
            du = (hv - target) / dhv
            u -= du
            if abs(du) <= tol * (abs(s.tau0) + 1):
                break
        return s.tau0 + u, None, it


def bisect(starts, x):
    """The index of the segment whose start is the last one <= x (starts increasing)."""
    lo, hi = 0, len(starts) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if starts[mid] <= x:
            lo = mid
        else:
            hi = mid - 1
    return lo


@functools.lru_cache(maxsize=16)
def float_branch(sign, order=30, rtol=1e-16):
    return Branch(FloatOps, sign, order, rtol)


@functools.lru_cache(maxsize=8)
def float_arrays(sign, order=30, rtol=1e-16):
    """The float branch in array form for vectorised evaluation."""
    b = float_branch(sign, order, rtol)
    starts = np.array([float(s.tau0) for s in b.segments])
    coef = np.array([[float(c) for c in s.coef] for s in b.segments])
    series = np.array([float(c) for c in b.series])
    return b, starts, coef, series


def series_vec(series, lam, z):
    """Y and dY/dτ from the manifold's power series at z = ±e^{λτ} (array), by Horner's rule."""
    ys = np.zeros_like(z)
    ds = np.zeros_like(z)
    for k in range(len(series) - 1, -1, -1):
        ys = ys * z + series[k]
        ds = ds * z + k * lam * series[k]
    return ys, ds


def eval_branch_vec(sign, tau, order=30, rtol=1e-16):
    """Vectorised Y(τ), dY/dτ on one branch (float64)."""
    b, starts, coef, series = float_arrays(sign, order, rtol)
    tau = np.asarray(tau, dtype=float)
    y = np.empty_like(tau)
    dy = np.empty_like(tau)
    lam = b.lam
    m_ser = tau <= b.tau_a
    if np.any(m_ser):
        y[m_ser], dy[m_ser] = series_vec(series, lam, sign * np.exp(lam * tau[m_ser]))
    m_asy = tau >= b.tau_b
    if np.any(m_asy):
        if sign < 0:
            raise ValueError("evaluation beyond the lower branch of the SCE manifold")
        u = np.exp(b.log_c + tau[m_asy])
        a = 3 * math.pi / 8
        y[m_asy], dy[m_asy] = u + a / u, u - a / u
    m_tay = ~(m_ser | m_asy)
    if np.any(m_tay):
        tt = tau[m_tay]
        idx = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, len(starts) - 1)
        uu = tt - starts[idx]
        cc = coef[idx]
        K = cc.shape[1] - 1
        yt = cc[:, K].copy()
        dt = K * cc[:, K]
        for k in range(K - 1, -1, -1):
            yt = yt * uu + cc[:, k]
            if k > 0:
                dt = dt * uu + k * cc[:, k]
        y[m_tay], dy[m_tay] = yt, dt
    return y, dy


# --------------------------------------------------------------------------------------
