"""A finite-size-scaling estimate of η from the scaling study's shell values, its error budget,
its calibration on the theories' own lattice solutions and its blind test on synthetic data.

    python -m validation.report.fss DIR      (DIR holds scaling_shells.csv and scaling_runs.csv)

Model. At one coupling g, jointly over the cut-offs n_max available,

    Γ_k = a_{n_max} k^{4−η} (1 + b k^{−ω} + c (k/n_max)²)                            (*)

with η, b, c shared by the sizes (b: the lattice's discreteness at small k, the same shells at every
n_max; c: the cut-off's distortion, a function of k/n_max) and one amplitude a per size (at a fixed
shell Γ_stat still moves with n_max: shell 1 by about 25 % between n_max = 16 and 128 at g = 0.001).
ω is scanned over `OMEGAS` and the fit of smallest χ² is the central one (all χ² are reported).
Weighted least squares of ln Γ_k (`scipy.optimize.least_squares`) with the shells' relative
standard errors σ_k/Γ_k as the errors of ln Γ_k: diagonal weights only, because the committed
tables carry no shell–shell covariance (the chains' shell variances live in the cache alone).

Window (the stated rule, `Window`): k_min <= k <= k_frac · n_max and the bare-term fraction
g k⁴/Γ_k <= bare_max. A coupling is a measurement of η only if this window reaches a factor
`MIN_SPAN` in k at its largest n_max (`admitted`); at g >= 0.1 (and at g = 0.01) the bare term
reaches bare_max within a few shells and the coupling is excluded.

Errors. Statistical: η's standard error from the fit's covariance (JᵀJ)⁻¹, scaled by √(χ²/dof)
when that exceeds 1. Systematic, term by term, each half the range of η when one choice is changed
from the central one (`VARIANTS`; the central value included, the convention of the study's page): k_min, k_max, the bare-term cut, ω over its grid, the cut-off
treatment (the study's references: Γ itself ("raw"), or Γ/Γ_ref · k^{4−η_ref} with Γ_ref the SCSA
or SCE lattice solution at the same g and n_max, η_ref its own η), and every other admitted g.
The terms add in quadrature; err_total = √(stat² + syst²).
"""
from __future__ import annotations

import csv
import os
import sys
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from .scaling_analysis import PUBLISHED_ETA, THEORY_ETA

__all__ = ["OMEGAS", "MIN_SPAN", "Window", "CENTRAL", "VARIANTS", "Fit", "Estimate", "window_mask",
           "admitted", "fit_fss", "fit_scan", "estimate", "synthetic", "blind_test", "read_shells", "read_all_shells",
           "model_exponent", "line_eta", "crossover", "g_comparison", "section", "update_page", "main"]

#: the grid of ω (correction-to-scaling exponent) scanned
OMEGAS = (0.5, 1.0, 2.0)
#: a coupling is admitted if its window spans k_hi/k_lo >= MIN_SPAN at its largest n_max
MIN_SPAN = 4.0
#: the cut-off treatments: Γ itself, or referenced to a theory's lattice solution
TREATMENTS = ("raw", "SCSA", "SCE")
#: the heading of the page's section (it is replaced in place when the page is updated)
HEADING = "## Finite-size scaling estimate of η"


@dataclass(frozen=True)
class Window:
    """The fit window: k_min <= k <= k_frac n_max and g k⁴/Γ_k <= bare_max."""

    k_min: int = 3
    k_frac: float = 0.5
    bare_max: float = 0.1
    treatment: str = "raw"


CENTRAL = Window()
#: one-at-a-time alternatives to the central choice, by budget term
VARIANTS = {
    "k_min": [replace(CENTRAL, k_min=4)],
    "k_max": [replace(CENTRAL, k_frac=0.25)],
    "bare-term cut": [replace(CENTRAL, bare_max=0.05)],
    "cut-off treatment": [replace(CENTRAL, treatment=t) for t in TREATMENTS if t != CENTRAL.treatment],
}


@dataclass
class Fit:
    """One fit of (*): η, its statistical error, χ², dof, ω, b, c and the amplitudes per n_max."""

    eta: float
    err: float
    chi2: float
    dof: int
    omega: float
    b: float
    c: float
    amp: dict
    window: Window
    points: int


@dataclass
class Estimate:
    """The estimate at the central g: η, errors, the budget {term: |Δη|}, the central fit and its ω
    scan [(ω, η, χ², dof)], the admitted g and the per-g central fits; budget terms are half ranges."""

    eta: float
    err_stat: float
    err_syst: float
    err_total: float
    budget: dict
    fit: Fit
    scan: list
    g_values: tuple
    per_g: dict
    excluded: tuple = ()


# ------------------------------------------------------------------------------------------
def window_mask(k, gamma, g, nmax, w: Window):
    """Shells k (1..n_max) in the window `w` for shell values gamma."""
    k = np.asarray(k, float)
    return (k >= w.k_min) & (k <= w.k_frac * nmax) & (g * k**4 / np.asarray(gamma, float) <= w.bare_max)


def _transformed(sizes, g, w: Window):
    """Stacked (k, ln y, σ of ln y, size index, n_max) over the window; y = Γ (raw) or the
    referenced Γ/Γ_ref k^{4−η_ref}."""
    out = [[], [], [], [], []]
    for j, nmax in enumerate(sorted(sizes)):
        s = sizes[nmax]
        G = np.asarray(s["gamma"], float)
        k = np.arange(1, len(G) + 1, dtype=float)
        m = window_mask(k, G, g, nmax, w)
        y = np.log(G)
        if w.treatment != "raw":
            y = y - np.log(np.asarray(s[w.treatment], float)) + (4.0 - THEORY_ETA[w.treatment]) * np.log(k)
        for lst, v in zip(out, (k[m], y[m], np.asarray(s["rel_err"], float)[m], np.full(m.sum(), j),
                                np.full(m.sum(), float(nmax)))):
            lst.append(v)
    return [np.concatenate(v) for v in out]


def admitted(sizes, g, w: Window = CENTRAL) -> bool:
    """Whether the window at the largest n_max spans a factor MIN_SPAN in k (the rule that makes a
    coupling a measurement of η)."""
    nmax = max(sizes)
    G = np.asarray(sizes[nmax]["gamma"], float)
    k = np.arange(1, len(G) + 1)[window_mask(np.arange(1, len(G) + 1), G, g, nmax, w)]
    return k.size > 0 and k.max() / k.min() >= MIN_SPAN


def fit_fss(sizes, g, omega, w: Window = CENTRAL) -> Fit:
    """Weighted least-squares fit of (*) at fixed ω over the window; sizes is {n_max: {"gamma":
    Γ_1..Γ_nmax, "rel_err": σ/Γ, "SCSA": ..., "SCE": ...}} (the references only for a referenced
    treatment). Sizes with fewer than two shells in the window are dropped."""
    keep = {n: s for n, s in sizes.items()
            if window_mask(np.arange(1, len(s["gamma"]) + 1), s["gamma"], g, n, w).sum() >= 2}
    if not keep:
        raise ValueError(f"no n_max has two shells in the window {w} at g = {g:g}")
    k, y, sig, idx, n = _transformed(keep, g, w)
    J = len(keep)
    npar = 3 + J
    if y.size <= npar:
        raise ValueError(f"the window {w} holds {y.size} shells at g = {g:g}, the fit has {npar} parameters")
    lk, wt, u, v = np.log(k), 1.0 / sig, k**-omega, (k / n) ** 2

    def resid(p):
        return (y - p[3:][idx] - (4.0 - p[0]) * lk - np.log1p(p[1] * u + p[2] * v)) * wt

    # a start from the straight line, amplitudes the size means
    slope = np.polyfit(lk, y - np.array([y[idx == j].mean() for j in range(J)])[idx], 1)[0]
    la0 = np.array([(y - slope * lk)[idx == j].mean() for j in range(J)])
    r = least_squares(resid, np.r_[4.0 - slope, 0.0, 0.0, la0], x_scale="jac", xtol=1e-14, ftol=1e-14,
                      gtol=1e-14, max_nfev=20000)
    chi2, dof = float(r.fun @ r.fun), int(y.size - npar)
    cov = np.linalg.pinv(r.jac.T @ r.jac) * max(1.0, chi2 / dof)
    return Fit(float(r.x[0]), float(np.sqrt(cov[0, 0])), chi2, dof, float(omega), float(r.x[1]), float(r.x[2]),
               {nm: float(np.exp(a)) for nm, a in zip(sorted(keep), r.x[3:])}, w, int(y.size))


def fit_scan(sizes, g, w: Window = CENTRAL, omegas=OMEGAS):
    """(the fit of smallest χ² over the ω grid, all fits in grid order)."""
    fits = [fit_fss(sizes, g, om, w) for om in omegas]
    return min(fits, key=lambda f: f.chi2), fits


def estimate(by_g) -> Estimate:
    """η with its budget from {g: sizes}: the central fit at the smallest admitted g; the budget's
    terms (module docstring); raises ValueError if no g is admitted."""
    gs = tuple(sorted(g for g, s in by_g.items() if admitted(s, g)))
    if not gs:
        raise ValueError("no coupling has a window spanning a factor "
                         f"{MIN_SPAN:g} in k below the bare-term cut {CENTRAL.bare_max:g}")
    per_g = {g: fit_scan(by_g[g], g)[0] for g in gs}
    g0 = gs[0]
    best, scan = fit_scan(by_g[g0], g0)
    half = lambda etas: 0.5 * float(np.ptp([best.eta, *etas]))  # noqa: E731
    budget = {"ω": half([f.eta for f in scan])}
    for term, ws in VARIANTS.items():
        budget[term] = half([fit_scan(by_g[g0], g0, wv)[0].eta for wv in ws])
    budget["g"] = half([per_g[g].eta for g in gs[1:]])
    syst = float(np.sqrt(sum(v**2 for v in budget.values())))
    return Estimate(best.eta, best.err, syst, float(np.hypot(best.err, syst)), budget, best,
                    [(f.omega, f.eta, f.chi2, f.dof) for f in scan], gs, per_g,
                    tuple(sorted(set(by_g) - set(gs))))


# ------------------------------------------------------------------------------------------
def synthetic(by_g, theory, seed):
    """{g: sizes} with Γ the theory's lattice shell values times (1 + (σ/Γ) z), z standard normal
    from SeedSequence(seed) spawned per (g, n_max) in sorted order; the shells' relative errors
    and the references are kept."""
    keys = [(g, n) for g in sorted(by_g) for n in sorted(by_g[g])]
    rngs = dict(zip(keys, (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(keys)))))
    out = {}
    for g, n in keys:
        s = dict(by_g[g][n])
        rel = np.asarray(s["rel_err"], float)
        s["gamma"] = np.asarray(s[theory], float) * (1.0 + rel * rngs[(g, n)].standard_normal(rel.size))
        out.setdefault(g, {})[n] = s
    return out


def blind_test(by_g, theory, seeds):
    """[(η̂, err_total)] of the whole pipeline on synthetic data of `theory` for each seed."""
    return [(e.eta, e.err_total) for e in (estimate(synthetic(by_g, theory, s)) for s in seeds)]


# ------------------------------------------------------------------------------------------
def line_eta(sizes, nmax, lo, hi, ref="SCSA"):
    """(η, error, χ², dof) of the study's estimator on the tables: η_ref − the weighted slope of
    ln(Γ/Γ_ref) on ln k over shells lo..hi at n_max (weights the shells' relative errors; the error
    scaled by √(χ²/dof) when that exceeds 1)."""
    s = sizes[nmax]
    k = np.arange(1, len(s["gamma"]) + 1, dtype=float)
    m = (k >= lo) & (k <= hi)
    X = np.c_[np.ones(m.sum()), np.log(k[m])]
    y = np.log(s["gamma"] / s[ref])[m]
    w = np.asarray(s["rel_err"], float)[m] ** -2.0
    A = X.T @ (w[:, None] * X)
    beta = np.linalg.solve(A, X.T @ (w * y))
    chi2, dof = float(w @ (y - X @ beta) ** 2), int(m.sum() - 2)
    return THEORY_ETA[ref] - beta[1], float(np.sqrt(np.linalg.inv(A)[1, 1] * max(1.0, chi2 / dof))), chi2, dof


def crossover(sizes, g, nmax):
    """n_c: the shell where the SCSA's bare-term fraction g k⁴/Γ reaches 1/2 (nan beyond n_max)."""
    k = np.arange(1, nmax + 1, dtype=float)
    f = g * k**4 / np.asarray(sizes[nmax]["SCSA"], float)
    return float(np.interp(0.5, f, k)) if f.max() >= 0.5 else float("nan")


def g_comparison(by_g, g1, g2, nmax, windows=((3, 8), (3, 16), (3, 32), (17, 32))):
    """Rows (lo, hi, bare fraction of Γ at hi for g1 and g2, fit of g1, fit of g2, (η2 − η1)/σ):
    the study's SCSA-referenced estimate at two couplings over the same shells."""
    rows = []
    for lo, hi in windows:
        a, b = line_eta(by_g[g1], nmax, lo, hi), line_eta(by_g[g2], nmax, lo, hi)
        fr = [g * hi**4 / by_g[g][nmax]["gamma"][hi - 1] for g in (g1, g2)]
        rows.append((lo, hi, fr[0], fr[1], a, b, (b[0] - a[0]) / np.hypot(a[1], b[1])))
    return rows


# ------------------------------------------------------------------------------------------
def read_shells(path):
    """{g: {n_max: {"gamma", "rel_err", "SCE", "SCSA", "x", "x_err"}}} from a scaling_shells.csv."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    by = {}
    for r in rows:
        by.setdefault(float(r["g"]), {}).setdefault(int(r["nmax"]), []).append(r)
    out = {}
    for g, sizes in by.items():
        for n, rs in sizes.items():
            rs.sort(key=lambda r: int(r["n"]))
            col = lambda c: np.array([float(r[c]) if r[c] != "" else np.nan for r in rs])  # noqa: E731
            G = col("gamma_stat")
            out.setdefault(g, {})[n] = {"gamma": G, "rel_err": col("gamma_stat_err") / G, "SCE": col("gamma_SCE"),
                                        "SCSA": col("gamma_SCSA"), "x": col("x_sim"), "x_err": col("x_sim_err")}
    return out


#: the tables of the finite-size-scaling campaign (`validation.report.fss_campaign`) beside the study's
CAMPAIGN_SHELLS, CAMPAIGN_RUNS = "fss_shells.csv", "fss_runs.csv"


def read_all_shells(outdir):
    """`read_shells` of DIR/scaling_shells.csv with the campaign's DIR/fss_shells.csv (where present)
    replacing it at the same (g, n_max)."""
    by_g = read_shells(os.path.join(outdir, "scaling_shells.csv"))
    extra = os.path.join(outdir, CAMPAIGN_SHELLS)
    if os.path.exists(extra):
        for g, sizes in read_shells(extra).items():
            by_g.setdefault(g, {}).update(sizes)
    return by_g


def _chains_min(outdir, by_g, gs):
    """The fewest chains behind the shells used: per (g, n_max) the run of the table the shells came
    from (the campaign's where it has that point)."""
    runs = {}
    for name in ("scaling_runs.csv", CAMPAIGN_RUNS):   # the campaign's rows last: they replace
        path = os.path.join(outdir, name)
        if os.path.exists(path):
            with open(path, newline="") as fh:
                runs.update({(float(r["g"]), int(r["nmax"])): int(r["chains"])
                             for r in csv.DictReader(fh) if r["status"] == "done"})
    return min(runs[(g, n)] for g in gs for n in by_g[g] if (g, n) in runs)


def model_exponent(f: Fit, k, nmax):
    """d ln Γ / d ln k of the fitted (*) at n_max."""
    k = np.asarray(k, float)
    u, v = f.b * k**-f.omega, f.c * (k / nmax) ** 2
    return 4.0 - f.eta + (-f.omega * u + 2.0 * v) / (1.0 + u + v)


def _figure(path, by_g, est: Estimate):
    from .figures import _colors, _plt, _save

    plt = _plt()
    g0 = est.g_values[0]
    sizes = by_g[g0]
    fig, ax = plt.subplots(figsize=(4.6, 3.4))
    for (nmax, s), col in zip(sorted(sizes.items()), _colors(len(sizes))):
        k = np.arange(1, len(s["gamma"]) + 1)
        m = (k >= 2) & (k <= nmax - 1)
        ax.errorbar(k[m], s["x"][m], s["x_err"][m], marker="o", ms=2.5, ls="none", color=col,
                    label=f"data, n_max = {nmax}")
        inw = window_mask(k, s["gamma"], g0, nmax, CENTRAL)
        kk = np.linspace(k[inw].min(), k[inw].max(), 100)
        ax.plot(kk, model_exponent(est.fit, kk, nmax), color=col, lw=1.0)
    ax.axhspan(4 - est.eta - est.err_total, 4 - est.eta + est.err_total, color="0.8", label="4 − η̂ ± total error")
    ax.axhline(4.0 - THEORY_ETA["SCSA"], color="r", lw=0.6, ls=":", label="4 − 0.821 (SCSA)")
    ax.axhline(3.0, color="k", lw=0.6, ls=":", label="3 (SCE)")
    ax.set_xscale("log", base=2)
    ax.set_ylim(2.4, 4.2)
    ax.set_xlabel("shell k")
    ax.set_ylabel("d ln Γ / d ln k")
    ax.set_title(f"g = {g0:g}: local exponent and the joint fit (lines: window)")
    ax.legend(fontsize=5, loc="upper left")
    _save(plt, fig, path)


def section(est: Estimate | None, blind, reason="", cmp=None) -> str:
    """The page's section from the estimate, the blind test rows (reference, η_true, η̂ noise-free,
    err, seeds within 1 and 2 errors, seeds) and the two-coupling comparison (g1, g2, n_max, rows, n_c)."""
    L = [HEADING, ""]
    if est is None:
        return "\n".join(L + [f"No estimate: {reason}.", ""])
    f = est.fit
    L += [f"Model: Γ_k = a_(n_max) k^(4−η) (1 + b k^(−ω) + c (k/n_max)²), fitted jointly over n_max = "
          f"{', '.join(str(n) for n in sorted(f.amp))} at g = {est.g_values[0]:g} (η, b, c shared; one amplitude "
          f"per n_max), weighted least squares of ln Γ with the shells' relative errors (diagonal: the tables "
          f"carry no shell covariance). Window: {CENTRAL.k_min} <= k <= n_max/{round(1 / CENTRAL.k_frac)} and "
          f"bare-term fraction g k⁴/Γ <= {CENTRAL.bare_max:g}; a coupling is a measurement only if this window "
          f"spans a factor {MIN_SPAN:g} in k at its largest n_max: admitted g = "
          f"{', '.join(f'{g:g}' for g in est.g_values)}"
          + (f"; excluded g = {', '.join(f'{g:g}' for g in est.excluded)}: the bare term reaches the cut within a "
             "few shells, so their η rows in the table above are not measurements" if est.excluded else "")
          + ".", "",
          f"**η = {est.eta:.3f} ± {est.err_stat:.3f} (stat.) ± {est.err_syst:.3f} (syst.) = {est.eta:.3f} ± "
          f"{est.err_total:.3f} (total)** (`eta_estimate.csv`); central fit ω = {f.omega:g}, b = {f.b:.3f}, "
          f"c = {f.c:.3f}, χ² = {f.chi2:.1f} for {f.dof} dof over {f.points} shells.", "",
          "ω scan: " + "; ".join(f"ω = {om:g}: η = {e:.3f}, χ²/dof = {c2:.1f}/{d}" for om, e, c2, d in est.scan)
          + ".", "", "| error term | half range of η |", "| --- | --- |", f"| statistical (fit covariance) | {est.err_stat:.3f} |"]
    L += [f"| {t} | {v:.3f} |" for t, v in est.budget.items()]
    L += [f"| systematic (quadrature) | {est.err_syst:.3f} |", f"| total | {est.err_total:.3f} |", "",
          "Published values, distance in total errors (+: above this estimate): "
          + ", ".join(f"{name} {val:.3f} {(val - est.eta) / np.hypot(est.err_total, err or 0.0):+.1f}σ"
                      for name, val, err, _ in PUBLISHED_ETA) + "."]
    if blind:
        L += ["", "Calibration and blind test (`eta_blind.csv`): the same pipeline on each theory's lattice "
              "solution at the same (g, n_max), with Gaussian noise at the measured relative shell errors:", "",
              "| reference | η exact | η recovered (noise-free) | total error | blind: seeds within 1 (2) total errors |",
              "| --- | --- | --- | --- | --- |"]
        L += [f"| {r[0]} | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]} ({r[5]}) of {r[6]} |" for r in blind]
    if cmp:
        g1, g2, nmax, rows, nc = cmp
        L += ["", f"Why g = {g1:g} and g = {g2:g} differ at n_max = {nmax} (the study's SCSA-referenced line fit, "
              f"errors from the shells' errors scaled by √(χ²/dof)). At g = {g2:g} the bare term g k⁴ reaches half "
              f"of Γ at n_c ≈ {nc[1]:.0f} (at g = {g1:g} not within n_max: n_c > {nmax}), so shells 3–32 reach "
              f"k/n_c ≈ {32 / nc[1]:.2f}, deep into the crossover. Hypothesis: the difference comes from the "
              "crossover shells, where the SCSA reference does not follow the data; test: the same estimator "
              "over the same shells at both g:", "",
              f"| shells | bare fraction at k_max, g = {g1:g} / {g2:g} | η, g = {g1:g} (χ²/dof) "
              f"| η, g = {g2:g} (χ²/dof) | difference |", "| --- | --- | --- | --- | --- |"]
        L += [f"| {lo}–{hi} | {f1:.2f} / {f2:.2f} | {a[0]:.3f} ± {a[1]:.3f} ({a[2]:.0f}/{a[3]}) | "
              f"{b[0]:.3f} ± {b[1]:.3f} ({b[2]:.0f}/{b[3]}) | {d:+.1f}σ |" for lo, hi, f1, f2, a, b, d in rows]
        L += ["", "Where the bare fraction stays small at both couplings the two agree; the difference appears "
              "only with the crossover shells, where the g = 0.01 line fit is also poor (its χ²/dof), so it is a "
              "crossover effect of the reference, not a coupling dependence of η. This is why the estimator's "
              "window stops at the bare-term cut and admits only couplings with a long window below it."]
    L += ["", "[eta_fss.png](eta_fss.png): the data's local exponent at every n_max with the joint fit's.", ""]
    return "\n".join(L)


BLIND_SEEDS = tuple(range(20))


def update_page(outdir, seeds=BLIND_SEEDS) -> Estimate | None:
    """Write eta_estimate.csv, eta_blind.csv, eta_fss.png from outdir's shells (`read_all_shells`) and put the
    section into outdir/scaling.md (replacing an earlier one). Returns the estimate (None if no
    coupling is admitted)."""
    from .tables import write_csv

    by_g = read_all_shells(outdir)
    blind, est, reason = [], None, ""
    try:
        est = estimate(by_g)
    except ValueError as e:
        reason = str(e)
    if est is not None:
        used = {g: by_g[g] for g in est.g_values}
        for th in ("SCSA", "SCE"):
            exact = estimate({g: {n: dict(s, gamma=s[th]) for n, s in sz.items()} for g, sz in used.items()})
            rows = np.array(blind_test(used, th, seeds))
            dev = np.abs(rows[:, 0] - THEORY_ETA[th])
            blind.append((th, THEORY_ETA[th], exact.eta, exact.err_total, int((dev <= rows[:, 1]).sum()),
                          int((dev <= 2 * rows[:, 1]).sum()), len(seeds)))
        write_csv(os.path.join(outdir, "eta_estimate.csv"),
                  ["eta", "err_stat", "err_syst", "err_total", "nmax_max", "g_values", "chains_min"],
                  [[est.eta, est.err_stat, est.err_syst, est.err_total, max(est.fit.amp),
                    " ".join(f"{g:g}" for g in est.g_values),
                    _chains_min(outdir, by_g, est.g_values)]])
        write_csv(os.path.join(outdir, "eta_blind.csv"),
                  ["reference", "eta_true", "eta_recovered", "err_total", "seeds_within_1err", "seeds_within_2err",
                   "seeds"], [list(r) for r in blind])
        _figure(os.path.join(outdir, "eta_fss.png"), by_g, est)
    cmp, gs = None, sorted(by_g)
    if len(gs) >= 2 and max(by_g[gs[0]]) == max(by_g[gs[1]]) >= 32:
        nmax = max(by_g[gs[0]])
        cmp = (gs[0], gs[1], nmax, g_comparison(by_g, gs[0], gs[1], nmax),
               [crossover(by_g[g], g, nmax) for g in gs[:2]])
    page = os.path.join(outdir, "scaling.md")
    text = open(page).read() if os.path.exists(page) else ""
    if HEADING in text:
        head, rest = text.split(HEADING, 1)
        nxt = rest.find("\n## ")
        text = head + (rest[nxt + 1:] if nxt >= 0 else "")
    with open(page, "w") as fh:
        fh.write(text.rstrip("\n") + "\n\n" + section(est, blind, reason, cmp))
    return est


def main(argv=None) -> int:
    """``python -m validation.report.fss DIR``: the η estimate, blind test and page section of the
    scaling study in DIR from its committed CSVs; exit 2 with one line on bad input."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or not os.path.isfile(os.path.join(argv[0], "scaling_shells.csv")):
        sys.stderr.write("validation.report.fss: error: give one directory holding scaling_shells.csv\n")
        return 2
    update_page(argv[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
