"""The dynamics map: is every mode's C(t) one exponential e^{−Γ t} with the static Γ
(eq:nonlin dyn two pt function), at every g and scale?

    python -m validation report --dynamics --out DIR [--quick] [--g LIST] [--nmax N] [--levels L]
                                [--windows LIST] [--workers W] [--seed S] [--dry-run] [--no-progress]

Per cell (g, n_max) of the plan (`validation.report.dynamics_plan`): exact equilibrium statics and
initial states from HMC, the Langevin dynamics at coupled time-step levels dt, dt/2 (, dt/4) from
one Brownian path (`validation.multilevel`), the control variate of every class (of |n|² = 1 in
the cells made before, `dynamics_plan.Cell.control_all`). Writes DIR/dynamics.md,
DIR/dynamics_map.csv and DIR/dynamics_ratio.png; caches each cell in DIR/cache/.

Estimators (per |n|² class, `class_estimates`). From the per-realization rows of every level, a
delete-one-realization jackknife of the whole pipeline: level means -> C(t) -> per level the
quantities below -> the extrapolation Q_0 = 2 Q(h) − Q(2h) (and with 3 levels the observed order of
the ratio). Γ_stat is the sampler's (exact, no time-step bias), the fit windows are in its units.

* ratio_w = Γ_dyn/Γ_stat, Γ_dyn the uniform-in-t least-squares slope of −ln C over [0, w]/Γ_stat.
* departure_k = e^k C(k/Γ_stat) − 1, k = 1, 2, 3 (ln C interpolated linearly between lags): 0 for
  one exponential of rate Γ_stat.
* relvar = κ2/κ1², from −ln C = κ1 t − κ2 t²/2 fitted over [0, 2]/Γ_stat: the relative variance of
  a distribution of decay rates (C = ⟨e^{−γt}⟩ has cumulants κ1 = ⟨γ⟩, κ2 = var γ); 0 for one
  exponential.
* beta: the exponent of C = exp(−(Γt)^β) from the slope of ln(−ln C) against ln t over
  (0, 2]/Γ_stat; 1 for one exponential.

Total error (``*_err``): statistical (jackknife, with the sampler's error of Γ_stat propagated)
⊕ extrapolation, the latter |Q_0 − Q(h)| (the extrapolated minus the finest level's value).
``dt_extrapolated`` = 1 where the value is Q_0. ``controlled`` = 1 where the class's values are the
control variate's; there ``ctl_var_ratio`` and ``ctl_var_k`` state the variance it leaves: the
squared ratio of its statistical error to the plain estimate's from the same realizations, of the
ratio and of C(k/Γ_stat).
"""
from __future__ import annotations

import csv
import math
import os
import sys
import time

import numpy as np

# the verdict's words and thresholds are sce's (sce.solve prints the same verdict from the shipped map)
from sce.accuracy import DEPART_MIN, RESOLVED_MAX  # noqa: F401  (the page's thresholds)
from sce.accuracy import dynamic_verdict as verdict

from ..engine.measure import fit_gamma, jackknife
from ..engine.runner import make_executor
from ..multilevel import control_classes
from . import dynamics_plan as DP
from .dynamics_page import (LARGEST_DIR, coverage, draw, dynamic_exponent, page, read_refined,  # noqa: F401
                            scaling_eta)
from .dynamics_plan import DEPARTURE_K, MAIN_WINDOW, TARGET_N1, TARGET_OTHER, WINDOWS  # noqa: F401

__all__ = ["WINDOWS", "DEPARTURE_K", "class_estimates", "pipeline_quantities", "departures", "cumulant_ratio",
           "stretch_exponent", "dynamic_exponent", "verdict", "analyse_cell", "coverage", "read_refined", "scaling_eta", "write_csv",
           "page", "build", "run"]

PROG = "validation.report"


def _interp_log(lags, C, t):
    """ln C at times t (K,) interpolated linearly between lags; C (..., nl, K); nan beyond the lags
    or where C <= 0."""
    i = np.clip(np.searchsorted(lags, t), 1, len(lags) - 1)
    t0, t1 = lags[i - 1], lags[i]
    w = (t - t0) / (t1 - t0)
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.log(np.where(C > 0, C, np.nan))
    idx = np.broadcast_to(i, C.shape[:-2] + (1, C.shape[-1]))
    a = np.take_along_axis(L, idx - 1, axis=-2)[..., 0, :]
    b = np.take_along_axis(L, idx, axis=-2)[..., 0, :]
    return np.where(t <= lags[-1], (1 - w) * a + w * b, np.nan)


def departures(lags, C, gamma, ks=DEPARTURE_K):
    """e^k C(k/Γ) − 1 per class for each k (..., len(ks), K)."""
    return np.stack([np.expm1(k + _interp_log(lags, C, k / gamma)) for k in ks], axis=-2)


def _window(lags, gamma, hi, lo_open=False):
    t = lags[:, None]
    return ((t > 0) if lo_open else (t >= 0)) & (t <= hi / gamma[None, :] * (1 + 1e-12))


def cumulant_ratio(lags, C, gamma, window=MAIN_WINDOW):
    """κ2/κ1² per class from the least-squares fit −ln C = κ1 t − (κ2/2) t² through the origin over
    [0, window]/Γ (C(0) = 1)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        y = -np.log(np.where(C > 0, C, np.nan))
    m = _window(lags, gamma, window) & np.isfinite(y)
    y = np.where(m, y, 0.0)
    t = np.where(m, lags[:, None], 0.0)
    s2, s3, s4 = (t**2).sum(-2), (t**3).sum(-2), (t**4).sum(-2)
    ty, t2y = (t * y).sum(-2), (t**2 * y).sum(-2)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = s2 * s4 - s3**2
        a = (ty * s4 - t2y * s3) / det
        b = (s2 * t2y - s3 * ty) / det
        out = -2.0 * b / a**2
    return np.where(m.sum(-2) >= 4, out, np.nan)


def stretch_exponent(lags, C, gamma, window=MAIN_WINDOW):
    """β of C = exp(−(Γ't)^β): the least-squares slope of ln(−ln C) against ln t over (0, window]/Γ."""
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(-np.log(np.where((C > 0) & (C < 1), C, np.nan)))
        x = np.log(np.where(lags > 0, lags, np.nan))[:, None]
    m = _window(lags, gamma, window, lo_open=True) & np.isfinite(y)
    n = m.sum(-2)
    xm = np.where(m, x, 0.0).sum(-2) / n
    ym = np.where(m, y, 0.0).sum(-2) / n
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(m, x - xm[..., None, :], 0.0)
        beta = (dx * np.where(m, y - ym[..., None, :], 0.0)).sum(-2) / (dx**2).sum(-2)
    return np.where(n >= 3, beta, np.nan)


def names(windows=WINDOWS):
    """The per-level quantities of `pipeline_quantities`, in order (each K values)."""
    return (("gamma_run",) + tuple(f"gamma_dyn_{w:g}" for w in windows)
            + tuple(f"departure_{k}" for k in DEPARTURE_K) + ("relvar", "beta"))


def pipeline_quantities(lags, C, v, gamma, windows=WINDOWS):
    """The quantities `names` of one level (..., len(names), K) from its C (..., nl, K), class
    variances v (..., K) and the reference Γ_stat (K,) of the windows."""
    with np.errstate(divide="ignore"):
        q = [1.0 / (2.0 * v)]
    q += [fit_gamma(lags, C, gamma, (0.0, w)) for w in windows]
    q += list(np.moveaxis(departures(lags, C, gamma), -2, 0))
    q += [cumulant_ratio(lags, C, gamma), stretch_exponent(lags, C, gamma)]
    return np.stack(q, axis=-2)


def class_estimates(Z, lags, gamma, normalise=False, windows=WINDOWS):
    """{name: dict(value, stat, fine, levels, order)} per class from the per-realization level rows
    Z (R, L, 1 + nl, K) (`validation.multilevel.level_rows`; normalise=True for the control
    variate's unnormalised pair means, `control_rows`), lags (nl,), the sampler's Γ_stat (K,).
    value: the extrapolation 2 Q(h) − Q(2h), stat its jackknife error, fine Q(h), levels (L, K),
    order (the observed order log2 of the successive differences; nan with 2 levels)."""
    Z = np.asarray(Z, float)
    R, L, _, K = Z.shape
    lags, gamma = np.asarray(lags, float), np.asarray(gamma, float)
    NAMES = names(windows)
    nq = len(NAMES)

    def f(m):
        v, C = m[..., 0, :], m[..., 1:, :]
        if normalise:
            C = C / v[..., None, :]
        Q = np.stack([pipeline_quantities(lags, C[..., l, :, :], v[..., l, :], gamma, windows) for l in range(L)], axis=-3)
        X = 2.0 * Q[..., -1, :, :] - Q[..., -2, :, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            p = (np.log2((Q[..., -3, :, :] - Q[..., -2, :, :]) / (Q[..., -2, :, :] - Q[..., -1, :, :]))
                 if L >= 3 else np.full_like(X, np.nan))
        return np.concatenate([Q.reshape(Q.shape[:-3] + (-1,)), X.reshape(X.shape[:-2] + (-1,)),
                               p.reshape(p.shape[:-2] + (-1,))], axis=-1)

    with np.errstate(divide="ignore", invalid="ignore"):
        est, err = jackknife(Z, f)
    Q, X, p = np.split(est, [L * nq * K, (L + 1) * nq * K])
    Xe, pe = np.split(err, [L * nq * K, (L + 1) * nq * K])[1:]
    Q = Q.reshape(L, nq, K)
    X, Xe, p, pe = (a.reshape(nq, K) for a in (X, Xe, p, pe))
    return {nm: dict(value=X[i], stat=Xe[i], fine=Q[-1, i], levels=Q[:, i], order=p[i], order_err=pe[i])
            for i, nm in enumerate(NAMES)}


def combine(plain, labels, controlled):
    """The plain estimates with the classes of `controlled` ({class: estimates of that one class})
    replacing theirs: the per-class estimator takes a controlled estimate wherever one exists."""
    out = {nm: {k: np.array(v, float, copy=True) for k, v in d.items()} for nm, d in plain.items()}
    for K, est in controlled.items():
        j = int(np.searchsorted(labels, K))
        for nm in out:
            for k in out[nm]:
                if out[nm][k].ndim == 1:
                    out[nm][k][j] = est[nm][k][0]
                else:
                    out[nm][k][..., j] = est[nm][k][..., 0]
    return out


def _total(d):
    """statistical ⊕ extrapolation (|Q_0 − Q(h)|)."""
    return np.hypot(d["stat"], d["value"] - d["fine"])


def analyse_cell(cell, data, windows=WINDOWS) -> list:
    """The CSV rows of one cell (one per |n|² class) from its cached arrays; windows: the fit windows
    (units of 1/Γ_stat; MAIN_WINDOW is always among them)."""
    windows = tuple(sorted(set(float(w) for w in windows) | {MAIN_WINDOW}))
    labels = np.asarray(data["labels"])
    gs, gse = np.asarray(data["hmc_gamma"], float), np.asarray(data["hmc_gamma_err"], float)
    # Z of cells run before the engine kept P_class: each realization's normalised C(t) (Z_normalise absent)
    est = class_estimates(data["Z"], data["lags"], gs, normalise=bool(data.get("Z_normalise", False)), windows=windows)
    # the controlled classes (cells made before control_all: |n|² = 1 alone, control_classes absent)
    kc = np.atleast_1d(data.get("control_classes", 1))
    ctl = {}
    for j, z, t in control_classes(data["Zc"], data["control_lags"]):
        i = int(np.searchsorted(labels, kc[j]))
        ctl[int(kc[j])] = class_estimates(z, t, gs[i:i + 1], normalise=True, windows=windows)
    plain, est = est, combine(est, labels, ctl)
    rel = gse / gs
    rows = []
    for j, K in enumerate(labels):
        row = dict(g=cell.g, nmax=cell.nmax, n2=int(K), n=math.sqrt(K), gamma_stat=gs[j], gamma_stat_err=gse[j],
                   gamma_stat_run=est["gamma_run"]["value"][j], gamma_stat_run_err=_total(est["gamma_run"])[j],
                   controlled=int(K in ctl), dt_extrapolated=1, levels=cell.levels, dt=cell.dt,
                   realizations=cell.realizations)
        for w in windows:
            d = est[f"gamma_dyn_{w:g}"]
            r = d["value"][j] / gs[j]
            r_err = math.hypot(_total(d)[j] / gs[j], r * rel[j])
            suffix = "" if w == MAIN_WINDOW else f"_w{w:g}"
            row[f"ratio{suffix}"], row[f"ratio{suffix}_err"] = r, r_err
            if w == MAIN_WINDOW:
                row["gamma_dyn"], row["gamma_dyn_err"] = d["value"][j], _total(d)[j]
                row["ratio_order"], row["ratio_order_err"] = d["order"][j], d["order_err"][j]
                # the total error's parts (the refinement plan sizes realizations and levels from them)
                row["ratio_stat"] = math.hypot(d["stat"][j] / gs[j], r * rel[j])
                row["ratio_extrap"] = abs(d["value"][j] - d["fine"][j]) / gs[j]
        for k in DEPARTURE_K:
            d = est[f"departure_{k}"]
            # the sampler's error of Γ_stat moves the time k/Γ_stat: δ ≈ (1 + dep) k ratio δΓ/Γ
            row[f"departure_{k}"] = d["value"][j]
            row[f"departure_{k}_err"] = math.hypot(_total(d)[j], (1 + d["value"][j]) * k * row["ratio"] * rel[j])
        for nm in ("relvar", "beta"):
            row[nm], row[f"{nm}_err"] = est[nm]["value"][j], _total(est[nm])[j]
        # the variance the control variate leaves, relative to the plain estimate of the same
        # realizations: of the ratio and of C(k/Γ_stat) (departure_k is e^k C − 1: the same ratio)
        for col, nm in [("ctl_var_ratio", f"gamma_dyn_{MAIN_WINDOW:g}")] + [(f"ctl_var_{k}", f"departure_{k}")
                                                                             for k in DEPARTURE_K]:
            with np.errstate(divide="ignore", invalid="ignore"):
                row[col] = (est[nm]["stat"][j] / plain[nm]["stat"][j]) ** 2 if K in ctl else math.nan
        rows.append(row)
    return rows


HEAD = ("g", "nmax", "n2", "gamma_stat", "gamma_stat_err", "gamma_stat_run", "gamma_stat_run_err", "gamma_dyn",
        "gamma_dyn_err", "ratio", "ratio_err")
TAIL = ("departure_1", "departure_1_err", "departure_2", "departure_2_err", "departure_3", "departure_3_err",
           "relvar", "relvar_err", "beta", "beta_err", "ratio_order", "ratio_order_err", "ratio_stat", "ratio_extrap",
           "dt_extrapolated",
           "controlled", "ctl_var_ratio", "ctl_var_1", "ctl_var_2", "ctl_var_3", "levels", "dt", "realizations")


def write_csv(path, rows):
    """dynamics_map.csv: HEAD, the ratio of every other window (ratio_w<w>, ratio_w<w>_err), TAIL."""
    extra = sorted({k for r in rows for k in r if k.startswith("ratio_w")}, key=lambda k: (float(k[7:].split("_")[0]), k))
    cols = HEAD + tuple(extra) + TAIL
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([f"{r[c]:.6g}" if isinstance(r[c], float) else r[c] for c in cols])


def build(outdir, cells, argv=(), progress=True, executor=None, run_missing=True, windows=WINDOWS):
    """Run (or load) every cell in plan order (run_missing=False: load only; a set of cells: run those
    alone), then write dynamics_map.csv, the figure and dynamics.md; a planned cell not run shows the
    cached cell of the same g, n_max and seed it replaces (`dynamics_plan.cached_alternative`) and is
    listed as missing. Returns {(g, nmax): rows}."""
    t0 = time.perf_counter()
    cells = list(cells)
    cache = os.path.join(outdir, "cache")
    os.makedirs(cache, exist_ok=True)
    if run_missing:
        for c in cells:
            if run_missing is True or c in run_missing:
                DP.run_cell(c, cache, executor=executor, progress=progress)
    rows_by_cell, missing, measured, shown = {}, [], [0.0, 0.0], []
    for i, c in enumerate(cells):
        d = DP.load_cell(cache, c)
        if d is None:
            # a planned cell not run (--cached-only, --budget) shows the cached cell it replaces, if any
            alt = DP.cached_alternative(cache, c)
            if alt is not None:
                missing.append(c)
                shown.append((c, alt))
                cells[i] = c = alt
                d = DP.load_cell(cache, c)
        if d is None:
            missing.append(c)
        else:
            rows_by_cell[(c.g, c.nmax)] = analyse_cell(c, d, windows)
            measured[0] += d["hmc_seconds"] + d["levels_seconds"]
            measured[1] += DP.cell_cost(c)
    allrows = [r for c in cells for r in rows_by_cell.get((c.g, c.nmax), [])]
    write_csv(os.path.join(outdir, "dynamics_map.csv"), allrows)
    if allrows:
        draw(outdir, allrows)
    budget = sum(DP.cell_cost(c) for c in cells)
    with open(os.path.join(outdir, "dynamics.md"), "w") as fh:
        fh.write(page(cells, rows_by_cell, missing, list(argv), time.perf_counter() - t0, budget, measured, shown,
                      read_refined(os.path.join(outdir, LARGEST_DIR, "dynamics_map.csv"))))
    return rows_by_cell


def _fail(msg) -> int:
    sys.stderr.write(f"{PROG}: error: {msg}\n")
    return 2


def run(args, argv=()) -> int:
    """The ``--dynamics`` command for parsed report arguments; 0, or 2 with a one-line message."""
    windows = getattr(args, "windows", None)
    if windows is not None and not all(0 < w <= 10 for w in windows):
        return _fail(f"--windows must lie in (0, 10], got {','.join(f'{w:g}' for w in windows)}")
    levels = getattr(args, "levels", None)
    if levels is not None and levels < 2:
        return _fail(f"--levels must be an integer >= 2, got {levels}")
    if args.nmax is not None and args.nmax < 2:
        return _fail(f"--nmax must be an integer >= 2, got {args.nmax}")
    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    if getattr(args, "largest_scale", None):
        if args.g or args.nmax is not None or args.quick or args.tiny:
            return _fail("--largest-scale sets its own cells: drop --g, --nmax, --quick")
        try:
            cells = DP.largest_plan(args.largest_scale, seed=args.seed)
        except ValueError as e:
            return _fail(e)
    else:
        gs = tuple(args.g) if args.g else (DP.QUICK_G if args.quick or args.tiny else DP.FULL_G)
        cells = DP.plan(gs, None if args.nmax is None else [args.nmax], quick=args.quick, tiny=args.tiny,
                        seed=args.seed)
    if levels is not None:
        cells = [DP.Cell(**dict(c.__dict__, levels=int(levels))) for c in cells]
    refine_csv = getattr(args, "refine", None)
    if refine_csv:
        if getattr(args, "largest_scale", None):
            return _fail("--refine sizes the map's cells: not with --largest-scale (which refines |n|^2 = 1)")
        try:
            cells = DP.class_plan(refine_csv, cells, TARGET_OTHER)
        except ValueError as e:
            return _fail(e)
    budget = getattr(args, "budget", None)   # checked by validation.report.run
    if args.dry_run:
        tot = 0.0
        for c in cells:
            k = DP.cell_cost(c)
            tot += k
            print(f"cell g={c.g:<6g} nmax={c.nmax} levels={c.levels} dt={c.dt:.4g} T={c.time:.3g} "
                  f"R={c.realizations} hmc_traj={c.trajectories} core-s={k:.0f} key={DP.cell_key(c)}")
        print(f"projected: {tot:.0f} core-s = {tot / 3600:.2f} CPU-hours "
              f"({tot / 60 / max(args.workers, 1):.1f} min on {args.workers} workers)")
        return 0
    try:
        # the cells' realizations run on --workers processes (or --scheduler): bit-identical either way;
        # --cached-only runs nothing, so no pool is started
        cached_only = getattr(args, "cached_only", False)
        run_missing = not cached_only
        if budget is not None and not cached_only:   # the cheapest uncached cells that fit; the others shown as missing
            run_missing = DP.within_budget(cells, os.path.join(args.out, "cache"), budget * 3600.0)
            sys.stderr.write(f"{PROG}: --budget {budget:g} core-hours runs {len(run_missing)} of the uncached cells\n")
        executor, closer = make_executor(args.workers, getattr(args, "scheduler", None),
                                         tasks=0 if not run_missing else max(c.realizations for c in cells))
        try:
            build(args.out, cells, argv=argv, progress=not args.no_progress, windows=windows or WINDOWS,
                  run_missing=run_missing, executor=executor)
        finally:
            closer()
    except (ValueError, RuntimeError, ArithmeticError) as e:
        return _fail(e)
    return 0
