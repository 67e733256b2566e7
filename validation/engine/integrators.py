"""Time steppers for eq:langevin equ nondim, in a registry `INTEGRATORS` ('euler', 'etd').

Both advance a batch xi of shape (B, 2n+1, n+1) by one step given unit noise w of the same
shape (validation.engine.noise: E|w_n|^2 = 1, Hermitian, w_0 real), and share one interface for
their rules: ``default_dt(g, nmax, gamma_max, gamma_nl, operator)``, ``explicit_rate(gamma_max,
gamma_nl)`` (the largest rate the step treats explicitly) and ``safe_dt(explicit_rate)``, with
gamma_max = max_n Γ_n (the SCE rates, or 4 g nmax^4 for --linear) and gamma_nl = max_n (Γ_SCE,n
- g|n|^4) the largest nonlinear rate (0 for --linear).

euler -- forward Euler-Maruyama, the paper's forward iteration (sec:simulations):
    xi <- xi + dt (-g|n|^4 xi + N(xi)) + sqrt(dt) w.
    Default dt (paper): the largest power of 2 strictly below tau_min = 4/(nmax^3 (1 + 4 g nmax))
    (eq: tau min). Linear discrete-time stationary variance: 1/(lambda (2 - lambda dt)), lambda = g|n|^4.
    At large g nmax the corner modes |n|^2 = 2 nmax^2 have lambda tau_min -> 4 > 2, so the paper's
    rule is linearly unstable there; the blow-up check catches it and names a safe dt.

etd (default) -- exponential time differencing (ETD1) with a diagonal linear operator
Lambda_n integrated exactly, including the exact Ornstein-Uhlenbeck noise increment:
    xi <- e^{-Lambda dt} xi + (1 - e^{-Lambda dt})/Lambda * R(xi) + sqrt((1 - e^{-2 Lambda dt})/(2 Lambda)) w,
    R(xi) = N(xi) - (g|n|^4 - Lambda_n) xi  (explicit).
    operator='bare': Lambda_n = g|n|^4. operator='sce' (default for nonlinear runs): Lambda_n =
    Gamma_n of the discrete SCE equation on the same lattice (eq:disc integ eq,
    `validation.engine.lattice.gamma_sce`), which absorbs the mean nonlinear stiffness, so that
    only the fluctuating part of the FvK force is explicit; this cuts the O(dt) bias of ETD1
    (docs/numerics.md, "Time-step bias"). Any Lambda gives a consistent scheme (same dt -> 0
    limit); the zero mode has Lambda_0 = 0 (a random walk, eq: zeroth mode equ).
    Default dt rule: the largest power of 2 <= C(gamma) / Gamma_nl, Gamma_nl the largest nonlinear
    (explicit) rate on the lattice, gamma = g nmax (g of eq:g definition), and
        C(gamma) = C_ETD * clip((gamma / GAMMA_REF)^(1/3), 1/4, 1),   C_ETD = 0.1, GAMMA_REF = 10
    for operator='sce' (C_ETD_BARE = 0.01 for 'bare'). Why gamma: the explicit part is the
    fluctuation of the FvK force about its SCE mean, and it grows relative to the linear rate as
    gamma falls, so the bias per unit dt Gamma_nl does too; halving the default dt moves
    Gamma_stat by less than its statistical error (benchmarks/dt_bias.py measures it). Below
    gamma = 0.16 (the 1/4 floor) the rule is not measured; long runs at small gamma resolve more:
    extrapolate (validation.richardson). For --linear runs the step is exact for any dt, so the
    rule only resolves decays for the correlator: the largest power of 2 <= C_LINEAR /
    max(g nmax^4, 1 + g), C_LINEAR = 0.1 (Gamma dt <= 0.1 at shell nmax, and dt <= tau_max / 10).
    Dynamics need more: a mode's C(t) is resolved only if Gamma_n dt << 1, so Gamma_dynamic
    of the fastest shells is nan (fewer than 3 lags in the fit window) unless dt is reduced.

Backends: ``step`` updates xi (and scales w) in place in their own array namespace and device
(`validation.engine.backend`); the rates and factors above are numpy arrays on the host, copied
once to each namespace and device.
"""
from __future__ import annotations

import math

import numpy as np

from .backend import HostConstants, device_of, namespace
from .model import FvKModel

# etd default dt = largest power of 2 <= C(gamma) / Gamma_nl (see module docstring, dt_bias.py)
C_ETD = 0.1       # operator='sce' (default), gamma = g nmax >= GAMMA_REF
GAMMA_REF = 10.0  # below it C falls like gamma^(1/3) ...
C_FLOOR = 0.25    # ... down to C_ETD / 4 (gamma <= 0.16; g = 0.01 at nmax = 20 is gamma = 0.2)
C_ETD_BARE = 0.01  # operator='bare': its O(dt) bias is much larger (docs/numerics.md, "Time-step bias")
C_LINEAR = 0.1    # --linear (exact step): the largest Gamma dt of a shell


class BlowUpError(RuntimeError):
    """The integration diverged (non-finite value or growth past the bound)."""


def pow2_below(x: float, strict: bool = True) -> float:
    """Largest power of 2 strictly below x (or <= x if not strict)."""
    k = math.floor(math.log2(x))
    if strict and 2.0**k >= x:
        k -= 1
    return 2.0**k


def tau_min(g: float, nmax: int) -> float:
    """eq: tau min: 4 / (nmax^3 (1 + 4 g nmax))."""
    return 4.0 / (nmax**3 * (1.0 + 4.0 * g * nmax))


def tau_max(g: float) -> float:
    """sec:simulations: tau_max ~ 1/Gamma_1 ~ 1/(1 + g)."""
    return 1.0 / (1.0 + g)


def paper_duration(g: float) -> float:
    """sec:simulations: T = 4 x the smallest power of 2 above tau_max."""
    t = tau_max(g)
    k = math.ceil(math.log2(t))
    if 2.0**k <= t:
        k += 1
    return 4.0 * 2.0**k


class Euler:
    name = "euler"

    def __init__(self, model: FvKModel, dt: float, operator=None):
        if operator is not None:
            raise ValueError("euler integrates no linear operator exactly (operator must be None)")
        self.model, self.dt = model, float(dt)
        self.sqdt = math.sqrt(self.dt)
        self.noise_amplitude = np.full(np.shape(model.rate), self.sqdt)  # the increment is noise_amplitude * w
        self.noise_rate = np.zeros(np.shape(model.rate))  # a plain Wiener increment (noise.substep_weights)

    @staticmethod
    def default_dt(g, nmax, gamma_max, gamma_nl, operator="bare"):
        """The paper's rule: the largest power of 2 strictly below tau_min (eq: tau min)."""
        return pow2_below(tau_min(g, nmax))

    @staticmethod
    def explicit_rate(gamma_max, gamma_nl):
        """Everything is explicit: the largest rate gamma_max."""
        return gamma_max

    def step(self, xi, w):
        f = self.model.drift(xi)
        f *= self.dt
        xi += f
        w *= self.sqdt
        xi += w
        return xi

    def stationary_variance_linear(self):
        """Exact discrete-time variance of the linear scheme: 1/(lambda (2 - lambda dt))."""
        lam = self.model.rate
        with np.errstate(divide="ignore"):
            return 1.0 / (lam * (2.0 - lam * self.dt))

    def safe_dt(self, explicit_rate):
        # linear stability of the corner mode plus the explicit rate, with a margin
        lam = self.model.g * 4.0 * self.model.nmax**4 + explicit_rate
        return pow2_below(0.5 / lam)


class ETD:
    name = "etd"

    def __init__(self, model: FvKModel, dt: float, operator=None):
        self.model, self.dt = model, float(dt)
        lam = model.rate if operator is None else np.asarray(operator, float)
        self.Lambda = lam
        x = lam * self.dt
        self.E1 = np.exp(-x)
        # (1 - e^{-x})/Lambda and sqrt((1 - e^{-2x})/(2 Lambda)), with their Lambda -> 0 limits
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = np.where(lam > 0, -np.expm1(-x) / lam, self.dt)
            s2 = np.where(lam > 0, -np.expm1(-2 * x) / (2 * lam), self.dt)
        self.phi1 = phi
        self.sigma = np.sqrt(s2)
        self.noise_amplitude = self.sigma  # the increment is noise_amplitude * w
        self.noise_rate = lam  # its OU rate (noise.substep_weights)
        # R = N + (Lambda - g|n|^4) xi, so e^{-x} xi + phi1 R = A xi + phi1 N: one factor for the xi terms
        self.A = self.E1 + self.phi1 * (lam - model.rate)
        self._consts = HostConstants(A=self.A, phi1=self.phi1, sigma=self.sigma)

    @staticmethod
    def dt_constant(g, nmax, operator="sce"):
        """C of the default rule: C_ETD clip((g nmax / GAMMA_REF)^(1/3), C_FLOOR, 1) ('sce'), C_ETD_BARE ('bare')."""
        if operator == "bare":
            return C_ETD_BARE
        return C_ETD * min(1.0, max(C_FLOOR, (g * nmax / GAMMA_REF) ** (1.0 / 3.0)))

    @staticmethod
    def default_dt(g, nmax, gamma_max, gamma_nl, operator="sce"):
        """Largest power of 2 <= C / Gamma_nl; for --linear (gamma_nl = 0: nothing explicit, the
        step is exact) the largest power of 2 <= C_LINEAR / max(g nmax^4, 1/tau_max)."""
        if gamma_nl == 0:
            return pow2_below(C_LINEAR / max(g * nmax**4, 1.0 / tau_max(g)), strict=False)
        return pow2_below(ETD.dt_constant(g, nmax, operator) / gamma_nl, strict=False)

    @staticmethod
    def explicit_rate(gamma_max, gamma_nl):
        """Only the nonlinear part is explicit: gamma_nl (kept > 0)."""
        return max(gamma_nl, 1e-300)

    def step(self, xi, w):
        c = self._consts(namespace(xi), device_of(xi))
        r = self.model.nonlinear(xi)
        r *= c["phi1"]
        xi *= c["A"]
        xi += r
        w *= c["sigma"]
        xi += w
        return xi

    def stationary_variance_linear(self):
        """The linear ETD step is exact: 1/(2 g|n|^4)."""
        with np.errstate(divide="ignore"):
            return 1.0 / (2.0 * self.model.rate)

    def safe_dt(self, explicit_rate):
        return pow2_below(0.5 * C_ETD / explicit_rate, strict=False)


INTEGRATORS = {"euler": Euler, "etd": ETD}
