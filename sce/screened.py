r"""The screened self-consistent theory (SCSA, issue 8) beside the SCE: one import for both forms.

    Γ_n  = g|n|⁴ + ½ Σ_{ℓ≠0,n} |n×ℓ|⁴ / (Γ_ℓ [|n−ℓ|⁴ + P(n−ℓ)]),
    P(m) = ¼ Σ_{a≠0,m} |a×m|⁴ / (Γ_a Γ_{m−a}),

on the lattice (``solve_screened_lattice``, module ``sce.screened_lattice``) and in the continuum
with the cut-off disk (``solve_screened_continuous``, module ``sce.screened_continuous``).  With
P ≡ 0 they are eq:disc integ eq and eq:cont integ eq.

For the CLI's ``--theory both``: ``scsa_predictions(g, nmax, lattice)`` returns, per axis mode
(n, 0), n = 1..n_max, the continuum Γ(n), the lattice Γ_(n,0) and the lattice shell harmonic mean.
"""
from __future__ import annotations

import math

import numpy as np

from .screened_continuous import ETA_SCSA, ScreenedContinuousSolution, solve_screened_continuous
from .screened_lattice import ScreenedLatticeSolution, solve_screened_lattice

__all__ = [
    "ETA_SCSA",
    "ScreenedContinuousSolution",
    "ScreenedLatticeSolution",
    "solve_screened_continuous",
    "solve_screened_lattice",
    "scsa_predictions",
]


def scsa_predictions(g, nmax, lattice="box", continuous=True):
    """SCSA values for n = 1..n_max: dict with ``n``, ``gamma_scsa_continuous`` (NaN if
    ``continuous=False``), ``gamma_scsa_discrete_axis`` (Γ_(n,0)), ``gamma_scsa_discrete_shell``
    (harmonic mean over round(|n|) = n), and the two solution objects."""
    lat = solve_screened_lattice(g, nmax, lattice)
    n = np.arange(1, lat.nmax + 1, dtype=float)
    if continuous:
        cont = solve_screened_continuous(g, float(lat.nmax), n_range=(1.0, math.sqrt(2) * lat.nmax))
        gc = np.asarray(cont.gamma(n), float)
    else:
        cont, gc = None, np.full(n.shape, np.nan)
    return {
        "n": n,
        "gamma_scsa_continuous": gc,
        "gamma_scsa_discrete_axis": np.asarray(lat.axis, float),
        "gamma_scsa_discrete_shell": np.asarray(lat.shell, float),
        "lattice_solution": lat,
        "continuous_solution": cont,
    }
