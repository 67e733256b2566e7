r"""The screened self-consistent theory (SCSA) beside the SCE: one import for both forms.

    Γ_n  = g|n|⁴ + ½ Σ_{ℓ≠0,n} |n×ℓ|⁴ / (Γ_ℓ [|n−ℓ|⁴ + P(n−ℓ)]),
    P(m) = ¼ Σ_{a≠0,m} |a×m|⁴ / (Γ_a Γ_{m−a}),

on the lattice (``solve_screened_lattice``, module ``sce.screened_lattice``) and in the continuum
with the cut-off disk (``solve_screened_continuous``: the equations in ``sce.screened_continuous``,
the solvers in ``sce.screened_continuum_inf`` (n_max = ∞) and ``sce.screened_continuum_finite``).
With P ≡ 0 they are eq:disc integ eq and eq:cont integ eq.
"""
from __future__ import annotations

import math
import time

from .checks import check_maxiter, check_tol
from .screened_continuous import ETA_SCSA, ScreenedContinuousSolution, check_screened_problem
from .screened_continuum_finite import solve_cutoff
from .screened_continuum_inf import solve_no_cutoff
from .screened_lattice import ScreenedLatticeSolution, solve_screened_lattice

__all__ = [
    "ETA_SCSA",
    "ScreenedContinuousSolution",
    "ScreenedLatticeSolution",
    "solve_screened_continuous",
    "solve_screened_lattice",
]


def solve_screened_continuous(g, nmax=math.inf, *, n_range=None, h=None, interp_order=8, tol=1e-10, s=6,
                              n_ang=None, screened=True, maxiter=60, decades_below=4.0):
    r"""Solve the continuum SCSA equations (``sce.screened_continuous``) for Γ(n), P(n).

    Parameters
    ----------
    g : float >= 0.  nmax : integer >= 1 or ``math.inf`` (then g > 0).
    n_range : (n_lo, n_hi) where Γ is wanted; default (min(1, n_max/8), n_max·√2) with a cut-off
        (box-lattice corners included; n_hi <= 2 n_max) and (1, 1e3) without.
    h : grid spacing: in the logit coordinate s with a cut-off (default 0.1), in ln n without
        (default ln2/8).  interp_order : Lagrange interpolation order.
    tol : required max relative residual of the discretised equations (ConvergenceError otherwise).
    s : partition-of-unity exponent; n_ang : angular points near the diagonal (default 64 with a
        cut-off, 32 without).
    screened : False sets P ≡ 0 (then the equation is eq:cont integ eq — a check).
    maxiter : Newton iterations (Newton–Krylov iterations without a cut-off).
    decades_below : grid extends this many decades below n_lo (IR contributions truncated there).

    Returns
    -------
    ScreenedContinuousSolution (``CutoffSolution`` or ``NoCutoffSolution``).
    """
    t0 = time.perf_counter()
    g, nmax = check_screened_problem(g, nmax)
    tol = check_tol(tol)
    maxiter = check_maxiter(maxiter)
    finite = math.isfinite(nmax)
    if h is not None:
        h = float(h)
        if not (0 < h <= 0.3):
            raise ValueError(f"h must be in (0, 0.3], got {h!r}")
    if n_range is None:
        n_range = (min(1.0, nmax / 8), nmax * math.sqrt(2)) if finite else (1.0, 1e3)
    n_lo, n_hi = map(float, n_range)
    if not (0 < n_lo < n_hi):
        raise ValueError("n_range must satisfy 0 < n_lo < n_hi")
    kw = dict(interp_order=interp_order, tol=tol, s=s, screened=screened, maxiter=maxiter,
              decades_below=decades_below, t0=t0)
    if finite:
        if n_hi > 2 * nmax * (1 + 1e-12):
            raise ValueError("with a cut-off, n_range may reach at most 2 n_max")
        return solve_cutoff(g, nmax, n_lo, min(n_hi, 2 * nmax), h=0.1 if h is None else h,
                            n_ang=64 if n_ang is None else int(n_ang), **kw)
    return solve_no_cutoff(g, n_lo, n_hi, h=math.log(2.0) / 8 if h is None else h,
                           n_ang=32 if n_ang is None else int(n_ang), **kw)
