r"""The screened self-consistent theory (SCSA, issue 8) on the lattice.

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
from scipy.sparse.linalg import LinearOperator, gmres

from .errors import ConvergenceError, check_g
from .lattice import ModeAccess
from .kernel import Cross4, difference_grid, get_lattice, kernel_fft, lattice_sum, shell_stats

__all__ = [
    "ScreenedLatticeSolution",
    "solve_screened_lattice",
    "bubble_lattice",
    "residual_screened_lattice",
]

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
class ScreenedLatticeSolution(ModeAccess):
    r"""Solution of the screened lattice equations (module docstring; P ≡ 0 gives eq:disc integ eq).

    Attributes
    ----------
    g, nmax, lattice, screened : the problem (``screened=False``: P ≡ 0, the bare SCE).
    gamma : (2n_max+1, 2n_max+1) array, Γ at mode (nx[i,j], ny[i,j]); NaN off the lattice and at 0.
    nx, ny : integer mode coordinates (``indexing="ij"``: gamma[n_x+n_max, n_y+n_max]).
    axis : Γ_(n,0), n = 1..n_max.
    shell_k, shell, shell_count, anisotropy : shells k = 1..n_max (round(|n|) = k over the full
        plane); ``shell`` is the harmonic mean of Γ over the shell (what a simulation's
        shell-averaged structure factor measures), ``anisotropy`` max/min of Γ on the shell.
    P : (4n_max+1, 4n_max+1) bubble P(m) on the difference grid (index [m_x+2n_max, m_y+2n_max]).
    mx, my : integer coordinates of ``P``.
    P_axis : P at (m,0), m = 1..2n_max.  ``screening_axis``: P/|m|⁴ there.
    residual : max relative residual; iterations (Newton), krylov_iterations, converged, message,
    elapsed (s).
    """

    g: float
    nmax: int
    lattice: str
    screened: bool
    gamma: np.ndarray = field(repr=False)
    nx: np.ndarray = field(repr=False)
    ny: np.ndarray = field(repr=False)
    axis: np.ndarray = field(repr=False)
    shell_k: np.ndarray = field(repr=False)
    shell: np.ndarray = field(repr=False)
    shell_count: np.ndarray = field(repr=False)
    anisotropy: np.ndarray = field(repr=False)
    P: np.ndarray = field(repr=False)
    mx: np.ndarray = field(repr=False)
    my: np.ndarray = field(repr=False)
    P_axis: np.ndarray = field(repr=False)
    screening_axis: np.ndarray = field(repr=False)
    residual: float
    iterations: int
    krylov_iterations: int
    converged: bool
    message: str
    elapsed: float

    def bubble_at(self, mx, my):
        """P(m) at integer m with |m_x|, |m_y| <= 2 n_max."""
        mx = np.asarray(mx).astype(int)
        my = np.asarray(my).astype(int)
        if np.any(np.abs(mx) > 2 * self.nmax) or np.any(np.abs(my) > 2 * self.nmax):
            raise ValueError(f"m outside |m_x|, |m_y| <= {2 * self.nmax}")
        out = self.P[mx + 2 * self.nmax, my + 2 * self.nmax]
        return out if np.ndim(out) else float(out)

    def shell_stats(self, kmax=None):
        """Per-shell k, count, shell (harmonic mean), anisotropy for k = 1..kmax (default n_max)."""
        return shell_stats(self.gamma, get_lattice(self.nmax, self.lattice), kmax)


def solve_screened_lattice(
    g,
    nmax,
    lattice="box",
    tol=1e-12,
    *,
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
    tol : required max relative residual (default 1e-12); missing it raises ConvergenceError.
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
    K = 4 * nmax + 1
    if gamma0 is None:
        from .lattice import solve_lattice

        gam = np.array(solve_lattice(g, nmax, lat.kind, tol=1e-6).gamma)
    else:
        gam = np.array(gamma0, dtype=float)
        if gam.shape != lat.shape:
            raise ValueError(f"gamma0 must have shape {lat.shape}, got {gam.shape}")
        if np.any(~(gam[mask] > 0)):
            raise ValueError("gamma0 must be positive on the lattice")
    sym = symmetrize_diff if symmetric else (lambda a: a)
    gam = sym(np.where(mask, gam, 1.0))
    zeroP = np.zeros((K, K))

    def state(gm):
        """Residual and the pieces the Jacobian reuses."""
        f = sym(np.where(mask, 1.0 / gm, 0.0))
        c4 = Cross4(f, lat, workers) if screened else None
        P = 0.25 * c4() if screened else zeroP
        P[2 * nmax, 2 * nmax] = 0.0
        W = _weight(P, nmax)
        kern = kernel_fft(lat, sym(W), workers=workers)
        rhs = gn4 + 0.5 * lattice_sum(f, lat, kernel=kern, symmetric=symmetric, workers=workers)
        r = np.where(mask, (gm - rhs) / gm, 0.0)
        return r, (f, c4, P, W, kern)

    sel = np.flatnonzero(mask)
    N = sel.size
    r, st = state(gam)
    res = float(np.max(np.abs(r)))
    it = nkry = 0
    msg = ""
    while res > tol and it < maxiter:
        it += 1
        f, c4, P, W, kern = st
        W2 = W * W

        def matvec(v, f=f, c4=c4, W2=W2, kern=kern):
            vf = np.zeros(lat.shape)
            vf.ravel()[sel] = np.ravel(v)
            vf = sym(vf) * f
            out = 0.5 * lattice_sum(vf, lat, kernel=kern, symmetric=symmetric, workers=workers)
            if screened:
                dW = sym(W2 * c4(vf))
                kd = kernel_fft(lat, dW, workers=workers)
                out -= 0.25 * lattice_sum(f, lat, kernel=kd, symmetric=symmetric, workers=workers)
            return np.ravel(v) + (f * out).ravel()[sel]

        counter = [0]

        def cb(_):
            counter[0] += 1

        A = LinearOperator((N, N), matvec=matvec, dtype=float)
        b = -r.ravel()[sel]
        eta = min(0.1, max(0.2 * tol / res, 0.1 * res))
        v, _info = gmres(A, b, rtol=eta, atol=0.0, restart=min(restart, N),
                         maxiter=max(1, max_krylov // restart), callback=cb, callback_type="pr_norm")
        nkry += counter[0]
        dv = np.zeros(lat.shape)
        dv.ravel()[sel] = v
        dv = sym(dv)
        step = 1.0
        ok = False
        while step >= 1e-3:
            trial = gam * (1.0 + step * dv)
            if np.all(trial[mask] > 0):
                rt, stt = state(trial)
                rest = float(np.max(np.abs(rt)))
                if rest < res:
                    ok = True
                    break
            step *= 0.5
        if not ok:
            msg = "line search failed"
            break
        gam, r, res, st = trial, rt, rest, stt
    if res > tol:
        raise ConvergenceError(
            f"solve_screened_lattice(g={g:g}, nmax={nmax}, lattice={lat.kind!r}) missed tol={tol:g}"
            + (f": {msg}" if msg else ""), residual=res, iterations=it)
    P = st[2].copy()
    gamma = np.where(mask, gam, np.nan)
    sst = shell_stats(gamma, lat)
    mx, my = difference_grid(nmax)
    P_axis = P[2 * nmax + 1:, 2 * nmax].copy()
    ms = np.arange(1, 2 * nmax + 1, dtype=float)
    for a in (gamma, P, P_axis):
        a.setflags(write=False)
    return ScreenedLatticeSolution(
        g=g, nmax=nmax, lattice=lat.kind, screened=bool(screened), gamma=gamma, nx=lat.nx, ny=lat.ny,
        axis=gamma[nmax + 1:, nmax].copy(), shell_k=sst["k"], shell=sst["shell"], shell_count=sst["count"],
        anisotropy=sst["anisotropy"], P=P, mx=mx, my=my, P_axis=P_axis, screening_axis=P_axis / ms**4,
        residual=res, iterations=it, krylov_iterations=nkry, converged=True,
        message=f"converged: max relative residual {res:.2e} <= {tol:g} after {it} Newton steps, {nkry} "
        f"Jacobian products ({lat.kind} lattice, {lat.n_modes} modes, {'screened' if screened else 'P = 0'})",
        elapsed=time.perf_counter() - t0,
    )


def symmetrize_diff(a):
    """D4 average of a square array, bitwise invariant under the 8 symmetries.

    The order of the additions makes the result exactly even and exactly transpose-symmetric
    (so ``kernel_fft`` takes its real, three-FFT path); FFT round-off otherwise breaks it.
    """
    u = a + a[::-1, ::-1]
    v = u + u[::-1, :]
    return (v + v.T) / 8.0
