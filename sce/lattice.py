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
(``accurate=True``; docs/numerics.md, "Lattice sums"), so the 1e-12 tolerance is met for every g >= 0.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .checks import check_g, check_lattice_kind, check_maxiter, check_memory, check_nmax, check_scale, check_tol
from .continuous import solve_continuous
from .kernel import first_order_sum, get_lattice, lattice_sum, shell_stats, solve_memory, symmetrize
from .newton import damped_newton, gmres
from .solution import Solution

__all__ = ["SOLVE_ARRAYS", "LatticeSolution", "LatticeModes", "solve_lattice", "residual_lattice", "continuous_guess",
           "lattice_problem", "lattice_start", "lattice_fields", "masked_newton_step", "relative_update",
           "geometric_mean_step"]


def continuous_guess(g, lat, continuous=None):
    """Γ_cont(|n|) at every grid point (NaN at 0), from ``continuous`` (a ``solve_continuous``
    result for this g and n_max; computed if None).

    For |n| > n_max (box corners) the continuous equation gives Γ(n) = Γ(n_max) + g(n⁴ − n_max⁴)
    exactly (the upper integral of eq:cont integ eq is empty there), which is what is used.
    Returns (array, continuous solution).
    """
    n = np.sqrt(lat.n2.astype(float))
    nmax = lat.nmax
    sol = solve_continuous(g, nmax) if continuous is None else continuous
    out = np.full(lat.shape, np.nan)
    pos = n > 0
    nn = np.minimum(n[pos], nmax)
    out[pos] = np.asarray(sol.gamma(nn), float) + g * (n[pos] ** 4 - nn**4)
    return out, sol


def residual_lattice(gamma, g, lat, symmetric=False, workers=None):
    """Relative residual (Γ_n − g|n|⁴ − ½ T[1/Γ](n)) / Γ_n of eq:disc integ eq (NaN off the lattice)."""
    gam = np.where(lat.mask, gamma, 1.0)
    n2 = lat.n2.astype(float)
    rhs = g * n2 * n2 + 0.5 * lattice_sum(1.0 / gam, lat, symmetric=symmetric, accurate=True, workers=workers)
    return np.where(lat.mask, (gam - rhs) / gam, np.nan)


@dataclass(frozen=True)
class LatticeModes(Solution):
    r"""What the lattice solutions (bare and screened) share: Γ at every mode of a lattice.

    Attributes
    ----------
    g, nmax, lattice : the problem.
    values : (2n_max+1, 2n_max+1) array, Γ at mode (nx[i,j], ny[i,j]); NaN off the lattice and at 0.
    nx, ny : integer mode coordinates of ``values`` (``indexing="ij"``: values[n_x+n_max, n_y+n_max]);
        ``grid`` is (nx, ny).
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
    residual : max relative residual of the solved equation at the returned Γ.
    iterations : Newton iterations; ``krylov_iterations`` the total GMRES iterations
        (= Jacobian–vector products).
    message, elapsed (seconds).
    """

    g: float
    nmax: int
    lattice: str
    values: np.ndarray = field(repr=False)
    nx: np.ndarray = field(repr=False)
    ny: np.ndarray = field(repr=False)
    axis: np.ndarray = field(repr=False)
    shell_k: np.ndarray = field(repr=False)
    shell: np.ndarray = field(repr=False)
    shell_count: np.ndarray = field(repr=False)
    anisotropy: np.ndarray = field(repr=False)
    residual: float
    iterations: int
    krylov_iterations: int
    message: str
    elapsed: float

    @property
    def grid(self):
        """(nx, ny), the integer mode coordinates of ``values``."""
        return self.nx, self.ny

    def gamma(self, nx, ny):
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
        out = self.values[nx + self.nmax, ny + self.nmax]
        if np.any(np.isnan(out)):
            raise ValueError(f"mode not on the {self.lattice} lattice of n_max = {self.nmax} (or n = 0)")
        return out if np.ndim(out) else float(out)

    def shell_stats(self, kmax=None):
        """Per-shell statistics for k = 1..kmax (default n_max; up to round(√2 n_max) on the box).

        Returns a dict of arrays: k, count, shell (harmonic mean), anisotropy (max/min),
        continuous (harmonic mean of the continuous Γ(|n|), continued beyond n_max as in
        ``continuous_guess``; NaN when the solution has none), ratio = shell/continuous.
        Shells with no mode give NaN.
        """
        return shell_stats(self.values, get_lattice(self.nmax, self.lattice), kmax,
                           getattr(self, "_gamma_continuous", None))


#: Float64 arrays of the padded M×M FFT grid that bound a bare lattice solve's peak memory.
SOLVE_ARRAYS = 16


def lattice_problem(g, nmax, lattice, tol, maxiter, arrays=SOLVE_ARRAYS, name="solve_lattice"):
    """The checked arguments of a lattice solver (``sce.checks``): g, the ``Lattice``, tol, maxiter,
    and g|n|⁴ on the grid.  Before the lattice is allocated, the solve's memory estimate
    (``arrays`` float64 arrays of the padded FFT grid, ``sce.kernel.solve_memory``) must fit in
    the machine's memory (``sce.checks.check_memory``)."""
    g = check_g(g)
    nmax = check_nmax(nmax, lattice=True)
    check_lattice_kind(lattice)
    check_memory(solve_memory(nmax, arrays), f"{name} at n_max = {nmax}")
    lat = get_lattice(nmax, lattice)
    check_scale(g, lat.nmax)
    n2 = lat.n2.astype(float)
    return g, lat, check_tol(tol), check_maxiter(maxiter), g * n2 * n2


def lattice_start(gamma0, lat, default):
    """The Newton start of a lattice solver: ``gamma0`` (a positive lattice array) or, if None,
    ``default()``; 1 off the lattice (where the sums ignore it)."""
    if gamma0 is None:
        gam = default()
    else:
        gam = np.array(gamma0, dtype=float)
        if gam.shape != lat.shape:
            raise ValueError(f"gamma0 must have shape {lat.shape}, got {gam.shape}")
        if np.any(~(gam[lat.mask] > 0)):
            raise ValueError("gamma0 must be positive on the lattice")
    return np.where(lat.mask, gam, 1.0)


def lattice_fields(gam, lat, gamma_continuous=None):
    """The mode fields of a ``LatticeModes`` (``values``, ``nx``, ``ny``, ``axis``, shells) from the
    converged iterate ``gam``; with ``gamma_continuous`` (a lattice array) also the shell statistics
    of the continuous Γ.  Arrays are read-only."""
    values = np.where(lat.mask, gam, np.nan)
    st = shell_stats(values, lat, None, gamma_continuous)
    fields = dict(values=values, nx=lat.nx, ny=lat.ny, axis=values[lat.nmax + 1:, lat.nmax].copy(),
                  shell_k=st["k"], shell=st["shell"], shell_count=st["count"], anisotropy=st["anisotropy"])
    for a in fields.values():
        a.setflags(write=False)
    return fields, st


def masked_newton_step(lat, sym, jacobian, restart, max_krylov):
    """The ``linear_step`` of ``sce.newton.damped_newton`` for a lattice solver in the relative
    variable v = δΓ/Γ: GMRES on the lattice modes for (I + B) v = −r, where
    ``jacobian(v, gam, state)`` is B v for a lattice array v (zero off the lattice); the correction
    is symmetrised by ``sym``."""
    sel = np.flatnonzero(lat.mask)

    def step(gam, r, state, eta):
        def matvec(v):
            full = np.zeros(lat.shape)
            full.ravel()[sel] = np.ravel(v)
            return np.ravel(v) + jacobian(full, gam, state).ravel()[sel]

        v, nmv = gmres(matvec, -r.ravel()[sel], eta, restart, max_krylov)
        dv = np.zeros(lat.shape)
        dv.ravel()[sel] = v
        return sym(dv), nmv

    return step


def geometric_mean_step(gam, r):
    """The rescue iteration of a lattice solve (``sce.newton.damped_newton``): Γ -> √(Γ·rhs), where
    rhs = Γ(1 − r) is the equation's right-hand side at Γ (r the relative residual, zero off the
    lattice).  The right-hand side decreases as Γ grows, so the geometric mean contracts toward the
    solution."""
    return gam * np.sqrt(1.0 - r)


def relative_update(gam, step, dv):
    """The trial Γ(1 + step·v) of a Newton step in the relative variable v = δΓ/Γ."""
    return gam * (1.0 + step * dv)


@dataclass(frozen=True)
class LatticeSolution(LatticeModes):
    r"""Solution of eq:disc integ eq on a lattice (the fields of ``LatticeModes``, and):

    gamma_continuous_shell : the harmonic mean of the continuous Γ(|n|) over the modes of each
        shell — the like-for-like continuous prediction for a shell.
    ratio_continuous : shell / gamma_continuous_shell (discrete / continuous).
    """

    gamma_continuous_shell: np.ndarray = field(repr=False)
    ratio_continuous: np.ndarray = field(repr=False)
    _gamma_continuous: np.ndarray = field(repr=False, default=None)

    def first_order_sum(self):
        """S(n) = Σ_{ℓ≠0,n}|n×ℓ|⁴/(|ℓ|⁴|n−ℓ|⁴) on this lattice (eq:sum integ approx; lattice array, cached)
        — the large-g limit Γ_n ≈ g|n|⁴ + S(n)/(2g); compare ``sce.kernel.first_order_sum_integral``."""
        return first_order_sum(self.nmax, self.lattice)


def solve_lattice(
    g,
    nmax,
    lattice="box",
    *,
    tol=1e-12,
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
        Newton iterations allowed; missing ``tol`` raises ``sce.ConvergenceError``.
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
    g, lat, tol, maxiter, gn4 = lattice_problem(g, nmax, lattice, tol, maxiter)
    nmax, mask = lat.nmax, lat.mask
    gcont, _ = continuous_guess(g, lat, continuous)
    sym = symmetrize if symmetric else (lambda a: a)
    gam = sym(lattice_start(gamma0, lat, gcont.copy))

    def residual_fn(gm):
        rhs = gn4 + 0.5 * lattice_sum(sym(1.0 / gm), lat, symmetric=symmetric, accurate=True, workers=workers)
        r = np.where(mask, (gm - rhs) / gm, 0.0)
        return r, float(np.max(np.abs(r))), None

    def jacobian(v, gm, _state):
        inv_g = 1.0 / gm
        return 0.5 * (inv_g * lattice_sum(sym(v * inv_g), lat, symmetric=symmetric, workers=workers))

    res = damped_newton(
        residual_fn, gam, masked_newton_step(lat, sym, jacobian, restart, max_krylov),
        tol=tol, maxiter=maxiter, update=relative_update, admissible=lambda trial: bool(np.all(trial[mask] > 0)),
        max_stall=4, name=f"solve_lattice(g={g:g}, nmax={nmax}, lattice={lat.kind!r})", rescue=geometric_mean_step)
    gcont = np.where(mask, gcont, np.nan)
    fields, st = lattice_fields(res.x, lat, gcont)
    return LatticeSolution(
        g=g, nmax=nmax, lattice=lat.kind, **fields,
        residual=res.residual, iterations=res.iterations, krylov_iterations=res.linear_iterations,
        message=f"converged: max relative residual {res.residual:.2e} <= {tol:g} after {res.iterations} Newton "
        f"steps, {res.linear_iterations} Jacobian products ({lat.kind} lattice, {lat.n_modes} modes)",
        elapsed=time.perf_counter() - t0,
        gamma_continuous_shell=st["continuous"], ratio_continuous=st["ratio"], _gamma_continuous=gcont,
    )
