r"""The screened self-consistent theory (SCSA) in the continuum: the equations, the pieces both
solvers share, and the solution type (the solvers: ``sce.screened_continuum_inf`` for n_max = ∞,
``sce.screened_continuum_finite`` with a cut-off; the entry point is
``sce.screened.solve_screened_continuous``).

In discrete-frequency units (q -> n), the continuum form of the screened lattice equations
(``sce.screened_lattice``) is

    Γ(q) = g q⁴ + ½ ∫_{|k|<=n_max} d²k |q×k|⁴ / (Γ(k) [|q−k|⁴ + P(|q−k|)]),
    P(p) = ¼ ∫_{|k|<=n_max, |p−k|<=n_max} d²k |k×p|⁴ / (Γ(k) Γ(|p−k|)).

The cut-off of P follows the lattice, where both a and m − a are lattice modes; so P(p) = 0 for
p >= 2 n_max.  With P ≡ 0 the angular integral eq:angular integral turns the first line into
eq:cont integ eq (3π/8 form).  Scaling: both screened terms scale like the bare ones
(P(n_max x) = n_max⁴ Π(x) like |m|⁴), so with a cut-off Γ(n) = n_max³ G(n/n_max; γ = g n_max),
and without one Γ(n) = g⁻³ G̃(g n).  For g = 0, n_max = ∞ there is no solution: Γ ~ n³ in the UV
makes the bubble diverge logarithmically (∫ dk/k), so g > 0 is required there.

Both solvers take y = Γ/x³ (x the scaled frequency) as unknowns and split each 2-D integral by a
smooth partition of unity into a part in polar coordinates around k = 0 and a part in polar
coordinates around m = q − k = 0 (the two points where the integrand is not smooth), with weights
χ = μ^s(1+μ^s)/(κ^s + μ^s(1+μ^s)) and 1 − χ (κ = k/q, μ = m/q; μ^s/(κ^s + μ^s) for P, whose
symmetric form (k <-> m) lets one polar part be doubled): each part then has a smooth integrand
in its own coordinates.  ``benchmarks/scsa_continuum_accuracy.py`` measures both solvers against
nested quadrature of the equations on the solvers' own interpolants and prints the errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import expit

from .checks import check_g, check_nmax, check_no_cutoff_scale, check_scale
from .solution import Solution

__all__ = ["ETA_SCSA", "ScreenedContinuousSolution", "check_screened_problem"]

#: The SCSA exponent for D = 2, d_c = 1 (Le Doussal & Radzihovsky 1992): 4/(1+√15).
ETA_SCSA = 4.0 / (1.0 + math.sqrt(15.0))


def check_screened_problem(g, nmax):
    """g and n_max (a float) by the rules of ``sce.checks``; ValueError also for g = 0 with
    n_max = ∞, which has no screened solution."""
    g = check_g(g)
    nmax = float(check_nmax(nmax))
    if math.isfinite(nmax):
        check_scale(g, nmax)
    else:
        check_no_cutoff_scale(g)
    if math.isinf(nmax) and g == 0:
        raise ValueError("g = 0 with nmax = inf has no screened solution (the bubble diverges "
                         "logarithmically in the UV); give g > 0 or a finite nmax")
    return g, nmax


def _chi_m(kappa, mu, s):
    """Partition weight of the part around m = 0 (the k-polar part gets 1 − this).

    χ_M = κ^s / (κ^s + μ^s (1 + μ^s)): → 1 as μ → 0, → 0 as κ → 0, ~μ^{−s} for μ → ∞.
    Evaluated in logarithms (κ, μ span hundreds of e-folds)."""
    lk = np.log(kappa)
    lm = np.log(mu)
    z = s * (lm - lk) + np.logaddexp(0.0, s * lm)
    return expit(-z)


def _chi_p(kappa, mu, s):
    """Bubble partition μ^s/(κ^s + μ^s) (k-polar part; doubled by the k <-> m symmetry)."""
    return expit(s * (np.log(mu) - np.log(kappa)))



@dataclass(frozen=True)
class ScreenedContinuousSolution(Solution):
    r"""Continuum SCSA solution (module docstring); ``sce.solution`` states the contract.

    Attributes
    ----------
    g, nmax : the problem (nmax may be ``math.inf``).
    n, values : grid nodes (in n; ``grid``) and Γ there; ``bubble_values`` P(n) at the same nodes.
    n_valid : (lo, hi) range of n where ``gamma`` is reported (away from the grid ends).
    residual : max relative residual of the discrete equations over the valid range.
    iterations, message, elapsed.
    h, interp_order : grid spacing (in ln n for n_max = ∞, in the logit coordinate s with a
        cut-off) and Lagrange interpolation order (for convergence studies).
    screened : False if P ≡ 0 was imposed.

    Methods (each subclass interpolates its own grid): ``gamma(n)``, ``structure_factor(n)``,
    ``bubble(n)``, ``local_exponent(n)`` on ``n_valid``; ``gamma_full(n)``, ``bubble_full(n)``
    on the whole grid (for quadrature checks of the equations).
    """

    g: float
    nmax: float
    n: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    bubble_values: np.ndarray = field(repr=False)
    n_valid: tuple
    residual: float
    iterations: int
    message: str
    elapsed: float
    h: float
    interp_order: int
    screened: bool

    @property
    def grid(self):
        """The nodes n of ``values``."""
        return self.n

    def bubble_full(self, n):
        """P(n) on the whole grid (0 at n >= 2 n_max with a cut-off), P ∝ n⁴·const below it."""
        n_arr = np.asarray(n, float)
        qv = self.bubble_values / self.n**4
        out = np.zeros_like(n_arr)
        lo = n_arr < self.n[0]
        out[lo] = n_arr[lo] ** 4 * qv[0]
        mid = (~lo) & (n_arr < 2 * self.nmax)
        if np.any(mid):
            m = n_arr[mid]
            out[mid] = m**4 * self._bubble_ratio(m)
        return out if out.ndim else float(out)

    @staticmethod
    def _check_range(n, lo, hi):
        if np.any(~(n > 0)) or np.any(~np.isfinite(n)):
            raise ValueError("n must be positive and finite")
        if np.any(n < lo * (1 - 1e-12)) or np.any(n > hi * (1 + 1e-12)):
            raise ValueError(f"n outside the solved range [{lo:.3g}, {hi:.3g}] (pass n_range to the solver)")
