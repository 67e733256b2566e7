r"""Analysis of a solved Γ: the C n³ + A n⁴ fit, the crossover, the heuristic A, the regime.

* :func:`fit_cubic_quartic` — eq:static fit / eq:Gamma n final, Γ_n ≈ C n³ + A n⁴, by
  *relative* least squares (each point weighted by 1/Γ_n, so the n ~ 1 modes, where Γ is
  small, count as much as the n ~ n_max ones).
* :func:`fit_integers` — the same fit over every integer n = 1..N at a cost independent of N.
* :func:`crossover` — eq:crossover def, n_c = |C/A|; :func:`crossover_note` — whether a fit has a
  crossover on the lattice (A > 0, n_c <= n_max), in words.
* :func:`heuristic_A` — eq:A heuristic, A ≈ g − 3C/(4 n_max), and its n_c.
* :func:`regime` — the paper's thresholds: linear for g >= 1, nonlinear for g <= 2/n_max.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import check_g, check_nmax

__all__ = ["Fit", "fit_cubic_quartic", "fit_integers", "crossover", "crossover_note", "heuristic_A", "regime", "REGIMES", "EXACT_FIT_MAX"]

REGIMES = ("linear", "intermediate", "nonlinear")
#: ``fit_integers`` sums over every integer up to this N, and by Euler–Maclaurin beyond
EXACT_FIT_MAX = 10**5
#: below this n the Euler–Maclaurin path sums every integer exactly
_EM_START = 1000


@dataclass(frozen=True)
class Fit:
    """Γ_n ≈ C n³ + A n⁴ (eq:static fit) and its crossover n_c = |C/A| (eq:crossover def).

    ``rms_rel`` is the rms relative deviation of the fit from the data; ``n`` the fitted points
    (for ``fit_integers`` beyond ``EXACT_FIT_MAX``: the range, [1, N]).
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


def crossover_note(C, A, nmax=math.inf):
    """(n_c, text) of a fit Γ_n ≈ C n³ + A n⁴: n_c = |C/A| (eq:crossover def) only for A > 0, where
    the n⁴ term overtakes the n³ one; for A <= 0 there is none (n_c None; the fit's zero at |C/A| is
    no crossover).  The text says so, and says when n_c lies beyond a finite cut-off n_max."""
    if C is None or A is None:
        return None, "n_c = n/a"
    where = " on this lattice" if math.isfinite(nmax) else ""
    if not A > 0:
        return None, f"no crossover{where} (A {'<' if A < 0 else '='} 0)"
    n_c = crossover(C, A)
    if not math.isfinite(n_c):
        return None, "n_c = n/a"
    text = f"n_c = |C/A| = {n_c:.6g}"
    if n_c > nmax:
        text += f", beyond the lattice's cut-off n_max = {int(nmax)}"
    return n_c, text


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


def _integer_sum(f, N):
    """Σ_{n=1}^{N} f(n) for f smooth and slowly varying (relative scale n) beyond ``_EM_START``:
    the integers below ``_EM_START`` exactly, the rest by Euler–Maclaurin,
    Σ_{n=K}^{N} f = ∫_K^N f dn + (f(K) + f(N))/2 + (f′(N) − f′(K))/12 + O(f‴/720), the integral by
    16-point Gauss–Legendre on panels of width 1/4 in ln n and f′ by second-order differences."""
    K = _EM_START
    exact = float(np.sum(f(np.arange(1, K, dtype=float))))
    x, w = np.polynomial.legendre.leggauss(16)
    edges = np.linspace(math.log(K), math.log(N), max(1, int(math.ceil(4 * math.log(N / K)))) + 1)
    half = 0.5 * np.diff(edges)
    u = (edges[:-1] + half)[:, None] + half[:, None] * x[None, :]
    integral = float(np.sum(half[:, None] * w[None, :] * f(np.exp(u)) * np.exp(u)))
    fK, fN = f(np.array([K - 1.0, K, K + 1.0])), f(np.array([N - 2.0, N - 1.0, N]))
    dK, dN = 0.5 * (fK[2] - fK[0]), 0.5 * (3 * fN[2] - 4 * fN[1] + fN[0])  # f′ (second order; N is the last point)
    return exact + integral + 0.5 * (fK[1] + fN[2]) + (dN - dK) / 12


def fit_integers(gamma, N, exact_max=EXACT_FIT_MAX):
    r"""The relative least-squares fit Γ_n ≈ C n³ + A n⁴ (eq:static fit) over every integer
    n = 1..N, ``gamma`` a vectorised Γ(n).

    For N <= ``exact_max`` it is :func:`fit_cubic_quartic` on the N points.  Beyond, the cost is
    independent of N: the normal equations of the same least squares,
    [[Σ n⁶/Γ², Σ n⁷/Γ²], [Σ n⁷/Γ², Σ n⁸/Γ²]] (C, A) = (Σ n³/Γ, Σ n⁴/Γ), and Σ (relative deviation)²,
    are summed exactly below n = 1000 and by Euler–Maclaurin with Gauss–Legendre quadrature above
    (the summands are smooth in ln n): about 10⁴ evaluations of Γ.
    """
    N = int(N)
    if N <= exact_max:
        n = np.arange(1, N + 1, dtype=float)
        return fit_cubic_quartic(n, gamma(n))
    # the fit of Γ/c is (C/c, A/c); c, a power of 2 (so the scaling is exact), near Γ(N)/N⁴ keeps every
    # n^p/Γ² of the normal equations a normal float64 for any g
    c = 2.0 ** round(math.log2(float(gamma(np.array([float(N)]))[0]) / float(N) ** 4))
    gs = lambda n: gamma(n) / c
    S = {p: _integer_sum(lambda n, p=p: n**p / gs(n) ** 2, N) for p in (6, 7, 8)}
    T = {p: _integer_sum(lambda n, p=p: n**p / gs(n), N) for p in (3, 4)}
    C, A = np.linalg.solve([[S[6], S[7]], [S[7], S[8]]], [T[3], T[4]])
    rel2 = _integer_sum(lambda n: ((C * n**3 + A * n**4 - gs(n)) / gs(n)) ** 2, N)
    C, A = C * c, A * c
    return Fit(float(C), float(A), crossover(C, A), math.sqrt(max(rel2, 0.0) / N), np.array([1.0, float(N)]))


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
