r"""The discrete SCE on the lattice: Γ_n for every mode (eq:disc integ eq), isotropy not assumed.

    Γ_n = g|n|⁴ + ½ Σ_{ℓ≠0,n} |n×ℓ|⁴ / (Γ_ℓ |n−ℓ|⁴),      n ≠ 0 on the lattice,

ℓ on the same lattice ("box": |n_x|,|n_y| <= n_max, the (2n_max+1)² lattice the paper simulates;
"disk": |n| <= n_max), n − ℓ unrestricted.  ⟨ξ_n ξ_−n⟩ = 1/(2Γ_n).

Method: inexact Newton–Krylov.  The residual and the exact Jacobian–vector product
(δΓ -> δΓ + ½ T[δΓ/Γ²]) are lattice sums T evaluated by FFT in O(N log N)
(``sce.kernel.lattice_sum``).  Newton works in relative variables δΓ = Γ v, where the
Jacobian is I + B with B v = ½ Γ⁻¹ T[v/Γ] a non-negative operator of spectral radius <= 1
(B·1 = (Γ − g|n|⁴)/Γ), so GMRES converges in a few tens of iterations.  The start is the
continuous solution (eq:cont integ eq, ``sce.continuous.solve_continuous``) at |n|, continued
beyond |n| = n_max (box corners) by the continuous equation itself, Γ(n) = Γ(n_max) + g(n⁴ − n_max⁴).
The D4 symmetry of the lattice is used by default (``symmetric=True``): the iterate is kept
D4-symmetric and each lattice sum runs on one quadrant with real cosine/sine transforms
(``sce.kernel.lattice_sum(..., symmetric=True)``).  Residuals use the rounding-safe form
(``accurate=True``), so the 1e-12 tolerance is met for every g >= 0 up to n_max = 512 at least.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import ConvergenceError, check_g

from .continuous import solve_continuous
from .kernel import (
    first_order_sum,
    get_lattice,
    lattice_sum,
    shell_stats,
    symmetrize,
)

__all__ = ["LatticeSolution", "solve_lattice", "residual_lattice", "continuous_guess"]


def continuous_guess(g, lat, continuous=None):
    """Γ_cont(|n|) at every grid point (NaN at 0): the continuous solution, or √(π/2)|n|³ + g|n|⁴.

    For |n| > n_max (box corners) the continuous equation gives Γ(n) = Γ(n_max) + g(n⁴ − n_max⁴)
    exactly (the upper integral of eq:cont integ eq is empty there), which is what is used.
    Returns (array, continuous_solution_or_None).
    """
    n = np.sqrt(lat.n2.astype(float))
    nmax = lat.nmax
    sol = continuous
    if sol is None:
        sol = solve_continuous(g, nmax)
    out = np.full(lat.shape, np.nan)
    pos = n > 0
    if sol is None:
        out[pos] = g * n[pos] ** 4 + math.sqrt(math.pi / 2) * n[pos] ** 3
        return out, None
    nn = np.minimum(n[pos], nmax)
    out[pos] = np.asarray(sol.gamma(nn), float) + g * (n[pos] ** 4 - nn**4)
    return out, sol


def residual_lattice(gamma, g, lat, symmetric=False, workers=None):
    """Relative residual (Γ_n − g|n|⁴ − ½ T[1/Γ](n)) / Γ_n of eq:disc integ eq (NaN off the lattice)."""
    gam = np.where(lat.mask, gamma, 1.0)
    n2 = lat.n2.astype(float)
    rhs = g * n2 * n2 + 0.5 * lattice_sum(1.0 / gam, lat, symmetric=symmetric, accurate=True, workers=workers)
    return np.where(lat.mask, (gam - rhs) / gam, np.nan)


class ModeAccess:
    """Γ at lattice modes, for the solution objects of the bare and the screened lattice solvers
    (which have ``gamma`` on the (2n_max+1)² grid, ``nmax`` and ``lattice``)."""

    def gamma_at(self, nx, ny):
        """Γ at mode(s) (nx, ny), vectorised; ValueError if a mode is not on the lattice or is 0."""
        nx = np.asarray(nx)
        ny = np.asarray(ny)
        if not (np.issubdtype(nx.dtype, np.integer) and np.issubdtype(ny.dtype, np.integer)):
            if not (np.all(np.mod(nx, 1) == 0) and np.all(np.mod(ny, 1) == 0)):
                raise ValueError("mode coordinates must be integers")
            nx = nx.astype(int)
            ny = ny.astype(int)
        if np.any(np.abs(nx) > self.nmax) or np.any(np.abs(ny) > self.nmax):
            raise ValueError(f"mode outside the {self.lattice} lattice of n_max = {self.nmax}")
        out = self.gamma[nx + self.nmax, ny + self.nmax]
        if np.any(np.isnan(out)):
            raise ValueError(f"mode not on the {self.lattice} lattice of n_max = {self.nmax} (or n = 0)")
        return out if np.ndim(out) else float(out)

    __call__ = gamma_at

    def structure_factor_at(self, nx, ny):
        """⟨ξ_n ξ_−n⟩ = 1/(2Γ_n) at mode(s) (nx, ny)."""
        return 0.5 / self.gamma_at(nx, ny)


@dataclass(frozen=True)
class LatticeSolution(ModeAccess):
    r"""Solution of eq:disc integ eq on a lattice.

    Attributes
    ----------
    g, nmax, lattice : the problem.
    gamma : (2n_max+1, 2n_max+1) array, Γ at mode (nx[i,j], ny[i,j]); NaN off the lattice and at 0.
    nx, ny : integer mode coordinates of ``gamma`` (``indexing="ij"``: gamma[n_x+n_max, n_y+n_max]).
    axis : Γ_(n,0) for n = 1..n_max.
    shell_k : the shells k = 1..n_max reported below.  Shell k is the set of lattice modes with
        round(|n|) = k over the full plane.  Only k <= n_max are reported: they are the shells the
        continuous theory (cut off at n_max) and the per-n output describe.  On the box lattice
        shells up to round(√2 n_max) exist (corners, incomplete rings); ``shell_stats(kmax)``
        gives them too.
    shell : the harmonic mean of Γ over shell k, 1/(2·mean over the shell of 1/(2Γ)) — what a
        simulation's shell-averaged structure factor measures.
    shell_count : number of modes in each shell.
    anisotropy : max/min of Γ over each shell (1 for an isotropic Γ; > 1 also because a shell
        mixes different |n|).
    gamma_continuous_shell : the harmonic mean of the continuous Γ(|n|) over the same modes —
        the like-for-like continuous prediction for a shell.
    ratio_continuous : shell / gamma_continuous_shell (discrete / continuous).
    residual : max relative residual of eq:disc integ eq at the returned Γ.
    iterations : Newton iterations; ``krylov_iterations`` the total GMRES iterations
        (= Jacobian–vector products).
    converged, message, elapsed (seconds).
    """

    g: float
    nmax: int
    lattice: str
    gamma: np.ndarray = field(repr=False)
    nx: np.ndarray = field(repr=False)
    ny: np.ndarray = field(repr=False)
    axis: np.ndarray = field(repr=False)
    shell_k: np.ndarray = field(repr=False)
    shell: np.ndarray = field(repr=False)
    shell_count: np.ndarray = field(repr=False)
    anisotropy: np.ndarray = field(repr=False)
    gamma_continuous_shell: np.ndarray = field(repr=False)
    ratio_continuous: np.ndarray = field(repr=False)
    residual: float
    iterations: int
    krylov_iterations: int
    converged: bool
    message: str
    elapsed: float
    _gamma_continuous: np.ndarray = field(repr=False, default=None)

    def first_order_sum(self):
        """S(n) = Σ_{ℓ≠0,n}|n×ℓ|⁴/(|ℓ|⁴|n−ℓ|⁴) on this lattice (eq:sum integ approx; lattice array, cached)
        — the large-g limit Γ_n ≈ g|n|⁴ + S(n)/(2g); compare ``sce.kernel.first_order_sum_integral``."""
        return first_order_sum(self.nmax, self.lattice)

    def shell_stats(self, kmax=None):
        """Per-shell statistics for k = 1..kmax (default n_max; up to round(√2 n_max) on the box).

        Returns a dict of arrays: k, count, shell (harmonic mean), anisotropy (max/min),
        continuous (harmonic mean of continuous Γ(|n|), continued beyond n_max as in
        ``continuous_guess``), ratio.  Shells with no mode give NaN.
        """
        return shell_stats(self.gamma, get_lattice(self.nmax, self.lattice), kmax, self._gamma_continuous)


def _dot_rows(V, w):
    """V @ w without BLAS: OpenBLAS threads busy-wait on a shared, oversubscribed machine and
    made level-1/2 calls on 1e4–1e6-vectors 2–10× slower than these numpy reductions."""
    return np.array([np.sum(v * w) for v in V])


def _gmres(matvec, b, rtol, restart, maxiter):
    """Restarted GMRES (classical Gram–Schmidt applied twice) for J x = b, x0 = 0.

    Returns (x, number of matvecs).  Stops when ||b − Jx|| <= rtol ||b|| (2-norm, by the
    Arnoldi estimate) or after ``maxiter`` matvecs in total.
    """
    beta0 = math.sqrt(np.sum(b * b))
    x = np.zeros_like(b)
    if beta0 == 0.0:
        return x, 0
    r = b.copy()
    beta = beta0
    nmv = 0
    while nmv < maxiter:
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
            if est <= rtol * beta0 or H[k + 1, k] <= 1e-300 or nmv >= maxiter:
                break
            V.append(w / H[k + 1, k])
        x = x + sum(yi * v for yi, v in zip(y, V))
        if est <= rtol * beta0 or nmv >= maxiter:
            break
        r = b - matvec(x)
        nmv += 1
        beta = math.sqrt(np.sum(r * r))
        if beta <= rtol * beta0:
            break
    return x, nmv


def solve_lattice(
    g,
    nmax,
    lattice="box",
    tol=1e-12,
    *,
    maxiter=50,
    symmetric=True,
    gamma0=None,
    restart=30,
    max_krylov=500,
    workers=None,
    continuous=None,
):
    r"""Solve eq:disc integ eq for Γ_n at every mode n ≠ 0 of the lattice.

    Parameters
    ----------
    g : float >= 0
        The coupling (eq:g definition).  g = 0 is allowed.
    nmax : int >= 1
        Lattice half-width n_max.
    lattice : "box" (default; |n_x|, |n_y| <= n_max) or "disk" (|n| <= n_max).
    tol : float
        Required max relative residual max_n |Γ_n − g|n|⁴ − ½Σ…| / Γ_n (default 1e-12).
    maxiter : int
        Newton iterations allowed; missing ``tol`` raises ``sce.errors.ConvergenceError``.
    symmetric : bool
        Use the D4 symmetry of the lattice (default).  ``False`` solves with no symmetry assumed
        (five inverse FFTs per sum; the symmetry of the result is then a check).
    gamma0 : array, optional
        Start (lattice array); default the continuous solution (``continuous_guess``).
    restart, max_krylov : GMRES restart length and Jacobian-product budget per Newton step.
    workers : FFT threads (default min(2, cpus)).
    continuous : a ``solve_continuous`` result to reuse (else it is computed).

    Returns
    -------
    LatticeSolution
    """
    t0 = time.perf_counter()
    g = check_g(g)
    lat = get_lattice(nmax, lattice)
    nmax = lat.nmax
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    if int(maxiter) < 1:
        raise ValueError(f"maxiter must be >= 1, got {maxiter!r}")
    mask = lat.mask
    n2 = lat.n2.astype(float)
    gn4 = g * n2 * n2
    gcont, csol = continuous_guess(g, lat, continuous)
    if gamma0 is None:
        gam = gcont.copy()
    else:
        gam = np.array(gamma0, dtype=float)
        if gam.shape != lat.shape:
            raise ValueError(f"gamma0 must have shape {lat.shape}, got {gam.shape}")
        if np.any(~(gam[mask] > 0)):
            raise ValueError("gamma0 must be positive on the lattice")
    gam = np.where(mask, gam, 1.0)
    if symmetric:
        gam = symmetrize(gam)
    sym = symmetrize if symmetric else (lambda a: a)

    def rel_residual(gm):
        rhs = gn4 + 0.5 * lattice_sum(sym(1.0 / gm), lat, symmetric=symmetric, accurate=True, workers=workers)
        return np.where(mask, (gm - rhs) / gm, 0.0)

    sel = np.flatnonzero(mask)
    N = sel.size
    r = rel_residual(gam)
    res = float(np.max(np.abs(r)))
    it = 0
    nkry = 0
    stall = 0
    msg = ""
    while res > tol and it < maxiter:
        it += 1
        inv_g = 1.0 / gam

        def matvec(v, inv_g=inv_g):
            full = np.zeros(lat.shape)
            full.ravel()[sel] = np.ravel(v)
            Tv = lattice_sum(sym(full * inv_g), lat, symmetric=symmetric, workers=workers)
            return np.ravel(v) + 0.5 * (inv_g * Tv).ravel()[sel]

        b = -r.ravel()[sel]
        # forcing term: superlinear early, just enough accuracy at the end
        eta = min(0.1, max(0.2 * tol / res, 0.1 * res))
        v, nmv = _gmres(matvec, b, eta, min(restart, N), max_krylov)
        nkry += nmv
        dv = np.zeros(lat.shape)
        dv.ravel()[sel] = v
        dv = sym(dv)
        # damped update keeping Γ > 0 and the residual decreasing
        step = 1.0
        while True:
            trial = gam * (1.0 + step * dv)
            if np.all(trial[mask] > 0):
                rt = rel_residual(trial)
                rest = float(np.max(np.abs(rt)))
                if rest < res or step < 1e-3:
                    break
            step *= 0.5
            if step < 1e-3:
                break
        if not np.all(trial[mask] > 0):
            msg = "no Newton step keeps Γ > 0"
            break
        stall = stall + 1 if rest > 0.5 * res else 0
        gam, r, res = trial, rt, rest
        if stall >= 4:  # at the round-off floor: more Newton steps will not help
            msg = "stalled (round-off floor of the lattice sum)"
            break
    converged = res <= tol
    if not converged:
        raise ConvergenceError(
            f"solve_lattice(g={g:g}, nmax={nmax}, lattice={lat.kind!r}) missed tol={tol:g}"
            + (f": {msg}" if msg else ""),
            residual=res,
            iterations=it,
        )
    gamma = np.where(mask, gam, np.nan)
    gcont = np.where(mask, gcont, np.nan)
    st = shell_stats(gamma, lat, None, gcont if csol is not None else None)
    axis = gamma[nmax + 1 :, nmax].copy()
    for a in (gamma, axis):
        a.setflags(write=False)
    return LatticeSolution(
        g=g,
        nmax=nmax,
        lattice=lat.kind,
        gamma=gamma,
        nx=lat.nx,
        ny=lat.ny,
        axis=axis,
        shell_k=st["k"],
        shell=st["shell"],
        shell_count=st["count"],
        anisotropy=st["anisotropy"],
        gamma_continuous_shell=st["continuous"],
        ratio_continuous=st["ratio"],
        residual=res,
        iterations=it,
        krylov_iterations=nkry,
        converged=True,
        message=f"converged: max relative residual {res:.2e} <= {tol:g} after {it} Newton steps, "
        f"{nkry} Jacobian products ({lat.kind} lattice, {lat.n_modes} modes)"
        + ("" if csol is not None else "; no continuous solution, ratios NaN"),
        elapsed=time.perf_counter() - t0,
        _gamma_continuous=gcont if csol is not None else None,
    )
