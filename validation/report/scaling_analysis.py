"""The numbers of the scaling study (``validation.report.scaling``): the local exponent, the
delete-one-chain jackknife, the η fit, the theories' shell values, and one (g, n_max) point.

See ``validation.report.scaling`` for the estimators' definitions.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from sce import theories as _registry
from sce.errors import ConvergenceError

from ..bridge import _source_hash, harmonic_means
from ..engine.lattice import CompactLattice
from ..engine.runner import CorruptFileError, load_arrays, save_arrays
from . import cache as RR

__all__ = ["ETA_SCSA", "THEORY_ETA", "PUBLISHED_ETA", "FIT_N_LO", "local_exponent", "jackknife", "fit_range",
           "eta_estimate", "theory_shells", "Point", "analyse_point"]

#: η of the SCSA, 4/(1 + √15) (Le Doussal & Radzihovsky 1992)
ETA_SCSA = 4.0 / (1.0 + math.sqrt(15.0))
#: the theories' own η (``sce.theories.Theory.exponent_eta``) by label, as registered at import: the
#: SCE's local exponent tends to 3, the SCSA's to 4 − η_SCSA. `Point.eta` reads the registry itself.
THEORY_ETA = {t.label: t.exponent_eta for t in _registry.THEORIES.values()}
#: published η of this model (2-D sheet, one out-of-plane component, phonons integrated out):
#: (method, value, error or None, reference)
PUBLISHED_ETA = (
    ("SCSA", ETA_SCSA, None, "Le Doussal & Radzihovsky, Phys. Rev. Lett. 69, 1209 (1992)"),
    ("second-order SCSA", 0.789, None, "Gazit, Phys. Rev. E 80, 041117 (2009)"),
    ("non-perturbative RG", 0.849, None, "Kownacki & Mouhanna, Phys. Rev. E 79, 040101 (2009)"),
    ("three-loop ε-expansion", 0.8872, None, "Metayer, Mouhanna & Teber, Phys. Rev. E 105, L012603 (2022)"),
    ("Fourier Monte Carlo", 0.795, 0.010, "Tröster, Phys. Rev. B 87, 104112 (2013)"),
    ("atomistic Monte Carlo, graphene", 0.85, None, "Los, Katsnelson, Yazyev, Zakharchenko & Fasolino, "
                                                    "Phys. Rev. B 80, 121405 (2009)"),
)
#: the smallest shell of the η fit (shells 1, 2 are dominated by the lattice's discreteness)
FIT_N_LO = 3


# ------------------------------------------------------------------------------------------
def local_exponent(gamma) -> np.ndarray:
    """x_n = ln(Γ_{n+1}/Γ_{n−1}) / ln((n+1)/(n−1)) for n = 2..K−1 of shell values Γ_1..Γ_K along the
    last axis (shape (..., K−2))."""
    gamma = np.asarray(gamma, float)
    n = np.arange(1, gamma.shape[-1] + 1, dtype=float)
    return np.log(gamma[..., 2:] / gamma[..., :-2]) / np.log(n[2:] / n[:-2])


def jackknife(chain_shell_variance, fn):
    """(fn(Γ), its delete-one-chain jackknife standard error) for Γ = 1/(2 mean over chains of
    the shell variances) (R, K); fn maps Γ along the last axis."""
    V = np.asarray(chain_shell_variance, float)
    R = V.shape[0]
    full = np.asarray(fn(1.0 / (2.0 * V.mean(0))), float)
    if R < 2:
        return full, np.full_like(full, np.nan)
    loo = (V.sum(0)[None] - V) / (R - 1)
    parts = np.asarray(fn(1.0 / (2.0 * loo)), float)
    return full, np.sqrt((R - 1) / R * ((parts - parts.mean(0)) ** 2).sum(0))


def fit_range(nmax, wide=False) -> tuple[int, int]:
    """The shells of the η fit: FIT_N_LO <= n <= max(FIT_N_LO + 1, n_max // 4), away from the
    cut-off, whose distortion of the exponent grows toward n_max; ``wide``: up to n_max // 2 (the
    check that a theory-referenced estimate does not depend on the cut-off's shells)."""
    return FIT_N_LO, min(int(nmax), max(FIT_N_LO + 1, int(nmax) // (2 if wide else 4)))


def _slope(lnn, y, w):
    """Weighted least-squares slope of y (..., K) on lnn (K) with weights w (K)."""
    xm = (w * lnn).sum() / w.sum()
    ym = (y * w).sum(-1, keepdims=True) / w.sum()
    return ((w * (lnn - xm)) * (y - ym)).sum(-1) / (w * (lnn - xm) ** 2).sum()


def eta_estimate(chain_shell_variance, gamma_err, reference, eta_ref, n_lo, n_hi):
    """(η, error): η_ref − slope of ln(Γ_n/reference_n) on ln n over shells n_lo..n_hi, weights
    (Γ_n/σ_n)² from the sampler's errors, jackknife error across chains (module docstring)."""
    sl = slice(n_lo - 1, n_hi)
    n = np.arange(1, len(reference) + 1, dtype=float)[sl]
    ref = np.asarray(reference, float)[sl]
    V = np.asarray(chain_shell_variance, float)
    w = (V.mean(0)[sl] * 2.0 * np.asarray(gamma_err, float)[sl]) ** -2.0   # 1/σ² of ln Γ
    return jackknife(V, lambda G: eta_ref - _slope(np.log(n), np.log(G[..., sl] / ref), w))


# ------------------------------------------------------------------------------------------
@dataclass
class Point:
    """One (g, n_max) of the study: the run's result (None if not finished) and the theories'
    shell values {label: Γ_1..Γ_nmax} (`theory_shells`)."""

    g: float
    nmax: int
    run: RR.Run
    res: object = None
    meta: dict | None = None
    theory: dict | None = None
    failed: str = ""   # why the run failed ("" if it did not)

    @property
    def done(self) -> bool:
        return self.res is not None

    def gamma(self):
        return np.asarray(self.res.shell_gamma_static, float), np.asarray(self.res.shell_gamma_static_err, float)

    def ratio(self, name):
        """sim/theory per shell with the sampler's standard error."""
        G, E = self.gamma()
        t = self.theory[name]
        return G / t, E / t

    def shell1_error(self, name):
        """theory/sim − 1 at shell 1, with its error."""
        G, E = self.gamma()
        t = self.theory[name][0]
        return t / G[0] - 1.0, t * E[0] / G[0] ** 2

    def exponent(self):
        return jackknife(self.res.chain_shell_variance, local_exponent)

    def eta(self, ref, wide=False):
        """η estimate with reference "raw" (Γ_ref = n⁴) or a theory's label, e.g. "SCE" or "SCSA"
        (module docstring), over `fit_range` (nmax, wide)."""
        n_lo, n_hi = fit_range(self.nmax, wide)
        if ref == "raw":
            reference, eta_ref = np.arange(1, self.nmax + 1, dtype=float) ** 4, 0.0
        else:
            reference, eta_ref = self.theory[ref], _registry.get(ref).exponent_eta
        return eta_estimate(self.res.chain_shell_variance, self.res.shell_gamma_static_err, reference, eta_ref,
                            n_lo, n_hi)


def _lattice_solution(theory, g, nmax):
    """A theory's solution on the box; if its Newton solve stalls just above the default max relative
    residual 1e-12 (the SCSA's does at g = 0.001, n_max = 128), the solve to 1e-10, still far below
    any statistical error of the study."""
    try:
        return theory.solve_lattice(g, nmax, "box")
    except ConvergenceError:
        return theory.solve_lattice(g, nmax, "box", tol=1e-10)


def theory_shells(g, nmax, cache_dir) -> dict:
    """{label: Γ_1..Γ_nmax} for every theory registered in `sce.theories.THEORIES`: each lattice
    solution's harmonic mean over the sampler's shells (``validation.bridge.harmonic_means``),
    cached in cache_dir by g, n_max and the solvers' source hash (a file lacking a registered
    theory is solved again)."""
    path = os.path.join(cache_dir, f"theory_scaling_{_source_hash()}_{float(g)!r}_{int(nmax)}.npz")
    labels = _registry.labels()
    try:
        z = load_arrays(path)
        return {nm: z[nm] for nm in labels}
    except (OSError, CorruptFileError, KeyError):
        pass
    lat = CompactLattice(int(nmax))
    out = {t.label: harmonic_means(lat.from_full_plane(_lattice_solution(t, g, nmax).values), int(nmax))[0]
           for t in _registry.THEORIES.values()}
    os.makedirs(cache_dir, exist_ok=True)
    save_arrays(path, out)
    return out


def analyse_point(p: Point, cache_dir) -> Point:
    """Attach the theories' shell values (solved once, cached in cache_dir)."""
    p.theory = theory_shells(p.g, p.nmax, cache_dir)
    return p
