"""Online measurements: variances, a multiple-tau correlator, and the derived Gamma's.

Everything is accumulated while stepping (no stored trajectories). Per realization r and
stored mode n (compact layout, zero mode excluded from all averages):

* <|xi_n|^2>: time average over the samples after burn-in.
* C_n(t) = <xi_n(0) xi_{-n}(t)> / <|xi_n|^2> (real part; the imaginary part vanishes in
  equilibrium) from a multiple-tau correlator with decimation: level 0 holds every sample
  (lags 0..p-1 samples), level l holds every 2^l-th sample and contributes lags
  p/2..p-1 in units of 2^l samples (log-spaced lags, memory O(p log T)). Decimation, not
  block averaging, so no smoothing bias at the coarse levels. Each mode is normalised by its
  own lag-0 value, then averaged with the full-plane weights per exact |n|^2 class and per
  shell (round|n| = k). A shell mixes different Gamma's (docs/numerics.md, "Shells and classes"): its C is a sum of
  exponentials, so prefer the class values.

Derived (function `summarize`), errors from the R independent realizations:
* gamma_static = 1/(2 <|xi|^2>) (eq:Gamma static) per shell / class: the mean over modes of
  the variance, then the reciprocal (the SCE prediction for it is the harmonic mean of
  Gamma_n); standard error by propagation of the realization-to-realization s.e.
* gamma_dynamic: least-squares fit of ln C(t) = a - Gamma t over the STATED window
  fit_window[0]/gamma_static <= t <= fit_window[1]/gamma_static (default (0, 2): C from 1
  to about e^-2), each lag weighted by its spacing so the fit is uniform in t despite the
  log-spaced lags; error by jackknife over realizations.
* gamma_initial = -dC/dt(0+) from the one-sided 3-point formula applied to ln C on lags 0, 1, 2
  samples: (4 ln C(dt_s) - ln C(2 dt_s)) / (2 dt_s) (C(0) = 1), jackknife error; nan where
  C(2 dt_s) < 1/e (the decay is not resolved by the time step: reduce dt).

  The identity it tests (overdamped equilibrium dynamics, any nonlinearity). With
  d xi_n = D_n dt + dW_n, D_n = -dE/d conj(xi_n), E|dW_n|^2 = dt, the stationary density is
  P ~ exp(-2E) (docs/numerics.md, "Gradient flow and equilibrium"). Ito: d/dt <conj(xi_n(0)) xi_n(t)> at 0+ = <conj(xi_n) D_n>
  = 1/2 <conj(xi_n) d ln P / d conj(xi_n)> = 1/2 int conj(xi_n) dP/d conj(xi_n)
  = -1/2 int P d conj(xi_n)/d conj(xi_n) = -1/2  (by parts in Re, Im of xi_n, with
  d/d conj(xi) = (d/dRe + i d/dIm)/2 so d conj(xi)/d conj(xi) = 1). Dividing by <|xi_n|^2>:
  -dC_n/dt(0+) = 1/(2 <|xi_n|^2>) = Gamma_stat,n exactly. The simulation
  reproduces it within its statistical and O(dt) error (tests/validation/engine/test_validation_measure.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import array_api_compat
import numpy as np

from .backend import Backend, namespace, to_host

#: samples per correlator block: a power of 2 (every level's decimation then lands on whole blocks)
BLOCK = 64
#: float64 elements per tile of a block (time rows x signal columns): a tile stays in the L2 cache
_TILE = 80_000


class MultiTau:
    """Decimating multiple-tau correlator of a batch of complex signals x (`shape`, e.g. (B, m)).

    Level l holds every 2^l-th sample (sample indices s = 0, 2^l, 2 2^l, ...) and accumulates
    Re(conj(y_{i-j}) y_i) over its own samples y_i for lags j = 0..p-1 (level 0) or p/2..p-1
    (levels >= 1), in units of 2^l samples. Samples are buffered: every `block` samples the
    block is correlated with each level's last p-1 samples at once, over tiles of the signals that
    fit in cache (one multiply-add pass per lag, `numpy.einsum`), instead of one pass over every
    lag per sample. The sums are those of the sample-by-sample algorithm up to the order of the
    additions. The pending samples are part of `state`, so the sums do not depend on where a run
    is cut into segments.

    backend (`validation.engine.backend.Backend`, default numpy): the buffers live on its device
    and `add` and the block correlation run in its namespace (one multiply-add reduction per lag
    over the whole block), so a device run moves nothing to the host per sample; `state` returns
    host numpy arrays (checkpoints) and `sums` computes on the host.
    """

    def __init__(self, levels: int, p: int, shape: tuple, state: dict | None = None, block: int = BLOCK,
                 backend: Backend | None = None):
        if p % 2:
            raise ValueError("p must be even")
        if block < 1 or block & (block - 1):
            raise ValueError("block must be a power of 2")
        self.levels, self.p, self.block, self.shape = int(levels), int(p), int(block), tuple(shape)
        self.width = 2 * int(np.prod(self.shape))  # real and imaginary parts, interleaved
        # level l's rows: its last p-1 samples, then room for its new samples of one block
        rows = [self.p - 1 + max(1, self.block >> lev) for lev in range(self.levels)]
        self._hist_rows = np.concatenate([[0], np.cumsum(rows)])
        self._lag_rows = np.concatenate([[0], self.p + (self.p // 2) * np.arange(self.levels)])
        if state is None:
            self.hist = np.zeros((self._hist_rows[-1], self.width))
            self.acc = np.zeros((self._lag_rows[-1], self.width))
            self.s = 0
        else:
            if not {"hist", "acc", "s"} <= set(state):
                raise ValueError("correlator state of another layout (a checkpoint of an older version?); remove it")
            self.hist, self.acc, self.s = state["hist"], state["acc"], int(state["s"])
            if self.hist.shape != (self._hist_rows[-1], self.width) or self.acc.shape != (self._lag_rows[-1], self.width):
                raise ValueError("correlator state does not match levels, p, shape and block")
        self._host = backend is None or backend.name == "numpy"
        if not self._host:
            self.hist, self.acc = backend.asarray(self.hist), backend.asarray(self.acc)

    def state(self) -> dict:
        return dict(hist=to_host(self.hist), acc=to_host(self.acc), s=np.int64(self.s))

    def add(self, x):
        """Add one sample x (complex, shape `shape`, in the correlator's namespace)."""
        r = self.p - 1 + self.s % self.block
        if self._host:
            self.hist[r].view(np.complex128).reshape(self.shape)[...] = x
        else:
            xp = namespace(x)
            self.hist[r, :] = xp.reshape(xp.stack([xp.real(x), xp.imag(x)], axis=-1), (-1,))
        self.s += 1
        if self.s % self.block == 0:
            self._flush(self.hist, self.acc, self.block)

    def _flush(self, hist, acc, n):
        """Correlate the last n samples (pending in level 0's rows) at every level, then shift each
        level's history by its new samples."""
        p, s0 = self.p, self.s - n
        xp = namespace(hist)
        host = array_api_compat.is_numpy_namespace(xp)
        pending = hist[p - 1:p - 1 + n, :]
        for lev in range(self.levels):
            step = 1 << lev
            first = (-s0) % step  # the first pending sample of this level (s % 2^lev == 0)
            if first >= n:
                break  # no new sample here, hence none at the coarser levels
            m = (n - 1 - first) // step + 1
            h = hist[int(self._hist_rows[lev]):int(self._hist_rows[lev + 1]), :]
            if lev:
                h[p - 1:p - 1 + m, :] = pending[first::step, :]
            lags = range(p) if lev == 0 else range(p // 2, p)
            out = acc[int(self._lag_rows[lev]):int(self._lag_rows[lev + 1]), :]
            if host:
                tile = max(64, _TILE // (p - 1 + m))
                for c in range(0, self.width, tile):
                    x = h[p - 1:p - 1 + m, c:c + tile]
                    for k, j in enumerate(lags):
                        out[k, c:c + tile] += np.einsum("tm,tm->m", h[p - 1 - j:p - 1 - j + m, c:c + tile], x)
            else:  # a device: one reduction per lag over the whole block
                x = h[p - 1:p - 1 + m, :]
                for k, j in enumerate(lags):
                    out[k, :] += xp.sum(h[p - 1 - j:p - 1 - j + m, :] * x, axis=0)
            if lev:
                h[:p - 1, :] = xp.asarray(h[m:m + p - 1, :], copy=True)
        h0 = hist[:int(self._hist_rows[1]), :]
        h0[:p - 1, :] = xp.asarray(h0[n:n + p - 1, :], copy=True)

    def sums(self) -> tuple[np.ndarray, np.ndarray]:
        """(acc, cnt): acc (nlags, *shape) the sums of Re(conj(x(t - lag)) x(t)) over the cnt (nlags,)
        pairs of every lag (`lags`), pending samples included, on the host; the state is left as it is."""
        hist, acc, n = to_host(self.hist), to_host(self.acc), self.s % self.block
        if n:
            hist, acc = hist.copy(), acc.copy()
            self._flush(hist, acc, n)
        a = acc.reshape((len(acc),) + self.shape + (2,))
        # level l has ceil(s / 2^l) samples; lag j pairs all but the first j of them
        nl = -(-self.s // (1 << self._lag_level()))
        cnt = np.maximum(nl - self._lag_index(), 0)
        return a[..., 0] + a[..., 1], cnt

    def _lag_level(self) -> np.ndarray:
        return np.repeat(np.arange(self.levels), np.diff(self._lag_rows))

    def _lag_index(self) -> np.ndarray:
        """j of every lag entry (lag = j 2^l samples)."""
        p = self.p
        return np.concatenate([np.arange(p)] + [np.arange(p // 2, p)] * (self.levels - 1))

    def lags(self) -> np.ndarray:
        """Lag of every entry of `sums` in samples."""
        return self._lag_index() << self._lag_level()


def levels_for(max_lag_samples: int, p: int = 16) -> int:
    """Number of levels so that the largest lag reaches max_lag_samples."""
    lev = 1
    while (p - 1) << (lev - 1) < max_lag_samples:
        lev += 1
    return lev


def _wls_slope(t, y, w):
    """Weighted LS slope of y(t) per column: t (L,), y and w (..., L, K)."""
    sw = w.sum(-2)
    with np.errstate(invalid="ignore", divide="ignore"):
        tb = (w * t[:, None]).sum(-2) / sw
        yb = (w * y).sum(-2) / sw
        dt = t[:, None] - tb[..., None, :]
        num = (w * dt * (y - yb[..., None, :])).sum(-2)
        den = (w * dt * dt).sum(-2)
        return num / den


def fit_gamma(t, C, gamma_ref, window):
    """-slope of ln C over window[0]/gamma_ref <= t <= window[1]/gamma_ref, uniform in t.

    t (L,), C (..., L, K), gamma_ref (K,). Needs >= 3 lags with C > 0 in the window, else nan.
    """
    t = np.asarray(t, float)
    # spacing weights (half distance to neighbours): a fit uniform in t
    sp = np.empty_like(t)
    sp[1:-1] = 0.5 * (t[2:] - t[:-2])
    sp[0] = 0.5 * (t[1] - t[0])
    sp[-1] = t[-1] - t[-2]
    lo, hi = window[0] / gamma_ref, window[1] / gamma_ref
    inwin = (t[:, None] >= lo[None, :] * (1 - 1e-12)) & (t[:, None] <= hi[None, :] * (1 + 1e-12))
    pos = C > 0
    w = np.where(inwin & pos, sp[:, None], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(pos, np.log(np.where(pos, C, 1.0)), 0.0)
        gam = -_wls_slope(t, y, w)
    enough = (w > 0).sum(-2) >= 3
    return np.where(enough, gam, np.nan)


def initial_rate(dts, C):
    """-dC/dt(0+) = -d ln C/dt(0+) (C(0) = 1) by the one-sided 3-point formula on ln C at lags
    0, dts, 2 dts: (4 ln C(dts) - ln C(2 dts)) / (2 dts) - exact for one exponential, so the
    discretisation error is O(dts) times the curvature of ln C only. C (..., L, K)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        l0 = np.log(C[..., 0, :])
        r = -(-3.0 * l0 + 4.0 * np.log(C[..., 1, :]) - np.log(C[..., 2, :])) / (2.0 * dts)
    # unresolved when the decay over 2 samples exceeds 1 e-fold (Gamma dt > 1/2): nan
    return np.where(C[..., 2, :] > np.exp(-1.0), r, np.nan)


def jackknife(per_real, func):
    """(func of the mean over axis 0, its jackknife standard error): the leave-one-out means of
    per_real's rows, one row per independent sample (a realization or a chain)."""
    R = per_real.shape[0]
    tot = per_real.sum(0)
    est = func(tot / R)
    if R < 2:
        return est, np.full_like(est, np.nan)
    loo = (tot[None] - per_real) / (R - 1)
    vals = func(loo)
    err = np.sqrt((R - 1) / R * np.sum((vals - vals.mean(0)) ** 2, axis=0))
    return est, np.where(np.isfinite(est), err, np.nan)


@dataclass(frozen=True)
class Statistics:
    """Per-shell (``labels`` = k) or per-|n|^2-class (``labels`` = |n|^2) results of a run.

    variance = <|xi|^2> averaged over the modes, gamma_static = 1/(2 variance) (eq:Gamma static),
    gamma_dynamic (fit of ln C over the stated window), gamma_initial (-dC/dt(0+)), C (nlags, K)
    the normalised correlation at the run's lag times; ``*_err`` are standard errors from the
    realizations (jackknife for the fitted rates), nan with one realization.
    """

    labels: np.ndarray
    variance: np.ndarray
    variance_err: np.ndarray
    gamma_static: np.ndarray
    gamma_static_err: np.ndarray
    gamma_dynamic: np.ndarray
    gamma_dynamic_err: np.ndarray
    gamma_initial: np.ndarray
    gamma_initial_err: np.ndarray
    C: np.ndarray
    C_err: np.ndarray


def static_statistics(var_real, matrix):
    """(variance, variance_err, gamma_static, gamma_static_err) per row of `matrix` (the shell or
    class averaging) from per-realization mode variances var_real (R, nmodes)."""
    R = var_real.shape[0]
    v = var_real @ matrix.T  # (R, K)
    vm = v.mean(0)
    se = v.std(0, ddof=1) / np.sqrt(R) if R > 1 else np.full_like(vm, np.nan)
    return vm, se, 1.0 / (2.0 * vm), (se / vm) / (2.0 * vm)  # not se/(2 vm²): vm² under/overflows first


def summarize(lattice, var_real, C_class_real, C_shell_real, lag_t, dts, fit_window=(0.0, 2.0), P_class_real=None):
    """Per-shell and per-class statics and dynamics from per-realization arrays.

    var_real (R, nmodes) time-averaged |xi_n|^2; C_*_real (R, nlags, K) normalised correlations.
    P_class_real (R, nlags, K_class), when given: the unnormalised class-mean pair means; then C(t)
    is a ratio of realization means, C_K = Σ_r P_K(t) / Σ_r P_K(0) per class and per shell the
    mode-weighted mean of its classes' C_K (every mode of a class is alike, so this is the per-mode
    normalisation done after the realization average). Without it (arrays of older runs) the
    realization mean of each realization's normalised C(t), biased by ≈ +0.8/(Γ T) in Γ_dyn for a run
    of duration T (docs/numerics.md, "C(t): ratio of means").
    Returns {"shell": Statistics, "class": Statistics}.
    """
    R = var_real.shape[0]
    out = {}
    if P_class_real is not None:
        P = np.asarray(P_class_real, float)
        # shell-of-class weights: each class lies in one shell (round|n| is a function of |n|^2)
        shell_of_class = (lattice.shell_matrix.sparse @ (lattice.class_matrix.sparse != 0).T.astype(float)).toarray()
    for name, labels, mat, Creal in (("shell", lattice.shells, lattice.shell_matrix, C_shell_real),
                                     ("class", lattice.classes, lattice.class_matrix, C_class_real)):
        vm, se, gs, gse = static_statistics(var_real, mat)
        if P_class_real is None:
            gd, gde = jackknife(Creal, lambda c: fit_gamma(lag_t, c, gs, fit_window))
            gi, gie = jackknife(Creal, lambda c: initial_rate(dts, c))
            Cm, Ce = Creal.mean(0), (Creal.std(0, ddof=1) / np.sqrt(R)) if R > 1 else np.full_like(Creal[0], np.nan)
        else:
            M = shell_of_class if name == "shell" else None

            def C_of(m, M=M):  # m: realization means of P (…, nlags, K_class)
                with np.errstate(invalid="ignore", divide="ignore"):
                    c = m / m[..., :1, :]
                return c if M is None else c @ M.T

            gd, gde = jackknife(P, lambda m: fit_gamma(lag_t, C_of(m), gs, fit_window))
            gi, gie = jackknife(P, lambda m: initial_rate(dts, C_of(m)))
            Cm, Ce = jackknife(P, C_of)
        out[name] = Statistics(labels, vm, se, gs, gse, gd, gde, gi, gie, Cm, Ce)
    return out
