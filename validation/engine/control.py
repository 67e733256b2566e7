"""A control variate for the dynamics of one |n|² class: an exactly solvable companion driven by
the same noise.

The slowest modes need the most realizations (their C(t) decays in ~1/Γ_1 while the step resolves
the fastest rate). For the modes of one class K (entries ``idx`` of the compact layout) the run
also advances the discrete Ornstein–Uhlenbeck process

    y_{k+1} = a y_k + s w_k,   a = e^{-Γ_c dt},   y_0 = ξ_0 (the field's own initial values),

where s w_k is exactly the noise increment the integrator adds to those modes at step k (its
``noise_amplitude`` times the unit noise) and Γ_c the companion's rate. Its second moments given
y_0 are exact:

    E[y_{k+m} y*_k | y_0] = a^m (v + a^{2k} (|y_0|² − v)),   v = s² / (1 − a²).

Both ξ and y are recorded at the series steps k_j = burn + j e (j = 0 .. N − 1), and per
realization the lag-m pair sums P_ξ(m) = Σ_j Re ξ_{j+m} ξ*_j, P_y(m) (the same for y) and
E_y(m) = E[P_y(m) | y_0] (closed form, `expected_pair_sums`) give the estimate

    C(m) = Σ_r (P_ξ − P_y + E_y)_r / (R (N − m)),

unbiased for any Γ_c (E[P_y − E_y] = 0 exactly: the noise is independent of y_0), with a variance
that is small when ξ and y stay close, i.e. where the class is nearly linear with rate Γ_c. At
g = 0.1, n_max = 20, |n|² = 1 with Γ_c the SCSA rate, corr(ξ, y) = 0.994 and the variance of
C(0.7/Γ) across realizations falls 25-fold. The normalised ρ(m) = C(m)/C(0), Γ_stat = 1/(2 C(0))
and Γ_dyn (the fit of ln ρ, `validation.engine.measure.fit_gamma`) carry jackknife errors over
realizations; the plain estimate ΣP_ξ/(R(N − m)) from the same series is kept beside it
(docs/numerics.md, "Control variate for the slowest modes").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .measure import jackknife, fit_gamma

#: most series samples per realization (memory: 2 series x entries x 16 bytes each)
MAX_SERIES = 2_000_000
#: default series spacing: about this many samples per 1/Γ_c
SAMPLES_PER_DECAY = 32


def class_entries(lattice, K: int):
    """(flat indices into the compact layout, weights summing to 1) of the entries of class |n|² = K,
    weighted as the class averages are (the full-plane weights of ``lattice.class_matrix``)."""
    j = np.flatnonzero(np.asarray(lattice.classes) == K)
    if j.size == 0 or K <= 0:
        raise ValueError(f"|n|^2 = {K} is not a class of the lattice with n_max = {lattice.nmax}")
    row = np.asarray(lattice.class_matrix[j[0]], float).ravel()
    idx = np.flatnonzero(row)
    return idx, row[idx] / row[idx].sum()


def companion_constants(rate: float, amplitude: np.ndarray, dt: float):
    """(a, v) of the companion: a = e^{-Γ_c dt}, v = s²/(1 − a²) its stationary variance per entry."""
    a = float(np.exp(-rate * dt))
    return a, np.asarray(amplitude, float) ** 2 / -np.expm1(-2.0 * rate * dt)


def pair_sums(x, L: int) -> np.ndarray:
    """P(m) = Σ_j Re x_{j+m} x*_j for m = 0 .. L along axis 1 of x (B, N, M), by FFT (zero-padded,
    so no wrap-around): shape (B, L+1, M)."""
    N = x.shape[1]
    nf = 1 << int(np.ceil(np.log2(max(2 * N - 1, 2))))
    X = np.fft.fft(x, n=nf, axis=1)
    return np.fft.ifft(X * np.conj(X), axis=1).real[:, :L + 1]


def expected_pair_sums(y0sq, x: float, v, every: int, burn: int, N: int, L: int) -> np.ndarray:
    """E[P_y(m) | y_0] for m = 0 .. L (module docstring), x = Γ_c dt (a = e^{-x}; in logs, so that
    a = 0 in float64 is exact too): with A = a^every,
    A^m [(N − m) v + (|y_0|² − v) a^{2 burn} Σ_{j < N−m} A^{2j}]. y0sq (B, M), v (M,): (B, L+1, M)."""
    m = np.arange(L + 1, dtype=float)
    lnA = -every * float(x)
    n = N - m
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        geo = np.where(lnA < 0, np.expm1(2.0 * n * lnA) / np.expm1(2.0 * lnA), n)  # Σ_{j<n} A^{2j}
    Am = np.exp(m * lnA)
    d = (np.asarray(y0sq, float) - v)[:, None, :]
    return Am[None, :, None] * (n[None, :, None] * v + d * np.exp(-2.0 * burn * float(x)) * geo[None, :, None])


def finalize(state: dict, weights, x: float, v, every: int, burn: int, L: int) -> dict:
    """Per-realization class-weighted (B, L+1) arrays P_ξ, P_y, E_y and the pair counts N − m of
    a chunk's recorded series (state keys ctl_h, ctl_ys, ctl_y0); x = Γ_c dt."""
    h, ys = state["ctl_h"], state["ctl_ys"]
    N = h.shape[1]
    L = min(L, N - 1)
    w = np.asarray(weights, float)
    Ph = pair_sums(h, L) @ w
    Py = pair_sums(ys, L) @ w
    Ey = expected_pair_sums(np.abs(state["ctl_y0"]) ** 2, x, v, every, burn, N, L) @ w
    return dict(Ph=Ph, Py=Py, Ey=Ey, npairs=(N - np.arange(L + 1)).astype(float))


@dataclass(frozen=True)
class ControlStatistics:
    """The control-variate estimates of one class K (module docstring): lags (times), the
    normalised correlation C with its error, Γ_stat = 1/(2 C(0)) and Γ_dyn (fit of ln C over the
    window in units of 1/Γ_stat) with jackknife errors, the same three from the plain estimate
    (``plain_*``), the companion's rate and variance_ratio = var(P_ξ − P_y)/var(P_ξ) across
    realizations at the lag nearest 1/Γ_stat (the variance the control variate leaves)."""

    K: int
    rate: float
    lags: np.ndarray
    C: np.ndarray
    C_err: np.ndarray
    gamma_static: float
    gamma_static_err: float
    gamma_dynamic: float
    gamma_dynamic_err: float
    plain_C: np.ndarray
    plain_gamma_static: float
    plain_gamma_static_err: float
    plain_gamma_dynamic: float
    plain_gamma_dynamic_err: float
    variance_ratio: float

    def summary(self) -> dict:
        """The scalars (the --json block "control")."""
        return {"n2": self.K, "companion_rate": self.rate, "gamma_static": self.gamma_static,
                "gamma_static_err": self.gamma_static_err, "gamma_dynamic": self.gamma_dynamic,
                "gamma_dynamic_err": self.gamma_dynamic_err, "plain_gamma_static": self.plain_gamma_static,
                "plain_gamma_static_err": self.plain_gamma_static_err,
                "plain_gamma_dynamic": self.plain_gamma_dynamic,
                "plain_gamma_dynamic_err": self.plain_gamma_dynamic_err, "variance_ratio": self.variance_ratio}


def _estimates(Q, lags, window):
    """(ρ, its error, Γ_stat, error, Γ_dyn, error) with jackknife errors from per-realization pair
    means Q (R, L+1); the fit window is in units of the pooled Γ_stat (as `summarize` does)."""
    gs, gse = jackknife(Q[:, :1], lambda q: 1.0 / (2.0 * q))
    rho, rho_err = jackknife(Q, lambda q: q / q[..., :1])
    gd, gde = jackknife(Q, lambda q: fit_gamma(lags, (q / q[..., :1])[..., None], gs, window)[..., 0])
    return rho, rho_err, float(gs[0]), float(gse[0]), float(gd), float(gde)


def estimate(K, rate, Ph, Py, Ey, npairs, dt_series: float, window) -> ControlStatistics:
    """ControlStatistics from the per-realization `finalize` arrays of a run (realizations in order)."""
    lags = np.arange(Ph.shape[1]) * dt_series
    rho, rho_err, gs, gse, gd, gde = _estimates((Ph - Py + Ey) / npairs, lags, window)
    prho, _, pgs, pgse, pgd, pgde = _estimates(Ph / npairs, lags, window)
    m = int(np.clip(np.rint(1.0 / (gs * dt_series)), 0, Ph.shape[1] - 1)) if np.isfinite(gs) and gs > 0 else 0
    with np.errstate(invalid="ignore", divide="ignore"):
        vr = float(np.var(Ph[:, m] - Py[:, m]) / np.var(Ph[:, m])) if Ph.shape[0] > 1 else float("nan")
    return ControlStatistics(int(K), float(rate), lags, rho, rho_err, gs, gse, gd, gde, prho, pgs, pgse,
                             pgd, pgde, vr)
