"""The discrete SCE rates Γ_n on the simulated lattice (eq:disc integ eq), in the simulator's layout.

    Γ_n = g|n|⁴ + ½ Σ_{ℓ≠0,n} |n×ℓ|⁴ / (Γ_ℓ |n−ℓ|⁴),   ℓ over |ℓ_i| <= n_max,

solved by the package's lattice solver (:func:`sce.lattice.solve_lattice`, box lattice) and
mapped to the compact rfft layout of :mod:`validation.lattice`.  Used as the linear operator
of the ETD step, for the initial variance 1/(2Γ_n) and for the HMC masses.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from sce.lattice import solve_lattice


@lru_cache(maxsize=32)
def _solve(g: float, nmax: int) -> np.ndarray:
    gam = solve_lattice(g, nmax, "box").gamma.copy()
    gam[nmax, nmax] = np.inf  # the zero mode decouples (eq: zeroth mode equ)
    return gam


def gamma_full_plane(g: float, nmax: int) -> np.ndarray:
    """Γ on the full (2n_max+1)² plane, index [n_x + n_max, n_y + n_max]; inf at n = 0."""
    return _solve(float(g), int(nmax)).copy()


def gamma_compact(g: float, nmax: int) -> np.ndarray:
    """Γ_n in the compact rfft layout of validation.lattice (0 at n = 0)."""
    full = gamma_full_plane(g, nmax)
    n = nmax
    rows = np.r_[0:n + 1, -n:0] + n
    out = full[rows][:, n:].copy()
    out[0, 0] = 0.0
    return out
