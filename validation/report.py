"""The validation report: sec:simulations of the paper regenerated, with the solved SCE (and the
screened SCSA) drawn beside the simulation, and the theories' errors measured (issues 7 and 8).

    python -m validation.report --out DIR [--quick] [--g LIST] [--nmax N] [--workers W]
                                [--scheduler ADDRESS] [--seed S] [--statics hmc|langevin]
                                [--dry-run] [--no-progress]

writes DIR/report.md, PNG figures and CSV tables beside it, and caches every simulation in
DIR/cache/ (keyed by its parameters: a rerun only redraws, an interrupted run resumes).

Contents (figure numbers as in the paper): Fig. 1 static structure factor (eq:static fit fits,
n^-3/n^-4 guides, SCE discrete-shell and continuous lines, SCSA); Fig. 2 C_n(t) at g = 0.5 with
exponential fits; Fig. 3 Γ_dyn (eq:Gamma fit); Fig. 4 Γ_dyn/Γ_stat per exact |n|² class with the
initial decay rate (= Γ_stat exactly) and the departure of C(t) from one exponential; Fig. 5
C(g), A(g) with eq:A heuristic; Fig. 6 the theories' accuracy, sim/theory per shell; a table of
every run. All verdicts in the text are generated from the numbers.

Simulations: dynamics from the Langevin simulator (``validation.simulate``, ETD with the SCE
operator, exact dealiasing, dt = ``validation.coarse_dt``); statics by default from exact Hybrid Monte Carlo
of the same equilibrium density exp(-2E) (``validation.report_hmc``: no time-step bias, and the
only way to reach a 5% error on Γ_stat at n = 1 for small g within the budget), with the Langevin
statics shown beside it as a check of the dynamics' dt bias.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import report_runs as RR

QUICK_G = (0.05, 0.5, 5.0)
QUICK_NMAX = 8
FULL_G = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
FULL_NMAX = 20
FIT_WINDOW = (0.0, 2.0)   # Γ_dyn fit window, units of 1/Γ_stat (the simulator's default)
DPI = 100
QI_MAX_GDT = 0.05         # initial-rate check only where Γ_stat dt_sample <= this


def tau_max(g):
    return 1.0 / (1.0 + g)


# ------------------------------------------------------------------------------------------
# the plan
def plan(gs, nmax, *, quick=False, seed=2024, statics="hmc", tiny=False):
    """The runs of a report. Deterministic (it defines the cache keys).

    Langevin (dynamics): dt = validation.coarse_dt (0.1/Gamma_nl; its time-step bias of the
    statics is measured against HMC in the report), R = 4 realizations (one chunk each, so two workers stay busy), burn-in
    2 τ_max from the SCE Gaussian state, measured duration T per realization set by a budget of
    realization-steps per g (S_quick = 1.2e5, S_full = 4e5): T = clip(S dt/R − burn-in, T_min, 32)
    with T_min = 2 (quick) or 1 (full). HMC (statics): R = 4 chains, 600 (quick) or 2000
    (full) trajectories after 50/100 burn-in, ε = 0.2, L = 8.
    tiny: a smoke-test plan (very short runs) for the test suite.
    """
    from validation import coarse_dt

    runs = []
    for i, g in enumerate(gs):
        s = seed + 1000 * i
        dt = coarse_dt(g, nmax)
        burn = 2.0 * tau_max(g)
        if tiny:
            T, burn, R = 4.0 * tau_max(g), 2.0 * tau_max(g), 4
        else:
            R = 4
            budget = 1.2e5 if quick else 4e5
            tmin = 2.0 if quick else 1.0
            T = min(max(budget * dt / R - burn, tmin), 32.0)
        max_lag = min(T / 2.0, 6.0 * tau_max(g))
        runs.append(RR.langevin_run(g, nmax, time=T, burn_in=burn, realizations=R, seed=s, dt=dt,
                                    max_lag=max_lag, fit_window=FIT_WINDOW, role="dynamics"))
        if statics == "hmc":
            ntraj, nburn = (300, 20) if tiny else ((600, 50) if quick else (2000, 100))
            runs.append(RR.hmc_run(g, nmax, trajectories=ntraj, burn_in=nburn, realizations=4,
                                   seed=s + 1, role="statics"))
    return runs


# ------------------------------------------------------------------------------------------
# analysis helpers
def wls_cubic_quartic(n, gamma, sigma=None):
    """eq:static fit / eq:Gamma fit: Γ = C n³ + A n⁴ by weighted LS (σ; relative if None).

    Returns (C, A, C_err, A_err, chi2_per_dof); the errors are the propagated data errors
    (no rescaling by χ²) -- NaN for relative LS. Same estimator as sce.analysis.fit_cubic_quartic.
    """
    n = np.asarray(n, float)
    gamma = np.asarray(gamma, float)
    ok = np.isfinite(gamma) & (gamma > 0)
    have_sigma = sigma is not None and np.all(np.isfinite(np.asarray(sigma)[ok])) and np.all(np.asarray(sigma)[ok] > 0)
    s = np.asarray(sigma, float)[ok] if have_sigma else gamma[ok]
    n, y = n[ok], gamma[ok]
    if n.size < 2:
        return (math.nan,) * 5
    M = np.stack([n**3, n**4], axis=1) / s[:, None]
    coef, *_ = np.linalg.lstsq(M, y / s, rcond=None)
    C, A = (float(c) for c in coef)
    chi2 = float(np.sum(((C * n**3 + A * n**4 - y) / s) ** 2))
    dof = max(n.size - 2, 1)
    if have_sigma:
        cov = np.linalg.inv(M.T @ M)
        Ce, Ae = float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))
    else:
        Ce = Ae = math.nan
    return C, A, Ce, Ae, chi2 / dof


def interp_logt(t, C, t0):
    """C at times t0 (per column) by linear interpolation in t of C (lags t, shape (L, K))."""
    out = np.full(C.shape[1], np.nan)
    for k in range(C.shape[1]):
        if np.isfinite(t0[k]) and t[0] <= t0[k] <= t[-1]:
            out[k] = np.interp(t0[k], t, C[:, k])
    return out


def fit_line(t, C, gamma_ref, window):
    """(a, Γ) of ln C = a − Γ t over window/Γ_ref, uniform in t (same weighting as
    validation.measure.fit_gamma; a is the intercept, for drawing the fit)."""
    sp = np.empty_like(t)
    sp[1:-1] = 0.5 * (t[2:] - t[:-2])
    sp[0] = 0.5 * (t[1] - t[0])
    sp[-1] = t[-1] - t[-2]
    lo, hi = window[0] / gamma_ref, window[1] / gamma_ref
    m = (t >= lo * (1 - 1e-12)) & (t <= hi * (1 + 1e-12)) & (C > 0)
    if m.sum() < 3:
        return math.nan, math.nan
    w = sp[m]
    y = np.log(C[m])
    tt = t[m]
    tb, yb = np.average(tt, weights=w), np.average(y, weights=w)
    G = -np.sum(w * (tt - tb) * (y - yb)) / np.sum(w * (tt - tb) ** 2)
    return float(yb + G * tb), float(G)


@dataclass
class GResult:
    """Everything the report says about one g."""

    g: float
    nmax: int
    regime: str
    lang: object
    lang_meta: dict
    hmc: object = None
    hmc_meta: dict = None
    theories: dict = field(default_factory=dict)
    missing: dict = field(default_factory=dict)
    num: dict = field(default_factory=dict)


def analyse(gr: GResult):
    """Fill gr.num: statics, dynamics, fits, ratios to every theory."""
    L, H, nmax = gr.lang, gr.hmc, gr.nmax
    d = gr.num
    k = np.asarray(L.shells, float)
    d["k"] = k
    src = H if H is not None else L
    d["stat_source"] = "HMC" if H is not None else "Langevin"
    d["Gs"], d["Gs_e"] = np.asarray(src.shell_gamma_static, float), np.asarray(src.shell_gamma_static_err, float)
    d["S"], d["S_e"] = np.asarray(src.shell_variance, float), np.asarray(src.shell_variance_err, float)
    d["GsL"], d["GsL_e"] = np.asarray(L.shell_gamma_static, float), np.asarray(L.shell_gamma_static_err, float)
    if H is not None:
        # dt bias of the Langevin statics relative to the exact sampler
        d["dtbias"] = d["GsL"] / d["Gs"] - 1.0
        d["dtbias_e"] = np.hypot(d["GsL_e"] / d["Gs"], d["GsL"] * d["Gs_e"] / d["Gs"] ** 2)
    n2 = np.asarray(L.classes, float)
    sel = np.sqrt(n2) <= nmax + 1e-9
    d["n2"] = n2[sel]
    d["cn"] = np.sqrt(n2[sel])
    d["csel"] = sel
    g_ = lambda a: np.asarray(a, float)[sel]  # noqa: E731
    d["Gd"], d["Gd_e"] = g_(L.class_gamma_dynamic), g_(L.class_gamma_dynamic_err)
    d["Gsc"], d["Gsc_e"] = g_(L.class_gamma_static), g_(L.class_gamma_static_err)
    d["Gi"], d["Gi_e"] = g_(L.class_gamma_initial), g_(L.class_gamma_initial_err)
    d["q"] = d["Gd"] / d["Gsc"]
    d["q_e"] = np.abs(d["q"]) * np.hypot(d["Gd_e"] / d["Gd"], d["Gsc_e"] / d["Gsc"])
    d["qi"] = d["Gi"] / d["Gsc"]
    d["qi_e"] = np.abs(d["qi"]) * np.hypot(d["Gi_e"] / d["Gi"], d["Gsc_e"] / d["Gsc"])
    # the 3-point slope on lags 0, dt_s, 2 dt_s resolves -dC/dt(0+) only if Γ dt_s << 1 (its
    # relative truncation error is ~ (Γ dt_s)²/3); the ETD step allows Γ dt >> 1 at large g
    dts = float(L.dt) * float(getattr(L, "sample_every", 1))
    d["dt_sample"] = dts
    d["qi_ok"] = d["Gsc"] * dts <= QI_MAX_GDT
    d["qi"] = np.where(d["qi_ok"], d["qi"], np.nan)
    d["qi_e"] = np.where(d["qi_ok"], d["qi_e"], np.nan)
    t = np.asarray(L.lags, float)
    C = np.asarray(L.class_C, float)[:, sel]
    Ce = np.asarray(L.class_C_err, float)[:, sel]
    for j in (1, 2):
        t0 = j / d["Gsc"]
        ok = t0 >= 4.0 * dts  # resolved by the lags
        d[f"dep{j}"] = np.where(ok, interp_logt(t, C, t0) * math.e**j - 1.0, np.nan)
        d[f"dep{j}_e"] = np.where(ok, interp_logt(t, Ce, t0) * math.e**j, np.nan)
    # fits
    d["fit_stat"] = wls_cubic_quartic(k, d["Gs"], d["Gs_e"])
    d["fit_dyn"] = wls_cubic_quartic(d["cn"], d["Gd"], d["Gd_e"])
    C_s = d["fit_stat"][0]
    d["A_heur"] = gr.g - 3.0 * C_s / (4.0 * nmax)
    for name, th in gr.theories.items():
        tg = th.shell_gamma
        d[f"{name}_shell"] = tg
        d[f"{name}_class"] = th.class_gamma[sel]
        d[f"{name}_fit"] = wls_cubic_quartic(k, tg, None)
        d[f"rs_{name}"] = d["Gs"] / tg
        d[f"rs_{name}_e"] = d["Gs_e"] / tg
        d[f"rd_{name}"] = d["Gd"] / th.class_gamma[sel]
        d[f"rd_{name}_e"] = d["Gd_e"] / th.class_gamma[sel]


# ------------------------------------------------------------------------------------------
# words from numbers
def pm(x, e, digits=2, pct=False):
    """'x ± e' (percent if pct) with e rounded to `digits` significant figures."""
    if pct:
        x, e = 100 * x, 100 * e
    if not np.isfinite(e) or e <= 0:
        return f"{x:.3g}" + (" %" if pct else "")
    dec = max(0, digits - 1 - int(math.floor(math.log10(e))))
    dec = min(dec, 6)
    return f"{x:.{dec}f} ± {e:.{dec}f}" + (" %" if pct else "")


def over_under(ratio, err, what, theory="SCE", where="", nsig=2.0):
    """Sentence: does `theory` over/underestimate `what` (ratio = sim/theory)?"""
    dev = ratio - 1.0
    if not np.isfinite(dev):
        return f"the {theory} comparison for {what}{where} is not available"
    if np.isfinite(err) and abs(dev) <= nsig * err:
        return (f"the {theory} agrees with the simulated {what}{where} within the statistical error "
                f"(sim/{theory} = {pm(ratio, err, 2)})")
    # sim/theory < 1: the theory's Γ is larger -> it overestimates Γ
    verb = "overestimates" if dev < 0 else "underestimates"
    off = abs(1.0 / ratio - 1.0)
    off_e = err / ratio**2
    return (f"the {theory} {verb} {what}{where} by {pm(off, off_e, 2, pct=True)} "
            f"(sim/{theory} = {pm(ratio, err, 2)})")


def favour(d, kind, names=("SCE", "SCSA"), nsig=2.0):
    """Per shell/class: which theory the data favour (|dev| smaller and the theories' predictions
    differ by more than nsig data errors). Returns (counts dict, list of (index, winner))."""
    a, b = names
    ra, rb = d.get(f"r{kind}_{a}"), d.get(f"r{kind}_{b}")
    if ra is None or rb is None:
        return None, []
    ea, eb = d[f"r{kind}_{a}_e"], d[f"r{kind}_{b}_e"]
    res = []
    cnt = {a: 0, b: 0, "neither": 0}
    for i in range(len(ra)):
        if not (np.isfinite(ra[i]) and np.isfinite(rb[i])):
            continue
        da, db = abs(ra[i] - 1), abs(rb[i] - 1)
        sig = max(ea[i], eb[i]) if np.isfinite(ea[i]) else 0.0
        if abs(da - db) > nsig * sig and abs(ra[i] - rb[i]) > nsig * sig:
            w = a if da < db else b
        else:
            w = "neither"
        cnt[w] += 1
        res.append((i, w))
    return cnt, res


# ------------------------------------------------------------------------------------------
# figures
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "legend.fontsize": 6, "axes.titlesize": 9,
                         "lines.markersize": 3.5, "errorbar.capsize": 1.5})
    return plt


def _colors(n):
    plt = _plt()
    cm = plt.get_cmap("viridis")
    return [cm(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


THEORY_STYLE = {"SCE": dict(ls="--", lw=1.0), "SCSA": dict(ls="-.", lw=1.0)}


def n_cont(nmax):
    """The n grid of the continuous theory curves."""
    return np.linspace(1.0, float(nmax), 200)


def fig_static(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    cols = _colors(len(results))
    nn = None
    any_cscsa = False
    for c, gr in zip(cols, results):
        d = gr.num
        k = d["k"]
        ax[0].errorbar(k, d["S"], yerr=d["S_e"], fmt="o", color=c, label=f"g = {gr.g:g}")
        C, A = d["fit_stat"][:2]
        kk = np.linspace(1, k[-1], 200)
        ax[0].plot(kk, 1 / (2 * (C * kk**3 + A * kk**4)), "-", color=c, lw=0.8)
        # compensated panel: n^3 <|xi|^2> with the theories
        ax[1].errorbar(k, k**3 * d["S"], yerr=k**3 * d["S_e"], fmt="o", color=c)
        for name, st in THEORY_STYLE.items():
            if f"{name}_shell" in d:
                ax[1].plot(k, k**3 / (2 * d[f"{name}_shell"]), color=c, **st)
        kk = n_cont(gr.nmax)
        gc = d["cont"].get("SCE")
        if gc is not None:
            ax[1].plot(kk, kk**3 / (2 * gc), ":", color=c, lw=0.9)
        gcs = d["cont"].get("SCSA")
        if gcs is not None:
            ax[1].plot(kk, kk**3 / (2 * gcs), color=c, ls=(0, (1, 2, 4, 2)), lw=0.6)
            any_cscsa = True
        nn = k
    if nn is not None:
        y0 = results[0].num["S"][0]
        ax[0].plot(nn, y0 * nn**-3.0, "k--", lw=0.7, label=r"$\propto n^{-3}$")
        ax[0].plot(nn, y0 * nn**-4.0, "k:", lw=0.9, label=r"$\propto n^{-4}$")
    ax[0].set(xscale="log", yscale="log", xlabel="n (shell)", ylabel=r"$\langle\xi_n\xi_{-n}\rangle$",
              title="(a) static structure factor, fits of eq:static fit")
    ax[0].legend(ncol=2)
    h = [plt.Line2D([], [], color="k", marker="o", ls="", label="simulation"),
         plt.Line2D([], [], color="k", ls="--", label="SCE, discrete shell"),
         plt.Line2D([], [], color="k", ls=":", label="SCE, continuous")]
    if any("SCSA_shell" in gr.num for gr in results):
        h.append(plt.Line2D([], [], color="k", ls="-.", label="SCSA, discrete shell"))
    if any_cscsa:
        h.append(plt.Line2D([], [], color="k", ls=(0, (1, 2, 4, 2)), lw=0.6, label="SCSA, continuum"))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel="n (shell)", ylabel=r"$n^3\langle\xi_n\xi_{-n}\rangle$",
              title="(b) compensated, with the solved theories")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_correlation(gr, path, ns=(1, 2, 3, 4, 5)):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    L = gr.lang
    t = np.asarray(L.lags, float)
    n2all = np.asarray(L.classes, float)
    cols = _colors(len(ns))
    for c, n in zip(cols, ns):
        j = np.flatnonzero(n2all == n * n)
        if j.size == 0:
            continue
        j = int(j[0])
        Cj = np.asarray(L.class_C, float)[:, j]
        Cje = np.asarray(L.class_C_err, float)[:, j]
        Gs = float(np.asarray(L.class_gamma_static)[j])
        m = (t <= 3.0 / Gs) & (Cj > 0)
        ax[0].errorbar(t[m], Cj[m], yerr=Cje[m], fmt="o", color=c, label=f"|n|² = {n * n}")
        a, G = fit_line(t, Cj, Gs, FIT_WINDOW)
        tt = np.linspace(0, 3.0 / Gs, 100)
        ax[0].plot(tt, np.exp(a - G * tt), "-", color=c, lw=0.9)
        # (b): C e^{Γ_stat t} vs Γ_stat t -- flat at 1 for one exponential with the exact initial slope
        x = Gs * t[m]
        ax[1].errorbar(x, Cj[m] * np.exp(x), yerr=Cje[m] * np.exp(x), fmt="o", color=c)
        ax[1].plot(Gs * tt, np.exp(a - (G - Gs) * tt), "-", color=c, lw=0.9)
        for name, st in THEORY_STYLE.items():
            if name in gr.theories:
                gth = float(np.asarray(gr.theories[name].class_gamma)[j])
                ax[0].plot(tt, np.exp(-gth * tt), color=c, **st)
                ax[1].plot(Gs * tt, np.exp(-(gth - Gs) * tt), color=c, **st)
    ax[0].set(yscale="log", xlabel=r"$\bar t$", ylabel=r"$C_n(t)$ (normalised, per exact $|n|^2$ class)",
              title=f"(a) Fig. 2, g = {gr.g:g}: solid = exponential fit on t in [0, 2]/Γ_stat")
    ax[0].set_ylim(bottom=max(1e-3, ax[0].get_ylim()[0]))
    ax[0].legend()
    h = [plt.Line2D([], [], color="k", ls="-", label="exponential fit")]
    h += [plt.Line2D([], [], color="k", label=f"{nm}: $e^{{-\\Gamma_{{{nm}}} t}}$", **st)
          for nm, st in THEORY_STYLE.items() if nm in gr.theories]
    ax[1].legend(handles=h, handlelength=3)
    ax[1].axhline(1.0, color="k", lw=0.6)
    ax[1].set(yscale="log", xlabel=r"$\Gamma^{stat} t$", ylabel=r"$C(t)\,e^{\Gamma^{stat} t}$",
              title="(b) departure from the single exponential with the exact initial slope")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_gamma_dyn(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    cols = _colors(len(results))
    for c, gr in zip(cols, results):
        d = gr.num
        n = d["cn"]
        ax[0].errorbar(n, d["Gd"], yerr=d["Gd_e"], fmt="o", color=c, label=f"g = {gr.g:g}")
        C, A = d["fit_dyn"][:2]
        meas = np.isfinite(d["Gd"])
        nn = np.linspace(1, n[meas].max() if meas.any() else n[-1], 200)  # the fit where there are data
        ax[0].plot(nn, C * nn**3 + A * nn**4, "-", color=c, lw=0.8)
        ax[1].errorbar(n, d["Gd"] / n**3, yerr=d["Gd_e"] / n**3, fmt="o", color=c)
        for name, st in THEORY_STYLE.items():
            if f"{name}_class" in d:
                o = np.argsort(n)
                ax[1].plot(n[o], d[f"{name}_class"][o] / n[o] ** 3, color=c, **st)
    n = results[0].num["cn"]
    y0 = results[0].num["Gd"][0]
    ax[0].plot(n, y0 * n**3, "k--", lw=0.7, label=r"$\propto n^3$")
    ax[0].plot(n, y0 * n**4, "k:", lw=0.9, label=r"$\propto n^4$")
    ax[0].set(xscale="log", yscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)", ylabel=r"$\Gamma^{dyn}$",
              title="(a) Fig. 3: decay rates, fits of eq:Gamma fit")
    ax[0].legend(ncol=2)
    h = [plt.Line2D([], [], color="k", marker="o", ls="", label="simulation"),
         plt.Line2D([], [], color="k", ls="--", label="SCE (class harmonic mean)")]
    if any("SCSA_class" in gr.num for gr in results):
        h.append(plt.Line2D([], [], color="k", ls="-.", label="SCSA"))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel=r"$|n|$", ylabel=r"$\Gamma^{dyn}/|n|^3$",
              title="(b) compensated, with the theories")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_quasilinear(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.0))
    cols = _colors(len(results))
    for i, (c, gr) in enumerate(zip(cols, results)):
        d = gr.num
        n = d["cn"] * (1 + 0.012 * (i - len(results) / 2))  # small offsets so bars do not overlap
        ax[0].errorbar(n, d["q"], yerr=d["q_e"], fmt="o", color=c, label=f"g = {gr.g:g}")
        ax[1].errorbar(n, d["qi"], yerr=d["qi_e"], fmt="o", color=c)
        ax[2].errorbar(n, d["dep2"], yerr=d["dep2_e"], fmt="o", color=c)
    for a in ax[:2]:
        a.axhline(1.0, color="k", lw=0.7)
    ax[2].axhline(0.0, color="k", lw=0.7)
    lo, hi = FIT_WINDOW
    ax[0].set(xscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)", ylabel=r"$\Gamma^{dyn}/\Gamma^{stat}$",
              title=f"(a) quasi-linearity, fit window t in [{lo:g}, {hi:g}]/Γ_stat")
    ax[1].set(xscale="log", xlabel=r"$|n|$", ylabel=r"$-\dot C(0^+)/\Gamma^{stat}$",
              title="(b) initial decay rate (exact identity: 1)")
    ax[2].set(xscale="log", xlabel=r"$|n|$", ylabel=r"$e^{2}\,C(2/\Gamma^{stat}) - 1$",
              title="(c) departure from one exponential at t = 2/Γ_stat")
    ax[0].legend(ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_fit_parameters(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.0))
    g = np.array([gr.g for gr in results])
    nmax = results[0].nmax
    fs = np.array([gr.num["fit_stat"] for gr in results])
    fd = np.array([gr.num["fit_dyn"] for gr in results])
    ax[0].errorbar(g, fs[:, 0], yerr=fs[:, 2], fmt="b+", ms=6, label="static fit (eq:static fit)")
    ax[0].errorbar(g, fd[:, 0], yerr=fd[:, 2], fmt="ro", mfc="none", label="dynamic fit (eq:Gamma fit)")
    ax[1].errorbar(g, fs[:, 1], yerr=fs[:, 3], fmt="b+", ms=6, label="static fit")
    ax[1].errorbar(g, fd[:, 1], yerr=fd[:, 3], fmt="ro", mfc="none", label="dynamic fit")
    ax[1].plot(g, [gr.num["A_heur"] for gr in results], "k-", lw=0.8,
               label=r"eq:A heuristic $g - 3C_{stat}/(4n_{max})$")
    for name, st in THEORY_STYLE.items():
        key = f"{name}_fit"
        if all(key in gr.num for gr in results):
            ft = np.array([gr.num[key] for gr in results])
            ax[0].plot(g, ft[:, 0], color="g" if name == "SCE" else "m", label=f"{name} (fit to its shells)", **st)
            ax[1].plot(g, ft[:, 1], color="g" if name == "SCE" else "m", label=f"{name}", **st)
    ax[0].set(xscale="log", xlabel="g", ylabel="C(g)", title=f"(a) C(g), n_max = {nmax}")
    ax[1].set(xscale="log", yscale="symlog", xlabel="g", ylabel="A(g)",
              title="(b) A(g) (symlog: A may be negative)")
    ax[1].set_yscale("symlog", linthresh=1e-2)
    for a in ax:
        a.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_accuracy(results, names, path):
    plt = _plt()
    ncol = max(1, len(names))
    fig, ax = plt.subplots(2, ncol, figsize=(5 * ncol, 7), squeeze=False)
    cols = _colors(len(results))
    for j, name in enumerate(names):
        for i, (c, gr) in enumerate(zip(cols, results)):
            d = gr.num
            if f"rs_{name}" not in d:
                continue
            off = 1 + 0.012 * (i - len(results) / 2)
            ax[0, j].errorbar(d["k"] * off, d[f"rs_{name}"], yerr=d[f"rs_{name}_e"], fmt="o-", lw=0.5,
                              color=c, label=f"g = {gr.g:g}")
            ax[1, j].errorbar(d["cn"] * off, d[f"rd_{name}"], yerr=d[f"rd_{name}_e"], fmt="o", color=c)
        ax[0, j].set(xscale="log", xlabel="n (shell)", ylabel=f"Γ_stat(sim) / Γ({name}, discrete shell)",
                     title=f"statics vs {name}")
        ax[1, j].set(xscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)",
                     ylabel=f"Γ_dyn(sim) / Γ({name}, class)", title=f"dynamics vs {name}")
        for a in ax[:, j]:
            a.axhline(1.0, color="k", lw=0.7)
        ax[0, j].legend(ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


# ------------------------------------------------------------------------------------------
# the markdown
def _table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(out)


def _f(x, p=4):
    return "–" if x is None or not np.isfinite(x) else f"{x:.{p}g}"


def write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def report_text(results, names, missing_names, runs_table, args, wall, outdir):
    nmax = results[0].nmax
    L = []
    A = L.append
    import sce

    A(f"# Validation report: simulation vs the SCE{' and the SCSA' if 'SCSA' in names else ''}")
    A("")
    A(f"Generated by `python -m validation.report {' '.join(args)}` (package `sce` {sce.__version__}), "
      f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; report wall time {wall:.0f} s "
      f"(simulation time summed over runs: {sum(r[-3] for r in runs_table):.0f} s of stepping).")
    A("")
    A(f"Model: eq:langevin equ nondim on the box lattice |n_x|, |n_y| <= n_max = {nmax} "
      f"({(2 * nmax + 1)}×{(2 * nmax + 1)} modes), exact dealiasing. "
      f"g = {', '.join(f'{gr.g:g}' for gr in results)} "
      f"(regimes by sce.analysis.regime: " +
      ", ".join(f"{gr.g:g} {gr.regime}" for gr in results) + ").")
    A("")
    A("**How the numbers are made.** Shell k = the modes with round(|n|) = k over the full plane "
      "(stored n_y > 0 modes weighted 2, n_y = 0 modes 1); Γ_stat = 1/(2·mean over the shell of "
      "⟨|ξ_n|²⟩) (eq:Gamma static), compared with the harmonic mean of the theory's Γ_n over the same "
      "modes (like with like). Dynamics per exact |n|² class (a shell mixes different Γ and its C(t) is "
      "a sum of exponentials): each mode's C(t) normalised by its own variance, then averaged; "
      f"Γ_dyn = −slope of ln C over t ∈ [{FIT_WINDOW[0]:g}, {FIT_WINDOW[1]:g}]/Γ_stat (uniform in t). "
      "Errors are standard errors over independent realizations (jackknife for fitted rates); ratios "
      "of two measured quantities propagate both errors as if independent (conservative).")
    A("")
    src = results[0].num["stat_source"]
    if src == "HMC":
        A("**Statics from exact sampling.** The static Γ_stat of Figs. 1, 5, 6 comes from Hybrid Monte "
          "Carlo of the equilibrium density ∝ exp(−2E) (`validation.report_hmc`; Metropolis-corrected, "
          "so free of time-step bias, and preconditioned by the SCE so that the slow shell-1 modes "
          "decorrelate in a few trajectories). The Langevin runs (dynamics) measure Γ_stat too; their "
          "difference from HMC is the dynamics' time-step bias plus noise, tabulated in § 8. "
          "Fig. 4 uses the Langevin run's own Γ_stat (same run, same dt).")
        A("")
    if missing_names:
        for nm, why in missing_names.items():
            A(f"*{nm}: {why}; its lines and columns are omitted.*")
        A("")

    # ---- headline
    A("## Headline")
    A("")
    for gr in results:
        d = gr.num
        e = d["Gs_e"][0] / d["Gs"][0]
        parts = [f"- **g = {gr.g:g}** ({gr.regime}): Γ_stat(shell 1) = {pm(d['Gs'][0], d['Gs_e'][0], 2)} "
                 f"({100 * e:.2g} % s.e., {d['stat_source']})"]
        for nm in names:
            if f"rs_{nm}" in d:
                parts.append(over_under(d[f"rs_{nm}"][0], d[f"rs_{nm}_e"][0], "Γ_stat", nm, " at shell 1"))
        j1 = int(np.flatnonzero(d["n2"] == 1)[0]) if np.any(d["n2"] == 1) else 0
        parts.append(f"Γ_dyn/Γ_stat at |n|² = 1: {pm(d['q'][j1], d['q_e'][j1], 2)}")
        A("; ".join(parts) + ".")
    A("")

    # ---- 1. statics
    A("## 1. Static structure factor (Fig. 1)")
    A("")
    A("![Fig. 1](fig1_static.png)")
    A("")
    A("Symbols: simulation with error bars; (a) solid lines: fits of eq:static fit "
      "⟨ξξ⟩ = 1/(2(Cn³ + An⁴)) weighted by the errors, dashed/dotted guides ∝ n⁻³ and n⁻⁴; (b) n³⟨ξξ⟩ "
      "with the SCE discrete-shell values (dashed), the continuous SCE (dotted)"
      + (", the SCSA discrete shell (dash-dot) and continuum (fine dash-dot)" if "SCSA" in names else "")
      + ". The continuous curves are Γ(|n|) at the shell index; the discrete shell values are the "
      "harmonic means over the shell's modes (shell 1 contains |n| = 1 and √2), which is why they differ at small n.")
    A("")
    rows = []
    for gr in results:
        C, Af, Ce, Ae, chi = gr.num["fit_stat"]
        rows.append([f"{gr.g:g}", pm(C, Ce, 2), pm(Af, Ae, 2), f"{chi:.3g}",
                     "∞" if Af == 0 else f"{abs(C / Af):.3g}"])
    A(_table(["g", "C (static fit)", "A (static fit)", "χ²/dof", "n_c = |C/A|"], rows))
    A("")
    chis = [gr.num["fit_stat"][4] for gr in results]
    bad = [f"{gr.g:g}" for gr, c in zip(results, chis) if c > 3]
    A("The two-parameter form eq:static fit " + (
        f"describes the data within errors at every g (χ²/dof <= {max(chis):.2g})." if not bad else
        f"is rejected by the data at g = {', '.join(bad)} (χ²/dof up to {max(chis):.3g} with the "
        "simulation's error bars): with small errors the curvature of Γ_n is not exactly Cn³ + An⁴."))
    A("")

    # ---- 2. C(t)
    g2 = min(results, key=lambda gr: abs(math.log(gr.g / 0.5)))
    A(f"## 2. Time correlation at g = {g2.g:g} (Fig. 2)")
    A("")
    A("![Fig. 2](fig2_correlation.png)")
    A("")
    d = g2.num
    rows = []
    for n in (1, 2, 3, 4, 5):
        j = np.flatnonzero(d["n2"] == n * n)
        if j.size:
            j = int(j[0])
            rows.append([n * n, pm(d["Gd"][j], d["Gd_e"][j]), pm(d["Gsc"][j], d["Gsc_e"][j]),
                         pm(d["q"][j], d["q_e"][j]), pm(d["dep2"][j], d["dep2_e"][j])])
    A(_table(["|n|²", "Γ_dyn", "Γ_stat (same run)", "Γ_dyn/Γ_stat", "e²C(2/Γ_stat) − 1"], rows))
    A("")

    # ---- 3. Γ_dyn
    A("## 3. Dynamic decay rates (Fig. 3)")
    A("")
    A("![Fig. 3](fig3_gamma_dyn.png)")
    A("")
    rows = []
    for gr in results:
        C, Af, Ce, Ae, chi = gr.num["fit_dyn"]
        rows.append([f"{gr.g:g}", pm(C, Ce, 2), pm(Af, Ae, 2), f"{chi:.3g}"])
    A(_table(["g", "C (dynamic fit)", "A (dynamic fit)", "χ²/dof"], rows))
    A("")
    res = []
    for gr in results:
        d = gr.num
        ok = np.isfinite(d["Gd"])
        res.append(f"g = {gr.g:g}: |n| <= {d['cn'][ok].max():.3g} ({int(ok.sum())} of {ok.size} classes)"
                   if ok.any() else f"g = {gr.g:g}: none")
    A("Γ_dyn is measured where the lags resolve the decay (at least three lags inside the fit window, "
      "i.e. Γ·dt ≲ 1; the ETD step integrates faster linear decay exactly but samples it too coarsely "
      "to fit): " + "; ".join(res) + ". The fits of eq:Gamma fit use these classes, weighted by their errors.")
    A("")

    # ---- 4. quasi-linearity
    A("## 4. Quasi-linearity Γ_dyn/Γ_stat (Fig. 4)")
    A("")
    A("![Fig. 4](fig4_quasilinearity.png)")
    A("")
    A(f"Fit window: t ∈ [{FIT_WINDOW[0]:g}, {FIT_WINDOW[1]:g}]/Γ_stat of each class (C from 1 to ≈ e⁻²). "
      "(b) the initial decay rate −dC/dt(0⁺) (3-point formula on the first two lags; shown only for "
      f"classes with Γ_stat·dt <= {QI_MAX_GDT:g}, where that formula resolves it) equals Γ_stat by an "
      "exact identity of equilibrium overdamped dynamics, whatever the nonlinearity; (c) the departure of "
      "C from the single exponential e^(−Γ_stat t) that the SCE predicts, at t = 2/Γ_stat.")
    A("")
    rows = []
    allq, allqe, alld = [], [], []
    for gr in results:
        d = gr.num
        j1 = int(np.argmin(d["n2"]))
        hi = d["cn"] >= max(2.0, 0.5 * gr.nmax)
        w = 1 / d["q_e"][hi] ** 2
        ok = np.isfinite(w) & np.isfinite(d["q"][hi])
        qhi = np.sum(w[ok] * d["q"][hi][ok]) / np.sum(w[ok]) if ok.any() else math.nan
        qhie = 1 / math.sqrt(np.sum(w[ok])) if ok.any() else math.nan
        wi = 1 / d["qi_e"] ** 2
        oki = np.isfinite(wi) & np.isfinite(d["qi"])
        qi = np.sum(wi[oki] * d["qi"][oki]) / np.sum(wi[oki]) if oki.any() else math.nan
        qie = 1 / math.sqrt(np.sum(wi[oki])) if oki.any() else math.nan
        rows.append([f"{gr.g:g}", pm(d["q"][j1], d["q_e"][j1]), pm(qhi, qhie), pm(qi, qie),
                     pm(d["dep1"][j1], d["dep1_e"][j1]), pm(d["dep2"][j1], d["dep2_e"][j1])])
        allq.append((gr.g, d["q"][j1], d["q_e"][j1], qhi, qhie))
        d["q_hi"], d["q_hi_e"], d["qi_mean"], d["qi_mean_e"] = qhi, qhie, qi, qie
        alld.append((gr.g, d["dep2"][j1], d["dep2_e"][j1]))
        allqe.append((gr.g, qi, qie))
    A(_table(["g", "Γ_dyn/Γ_stat, |n|² = 1", f"same, |n| >= max(2, n_max/2) (weighted mean)",
              "−Ċ(0⁺)/Γ_stat (all classes, weighted mean)", "e C(1/Γ_stat) − 1, |n|² = 1",
              "e² C(2/Γ_stat) − 1, |n|² = 1"], rows))
    A("")
    A(_quasilinear_words(allq, alld, allqe))
    A("")

    # ---- 5. C(g), A(g)
    A("## 5. Fit parameters C(g), A(g) (Fig. 5)")
    A("")
    A("![Fig. 5](fig5_fit_parameters.png)")
    A("")
    rows = []
    for gr in results:
        d = gr.num
        r = [f"{gr.g:g}", pm(d["fit_stat"][1], d["fit_stat"][3]), pm(d["fit_dyn"][1], d["fit_dyn"][3]),
             _f(d["A_heur"])]
        for nm in names:
            r.append(_f(d[f"{nm}_fit"][1]) if f"{nm}_fit" in d else "–")
        rows.append(r)
    A(_table(["g", "A static", "A dynamic", "eq:A heuristic g − 3C_stat/(4n_max)"]
             + [f"A of the {nm} (fit to its shells)" for nm in names], rows))
    A("")
    A(_A_words(results, names))
    A("")

    # ---- 6. accuracy
    A("## 6. The theories' accuracy (Fig. 6)")
    A("")
    A("![Fig. 6](fig6_accuracy.png)")
    A("")
    A("Ratios sim/theory per shell (statics) and per class (dynamics); a ratio below 1 means the theory's Γ is "
      "too large (it overestimates Γ, i.e. underestimates the fluctuations). Full tables: "
      "`table_statics.csv`, `table_dynamics.csv`.")
    A("")
    hdr = ["g", "shell n", "Γ_stat (sim)"]
    for nm in names:
        hdr += [f"Γ_{nm}", f"Γ_stat/Γ_{nm}"]
    rows = []
    for gr in results:
        d = gr.num
        picks = sorted(set([1, 2, 3, max(1, gr.nmax // 2), gr.nmax]))
        for kk in picks:
            i = kk - 1
            r = [f"{gr.g:g}", kk, pm(d["Gs"][i], d["Gs_e"][i], 2)]
            for nm in names:
                if f"rs_{nm}" in d:
                    r += [_f(d[f"{nm}_shell"][i], 5), pm(d[f"rs_{nm}"][i], d[f"rs_{nm}_e"][i], 2)]
                else:
                    r += ["–", "–"]
            rows.append(r)
    A(_table(hdr, rows))
    A("")
    hdr = ["g", "|n|²", "Γ_dyn (sim)"]
    for nm in names:
        hdr += [f"Γ_dyn/Γ_{nm}"]
    rows = []
    for gr in results:
        d = gr.num
        for n2 in (1, 2, 4, 9):
            j = np.flatnonzero(d["n2"] == n2)
            if not j.size:
                continue
            j = int(j[0])
            r = [f"{gr.g:g}", n2, pm(d["Gd"][j], d["Gd_e"][j], 2)]
            for nm in names:
                r.append(pm(d[f"rd_{nm}"][j], d[f"rd_{nm}_e"][j], 2) if f"rd_{nm}" in d else "–")
            rows.append(r)
    A(_table(hdr, rows))
    A("")
    A(_accuracy_words(results, names))
    A("")

    # ---- 7. runs
    A("## 7. Runs")
    A("")
    A(_table(["kind", "g", "n_max", "integrator", "dealiasing", "dt", "steps (+burn-in)", "realizations",
              "seed", "wall s", "version", "key"],
             [r[:-3] + [f"{r[-3]:.1f}", r[-2], r[-1]] for r in runs_table]))
    A("")
    A("`kind` langevin: `validation.simulate` (ETD with the SCE linear operator, dt = the largest power of 2 "
      "<= 0.1/Γ_nl, `validation.coarse_dt`; steps = measured steps after "
      "burn-in, per realization); hmc: `validation.report_hmc` (dt column = leapfrog ε, steps = "
      "trajectories × leapfrog steps). Wall s = CPU time spent stepping, summed over realizations/chains. "
      "Results are cached in `cache/` under the key (hash of the resolved parameters and version).")
    A("")

    # ---- 8. checks
    if results[0].hmc is not None:
        A("## 8. Check: Langevin statics against exact sampling (time-step bias)")
        A("")
        rows = []
        for gr in results:
            d = gr.num
            b, be = d["dtbias"], d["dtbias_e"]
            z = np.abs(b) / be
            i = int(np.nanargmax(np.abs(b)))
            ok = np.isfinite(be) & (be > 0)
            chi = float(np.mean((b[ok] / be[ok]) ** 2)) if ok.any() else math.nan
            rows.append([f"{gr.g:g}", f"{gr.lang.dt:.3g}", pm(b[0], be[0], 2, pct=True),
                         f"{i + 1}: " + pm(b[i], be[i], 2, pct=True), f"{chi:.3g}",
                         int(np.sum(z > 3))])
        A(_table(["g", "dt", "Γ_L/Γ_HMC − 1, shell 1", "largest |bias| (shell: value)",
                  "mean (bias/err)² over shells", "shells beyond 3σ"], rows))
        A("")
        A("Both samplers target the same density exp(−2E). A mean (bias/err)² near 1 means the Langevin "
          "statics agree with the exact sampler within errors; a systematic difference is a bias of the Langevin "
          "run (its time step, or incomplete equilibration from the SCE start), since HMC is exact for any "
          "leapfrog step (its acceptance: " + ", ".join(
              f"{gr.hmc.acceptance:.2f} at g = {gr.g:g}" for gr in results) + ").")
        A("")
    return "\n".join(L) + "\n"


def _quasilinear_words(allq, alld, allqe):
    s = []
    sig = [(g, q, e) for g, q, e, *_ in allq if np.isfinite(e) and abs(q - 1) > 2 * e]
    if sig:
        s.append("At |n|² = 1 the fitted Γ_dyn differs from Γ_stat by more than two standard errors at g = "
                 + ", ".join(f"{g:g} ({pm(q, e, 2)})" for g, q, e in sig) + "; at the other g it is 1 within errors.")
    else:
        s.append("At |n|² = 1 the fitted Γ_dyn equals Γ_stat within two standard errors at every g "
                 "(the shell-1 errors of the dynamics are the largest in the report).")
    hi = [(g, q, e) for g, _, _, q, e in allq if np.isfinite(e) and np.isfinite(q)]
    below = [(g, q, e) for g, q, e in hi if q < 1 - 2 * e]
    above = [(g, q, e) for g, q, e in hi if q > 1 + 2 * e]
    if below:
        s.append("At the large-|n| classes (|n| >= max(2, n_max/2)) Γ_dyn/Γ_stat is significantly below 1 at g = "
                 + ", ".join(f"{g:g} ({pm(q, e, 2)})" for g, q, e in below)
                 + ": there C(t) decays more slowly than e^(−Γ_stat t) within the window.")
    if above:
        s.append("It is significantly above 1 at g = " + ", ".join(f"{g:g} ({pm(q, e, 2)})" for g, q, e in above) + ".")
    rest = [f"{g:g}" for g, q, e in hi if abs(q - 1) <= 2 * e]
    if rest:
        s.append("At large |n| it is 1 within two standard errors at g = " + ", ".join(rest) + ".")
    okq = [(g, q, e) for g, q, e in allqe if np.isfinite(e) and e > 0]
    if okq:
        worst = max(okq, key=lambda x: abs(x[1] - 1))
        zs = max(abs(q - 1) / e for _, q, e in okq)
        s.append("The initial decay rate satisfies the exact identity −Ċ(0⁺) = Γ_stat to within "
                 f"{100 * abs(worst[1] - 1):.2g} % at every g (largest deviation {pm(worst[1] - 1, worst[2], 2, pct=True)} "
                 f"at g = {worst[0]:g}, {zs:.2g} standard errors at most; the estimator's own discretisation "
                 f"error is O(Γ_stat·dt) <= {QI_MAX_GDT:g} here).")
    pos = [(g, x, e) for g, x, e in alld if np.isfinite(e) and x > 2 * e]
    neg = [(g, x, e) for g, x, e in alld if np.isfinite(e) and x < -2 * e]
    if pos:
        s.append("At |n|² = 1, C(t) lies above e^(−Γ_stat t) at t = 2/Γ_stat by "
                 + ", ".join(f"{100 * x:.2g} ± {100 * e:.2g} % at g = {g:g}" for g, x, e in pos) + ".")
    if neg:
        s.append("At |n|² = 1, C(t) lies below e^(−Γ_stat t) at t = 2/Γ_stat at g = "
                 + ", ".join(f"{g:g} ({100 * x:.2g} ± {100 * e:.2g} %)" for g, x, e in neg) + ".")
    if not pos and not neg:
        s.append("At |n|² = 1, C(t) is the single exponential e^(−Γ_stat t) within errors up to t = 2/Γ_stat at every g.")
    s.append("For the paper's quasi-linearity claim this means: the equality of the initial decay rate and Γ_stat is "
             "an identity (it holds for any nonlinearity and tests the simulation, not the SCE); the nontrivial "
             "content of quasi-linearity is how close C(t) stays to one exponential, which the ratios and "
             "departures above measure, for the stated window.")
    return " ".join(s)


def _A_words(results, names):
    s = []
    diff = []
    for gr in results:
        d = gr.num
        As, Ase = d["fit_stat"][1], d["fit_stat"][3]
        Ad, Ade = d["fit_dyn"][1], d["fit_dyn"][3]
        diff.append((gr.g, Ad - As, math.hypot(Ase, Ade) if np.isfinite(Ase) and np.isfinite(Ade) else math.nan))
    sig = [(g, x, e) for g, x, e in diff if np.isfinite(e) and abs(x) > 2 * e]
    if sig:
        s.append("A_dyn − A_stat is significant (> 2σ) at g = " + ", ".join(
            f"{g:g} ({pm(x, e, 2)})" for g, x, e in sig) + ".")
        if all(x < 0 for _, x, _ in sig):
            s.append("Everywhere it is significant A_dyn < A_stat, the sign the paper reports.")
    else:
        s.append("A_dyn and A_stat agree within two standard errors at every g.")
    negd = [gr.g for gr in results if gr.num["fit_dyn"][1] < 0]
    negs = [gr.g for gr in results if gr.num["fit_stat"][1] < 0]
    if negd:
        s.append("The dynamic A is negative at g = " + ", ".join(f"{g:g}" for g in negd) + ".")
    if negs:
        s.append("The static A is negative at g = " + ", ".join(f"{g:g}" for g in negs) + ".")
    # heuristic vs the static fit
    hv = [(gr.g, gr.num["A_heur"], gr.num["fit_stat"][1], gr.num["fit_stat"][3]) for gr in results]
    ok = [(g, h, a, e) for g, h, a, e in hv if np.isfinite(e)]
    if ok:
        far = [(g, h, a, e) for g, h, a, e in ok if abs(h - a) > 2 * e]
        s.append("The heuristic eq:A heuristic " + (
            "matches the static A within 2σ at every g." if not far else
            "misses the static A by more than 2σ at g = " + ", ".join(f"{g:g} ({h:.3g} vs {a:.3g})" for g, h, a, e in far) + "."))
    ident_ok = all(abs(gr.num.get("qi_mean", math.nan) - 1) < 0.02 for gr in results
                   if np.isfinite(gr.num.get("qi_mean", math.nan)))
    qhis = [(gr.g, gr.num.get("q_hi", math.nan), gr.num.get("q_hi_e", math.nan)) for gr in results]
    s.append("What the data say about the open A(g) question: the SCE predicts Γ_dyn = Γ_stat for every mode, so "
             "it predicts A_dyn = A_stat; any gap is outside first-order SCE by construction.")
    if ident_ok:
        s.append("Because the measured initial decay rates equal Γ_stat (§ 4, to < 2 %), a gap between the "
                 "fitted Γ_dyn and Γ_stat can only come from C(t) bending away from one exponential inside the "
                 f"fit window [{FIT_WINDOW[0]:g}, {FIT_WINDOW[1]:g}]/Γ_stat; it is a property of the window, "
                 "not a renormalised rate.")
    sigq = [(g, q, e) for g, q, e in qhis if np.isfinite(e) and abs(q - 1) > 2 * e]
    if sigq:
        s.append("Here the gap at large |n|, which controls A, is Γ_dyn/Γ_stat − 1 = "
                 + ", ".join(f"{pm(q - 1, e, 2, pct=True)} at g = {g:g}" for g, q, e in sigq) + ".")
    return " ".join(s)


def _accuracy_words(results, names):
    s = []
    by_reg = {}
    for gr in results:
        by_reg.setdefault(gr.regime, []).append(gr)
    for nm in names:
        for reg, grs in by_reg.items():
            parts = []
            for gr in grs:
                d = gr.num
                if f"rs_{nm}" not in d:
                    continue
                r, e = d[f"rs_{nm}"], d[f"rs_{nm}_e"]
                off = np.abs(1 / r - 1)
                i = int(np.nanargmax(off))
                parts.append(f"at g = {gr.g:g} " + over_under(r[0], e[0], "Γ_stat", nm, " at shell 1")
                             + f"; its largest static error is at shell {i + 1} ({pm(1 / r[i] - 1, e[i] / r[i] ** 2, 2, pct=True)} "
                             f"in Γ_{nm}/Γ_sim − 1) and the rms over shells is {100 * math.sqrt(np.nanmean((1 / r - 1) ** 2)):.2g} %")
            if parts:
                s.append(f"**{nm}, {reg} regime:** " + "; ".join(parts) + ".")
        for reg, grs in by_reg.items():
            parts = []
            for gr in grs:
                d = gr.num
                if f"rd_{nm}" not in d:
                    continue
                r, e = d[f"rd_{nm}"], d[f"rd_{nm}_e"]
                j = int(np.argmin(d["n2"]))
                parts.append(f"at g = {gr.g:g} " + over_under(r[j], e[j], "Γ_dyn", nm, " at |n|² = 1"))
            if parts:
                s.append(f"**{nm} dynamics, {reg} regime:** " + "; ".join(parts) + ".")
    if len(names) >= 2:
        a, b = names[:2]
        for kind, what in (("s", "Γ_stat (per shell)"), ("d", "Γ_dyn (per class)")):
            parts = []
            for gr in results:
                cnt, lst = favour(gr.num, kind, (a, b))
                if cnt is None:
                    continue
                wb = [i for i, w in lst if w == b]
                lab = (lambda i: int(gr.num["k"][i])) if kind == "s" else (lambda i: int(gr.num["n2"][i]))
                ra, rb = gr.num[f"r{kind}_{a}"], gr.num[f"r{kind}_{b}"]
                ma = 100 * np.nanmedian(np.abs(ra - 1))
                mb = 100 * np.nanmedian(np.abs(rb - 1))
                desc = (f"g = {gr.g:g}: {b} closer at {cnt[b]}, {a} closer at {cnt[a]}, indistinguishable at "
                        f"{cnt['neither']} (median |sim/theory − 1|: {a} {ma:.2g} %, {b} {mb:.2g} %)")
                if wb and kind == "s":
                    desc += f" ({b} wins shells {lab(wb[0])}–{lab(wb[-1])})" if len(wb) > 1 else f" ({b} wins shell {lab(wb[0])})"
                parts.append(desc)
            if parts:
                s.append(f"**Which theory the data favour, {what}** (closer to the data, and the two "
                         f"predictions differ by > 2σ): " + "; ".join(parts) + ".")
        dev = []
        for gr in results:
            d = gr.num
            ok = np.isfinite(d["q"]) & np.isfinite(d["q_e"]) & (np.abs(d["q"] - 1) > 2 * d["q_e"])
            if ok.any():
                j = int(np.argmax(np.where(ok, np.abs(d["q"] - 1), -1)))
                dev.append(f"g = {gr.g:g}: {int(ok.sum())} of {int(np.isfinite(d['q']).sum())} classes, largest "
                           f"{pm(d['q'][j] - 1, d['q_e'][j], 2, pct=True)} at |n|² = {int(d['n2'][j])}")
        s.append(f"**Quasi-linearity Γ_dyn/Γ_stat:** both theories predict exactly 1 (both are Gaussian, "
                 f"single-exponential closures), so neither is favoured; "
                 + ("the data depart from 1 by more than 2σ at " + "; ".join(dev) + " — outside both theories."
                    if dev else "the data are 1 within 2σ at every class and g, as both predict."))
    return "\n\n".join(s)


# ------------------------------------------------------------------------------------------
def runs_table_rows(plan_runs, results_by_key):
    rows = []
    for r in plan_runs:
        k = RR.run_key(r)
        res, meta = results_by_key[k]
        sp = meta["resolved"]
        if r.kind == "langevin":
            rows.append(["langevin", f"{r.g:g}", r.nmax, sp["integrator"] + "/" + sp["operator"], sp["dealias"],
                         f"{sp['dt']:.4g}", f"{sp['steps']} (+{sp['burn_in_steps']})", sp["realizations"],
                         sp["seed"], float(meta["wall_seconds"]), meta["version"], k])
        else:
            rows.append(["hmc", f"{r.g:g}", r.nmax, f"HMC L={sp['nleap']}", sp["dealias"], f"ε={sp['eps']:g}",
                         f"{sp['trajectories']}×{sp['nleap']} (+{sp['burn_in']} traj.)", sp["realizations"],
                         sp["seed"], float(meta["wall_seconds"]), meta["version"], k])
    return rows


def build_report(outdir, gs, nmax, *, quick=False, workers=2, scheduler=None, seed=2024,
                 statics="hmc", progress=True, tiny=False, argv=(), executor=None):
    """Run (or load) the plan, analyse, draw, write DIR/report.md. Returns the list of GResult."""
    from sce.analysis import regime

    from .bridge import cached_theories

    t0 = time.perf_counter()
    os.makedirs(outdir, exist_ok=True)
    runs = plan(gs, nmax, quick=quick, seed=seed, statics=statics, tiny=tiny)
    closer = lambda: None  # noqa: E731
    if executor is None:
        executor, closer = RR.make_executor(workers, scheduler)
    try:
        from .engine.runner import InlineExecutor

        parallel = not isinstance(executor, InlineExecutor)  # threads only help with real workers
        got = RR.execute(runs, os.path.join(outdir, "cache"), executor, parallel=parallel, progress=progress)
    finally:
        closer()
    results = []
    missing_all = {}
    for g in gs:
        lr = [r for r in runs if r.g == float(g) and r.kind == "langevin"][0]
        hr = [r for r in runs if r.g == float(g) and r.kind == "hmc"]
        L, Lm = got[RR.run_key(lr)]
        H, Hm = got[RR.run_key(hr[0])] if hr else (None, None)
        th, miss, cont = cached_theories(float(g), nmax, os.path.join(outdir, "cache"), n_cont(nmax))
        missing_all.update(miss)
        gr = GResult(float(g), nmax, regime(g, nmax), L, Lm, H, Hm, th, miss)
        gr.num["cont"] = cont
        analyse(gr)
        results.append(gr)
    names = [nm for nm in ("SCE", "SCSA") if all(nm in gr.theories for gr in results)]
    missing_names = {nm: why for nm, why in missing_all.items() if nm not in names}
    fig_static(results, os.path.join(outdir, "fig1_static.png"))
    g2 = min(results, key=lambda gr: abs(math.log(gr.g / 0.5)))
    fig_correlation(g2, os.path.join(outdir, "fig2_correlation.png"))
    fig_gamma_dyn(results, os.path.join(outdir, "fig3_gamma_dyn.png"))
    fig_quasilinear(results, os.path.join(outdir, "fig4_quasilinearity.png"))
    fig_fit_parameters(results, os.path.join(outdir, "fig5_fit_parameters.png"))
    fig_accuracy(results, names, os.path.join(outdir, "fig6_accuracy.png"))
    # CSV tables
    hdr = ["g", "n", "gamma_stat", "gamma_stat_err", "source", "gamma_stat_langevin", "gamma_stat_langevin_err"]
    for nm in names:
        hdr += [f"gamma_{nm}", f"ratio_{nm}", f"ratio_{nm}_err"]
    rows = []
    for gr in results:
        d = gr.num
        for i, kk in enumerate(d["k"]):
            r = [gr.g, int(kk), d["Gs"][i], d["Gs_e"][i], d["stat_source"], d["GsL"][i], d["GsL_e"][i]]
            for nm in names:
                r += [d[f"{nm}_shell"][i], d[f"rs_{nm}"][i], d[f"rs_{nm}_e"][i]]
            rows.append(r)
    write_csv(os.path.join(outdir, "table_statics.csv"), hdr, rows)
    hdr = ["g", "n2", "gamma_dyn", "gamma_dyn_err", "gamma_stat", "gamma_stat_err", "ratio_dyn_stat",
           "ratio_dyn_stat_err", "gamma_initial", "gamma_initial_err", "dep1", "dep1_err", "dep2", "dep2_err"]
    for nm in names:
        hdr += [f"gamma_{nm}", f"ratio_dyn_{nm}", f"ratio_dyn_{nm}_err"]
    rows = []
    for gr in results:
        d = gr.num
        for j, n2 in enumerate(d["n2"]):
            r = [gr.g, int(n2)] + [d[x][j] for x in ("Gd", "Gd_e", "Gsc", "Gsc_e", "q", "q_e", "Gi", "Gi_e",
                                                     "dep1", "dep1_e", "dep2", "dep2_e")]
            for nm in names:
                r += [d[f"{nm}_class"][j], d[f"rd_{nm}"][j], d[f"rd_{nm}_e"][j]]
            rows.append(r)
    write_csv(os.path.join(outdir, "table_dynamics.csv"), hdr, rows)
    rt = runs_table_rows(runs, got)
    write_csv(os.path.join(outdir, "runs.csv"),
              ["kind", "g", "nmax", "integrator", "dealias", "dt", "steps", "realizations", "seed",
               "wall_seconds", "version", "key"], rt)
    wall = time.perf_counter() - t0
    text = report_text(results, names, missing_names, rt, list(argv), wall, outdir)
    with open(os.path.join(outdir, "report.md"), "w") as fh:
        fh.write(text)
    return results


# ------------------------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"validation.report: error: {message}\n")
        sys.exit(2)


def _glist(s):
    try:
        v = [float(x) for x in s.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--g must be a list of numbers, got {s!r}") from None
    if not v or any(not math.isfinite(x) or x <= 0 for x in v):
        raise argparse.ArgumentTypeError(f"--g values must be finite and > 0, got {s!r}")
    return tuple(v)


#: measured cost on this 2-core machine when it is not shared (validation.simulate at n_max = 20, one
#: realization per process: ~0.7 ms per ETD step + ~0.15 ms multiple-tau correlator + noise; HMC: one
#: FvK force, ~0.5 ms); scaled by the grid area (4 n_max + 1)² for other n_max, floor 0.3 (Python overhead dominates small grids). Under load x2-x3.
MS_PER_UNIT = {"langevin": 1.0, "hmc": 0.5}


def projected_cost(runs):
    """Projected core-seconds of a plan (work units x measured cost per unit, see MS_PER_UNIT)."""
    tot = 0.0
    for r in runs:
        area = ((4 * r.nmax + 1) / 81.0) ** 2
        tot += RR.work_units(r) * MS_PER_UNIT[r.kind] * 1e-3 * max(area, 0.3)
    return tot


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = _Parser(prog="python -m validation.report", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output directory (report.md, figures, cache/)")
    p.add_argument("--quick", action="store_true", help=f"g = {QUICK_G}, n_max = {QUICK_NMAX}, short runs")
    p.add_argument("--g", type=_glist, default=None, help="comma-separated g values")
    p.add_argument("--nmax", type=int, default=None)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--statics", choices=["hmc", "langevin"], default="hmc")
    p.add_argument("--dry-run", action="store_true", help="print the plan and its projected cost")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--tiny", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    gs = a.g or (QUICK_G if a.quick or a.tiny else FULL_G)
    nmax = a.nmax or (QUICK_NMAX if a.quick or a.tiny else FULL_NMAX)
    if nmax < 2:
        p.error(f"--nmax must be an integer >= 2, got {nmax}")
    if a.workers < 1:
        p.error(f"--workers must be >= 1, got {a.workers}")
    try:
        if a.dry_run:
            runs = plan(gs, nmax, quick=a.quick, seed=a.seed, statics=a.statics, tiny=a.tiny)
            for r in runs:
                s = RR.resolved(r)
                print(f"{r.kind:8s} g={r.g:<6g} nmax={r.nmax} units={RR.work_units(r):.3g} "
                      + (f"dt={s['dt']:.3g} steps={s['steps']} burn={s['burn_in_steps']} R={s['realizations']}"
                         if r.kind == "langevin" else f"traj={s['trajectories']} R={s['realizations']}"))
            cost = projected_cost(runs)
            print(f"projected: {cost:.0f} core-s ({MS_PER_UNIT['langevin']:g} ms per Langevin realization-step, "
                  f"{MS_PER_UNIT['hmc']:g} ms per HMC force at n_max = 20 on an unshared machine, scaled by grid "
                  f"area), i.e. {cost / max(a.workers, 1) / 60:.1f} min on {a.workers} workers")
            return 0
        build_report(a.out, gs, nmax, quick=a.quick, workers=a.workers, scheduler=a.scheduler, seed=a.seed,
                     statics=a.statics, progress=not a.no_progress, tiny=a.tiny, argv=argv)
    except (ValueError, RuntimeError) as e:
        sys.stderr.write(f"validation.report: error: {e}\n")
        return 2
    return 0


def add_arguments(parser):
    """Thin wrapper for ``python -m validation report``: every argument goes to `main`'s parser."""
    parser.prefix_chars = "\0"  # so that options (and --help) reach main's parser untouched
    parser.add_argument("argv", nargs=argparse.REMAINDER, help="the options of python -m validation.report")


def run(args) -> int:
    """Thin wrapper for ``python -m validation report``: `main` on the collected arguments."""
    return main(args.argv)


if __name__ == "__main__":
    sys.exit(main())
