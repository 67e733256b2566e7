"""Markov-chain diagnostics of the sampler's statics: effective sample size, Monte Carlo standard
error and the rank-normalised split-R̂ (Vehtari, Gelman, Simpson, Carpenter and Bürkner 2021,
"Rank-normalization, folding, and localization: an improved R̂"), by ``arviz_stats``.

Why: the spread of R chain means has R − 1 degrees of freedom, so with a few chains the error
bars themselves are uncertain by tens of percent and χ² tests over shells fail. The bulk ESS
combines the autocorrelation within each chain with the spread across chains, so the MCSE
σ/√ESS uses every draw; R̂ compares the chains' halves and flags chains that have not mixed.

Inputs are series of shape (R, T, K): per chain (axis 0) and per trajectory or batch (axis 1)
the shell or class mean of |ξ_n|² (`validation.engine.sampler`: ``series``, and the class batch
means of ``ClassBatches``). Γ_stat = 1/(2⟨|ξ|²⟩) (eq:Gamma static) takes its error by the delta
method, σ_Γ = Γ σ_v / v.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RHAT_THRESHOLD", "MIN_DRAWS", "ChainDiagnostics", "diagnose", "gamma_static", "flag_message"]

#: chains whose largest split-R̂ exceeds this are flagged (the threshold of Vehtari et al. 2021)
RHAT_THRESHOLD = 1.01
#: fewer draws per chain than this give NaN diagnostics (two halves of two draws each)
MIN_DRAWS = 4
#: float64 values of a series processed at once (arviz's rank normalisation copies it a few times)
_CHUNK = 2_000_000


@dataclass(frozen=True)
class ChainDiagnostics:
    """Per column of a series: the mean over every draw, the bulk ESS (in draws), the MCSE of the
    mean and the rank-normalised split-R̂; NaN where there are too few draws or the column is
    constant."""

    mean: np.ndarray
    ess: np.ndarray
    mcse: np.ndarray
    rhat: np.ndarray


def diagnose(series: np.ndarray) -> ChainDiagnostics:
    """ESS, MCSE of the mean and split-R̂ of each column of series (R chains, T draws, K columns),
    the columns taken in chunks so that the work memory stays a few times a chunk's size."""
    series = np.asarray(series, float)
    R, T, K = series.shape
    mean = series.mean(axis=(0, 1)) if R * T else np.full(K, np.nan)
    ess, mcse, rhat = (np.full(K, np.nan) for _ in range(3))
    if T >= MIN_DRAWS:
        # arviz-stats imports scipy.signal (~2 s cold): only the sampler's statistics need it, so
        # `import validation` and every other command start without it
        from arviz_stats.base import array_stats  # noqa: PLC0415

        step = max(1, _CHUNK // max(1, R * T))
        with np.errstate(invalid="ignore", divide="ignore"):
            for a in range(0, K, step):
                x = series[:, :, a:a + step]
                ess[a:a + step] = array_stats.ess(x, chain_axis=0, draw_axis=1, method="bulk")
                mcse[a:a + step] = array_stats.mcse(x, chain_axis=0, draw_axis=1, method="mean")
                rhat[a:a + step] = array_stats.rhat(x, chain_axis=0, draw_axis=1, method="rank")
    bad = ~(np.isfinite(ess) & np.isfinite(mcse) & (mcse > 0))
    for arr in (ess, mcse, rhat):
        arr[bad] = np.nan
    rhat[~np.isfinite(rhat)] = np.nan  # an infinite R̂ (no within-chain spread) is "not assessed" too
    return ChainDiagnostics(mean, ess, mcse, rhat)


def gamma_static(variance: np.ndarray, variance_err: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Γ_stat, its standard error) = (1/(2v), Γ σ_v/v) by the delta method (eq:Gamma static);
    written as (σ_v/v)/(2v), not σ_v/(2v²): v² under/overflows first."""
    v = np.asarray(variance, float)
    return 1.0 / (2.0 * v), (np.asarray(variance_err, float) / v) / (2.0 * v)


def flag_message(rhat_max: float) -> str:
    """The warning line of a flagged run (largest split-R̂ over the shells above RHAT_THRESHOLD, or
    unknown)."""
    if not np.isfinite(rhat_max):
        return (f"warning: split-R̂ unknown (fewer than {MIN_DRAWS} measured trajectories per chain, or a "
                "constant series): the errors are not assessed")
    return (f"warning: split-R̂ = {rhat_max:.4g} > {RHAT_THRESHOLD} at some shell: the chains have not "
            "mixed, the errors are not to be trusted; run longer (--trajectories, --burn-in)")
