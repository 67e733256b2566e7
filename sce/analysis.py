r"""Analysis of a solved Γ: the C n³ + A n⁴ fit, the crossover, the heuristic A, the regime.

* :func:`fit_cubic_quartic` — eq:static fit / eq:Gamma n final, Γ_n ≈ C n³ + A n⁴, by
  *relative* least squares (each point weighted by 1/Γ_n, so the n ~ 1 modes, where Γ is
  small, count as much as the n ~ n_max ones).
* :func:`crossover` — eq:crossover def, n_c = |C/A|.
* :func:`heuristic_A` — eq:A heuristic, A ≈ g − 3C/(4 n_max), and its n_c.
* :func:`regime` — the paper's thresholds: linear for g >= 1, nonlinear for g <= 2/n_max.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import check_g, check_nmax

__all__ = ["Fit", "fit_cubic_quartic", "crossover", "heuristic_A", "regime", "REGIMES"]

REGIMES = ("linear", "intermediate", "nonlinear")


@dataclass(frozen=True)
class Fit:
    """Γ_n ≈ C n³ + A n⁴ (eq:static fit) and its crossover n_c = |C/A| (eq:crossover def).

    ``rms_rel`` is the rms relative deviation of the fit from the data; ``n`` the fitted points.
    """

    C: float
    A: float
    n_c: float
    rms_rel: float
    n: np.ndarray

    def __call__(self, n):
        n = np.asarray(n, dtype=float)
        return self.C * n**3 + self.A * n**4

    def as_dict(self):
        return {"C": self.C, "A": self.A, "n_c": self.n_c}


def crossover(C, A):
    """n_c = |C/A| (eq:crossover def); ``inf`` when A = 0."""
    return math.inf if A == 0 else abs(C / A)


def fit_cubic_quartic(n, gamma, sigma=None):
    r"""Fit Γ_n = C n³ + A n⁴ by relative (weighted) linear least squares.

    Minimises Σ [(C n³ + A n⁴ − Γ_n)/s_n]² with s_n = ``sigma`` if given (e.g. the standard
    errors of simulated Γ), else s_n = Γ_n (relative least squares).

    Raises ValueError for fewer than two points, non-positive n, or non-finite data.
    """
    n = np.asarray(n, dtype=float).ravel()
    gamma = np.asarray(gamma, dtype=float).ravel()
    if n.shape != gamma.shape:
        raise ValueError("n and gamma must have the same length")
    if n.size < 2:
        raise ValueError("the C n^3 + A n^4 fit needs at least two points")
    if np.any(~np.isfinite(n)) or np.any(n <= 0) or np.any(~np.isfinite(gamma)):
        raise ValueError("fit data must be finite with n > 0")
    s = gamma if sigma is None else np.asarray(sigma, dtype=float).ravel()
    if np.any(~(s > 0)):
        raise ValueError("weights (sigma, or gamma for relative least squares) must be positive")
    M = np.stack([n**3, n**4], axis=1) / s[:, None]
    (C, A), *_ = np.linalg.lstsq(M, gamma / s, rcond=None)
    rel = (C * n**3 + A * n**4 - gamma) / gamma
    return Fit(float(C), float(A), crossover(C, A), float(np.sqrt(np.mean(rel**2))), n)


def heuristic_A(g, nmax, C):
    """eq:A heuristic: A ≈ g − 3C/(4 n_max), from Γ'(n_max) = 4 g n_max³; returns (A, n_c)."""
    A = g - (0.0 if math.isinf(nmax) else 3 * C / (4 * nmax))
    return float(A), crossover(C, A)


def regime(g, nmax):
    """The paper's classes: ``"linear"`` for g >= 1, ``"nonlinear"`` for g <= 2/n_max, else
    ``"intermediate"``.

    When both hold (only possible for n_max <= 2) the linear class wins: g >= 1 is the
    condition for the perturbation theory of sec:linear theory (small parameter 1/g²),
    which does not involve n_max.
    """
    g = check_g(g)
    nmax = float(check_nmax(nmax))
    if g >= 1:
        return "linear"
    if g <= 2 / nmax:
        return "nonlinear"
    return "intermediate"
