"""Time-step levels coupled through one Brownian path, and the extrapolation dt -> 0 from one run.

`simulate_levels` runs the same realizations (the same seeds, the same initial states) at the steps
dt, dt/2, ..., dt/2^(L-1), each level an ordinary run of the engine (so checkpoints, resume and
workers behave as for any run), with one difference: level l draws the unit normals of the finest
level, in the same order from the same streams, and combines each 2^(L-1-l) of them into its own
step's exact noise increment (`validation.engine.noise.substep_weights`: for ETD the OU
increment of the step, for Euler the plain Wiener increment). The finest level is therefore a plain
run at dt/2^(L-1), bit for bit, and every level follows the same Brownian path. All levels sample
the field at the same times (sample_every scaled by 2^l), so their correlators share lag times.

Per realization r the levels' measurements (class variances, C(t) per |n|^2 class) are combined by
Richardson extrapolation for a weak order-1 scheme from the two finest levels,

    X_0 = 2 X(h) - X(2h),   h = dt/2^(L-1),

and with L >= 3 the observed order p = log2[(X(4h) - X(2h)) / (X(2h) - X(h))] checks it (1 for
ETD1 and Euler; 2 where the bias is O(dt^2)). The rates Γ_stat = 1/(2 variance), Γ_dyn (the fit of
ln C over the window in units of 1/Γ_stat, `validation.engine.measure.fit_gamma`) and their ratio
are nonlinear in the realization means, so the errors come from a jackknife over realizations of
the whole pipeline (means -> fits -> extrapolation, `estimate_levels`). Because the levels share
the noise, the level difference X(2h) - X(h) has a much smaller variance than for independent
runs (var X(2h) + var X(h)): `LevelEstimate.variance_ratio` states the ratio per quantity.

The control variate (`validation.engine.control`, of one class or of several) rides on each level's
own noise: a companion driven by the combined increment w = Σ_j c_j w_j (Σ_j c_j² = 1) is still an
exact AR(1) process of that level's step, so its closed-form E_y holds and every level's controlled
estimate stays unbiased (`estimate_control`: one class at a time, each with its own lags).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from sce.cli_util import json_value

from .checks import integer
from .drivers import LANGEVIN
from .spec import SimulationSpec, build_spec
from .strategies import run_langevin
from .engine.integrators import BlowUpError
from .engine.lattice import CompactLattice
from .engine.measure import fit_gamma, jackknife
from .initial import initial_states

__all__ = ["simulate_levels", "estimate_levels", "level_specs", "level_rows", "rows_normalise", "control_rows", "control_lags", "control_classes", "estimate_control", "LevelSpec", "LevelEstimate", "MultilevelResult"]

#: the scalar quantities per |n|^2 class, then C(t) per class
SCALARS = ("variance", "gamma_static", "gamma_dynamic", "ratio")


@dataclass(frozen=True)
class LevelSpec(SimulationSpec):
    """A `SimulationSpec` of one coupled level: each of its steps takes its noise from
    noise_substeps consecutive increments of the finer level's stream (the engine's
    ``noise_substeps``; part of the checkpoints' identity)."""

    noise_substeps: int = 1


@dataclass(frozen=True)
class LevelEstimate:
    """One quantity (per |n|^2 class; C: (lags, classes)) over the levels: its value at each level
    (finest last) with jackknife errors, the extrapolation 2 X(h) - X(2h), the differences
    X(level l) - X(level l+1), the observed order p (nan for L = 2) and variance_ratio =
    var(X(2h) - X(h)) / (var X(2h) + var X(h)): the variance of the coupled difference against that
    of independent runs."""

    levels: np.ndarray
    levels_err: np.ndarray
    extrapolated: np.ndarray
    extrapolated_err: np.ndarray
    difference: np.ndarray
    difference_err: np.ndarray
    order: np.ndarray
    order_err: np.ndarray
    variance_ratio: np.ndarray


def _pipeline(lags, gs_pool, window, normalise, nlev):
    """The function jackknifed by `estimate_levels`: means m (..., L, 1 + nlags, K) (row 0 the class
    variance, then C(t), normalised per realization or, normalise=True, by the mean variance) ->
    one flat vector (..., n) of every level's quantities, the extrapolation, differences and order."""
    def f(m):
        v, C = m[..., 0, :], m[..., 1:, :]
        if normalise:
            C = C / v[..., None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            gs = 1.0 / (2.0 * v)
            gd = np.stack([fit_gamma(lags, C[..., l, :, :], gs_pool[l], window) for l in range(nlev)], axis=-2)
            X = np.concatenate([v, gs, gd, gd / gs, C.reshape(C.shape[:-2] + (-1,))], axis=-1)  # (..., L, Q)
            D = X[..., :-1, :] - X[..., 1:, :]
            p = np.log2(D[..., -2, :] / D[..., -1, :]) if nlev >= 3 else np.full(X.shape[:-2] + X.shape[-1:], np.nan)
        parts = [X, 2.0 * X[..., -1, :] - X[..., -2, :], D, p]
        return np.concatenate([x.reshape(x.shape[:m.ndim - 3] + (-1,)) for x in parts], axis=-1)
    return f


def estimate_levels(Z, lags, window, normalise=False) -> dict:
    """{name: LevelEstimate} for SCALARS and "C" from per-realization level data Z (R, L, 1 + nlags,
    K): Z[r, l, 0] the class variances of realization r at level l (finest last), Z[r, l, 1:] its
    C(t) per class. The fit window of level l is in units of its pooled Γ_stat (as
    `validation.engine.measure.summarize`); errors: jackknife of the whole pipeline."""
    Z = np.asarray(Z, float)
    R, nlev, nrow, K = Z.shape
    with np.errstate(divide="ignore"):
        gs_pool = 1.0 / (2.0 * Z[:, :, 0, :].mean(0))
    est, err = jackknife(Z, _pipeline(np.asarray(lags, float), gs_pool, window, normalise, nlev))
    Q = 4 * K + (nrow - 1) * K
    cuts = np.cumsum([nlev * Q, Q, (nlev - 1) * Q])
    split = lambda a: dict(zip(("levels", "extrapolated", "difference", "order"),  # noqa: E731
                               (x.reshape(-1, Q) if i in (0, 2) else x for i, x in enumerate(np.split(a, cuts)))))
    e, s = split(est), split(err)
    with np.errstate(divide="ignore", invalid="ignore"):
        vr = s["difference"][-1] ** 2 / (s["levels"][-2] ** 2 + s["levels"][-1] ** 2)
    out = {}
    for i, name in enumerate(SCALARS + ("C",)):
        sl = slice(i * K, (i + 1) * K) if i < 4 else slice(4 * K, Q)
        shape = (K,) if i < 4 else (nrow - 1, K)
        pick = lambda a: a[..., sl].reshape(a.shape[:-1] + shape)  # noqa: E731
        out[name] = LevelEstimate(pick(e["levels"]), pick(s["levels"]), pick(e["extrapolated"]),
                                  pick(s["extrapolated"]), pick(e["difference"]), pick(s["difference"]),
                                  pick(e["order"]), pick(s["order"]), pick(vr))
    return out


@dataclass(frozen=True)
class MultilevelResult:
    """`simulate_levels`: the steps dts (coarsest first), one `SimulationResult` per level, the |n|^2
    class labels, the lag times, {quantity: LevelEstimate} per class (``estimates``) and, with a
    control variate, the same from its estimates (``control``, its classes on the last axis)."""

    dts: tuple
    results: tuple
    labels: np.ndarray
    lags: np.ndarray
    estimates: dict
    control: dict | None = None
    #: the per-realization rows the estimates were made from: {"levels": (R, L, 1 + nlags, K)
    #: (`level_rows`), "normalise" (bool: those rows are pair means, normalised after the realization
    #: means), and with a control variate "control" (R, L, 2 + nlags, 1) (`control_rows`) and
    #: "control_lags"}, for estimators of one's own through `estimate_levels`' jackknife
    rows: dict | None = None

    def control_classes(self) -> list:
        """The |n|^2 classes of ``control``, in its order ([] without a control variate)."""
        c = self.results[-1].control
        return [] if c is None else [int(k) for k in c]

    def summary(self) -> dict:
        """Per class: the extrapolated Γ_stat, Γ_dyn and their ratio with errors, the observed order
        and the variance ratio of the coupled difference (the --json block "levels"); the same of
        the control variate's classes under "control" (with a control variate)."""
        def rows_of(est, labels):
            rows = []
            for j, k in enumerate(labels):
                row = {"n2": int(k)}
                for q in ("gamma_static", "gamma_dynamic", "ratio"):
                    e = est[q]
                    row.update({q: e.extrapolated[j], f"{q}_err": e.extrapolated_err[j], f"{q}_order": e.order[j],
                                f"{q}_order_err": e.order_err[j], f"{q}_variance_ratio": e.variance_ratio[j]})
                rows.append(row)
            return rows

        r = self.results[-1]
        out = {"g": r.g, "nmax": r.nmax, "dts": list(self.dts), "realizations": r.realizations,
               "seed": r.seed, "integrator": r.integrator, "operator": r.operator,
               "wall_seconds": float(sum(x.wall_seconds for x in self.results)),
               "classes": rows_of(self.estimates, self.labels)}
        if self.control is not None:
            out["control"] = rows_of(self.control, self.control_classes())
        return json_value(out)


def level_specs(base: SimulationSpec, L: int) -> list:
    """The L coupled level specs of a coarse spec `base`: level l at dt/2^l with 2^l times its steps,
    burn-in steps, sampling and control-series intervals (the same times), noise_substeps 2^(L-1-l)."""
    out = []
    for lvl in range(L):
        f = 2**lvl
        d = dict(dataclasses.asdict(base), dt=base.dt / f, steps=base.steps * f, burn_in_steps=base.burn_in_steps * f,
                 sample_every=base.sample_every * f, noise_substeps=2 ** (L - 1 - lvl))
        if base.control_class:  # one class: an int; several: one spacing per class
            d.update(control_every=(tuple(e * f for e in base.control_every)
                                    if isinstance(base.control_every, tuple) else base.control_every * f))
        out.append(LevelSpec(**d))
    return out


def simulate_levels(g, nmax, *, levels=2, initial=None, executor=None, workers=1, checkpoint=None,
                    fit_window=(0.0, 2.0), progress=False, segment=None, stop_after_segments=None,
                    **kw) -> MultilevelResult | None:
    """Run the coupled levels dt, dt/2, ..., dt/2^(levels-1) of one ensemble (module docstring) and
    extrapolate to dt -> 0. dt (the coarsest step; default: the integrator's rule) and the other
    keywords are those of `validation.simulate` (not target_error or richardson); the run's
    duration, burn-in and lags are fixed by the coarse level and kept in time by every level.
    levels: an integer >= 2 (3 or more also checks the order). checkpoint: a directory, one
    subdirectory per level. A level that diverges raises BlowUpError naming it and a safe step.
    Returns None when stopped by stop_after_segments (a test aid, as for `simulate`)."""
    L = integer("levels", levels, 2)
    lo, hi = (float(x) for x in fit_window)
    if kw.get("realizations") is None:
        kw["realizations"] = 8 if initial is None else None
    if initial is not None:
        probe = build_spec(g, nmax, **dict(kw, realizations=kw["realizations"] or 1))
        initial = initial_states(initial, probe.g, probe.nmax, probe.dealias, kw["realizations"])
        kw.update(realizations=initial.states.shape[0], burn_in=kw.get("burn_in") or 0.0)
    base = build_spec(g, nmax, workers=workers, **kw)
    specs = level_specs(base, L)
    run = dict(executor=executor, workers=workers, progress=progress, segment=segment, initial=initial)
    datas = []
    for lvl, spec in enumerate(specs):
        ck = checkpoint and f"{checkpoint}/level{lvl}"
        try:
            data = run_langevin(spec, checkpoint=ck, stop_after_segments=stop_after_segments, **run)
        except BlowUpError as e:
            raise BlowUpError(f"level {lvl} of {L} (dt = {spec.dt:.4g}): {e}") from None
        if data is None:
            return None
        datas.append(data)
    results = tuple(LANGEVIN.reduce(s, d, (lo, hi)) for s, d in zip(specs, datas))
    lat = CompactLattice(base.nmax)
    norm = rows_normalise(datas[0])   # the levels of one run come from one engine: all alike
    rows = dict(levels=np.stack([level_rows(lat, d) for d in datas], axis=1), normalise=norm)
    est = estimate_levels(rows["levels"], results[-1].lags, (lo, hi), normalise=norm)
    control = None
    if base.control_class:
        rows.update(control=np.stack([control_rows(d) for d in datas], axis=1), control_lags=control_lags(base, datas[0]))
        control = estimate_control(rows["control"], rows["control_lags"], (lo, hi))
    return MultilevelResult(tuple(s.dt for s in specs), results, lat.classes, results[-1].lags, est, control, rows)


def level_rows(lat, data) -> np.ndarray:
    """One level's per-realization rows for `estimate_levels`, (R, 1 + nlags, K): the class
    variances, then per class the unnormalised pair means P(t) of the engine's per-realization
    arrays (`validation.engine.trackers.Correlator`), for ``normalise=True`` (C = P/v after the
    realization means: a ratio of means, unbiased). Arrays of older runs without P_class give each
    realization's normalised C(t) instead (``normalise=False``; biased by ≈ +0.8/(Γ T) in Γ_dyn,
    docs/numerics.md, "C(t): ratio of means"): `rows_normalise` says which."""
    if "P_class" in data:
        P = np.asarray(data["P_class"], float)
        return np.concatenate([P[:, :1, :], P], axis=1)
    return np.concatenate([(data["var"] @ lat.class_matrix.T)[:, None, :], data["C_class"]], axis=1)


def rows_normalise(data) -> bool:
    """Whether `level_rows` of these arrays are unnormalised pair means (normalise=True)."""
    return "P_class" in data


def control_rows(data) -> np.ndarray:
    """The same for the control variate's classes (R, 2 + lags, classes): each class's variance, then
    its unnormalised pair means (P_ξ − P_y + E_y)/(N − m) (`validation.engine.control`;
    normalise=True); several classes are NaN beyond a class's own lags (`control_lags`)."""
    Q = (data["ctl_Ph"] - data["ctl_Py"] + data["ctl_Ey"]) / data["ctl_npairs"]
    Q = Q[..., None] if Q.ndim == 2 else Q
    return np.concatenate([Q[:, :1], Q], axis=1)


def control_lags(spec, data) -> np.ndarray:
    """The lag times of the control variate's series (spec of the coarsest level): (lags,) for one
    class, (lags, classes) for several, NaN beyond a class's own lags."""
    npairs = np.asarray(data["ctl_npairs"], float)
    if npairs.ndim == 1:
        return np.arange(npairs.shape[0]) * spec.dt * spec.control_every
    t = np.arange(npairs.shape[0])[:, None] * spec.dt * np.asarray(spec.control_every, float)[None, :]
    return np.where(np.isfinite(npairs), t, np.nan)


def control_classes(Zc, lags):
    """(j, rows, lags) of each class of control rows Zc (R, L, 2 + lags, classes) and their lag times
    (`control_lags`: (lags,) for one class, (lags, classes) NaN-padded for several), each class's
    rows (R, L, 2 + its lags, 1) cut to its own lags."""
    Zc, lags = np.asarray(Zc, float), np.asarray(lags, float)
    if lags.ndim == 1:
        yield 0, Zc, lags
        return
    for j in range(Zc.shape[-1]):
        m = int(np.isfinite(lags[:, j]).sum())
        yield j, Zc[:, :, :m + 1, j:j + 1], lags[:m, j]


def estimate_control(Zc, lags, window) -> dict:
    """{name: LevelEstimate} of the control variate's classes (`estimate_levels` with
    normalise=True, one class at a time when several have their own lags); classes on the last
    axis, C NaN-padded to the longest class's lags."""
    parts = [estimate_levels(z, t, window, normalise=True) for _, z, t in control_classes(Zc, lags)]
    if len(parts) == 1:
        return parts[0]
    nl = max(p["C"].levels.shape[-2] for p in parts)

    def pad(a, name):
        if name != "C":
            return a
        w = [(0, 0)] * a.ndim
        w[-2] = (0, nl - a.shape[-2])
        return np.pad(a, w, constant_values=np.nan)

    return {name: LevelEstimate(*(np.concatenate([pad(getattr(p[name], f.name), name) for p in parts], axis=-1)
                                  for f in dataclasses.fields(LevelEstimate)))
            for name in parts[0]}


def coupled_difference_ratio(est: LevelEstimate) -> float:
    """The median over classes of `LevelEstimate.variance_ratio` (finite entries; nan if none)."""
    v = np.asarray(est.variance_ratio, float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan
