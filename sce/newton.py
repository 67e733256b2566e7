r"""The damped (inexact) Newton driver shared by the lattice and the screened solvers.

Every such solver writes its equation as F(x) = 0 with a residual whose max norm is the solver's
``residual`` (a max relative residual of the solved equation) and a linear solver for the Newton
correction.  One Newton step is

1. the correction dx from J dx = −F, solved to the relative accuracy η of the forcing term
   η = min(0.1, max(0.2·tol/res, 0.1·res)) — superlinear early, just enough accuracy at the
   end (Krylov solvers use it; a direct solve ignores it);
2. a backtracking line search on the max norm: steps 1, ½, ¼, … >= ``min_step``; the first
   admissible trial whose residual is smaller than the current one is taken.

Far from the solution the Newton correction need not reduce the max norm at any step length; then,
if the solver gives a ``rescue`` iteration (a contraction toward the solution, e.g. the geometric
mean of Γ and the equation's right-hand side), up to ``RESCUE_STEPS`` of its steps are taken, until
the residual has dropped tenfold, and Newton resumes (at most ``MAX_RESCUES`` times per solve).

The iteration stops when the residual is <= ``tol``; it fails — ``ConvergenceError`` with
``.residual`` and ``.iterations`` — when ``maxiter`` steps do not reach ``tol``, when no step of
the line search reduces the residual, or (``max_stall``) after that many consecutive steps that
do not halve the residual (the round-off floor of the residual has been reached).

``gmres`` is the Krylov solver of the lattice solvers, a restarted GMRES that counts the
Jacobian–vector products (``benchmarks/bench_gmres.py`` times it against ``scipy.sparse.linalg.gmres``
inside the lattice solve, BLAS threads pinned to one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .errors import ConvergenceError

__all__ = ["NewtonResult", "damped_newton", "forcing_term", "gmres", "RESCUE_STEPS", "MAX_RESCUES"]

#: steps of a solver's rescue iteration per rescue, and rescues per solve (module docstring)
RESCUE_STEPS = 100
MAX_RESCUES = 3


def forcing_term(tol, res):
    """η = min(0.1, max(0.2·tol/res, 0.1·res)): the relative accuracy asked of the Newton correction."""
    return min(0.1, max(0.2 * tol / res, 0.1 * res))


def _dot_rows(V, w):
    """V @ w by numpy reductions, not BLAS: BLAS threads busy-wait when the cores are shared, and
    these level-1/2 products on long vectors are then slower than plain reductions."""
    return np.array([np.sum(v * w) for v in V])


def gmres(matvec, b, rtol, restart, max_matvec):
    """Solve J x = b (x0 = 0) to ||b − J x|| <= rtol·||b|| (2-norm, by the Arnoldi estimate) by
    restarted GMRES, classical Gram–Schmidt applied twice; ``matvec(v)`` is J v.

    Restart length min(``restart``, size of b); at most ``max_matvec`` products in total.
    Returns (x, number of Jacobian–vector products).
    """
    restart = min(restart, b.size)
    beta0 = math.sqrt(np.sum(b * b))
    x = np.zeros_like(b)
    if beta0 == 0.0:
        return x, 0
    r = b.copy()
    beta = beta0
    nmv = 0
    while nmv < max_matvec:
        V = [r / beta]
        H = np.zeros((restart + 1, restart))
        y = np.zeros(0)
        for k in range(restart):
            w = matvec(V[k])
            nmv += 1
            h = _dot_rows(V, w)
            w = w - sum(hi * v for hi, v in zip(h, V))
            h2 = _dot_rows(V, w)
            w = w - sum(hi * v for hi, v in zip(h2, V))
            H[: k + 1, k] = h + h2
            H[k + 1, k] = math.sqrt(np.sum(w * w))
            e1 = np.zeros(k + 2)
            e1[0] = beta
            y, *_ = np.linalg.lstsq(H[: k + 2, : k + 1], e1, rcond=None)
            est = np.sqrt(np.sum((e1 - H[: k + 2, : k + 1] @ y) ** 2))
            if est <= rtol * beta0 or H[k + 1, k] <= 1e-300 or nmv >= max_matvec:
                break
            V.append(w / H[k + 1, k])
        x = x + sum(yi * v for yi, v in zip(y, V))
        if est <= rtol * beta0 or nmv >= max_matvec:
            break
        r = b - matvec(x)
        nmv += 1
        beta = math.sqrt(np.sum(r * r))
        if beta <= rtol * beta0:
            break
    return x, nmv


@dataclass(frozen=True)
class NewtonResult:
    """The converged iterate ``x``, its residual vector ``r`` and max norm ``residual``, the solver's
    ``state`` at ``x`` (whatever ``residual_fn`` returned with it), Newton ``iterations`` and
    ``linear_iterations`` (the linear solver's count, e.g. Jacobian–vector products)."""

    x: Any
    r: Any
    residual: float
    state: Any
    iterations: int
    linear_iterations: int


def damped_newton(
    residual_fn: Callable,
    x0,
    linear_step: Callable,
    *,
    tol: float,
    maxiter: int,
    name: str,
    update: Callable = lambda x, step, dx: x + step * dx,
    admissible: Callable | None = None,
    max_stall: int | None = None,
    min_step: float = 1e-3,
    rescue: Callable | None = None,
) -> NewtonResult:
    """Damped Newton iteration for F(x) = 0 (module docstring).

    Parameters
    ----------
    residual_fn : x -> (r, res, state): the residual vector r, its max norm res, and anything the
        linear step reuses (state).
    x0 : start.
    linear_step : (x, r, state, eta) -> (dx, n_linear): the Newton correction, solved to relative
        accuracy eta, and the linear solver's iteration count.
    tol, maxiter : stop at res <= tol; at most maxiter Newton steps.
    name : how the solve is named in a ``ConvergenceError`` (e.g. ``"solve_lattice(g=0.1, nmax=20)"``).
    update : (x, step, dx) -> trial iterate (default x + step·dx).
    admissible : trial -> bool; inadmissible trials (e.g. a Γ <= 0) are not evaluated.
    max_stall : stop after this many consecutive steps that do not halve the residual (None: never).
    min_step : smallest line-search step.
    rescue : (x, r) -> the next iterate of a contraction toward the solution, used when no line-search
        step reduces the residual (module docstring); None: fail there.
    """
    x = x0
    r, res, state = residual_fn(x)
    it = n_lin = stall = rescues = 0
    msg = ""
    while res > tol and it < maxiter:
        it += 1
        dx, k = linear_step(x, r, state, forcing_term(tol, res))
        n_lin += k
        step, found, seen = 1.0, False, False
        while step >= min_step:
            trial = update(x, step, dx)
            if admissible is None or admissible(trial):
                seen = True
                rt, rest, stt = residual_fn(trial)
                if rest < res:
                    found = True
                    break
            step *= 0.5
        if not found and rescue is not None and rescues < MAX_RESCUES:
            rescues += 1
            target = 0.1 * res
            for _ in range(RESCUE_STEPS):
                x = rescue(x, r)
                r, res, state = residual_fn(x)
                if res <= target:
                    break
            stall = 0
            continue
        if not found:
            msg = "no damped Newton step reduces the residual" if seen else "no damped Newton step is admissible"
            break
        stall = stall + 1 if rest > 0.5 * res else 0
        x, r, res, state = trial, rt, rest, stt
        if max_stall is not None and stall >= max_stall:
            msg = "stalled at the round-off floor of the residual"
            break
    if not res <= tol:
        raise ConvergenceError(f"{name} missed tol={tol:g}" + (f": {msg}" if msg else ""),
                               residual=res, iterations=it)
    return NewtonResult(x, r, res, state, it, n_lin)
