r"""The continuous SCE equation (eq:cont integ eq) and its solver.

In discrete-frequency units (q -> n, Lg -> g, q_max -> n_max) the equation is

    Γ(n) = g n⁴ + (3π/8) [ ∫₀ⁿ k⁵/Γ(k) dk + n⁴ ∫ₙ^{n_max} k/Γ(k) dk ].

Method (exact reformulation, no discretisation of the integrals)
---------------------------------------------------------------
Write y = Γ/n³ and t = ln(n/n_max), γ = g n_max.  The two integrals become
convolutions in t with the kernels e^{-3(t-s)} (s < t) and e^{(t-s)} (s > t),
which are the Green's function of (d/dt + 3)(d/dt - 1).  Applying that operator
turns eq:cont integ eq into the *autonomous* ODE

    y'' + 2 y' - 3 y + (3π/2) / y = 0,                          (ODE)

with y -> √(π/2) as t -> -∞ (the small-q analysis, A₀ = √(π/2)) and, at the cut-off,
y'(0) + 3 y(0) = 4γ  (i.e. Γ'(n_max) = 4 g n_max³, the paper's derivative identity).
The fixed point y* = √(π/2) has exponents λ± = -1 ± √7, so every solution is a time
shift of ONE universal trajectory: the unstable manifold Y(τ) of y*, with an upper
branch (γ > γ_c = 3√(2π)/8, Γ turning over to n⁴) and a lower branch (γ < γ_c).
At γ = γ_c the fixed point itself is the solution, Γ = √(π/2) n³ exactly.

The manifold is computed once (cached): a power series in z = ±e^{λτ} near y*, then
Taylor-series steps in τ (order ~30, error-controlled), then, once Y is large, the
asymptotic form Y = u + (3π/8)/u, u = c e^τ, whose neglected terms are O(u⁻⁴).
A solve is a one-dimensional Newton root find for the shift (docs/numerics.md, "Continuous
equation"); its cost and accuracy are the same for every g and n_max (the scalings
Γ(n) = n_max³ G(n/n_max; γ) for finite n_max, Γ(n) = g⁻³ G̃(g n) for n_max = ∞, are built in).

Every solve re-evaluates the *integral* equation on a grid of nodes with composite
Gauss–Legendre quadrature (independent of the ODE) and reports that residual; if it
exceeds the tolerance a :class:`~sce.errors.ConvergenceError` is raised.

The same algorithm runs in mpmath arithmetic (:func:`solve_continuous_mp`) for
users who need more digits and as the independent reference of the tests.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .checks import check_g, check_nmax, check_no_cutoff_scale, check_scale, check_tol
from .errors import ConvergenceError
from .solution import Solution
from .trajectory import Branch, MpOps, eval_branch_vec, float_arrays, float_branch, series_vec

__all__ = [
    "GAMMA_C",
    "Y_STAR",
    "ContinuousSolution",
    "solve_continuous",
    "solve_continuous_mp",
    "MpContinuousSolution",
]

#: Γ/n³ at the fixed point, √(π/2) (the paper's A₀, and A_∞ at γ_c).
Y_STAR = math.sqrt(math.pi / 2)
#: The critical γ = g n_max = 3√(2π)/8 where Γ = √(π/2) n³ exactly.
GAMMA_C = 3 * math.sqrt(2 * math.pi) / 8

# public result and solver
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ContinuousSolution(Solution):
    r"""Solution Γ(n) of eq:cont integ eq for one (g, n_max).

    Attributes
    ----------
    g, nmax : float
        The coupling and the cut-off (``math.inf`` for no cut-off).
    g_nmax : float
        γ = g·n_max, the only parameter for finite n_max (``inf`` when n_max = ∞, g > 0).
    branch : str
        ``"upper"`` (γ > γ_c: Γ turns over to ~A n⁴), ``"lower"`` (γ < γ_c), ``"critical"``
        (γ = γ_c or g = 0 with n_max = ∞: Γ = √(π/2) n³ exactly) or ``"no-cutoff"`` (n_max = ∞, g > 0).
    n, values : ndarray
        The nodes where the integral equation was re-evaluated (``grid``), and Γ there.
    residual : float
        Max relative residual of the *integral* equation at the nodes (composite Gauss–Legendre).
    iterations : int
        Newton iterations of the shift root find.
    message : str
    """

    g: float
    nmax: float
    g_nmax: float
    branch: str
    n: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    residual: float
    iterations: int
    message: str
    _tau0: float = field(repr=False, default=0.0)  # τ of the manifold at the reference scale
    _z0: float | None = field(repr=False, default=None)
    _order: int = field(repr=False, default=30)
    _rtol: float = field(repr=False, default=1e-16)

    # t = ln(n / n_ref): n_ref = n_max (finite cut-off) or 1/g (no cut-off)
    def _t(self, n):
        n = np.asarray(n, dtype=float)
        if np.any(~np.isfinite(n)) or np.any(n <= 0):
            raise ValueError("n must be positive and finite")
        if math.isfinite(self.nmax):
            if np.any(n > self.nmax * (1 + 1e-12)):
                raise ValueError(f"n must not exceed n_max = {self.nmax:g}")
            n = np.minimum(n, self.nmax)
            ratio, log_ref = n / self.nmax, math.log(self.nmax)
        elif self.g > 0:
            ratio, log_ref = n * self.g, -math.log(self.g)
        else:
            return np.log(n)
        # a ratio below the normal range (n far below the reference scale) loses digits or is 0:
        # there ln n − ln n_ref
        tiny = ratio < np.finfo(float).tiny
        if np.any(tiny):
            with np.errstate(divide="ignore"):
                return np.where(tiny, np.log(n) - log_ref, np.log(ratio))
        return np.log(ratio)

    def _y_dy(self, n):
        """y = Γ/n³ and dy/d ln n."""
        t = self._t(n)
        if self.branch == "critical":
            return np.full_like(t, Y_STAR), np.zeros_like(t)
        sign = 1 if self.branch in ("upper", "no-cutoff") else -1
        tau = self._tau0 + t
        if self._z0 is not None:
            # root in the series region: use z = z0·(n/n_ref)^λ directly (no loss near γ_c)
            b, _, _, series = float_arrays(sign, self._order, self._rtol)
            lam = b.lam
            y = np.empty_like(t)
            dy = np.empty_like(t)
            m = tau <= b.tau_a
            y[m], dy[m] = series_vec(series, lam, self._z0 * np.exp(lam * t[m]))
            if np.any(~m):
                y[~m], dy[~m] = eval_branch_vec(sign, tau[~m], self._order, self._rtol)
            return y, dy
        return eval_branch_vec(sign, tau, self._order, self._rtol)

    @property
    def grid(self):
        """The nodes n of ``values``."""
        return self.n

    def gamma(self, n):
        """Γ(n) at any real 0 < n <= n_max (vectorised), relative error <= 1e-10."""
        n_arr = np.asarray(n, dtype=float)
        y, _ = self._y_dy(n_arr)
        out = n_arr**3 * y
        return out if out.ndim else float(out)

    def local_exponent(self, n):
        """d ln Γ / d ln n = 3 + (d ln y/d ln n), exact from the trajectory (3 at small n, -> 4 in the n⁴ tail)."""
        n_arr = np.asarray(n, dtype=float)
        y, dy = self._y_dy(n_arr)
        out = 3 + dy / y
        return out if out.ndim else float(out)


def _check_g_nmax(g, nmax):
    """g and n_max (as a float) by the package's rules (``sce.checks``)."""
    g, nmax = check_g(g), float(check_nmax(nmax))
    if math.isfinite(nmax):
        check_scale(g, nmax)
    else:
        check_no_cutoff_scale(g)
    return g, nmax


def _gauss_legendre(m):
    x, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (x + 1), 0.5 * w


def _residual(sol, forcing, t_nodes, finite):
    """Max relative residual of the integral equation, written in t:

        y(t) = F e^t + (3π/8) [ ∫_{-∞}^t e^{-3(t-s)}/y ds + ∫_t^{t_top} e^{(t-s)}/y ds ],

    integrated by composite Gauss–Legendre between the nodes with *stable* recurrences
    (the lower integral accumulated upwards, the upper one from the top down — never
    as the difference of two large cumulative sums).
    """
    xg, wg = _gauss_legendre(16)
    # extend below the lowest node far enough that e^{-3Δ} kills the truncated tail
    lead = np.arange(t_nodes[0] - 15.0, t_nodes[0], 0.5)
    tt = np.concatenate([lead, t_nodes])
    d = np.diff(tt)
    s = tt[:-1, None] + d[:, None] * xg[None, :]
    w = d[:, None] * wg[None, :]
    n_ref = sol.nmax if finite else 1.0 / sol.g
    f = 1.0 / sol._y_dy(np.exp(s) * n_ref)[0]
    low_inc = np.sum(w * np.exp(-3 * (tt[1:, None] - s)) * f, axis=1)
    up_inc = np.sum(w * np.exp(-(s - tt[:-1, None])) * f, axis=1)
    n_t = len(tt)
    A = np.empty(n_t)
    y0 = sol._y_dy(np.array([math.exp(tt[0]) * n_ref]))[0][0]
    A[0] = 1.0 / (3 * y0)  # y ≈ y* far below: ∫ e^{-3(t-s)} ds/y* (its error is damped by e^{-45})
    decay3 = np.exp(-3 * d)
    for i in range(n_t - 1):
        A[i + 1] = decay3[i] * A[i] + low_inc[i]
    B = np.empty(n_t)
    if finite:
        B[-1] = 0.0
    else:
        # tail beyond the top node in the asymptotic region y ≈ u + (3π/8)/u, u = c e^t:
        yt, dyt = sol._y_dy(np.array([math.exp(tt[-1]) * n_ref]))
        u = 0.5 * (yt[0] + dyt[0])
        B[-1] = 1 / (2 * u) - (3 * math.pi / 8) / (4 * u**3)
    decay1 = np.exp(-d)
    for i in range(n_t - 2, -1, -1):
        B[i] = decay1[i] * B[i + 1] + up_inc[i]
    y_nodes = sol._y_dy(np.exp(t_nodes) * n_ref)[0]
    k = len(lead)
    rhs = forcing * np.exp(t_nodes) + (3 * math.pi / 8) * (A[k:] + B[k:])
    return float(np.max(np.abs(y_nodes - rhs) / y_nodes))


def solve_continuous(g, nmax=math.inf, *, tol=1e-11, taylor_order=30, rtol=1e-16, nodes_per_unit=4):
    r"""Solve eq:cont integ eq for Γ(n), 0 < n <= n_max.

    Parameters
    ----------
    g : float
        The coupling of eq:g definition, g >= 0.
    nmax : float or int
        The cut-off n_max >= 1, or ``math.inf`` / ``float("inf")`` (then g > 0, or g = 0 where
        Γ = √(π/2) n³ exactly).
    tol : float
        Largest acceptable max relative residual of the integral equation at the nodes.
    taylor_order, rtol : int, float
        Taylor order and per-step relative tolerance of the universal trajectory
        (lower them only to study convergence). ``rtol`` is not scipy's: it bounds the last Taylor
        terms of a step, |Y_k| h^k <= rtol·|Y|, not a difference of results (docs/names.md).
    nodes_per_unit : int
        Residual nodes per unit of ln n.

    Returns
    -------
    ContinuousSolution
        ``.gamma(n)`` gives Γ at any real n, ``.structure_factor(n)``, ``.local_exponent(n)``.

    Raises
    ------
    ValueError
        For g < 0, non-finite g, n_max < 1 or NaN.
    ConvergenceError
        If the re-evaluated residual exceeds ``tol`` (carries the residual).
    """
    g, nmax = _check_g_nmax(g, nmax)
    tol = check_tol(tol)
    finite = math.isfinite(nmax)
    z0 = None
    if not finite and g == 0:
        branch, tau0, iters, gn = "critical", 0.0, 0, 0.0
    elif not finite:
        b = float_branch(1, taylor_order, rtol)
        branch, tau0, iters, gn = "no-cutoff", -b.log_c, 0, math.inf  # Γ -> g n⁴: u = c e^τ = g n
    else:
        gn = g * nmax
        if gn == GAMMA_C:
            branch, tau0, iters = "critical", 0.0, 0
        else:
            sign = 1 if gn > GAMMA_C else -1
            branch = "upper" if sign > 0 else "lower"
            b = float_branch(sign, taylor_order, rtol)
            tau0, z0, iters = b.find_tau(4 * gn)
            if tau0 is None:  # exactly at the fixed point within rounding
                branch, tau0, z0 = "critical", 0.0, None
    sol = ContinuousSolution(g, nmax, gn, branch, np.empty(0), np.empty(0), 0.0, iters, "",
                             tau0, z0, taylor_order, rtol)
    # residual nodes in t = ln(n/n_ref): from deep in the n³ region to the cut-off (or the n⁴ tail)
    if finite:
        t_lo = min(-12.0, -math.log(max(gn, 1e-300)) - 12.0) if gn > 0 else -12.0
        t_lo = max(t_lo, -60.0)
        t_nodes = np.linspace(t_lo, 0.0, int(round(-t_lo * nodes_per_unit)) + 1)
        forcing = gn
    else:
        t_nodes = np.linspace(-12.0, 14.0, 26 * nodes_per_unit + 1)
        forcing = 1.0 if g > 0 else 0.0
        if g == 0:
            t_nodes = np.linspace(-12.0, 12.0, 24 * nodes_per_unit + 1)
    if not finite and g == 0:
        n_ref = 1.0
    else:
        n_ref = nmax if finite else 1.0 / g
    n_nodes = np.exp(t_nodes) * n_ref
    if not finite and g == 0:
        res = 0.0  # Γ = √(π/2) n³ solves the equation exactly (checked in tests by quad)
    else:
        res = _residual(sol, forcing, t_nodes, finite)
    values = sol.gamma(n_nodes)
    if not res <= tol:
        raise ConvergenceError(f"continuous SCE solve for g={g!r}, nmax={nmax!r}: residual {res:.2e} exceeds "
                               f"tolerance {tol:.1e}", res, iters)
    return ContinuousSolution(g, nmax, gn, branch, n_nodes, values, res, iters,
                              f"converged: residual {res:.2e} <= {tol:.1e}", tau0, z0, taylor_order, rtol)


# --------------------------------------------------------------------------------------
# high-precision path
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MpContinuousSolution:
    """The solution in mpmath arithmetic: ``.gamma(n)`` returns mpmath numbers."""

    g: object
    nmax: object
    branch: str
    dps: int
    iterations: int
    _branch_obj: object = field(repr=False, default=None)
    _tau0: object = field(repr=False, default=None)
    _z0: object = field(repr=False, default=None)

    def gamma(self, n):
        import mpmath

        if isinstance(n, (list, tuple, np.ndarray)):
            return [self.gamma(v) for v in n]
        with mpmath.workdps(self.dps):
            n = mpmath.mpf(n)
            if n <= 0:
                raise ValueError("n must be positive")
            ystar = mpmath.sqrt(mpmath.pi / 2)
            if self.branch == "critical":
                return n**3 * ystar
            if mpmath.isinf(self.nmax):
                t = mpmath.log(n * self.g)
            else:
                if n > self.nmax:
                    raise ValueError("n must not exceed n_max")
                t = mpmath.log(n / self.nmax)
            b = self._branch_obj
            if self._z0 is not None:
                z = self._z0 * mpmath.exp(b.lam * t)
                if abs(z) <= b.z_a:
                    return n**3 * b.series_y(z)[0]
            return n**3 * b.y_dy(self._tau0 + t)[0]


@functools.lru_cache(maxsize=8)
def _mp_branch(sign, dps):
    import mpmath

    with mpmath.workdps(dps + 10):
        order = max(30, int(1.4 * dps))
        return Branch(MpOps(dps + 10), sign, order, mpmath.mpf(10) ** (-(dps + 5)))


def solve_continuous_mp(g, nmax=math.inf, dps=30):
    """The same solver in mpmath arithmetic with ``dps`` decimal digits (default 30).

    Slow (about a second for the first call of a branch) but accurate to ~dps digits; used by the
    tests as the reference that the float64 :func:`solve_continuous` matches to 1e-10.
    ``g`` and ``nmax`` may be strings or mpmath numbers for exact input.
    """
    import mpmath

    with mpmath.workdps(dps + 10):
        gm = mpmath.mpf(g)
        nm = mpmath.inf if (isinstance(nmax, float) and math.isinf(nmax)) or str(nmax) == "inf" else mpmath.mpf(nmax)
        _check_g_nmax(float(gm), float(nm))
        if mpmath.isinf(nm):
            if gm == 0:
                return MpContinuousSolution(gm, nm, "critical", dps, 0)
            b = _mp_branch(1, dps)
            return MpContinuousSolution(gm, nm, "no-cutoff", dps, 0, b, -b.log_c, None)
        gn = gm * nm
        gc = 3 * mpmath.sqrt(2 * mpmath.pi) / 8
        if gn == gc:
            return MpContinuousSolution(gm, nm, "critical", dps, 0)
        sign = 1 if gn > gc else -1
        b = _mp_branch(sign, dps)
        tau0, z0, it = b.find_tau(4 * gn)
        return MpContinuousSolution(gm, nm, "upper" if sign > 0 else "lower", dps, it, b, tau0, z0)
