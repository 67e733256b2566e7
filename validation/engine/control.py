"""A control variate for the dynamics of one |n|² class, or of several at once: an exactly solvable
companion driven by the same noise.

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

Several classes at once (`ClassLayout`): every class c has its own companion rate Γ_c (one
factor a_c per entry), its own series spacing e_c (a power of 2 near 1/(32 Γ_c dt), so a slow
class does not record as often as the fastest one) and its own lags; classes of equal spacing
share one series array (a "group"), whose pair sums are one FFT. The per-realization arrays of
several classes are padded with NaN to the longest class (axis 2 = the classes in ascending
|n|²), and their statistics form a `ControlSet`, a mapping |n|² -> `ControlStatistics` (one
class's `ControlStatistics` is itself the one-entry mapping K -> itself).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from .measure import jackknife, fit_gamma

#: most series samples per realization and class (memory: 2 series x entries x 16 bytes each)
MAX_SERIES = 2_000_000
#: most series values (samples x entries, all classes) per realization: 2 series x 16 bytes
#: each, i.e. 1 GiB per realization at the bound
MAX_SERIES_VALUES = 2**25
#: default series spacing: about this many samples per 1/Γ_c
SAMPLES_PER_DECAY = 32


def class_entries(lattice, K: int):
    """(flat indices into the compact layout, weights summing to 1) of the entries of class |n|² = K,
    weighted as the class averages are (the full-plane weights of ``lattice.class_matrix``)."""
    idx, wts, _ = classes_entries(lattice, (K,))
    return idx, wts


def classes_entries(lattice, classes):
    """(idx, weights, offsets) of the classes |n|² in `classes` (in that order): class j's entries
    are idx[offsets[j]:offsets[j+1]] (ascending), with the weights of `class_entries`, computed
    from the full-plane weights (docs/numerics.md, "rfft layout weights") as ``lattice.class_matrix``
    is: w_n / Σ_class w, then normalised to sum 1."""
    n2 = np.asarray(lattice.n2).ravel().astype(np.int64)
    w = np.asarray(lattice.weight, float).ravel()
    ks = np.asarray(classes, np.int64).ravel()
    live = np.flatnonzero(w > 0)
    order = live[np.argsort(n2[live], kind="stable")]  # by class, ascending index within one
    lo = np.searchsorted(n2[order], ks, "left")
    hi = np.searchsorted(n2[order], ks, "right")
    bad = np.flatnonzero((hi == lo) | (ks <= 0))
    if bad.size:
        raise ValueError(f"|n|^2 = {int(ks[bad[0]])} is not a class of the lattice with n_max = {lattice.nmax}")
    idx = np.concatenate([order[a:b] for a, b in zip(lo, hi)])
    offsets = np.concatenate([[0], np.cumsum(hi - lo)])
    parts = []
    for a, b in zip(offsets[:-1], offsets[1:]):
        r = w[idx[a:b]] / w[idx[a:b]].sum()  # the class_matrix row's values on the class
        parts.append(r / r.sum())
    return idx, np.concatenate(parts), offsets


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
    return _class_sums(state["ctl_h"], state["ctl_ys"], state["ctl_y0"], weights, x, v, every, burn, L)


def _class_sums(h, ys, y0, w, x, v, every, burn, L, Ph=None, Py=None):
    """`finalize` of one class from its series h, ys (B, N, M) (or their pair sums Ph, Py, when a
    group's were computed at once) and its companion's initial values y0 (B, M)."""
    N = h.shape[1]
    L = min(L, N - 1)
    w = np.asarray(w, float)
    Ph = (pair_sums(h, L) if Ph is None else Ph[:, :L + 1]) @ w
    Py = (pair_sums(ys, L) if Py is None else Py[:, :L + 1]) @ w
    Ey = expected_pair_sums(np.abs(y0) ** 2, x, v, every, burn, N, L) @ w
    return dict(Ph=Ph, Py=Py, Ey=Ey, npairs=(N - np.arange(L + 1)).astype(float))


@dataclass(frozen=True, eq=False)
class ClassLayout:
    """The companions of several classes in one run: the classes K (ascending; the order of every
    output), their rates, series spacings and lags; the entries ``idx`` of all classes in series
    order (a group's entries contiguous), their weights, the companion factor ``a`` = e^{-Γ_c dt},
    the noise amplitude ``amp`` and the stationary variance ``v`` per entry; ``slots[j]`` the entry
    range of class j and ``groups`` the (spacing, entry start, entry stop, classes) of the series
    arrays, one per distinct spacing."""

    classes: np.ndarray
    rates: np.ndarray
    every: np.ndarray
    lags: np.ndarray
    idx: np.ndarray
    weights: np.ndarray
    a: np.ndarray
    amp: np.ndarray
    v: np.ndarray
    slots: np.ndarray
    groups: tuple

    @classmethod
    def build(cls, lattice, classes, rates, every, lags, amplitude, dt: float) -> "ClassLayout":
        """The layout of `classes` with per-class rates, spacings (steps) and lags (samples);
        amplitude: the integrator's noise amplitude per stored mode (flat compact layout)."""
        classes, rates = np.asarray(classes, int).ravel(), np.asarray(rates, float).ravel()
        every, lags = np.asarray(every, int).ravel(), np.asarray(lags, int).ravel()
        if not len(classes) == len(rates) == len(every) == len(lags):
            raise ValueError(f"control variate: {len(classes)} classes need as many rates, series spacings and lags, "
                             f"got {len(rates)}, {len(every)} and {len(lags)}")
        order = np.lexsort((classes, every))  # series order: by spacing, then |n|^2
        idx, wts, off = classes_entries(lattice, classes[order])
        amp = np.asarray(amplitude, float).ravel()[idx]
        a, v = np.empty(idx.size), np.empty(idx.size)
        slots, groups = np.empty((len(classes), 2), int), []
        for p, j in enumerate(order):
            e0, e1 = off[p], off[p + 1]
            a[e0:e1], v[e0:e1] = companion_constants(rates[j], amp[e0:e1], dt)
            slots[j] = e0, e1
            if groups and groups[-1][0] == every[j]:
                groups[-1][2], groups[-1][3] = e1, groups[-1][3] + (j,)
            else:
                groups.append([int(every[j]), int(e0), int(e1), (j,)])
        return cls(classes, rates, every, lags, idx, wts, a, amp, v, slots, tuple(tuple(g) for g in groups))

    def finalize(self, y0, hs, yss, burn: int, dt: float) -> dict:
        """The per-realization arrays Ph, Py, Ey (B, L_max+1, classes) and npairs (L_max+1, classes),
        NaN beyond a class's own lags, from the companions' initial values y0 (B, entries) and each
        group's series hs, yss (B, N_g, entries of the group)."""
        B, nK = y0.shape[0], len(self.classes)
        L = [min(int(self.lags[j]), h.shape[1] - 1) for (_, _, _, js), h in zip(self.groups, hs) for j in js]
        out = {k: np.full((B, max(L) + 1, nK), np.nan) for k in ("Ph", "Py", "Ey")}
        out["npairs"] = np.full((max(L) + 1, nK), np.nan)
        for (every, g0, _, js), h, ys in zip(self.groups, hs, yss):
            Lg = min(int(self.lags[list(js)].max()), h.shape[1] - 1)
            Ph, Py = pair_sums(h, Lg), pair_sums(ys, Lg)  # every class of the group in one FFT
            for j in js:
                a, b = self.slots[j] - g0
                e0, e1 = self.slots[j]
                d = _class_sums(h[..., a:b], None, y0[:, e0:e1], self.weights[e0:e1], self.rates[j] * dt,
                                self.v[e0:e1], every, burn, int(self.lags[j]), Ph[..., a:b], Py[..., a:b])
                m = d["npairs"].size
                for k in ("Ph", "Py", "Ey"):
                    out[k][:, :m, j] = d[k]
                out["npairs"][:m, j] = d["npairs"]
        return out


def series_memory(nser, entries, batch: int, realizations: int, workers: int) -> int:
    """Bytes the control variate's series need: per realization the two series (ξ and y) of
    samples x entries complex values of every class (nser, entries per class), held by the driver
    for every realization and three times (in, working copy, out) per chunk in each busy process,
    plus the pair sums' FFTs of a chunk (three complex arrays of at most 4 N per entry)."""
    vals = int(np.dot(np.asarray(nser, np.int64), np.asarray(entries, np.int64)))
    procs = min(workers, -(-realizations // batch))
    return 32 * vals * (realizations + 3 * procs * batch) + procs * batch * 3 * 16 * 4 * vals


class _ByClass(Mapping):
    """The mapping |n|² -> `ControlStatistics` of the control-variate statistics of a run."""

    def _position(self, K) -> int:
        try:
            k = int(K)
        except (TypeError, ValueError):
            raise KeyError(K) from None
        hit = np.flatnonzero(np.atleast_1d(self.K) == k)
        if k != K or not hit.size:
            raise KeyError(K)
        return int(hit[0])

    def __iter__(self):
        return iter(int(k) for k in np.atleast_1d(self.K))

    def __len__(self):
        return int(np.size(self.K))


@dataclass(frozen=True)
class ControlStatistics(_ByClass):
    """The control-variate estimates of one class K (module docstring): lags (times), the
    normalised correlation C with its error, Γ_stat = 1/(2 C(0)) and Γ_dyn (fit of ln C over the
    window in units of 1/Γ_stat) with jackknife errors, the same three from the plain estimate
    (``plain_*``), the companion's rate, variance_ratios = var(P_ξ − P_y + E_y)/var(P_ξ) across
    realizations at every lag (the variance the control variate leaves: the controlled estimator's
    over the plain one's) and variance_ratio = var(P_ξ − P_y)/var(P_ξ) at the lag nearest 1/Γ_stat
    (without E_y, whose spread across realizations comes from the initial values only).

    Also the one-entry mapping K -> itself, so that a run's ``control`` reads the same way for one
    class as for several (`ControlSet`)."""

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
    variance_ratios: np.ndarray | None = None

    def __getitem__(self, K):
        self._position(K)
        return self

    def summary(self) -> dict:
        """The scalars (the --json block "control")."""
        return {"n2": self.K, "companion_rate": self.rate, "gamma_static": self.gamma_static,
                "gamma_static_err": self.gamma_static_err, "gamma_dynamic": self.gamma_dynamic,
                "gamma_dynamic_err": self.gamma_dynamic_err, "plain_gamma_static": self.plain_gamma_static,
                "plain_gamma_static_err": self.plain_gamma_static_err,
                "plain_gamma_dynamic": self.plain_gamma_dynamic,
                "plain_gamma_dynamic_err": self.plain_gamma_dynamic_err, "variance_ratio": self.variance_ratio}


@dataclass(frozen=True)
class ControlSet(_ByClass):
    """The control-variate estimates of several classes: the fields of `ControlStatistics`, each
    stacked over the classes (ascending |n|²; ``K`` their labels), the per-lag arrays (lags, C,
    C_err, plain_C, variance_ratios) padded with NaN to the class with the most lags. A mapping
    |n|² -> that class's `ControlStatistics` (``result.control[1]``); a file keeps the stacked
    arrays (`validation.io`)."""

    K: np.ndarray
    rate: np.ndarray
    lags: np.ndarray
    C: np.ndarray
    C_err: np.ndarray
    gamma_static: np.ndarray
    gamma_static_err: np.ndarray
    gamma_dynamic: np.ndarray
    gamma_dynamic_err: np.ndarray
    plain_C: np.ndarray
    plain_gamma_static: np.ndarray
    plain_gamma_static_err: np.ndarray
    plain_gamma_dynamic: np.ndarray
    plain_gamma_dynamic_err: np.ndarray
    variance_ratio: np.ndarray
    variance_ratios: np.ndarray

    @classmethod
    def of(cls, members) -> "ControlSet":
        """The set of the classes' `ControlStatistics` (in ascending K)."""
        members = sorted(members, key=lambda c: c.K)
        n = max(len(c.lags) for c in members)

        def stack(name):
            vals = [getattr(c, name) for c in members]
            if np.ndim(vals[0]) == 0:
                return np.array(vals)
            out = np.full((len(vals), n), np.nan)
            for r, x in zip(out, vals):
                r[:len(x)] = x
            return out
        return cls(**{f.name: stack(f.name) for f in fields(cls)})

    def __getitem__(self, K) -> ControlStatistics:
        j = self._position(K)
        m = int(np.isfinite(self.lags[j]).sum())
        vals = {f.name: getattr(self, f.name)[j] for f in fields(self)}
        vals = {k: (x[:m] if np.ndim(x) else x.item()) for k, x in vals.items()}
        return ControlStatistics(**dict(vals, K=int(vals["K"])))

    def summary(self) -> list:
        """One `ControlStatistics.summary` per class (the --json block "control" of several classes)."""
        return [self[K].summary() for K in self]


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
        vrs = (np.var(Ph - Py + Ey, axis=0) / np.var(Ph, axis=0)) if Ph.shape[0] > 1 else np.full(Ph.shape[1], np.nan)
    return ControlStatistics(int(K), float(rate), lags, rho, rho_err, gs, gse, gd, gde, prho, pgs, pgse,
                             pgd, pgde, vr, vrs)


def estimate_classes(classes, rates, every, Ph, Py, Ey, npairs, dt: float, window) -> ControlSet:
    """The `ControlSet` of several classes from their padded per-realization arrays (R, L_max+1,
    classes) (`ClassLayout.finalize`, realizations in order); every: the series spacings in steps."""
    members = []
    for j, K in enumerate(classes):
        m = int(np.isfinite(npairs[:, j]).sum())
        members.append(estimate(K, rates[j], Ph[:, :m, j], Py[:, :m, j], Ey[:, :m, j], npairs[:m, j],
                                dt * int(every[j]), window))
    return ControlSet.of(members)
