r"""The screened self-consistent theory (SCSA) on the lattice.

The first-order SCE (eq:disc integ eq) keeps the vertex 1/|m|⁴ bare.  Its RPA-screened version
(the SCSA of Le Doussal & Radzihovsky 1992, in this model's bar units) replaces it by
1/(|m|⁴ + P(m)):

    Γ_n  = g|n|⁴ + ½ Σ_{ℓ≠0,n} |n×ℓ|⁴ / (Γ_ℓ [|n−ℓ|⁴ + P(n−ℓ)]),          n ≠ 0 on the lattice,
    P(m) = ¼ Σ_{a≠0,m} |a×m|⁴ / (Γ_a Γ_{m−a}),                               a and m − a on the lattice.

P(m) = ½⟨S_m S_−m⟩ is the bubble of S = FT[L(ξ,ξ)] with the dressed ⟨|ξ_a|²⟩ = 1/(2Γ_a)
(V_eff = V/(1 + Vχ₀) with V = 1/(2|m|⁴), χ₀ = ⟨S_m S_−m⟩).  With P ≡ 0 (``screened=False``)
the equations are eq:disc integ eq.

Method
------
Both sums are FFT convolutions: P = ¼ Σ_a |a×m|⁴ f_a f_{m−a} with f = 1/Γ is five convolutions of
monomial-weighted f with f, each times a monomial of m (``_Cross4``), and the Γ-sum is the lattice sum
T_W[f] of ``sce.kernel.lattice_sum`` with the general weight W(m) = 1/(|m|⁴ + P(m)).
Newton–Krylov (GMRES) in the relative variable v = δΓ/Γ with the exact Jacobian–vector product

    δF/Γ = v + ½ Γ⁻¹ T_W[v f] − ¼ Γ⁻¹ T_{W² C(f, v f)}[f],       C(f,h)(m) = Σ_a |a×m|⁴ f_a h_{m−a},

(the last term is the screening's response: δP = −½ C(f, v f), δW = −W² δP).  Cost per residual
O(N log N); the D4 symmetry of the lattice is used (iterates are kept D4-symmetric).
The start is the bare lattice solution (``sce.lattice.solve_lattice``), which the screening
lowers.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .kernel import Cross4, difference_grid, get_lattice, kernel_fft, lattice_sum
from .lattice import (LatticeModes, geometric_mean_step, lattice_fields, lattice_problem, lattice_start,
                      masked_newton_step, relative_update, solve_lattice)
from .newton import damped_newton

__all__ = [
    "reachable_tol",
    "SCREENED_ARRAYS",
    "ScreenedLatticeSolution",
    "solve_screened_lattice",
    "bubble_lattice",
    "residual_screened_lattice",
]

#: Float64 arrays of the padded M×M FFT grid that bound a screened lattice solve's peak memory.
SCREENED_ARRAYS = 48
#: the round-off floor of the residual, in units of eps·sqrt(modes): each residual entry is a
#: difference of FFT convolution sums over all modes, whose float64 rounding grows like
#: eps·sqrt(number of terms) (docs/numerics.md, "Screened solve tolerance"); 40 covers the floors
#: met at n_max = 128 (1.4e-12 at g = 0.001, 1.9e-12 at g = 0) and keeps 1e-12 for n_max <= 61
ROUNDOFF_FLOOR = 36.0


def reachable_tol(tol: float, n_modes: int) -> float:
    """The tolerance a solve is held to: max(tol, ROUNDOFF_FLOOR · eps · sqrt(n_modes)), the
    asked-for one unless float64 sums over n_modes terms cannot reach it."""
    return max(float(tol), ROUNDOFF_FLOOR * np.finfo(float).eps * float(np.sqrt(n_modes)))


def _m4(nmax):
    mx, my = difference_grid(nmax)
    m2 = (mx * mx + my * my).astype(float)
    return m2 * m2


def bubble_lattice(gamma, nmax, lattice="box", workers=None):
    r"""P(m) = ¼ Σ_{a≠0,m} |a×m|⁴/(Γ_a Γ_{m−a}) on the (4n_max+1)² difference grid (FFT).

    ``gamma`` is a lattice array (index [n_x+n_max, n_y+n_max]; values off the lattice ignored).
    Output index [m_x+2n_max, m_y+2n_max]; P(0) = 0 by convention (the vertex at m = 0 is excluded).
    """
    lat = get_lattice(nmax, lattice)
    f = np.where(lat.mask, 1.0 / np.where(lat.mask, gamma, 1.0), 0.0)
    P = 0.25 * Cross4(f, lat, workers)()
    P[2 * lat.nmax, 2 * lat.nmax] = 0.0
    return P


def _weight(P, nmax):
    m4 = _m4(nmax)
    with np.errstate(divide="ignore"):
        W = 1.0 / (m4 + P)
    W[2 * nmax, 2 * nmax] = 0.0
    return W


def residual_screened_lattice(gamma, g, nmax, lattice="box", screened=True, workers=None):
    """Relative residual (Γ_n − g|n|⁴ − ½Σ…)/Γ_n of the screened equations (NaN off the lattice)."""
    lat = get_lattice(nmax, lattice)
    gam = np.where(lat.mask, gamma, 1.0)
    f = np.where(lat.mask, 1.0 / gam, 0.0)
    P = bubble_lattice(gam, nmax, lattice, workers) if screened else np.zeros((4 * lat.nmax + 1,) * 2)
    kern = kernel_fft(lat, _weight(P, lat.nmax), workers=workers)
    n2 = lat.n2.astype(float)
    rhs = g * n2 * n2 + 0.5 * lattice_sum(f, lat, kernel=kern, workers=workers)
    return np.where(lat.mask, (gam - rhs) / gam, np.nan)


@dataclass(frozen=True)
class ScreenedLatticeSolution(LatticeModes):
    r"""Solution of the screened lattice equations (module docstring; P ≡ 0 gives eq:disc integ eq):
    the fields of ``sce.lattice.LatticeModes``, and

    screened : False if P ≡ 0 was imposed (the bare SCE).
    P : (4n_max+1, 4n_max+1) bubble P(m) on the difference grid (index [m_x+2n_max, m_y+2n_max]).
    mx, my : integer coordinates of ``P``.
    P_axis : P at (m,0), m = 1..2n_max.  ``screening_axis``: P/|m|⁴ there.
    """

    screened: bool
    P: np.ndarray = field(repr=False)
    mx: np.ndarray = field(repr=False)
    my: np.ndarray = field(repr=False)
    P_axis: np.ndarray = field(repr=False)
    screening_axis: np.ndarray = field(repr=False)

    def bubble_at(self, mx, my):
        """P(m) at integer m with |m_x|, |m_y| <= 2 n_max."""
        mx = np.asarray(mx).astype(int)
        my = np.asarray(my).astype(int)
        if np.any(np.abs(mx) > 2 * self.nmax) or np.any(np.abs(my) > 2 * self.nmax):
            raise ValueError(f"m outside |m_x|, |m_y| <= {2 * self.nmax}")
        out = self.P[mx + 2 * self.nmax, my + 2 * self.nmax]
        return out if np.ndim(out) else float(out)


def solve_screened_lattice(
    g,
    nmax,
    lattice="box",
    *,
    tol=1e-12,
    screened=True,
    symmetric=True,
    maxiter=60,
    gamma0=None,
    restart=60,
    max_krylov=3000,
    workers=None,
):
    r"""Solve the screened lattice equations (SCSA, module docstring) for Γ_n and P(m).

    Parameters
    ----------
    g : float >= 0;  nmax : int >= 1;  lattice : "box" (|n_x|,|n_y| <= n_max) or "disk" (|n| <= n_max).
    tol : required max relative residual (default 1e-12), raised to the float64 round-off floor
        of sums over the lattice's modes where that is larger (`reachable_tol`: from n_max ~ 70 on
        the box); missing it raises ConvergenceError.
    screened : False sets P ≡ 0, which is eq:disc integ eq (the bare SCE) — a check.
    symmetric : keep the iterate D4-symmetric and use the three-FFT path (default); False assumes
        no symmetry (five FFTs per sum), so the symmetry of the result is then a check.
    maxiter : Newton steps allowed.  gamma0 : start (lattice array); default the bare SCE solution.
    restart, max_krylov : GMRES restart length and iteration budget per Newton step.
    workers : FFT threads.

    Returns
    -------
    ScreenedLatticeSolution
    """
    t0 = time.perf_counter()
    g, lat, tol, maxiter, gn4 = lattice_problem(g, nmax, lattice, tol, maxiter, SCREENED_ARRAYS,
                                                "solve_screened_lattice")
    nmax, mask = lat.nmax, lat.mask
    tol = reachable_tol(tol, lat.n_modes)
    K = 4 * nmax + 1
    sym = symmetrize_diff if symmetric else (lambda a: a)
    gam = sym(lattice_start(gamma0, lat, lambda: np.array(solve_lattice(g, nmax, lat.kind, tol=1e-6).values)))
    zeroP = np.zeros((K, K))

    def residual_fn(gm):
        """Residual, its max norm, and the pieces the Jacobian reuses."""
        f = sym(np.where(mask, 1.0 / gm, 0.0))
        c4 = Cross4(f, lat, workers) if screened else None
        P = 0.25 * c4() if screened else zeroP
        P[2 * nmax, 2 * nmax] = 0.0
        W = _weight(P, nmax)
        kern = kernel_fft(lat, sym(W), workers=workers)
        rhs = gn4 + 0.5 * lattice_sum(f, lat, kernel=kern, symmetric=symmetric, workers=workers)
        r = np.where(mask, (gm - rhs) / gm, 0.0)
        return r, float(np.max(np.abs(r))), (f, c4, P, W, kern)

    def jacobian(v, _gam, state):
        f, c4, _, W, kern = state
        vf = sym(v) * f
        out = 0.5 * lattice_sum(vf, lat, kernel=kern, symmetric=symmetric, workers=workers)
        if screened:
            kd = kernel_fft(lat, sym(W * W * c4(vf)), workers=workers)
            out -= 0.25 * lattice_sum(f, lat, kernel=kd, symmetric=symmetric, workers=workers)
        return f * out

    res = damped_newton(
        residual_fn, gam, masked_newton_step(lat, sym, jacobian, restart, max_krylov),
        tol=tol, maxiter=maxiter, update=relative_update, admissible=lambda trial: bool(np.all(trial[mask] > 0)),
        name=f"solve_screened_lattice(g={g:g}, nmax={nmax}, lattice={lat.kind!r})", rescue=geometric_mean_step)
    P = res.state[2].copy()
    fields, _ = lattice_fields(res.x, lat)
    mx, my = difference_grid(nmax)
    P_axis = P[2 * nmax + 1:, 2 * nmax].copy()
    ms = np.arange(1, 2 * nmax + 1, dtype=float)
    for a in (P, P_axis):
        a.setflags(write=False)
    return ScreenedLatticeSolution(
        g=g, nmax=nmax, lattice=lat.kind, **fields, residual=res.residual, iterations=res.iterations,
        krylov_iterations=res.linear_iterations,
        message=f"converged: max relative residual {res.residual:.2e} <= {tol:g} after {res.iterations} Newton "
        f"steps, {res.linear_iterations} Jacobian products ({lat.kind} lattice, {lat.n_modes} modes, "
        f"{'screened' if screened else 'P = 0'})",
        elapsed=time.perf_counter() - t0,
        screened=bool(screened), P=P, mx=mx, my=my, P_axis=P_axis, screening_axis=P_axis / ms**4,
    )


def symmetrize_diff(a):
    """D4 average of a square array, bitwise invariant under the 8 symmetries.

    The order of the additions makes the result exactly even and exactly transpose-symmetric
    (so ``kernel_fft`` takes its real, three-FFT path); FFT round-off otherwise breaks it.
    """
    u = a + a[::-1, ::-1]
    v = u + u[::-1, :]
    return (v + v.T) / 8.0
