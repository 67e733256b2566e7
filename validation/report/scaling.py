"""The scaling study: Γ_stat per shell against n_max, the theories' error at each n_max, and the
exponent η of the nonlinear regime.

    python -m validation report --scaling --out DIR [--quick] [--g LIST] [--nmax N] [--workers W]
                                [--seed S] [--dry-run] [--no-progress]

For every coupling g (eq:g definition) and cut-off n_max of the plan, exact equilibrium statics
from the chains of ``validation.sample`` (SCSA mass, ε tuned in the burn-in, fixed trajectories:
a ``"sample"`` run of `validation.report.cache`, cached in DIR/cache/ and resumable), beside the
first-order SCE (eq:disc integ eq) and the screened theory (SCSA) solved on the same lattice and
averaged over the same shells (``validation.bridge.cached_theories``). Writes DIR/scaling.md,
the figures ``scaling_error.png`` (each theory's shell-1 error against n_max),
``scaling_exponent.png`` (the local exponent) and ``scaling_ratio.png`` (sim/theory per shell), and
the tables ``scaling_runs.csv``, ``scaling_shells.csv``, ``scaling_eta.csv`` and ``accuracy.csv``
(columns g, nmax, n, theory, ratio, ratio_err). The runs go one after the other and the report is
rewritten after each, so an interrupted study leaves a report of the finished runs with the others
marked as missing.

Estimators.

* Local exponent at shell n (2 <= n <= n_max − 1), the centred difference
  x_n = ln(Γ_{n+1}/Γ_{n−1}) / ln((n+1)/(n−1)) of the shell values; for the theories the same
  difference of their shell harmonic means. Γ of a power law c n^p gives x_n = p exactly.
* η from the slope s of a weighted least-squares line through ln(Γ_n/Γ_n^ref) against ln n over
  the fit range n_lo <= n <= n_hi (`fit_range`; weights 1/σ² of ln Γ_n): η = η_ref − s. With
  Γ^ref = n⁴, η_ref = 0 this is the raw estimate 4 − d ln Γ/d ln n; with Γ^ref the SCSA (SCE)
  lattice solution at the same g and n_max, η_ref = 4/(1+√15) (1), so the cut-off and lattice
  distortion that the reference theory shares with the data cancels in the ratio.
* Errors: the shells of one chain are correlated, the chains are independent, so every derived
  quantity (x_n, η) gets a delete-one-chain jackknife error (`jackknife`) from the chains' shell
  variances ⟨|ξ|²⟩ (Γ = 1/(2⟨|ξ|²⟩), eq:Gamma static). The ratio sim/theory carries the sampler's
  standard error of Γ_stat (the theory is exact).
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from sce.errors import ConvergenceError
from sce.lattice import solve_lattice
from sce.screened import solve_screened_lattice

from ..bridge import _source_hash, harmonic_means
from ..engine.lattice import CompactLattice
from ..engine.runner import CorruptFileError, load_arrays, make_executor, read_checked, save_arrays
from . import cache as RR
from .figures import THEORY_STYLE, _colors, _plt, _save
from .tables import write_csv

__all__ = ["FULL_G", "FULL_NMAX", "QUICK_G", "QUICK_NMAX", "ETA_SCSA", "PUBLISHED_ETA", "THEORY_ETA",
           "run_parameters", "study_plan", "local_exponent", "jackknife", "fit_range", "eta_estimate",
           "theory_shells", "Point", "analyse_point", "build_scaling", "run"]

FULL_G = (0.001, 0.01, 0.1, 1.0)
FULL_NMAX = (16, 32, 64, 128)
QUICK_G = (0.01, 1.0)
QUICK_NMAX = (4, 6, 8)
#: η of the SCSA, 4/(1 + √15) (Le Doussal & Radzihovsky 1992)
ETA_SCSA = 4.0 / (1.0 + math.sqrt(15.0))
#: the theories' own η: the SCE's local exponent tends to 3, the SCSA's to 4 − η_SCSA
THEORY_ETA = {"SCE": 1.0, "SCSA": ETA_SCSA}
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


def run_parameters(g, nmax, quick=False) -> dict:
    """Chains, measured trajectories and burn-in of the study's run at (g, n_max): a fixed rule
    (deterministic cache keys) for a relative error of Γ_stat at shell 1 of about 2% (n_max 16),
    3–4% (32), 5% (64, and 128 at the smallest g) and 7% (128, the other g)."""
    if quick:
        return dict(chains=3, trajectories=30, burn_in=10)
    if nmax <= 16:
        return dict(chains=8, trajectories=300, burn_in=50)
    if nmax <= 32:
        return dict(chains=6, trajectories=80, burn_in=25)
    if nmax <= 64 or g <= min(FULL_G):
        return dict(chains=4, trajectories=60, burn_in=20)
    return dict(chains=4, trajectories=30, burn_in=15)


def study_plan(gs, nmaxs, *, quick=False, seed=2024) -> list:
    """The runs in the order they are run: the smallest g (the one η is estimated from) at every
    n_max first, then the other g by n_max ascending, so that an interrupted study has finished
    what the η estimate and the small lattices need."""
    gs = sorted(set(float(g) for g in gs))
    nmaxs = sorted(set(int(n) for n in nmaxs))
    order = [(gs[0], n) for n in nmaxs] + [(g, n) for n in nmaxs for g in gs[1:]]
    return [RR.sample_run(g, n, seed=int(seed), mass="scsa", role="scaling", **run_parameters(g, n, quick))
            for g, n in order]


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
    shell values {"SCE": Γ_1..Γ_nmax, "SCSA": ...}."""

    g: float
    nmax: int
    run: RR.Run
    res: object = None
    meta: dict | None = None
    theory: dict | None = None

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
        """η estimate with reference "raw" (Γ_ref = n⁴), "SCE" or "SCSA" (module docstring) over
        `fit_range` (nmax, wide)."""
        n_lo, n_hi = fit_range(self.nmax, wide)
        if ref == "raw":
            reference, eta_ref = np.arange(1, self.nmax + 1, dtype=float) ** 4, 0.0
        else:
            reference, eta_ref = self.theory[ref], THEORY_ETA[ref]
        return eta_estimate(self.res.chain_shell_variance, self.res.shell_gamma_static_err, reference, eta_ref,
                            n_lo, n_hi)


def _scsa_solution(g, nmax):
    """The SCSA on the box; if its Newton solve stalls just above the default max relative residual
    1e-12 (it does at g = 0.001, n_max = 128), the solve to 1e-10, still far below any statistical
    error of the study."""
    try:
        return solve_screened_lattice(g, nmax, "box")
    except ConvergenceError:
        return solve_screened_lattice(g, nmax, "box", tol=1e-10)


def theory_shells(g, nmax, cache_dir) -> dict:
    """{"SCE": Γ_1..Γ_nmax, "SCSA": ...}: each lattice solution's harmonic mean over the sampler's
    shells (``validation.bridge.harmonic_means``), cached in cache_dir by g, n_max and the
    solvers' source hash."""
    path = os.path.join(cache_dir, f"theory_scaling_{_source_hash()}_{float(g)!r}_{int(nmax)}.npz")
    try:
        z = load_arrays(path)
        return {nm: z[nm] for nm in ("SCE", "SCSA")}
    except (OSError, CorruptFileError):
        pass
    lat = CompactLattice(int(nmax))
    out = {nm: harmonic_means(lat.from_full_plane(sol.values), int(nmax))[0]
           for nm, sol in (("SCE", solve_lattice(g, nmax, "box")), ("SCSA", _scsa_solution(g, nmax)))}
    os.makedirs(cache_dir, exist_ok=True)
    save_arrays(path, out)
    return out


def analyse_point(p: Point, cache_dir) -> Point:
    """Attach the theories' shell values (solved once, cached in cache_dir)."""
    p.theory = theory_shells(p.g, p.nmax, cache_dir)
    return p


# ------------------------------------------------------------------------------------------
def _fmt(v, e, digits=3):
    return f"{v:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{v:.{digits}f}"


def _pct(v, e):
    return f"{100 * v:+.1f} ± {100 * e:.1f}%"


def write_tables(outdir, points):
    done = [p for p in points if p.done]
    rows = []
    for p in points:
        if not p.done:
            rows.append([f"{p.g:g}", p.nmax, p.run.p["chains"], p.run.p["trajectories"], p.run.p["burn_in"]]
                        + [""] * 9 + ["missing", RR.run_key(p.run)])
            continue
        G, E = p.gamma()
        r = p.res
        rows.append([f"{p.g:g}", p.nmax, p.run.p["chains"], p.run.p["trajectories"], p.run.p["burn_in"],
                     f"{r.acceptance:.3f}", f"{r.eps:.4g}", int(r.nleap), f"{r.tau_int[0]:.3f}",
                     f"{r.tau_int_err[0]:.3f}", f"{G[0]:.6g}", f"{E[0]:.3g}", f"{E[0] / G[0]:.4f}",
                     f"{p.meta['wall_seconds']:.1f}", "done", RR.run_key(p.run)])
    write_csv(os.path.join(outdir, "scaling_runs.csv"),
              ["g", "nmax", "chains", "trajectories", "burn_in", "acceptance", "eps", "nleap", "tau1",
               "tau1_err", "gamma1", "gamma1_err", "rel_err1", "chain_seconds", "status", "key"], rows)
    shells, acc = [], []
    for p in done:
        G, E = p.gamma()
        x, xe = p.exponent()
        for i in range(p.nmax):
            k = i + 1
            inner = 1 <= i <= p.nmax - 2
            shells.append([f"{p.g:g}", p.nmax, k, G[i], E[i], p.theory["SCE"][i], p.theory["SCSA"][i],
                           x[i - 1] if inner else "", xe[i - 1] if inner else "",
                           local_exponent(p.theory["SCE"])[i - 1] if inner else "",
                           local_exponent(p.theory["SCSA"])[i - 1] if inner else ""])
            for nm in ("SCE", "SCSA"):
                rv, re = p.ratio(nm)
                acc.append([f"{p.g:g}", p.nmax, k, nm, rv[i], re[i]])
    write_csv(os.path.join(outdir, "scaling_shells.csv"),
              ["g", "nmax", "n", "gamma_stat", "gamma_stat_err", "gamma_SCE", "gamma_SCSA", "x_sim", "x_sim_err",
               "x_SCE", "x_SCSA"], shells)
    write_csv(os.path.join(outdir, "accuracy.csv"), ["g", "nmax", "n", "theory", "ratio", "ratio_err"], acc)
    eta_rows = []
    for p in done:
        for wide in (False, True):
            lo, hi = fit_range(p.nmax, wide)
            for ref in ("raw", "SCSA", "SCE"):
                v, e = p.eta(ref, wide)
                eta_rows.append([f"{p.g:g}", p.nmax, lo, hi, ref, float(v), float(e)])
    write_csv(os.path.join(outdir, "scaling_eta.csv"), ["g", "nmax", "n_lo", "n_hi", "reference", "eta", "eta_err"],
              eta_rows)


def draw(outdir, points, gs, nmaxs):
    plt = _plt()
    done = [p for p in points if p.done]
    cols = dict(zip(sorted(gs), _colors(len(gs))))
    # shell-1 error of each theory against n_max
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 3.0), sharey=False)
    for ax, nm in zip(axes, ("SCE", "SCSA")):
        for g in sorted(gs):
            pts = [p for p in done if p.g == g]
            if pts:
                ev = np.array([p.shell1_error(nm) for p in pts])
                ax.errorbar([p.nmax for p in pts], 100 * ev[:, 0], 100 * ev[:, 1], marker="o",
                            color=cols[g], label=f"g = {g:g}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("n_max")
        ax.set_ylabel(f"Γ_{nm}/Γ_stat − 1 at shell 1 (%)")
        ax.set_title(f"{nm}: shell-1 error against n_max")
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    _save(plt, fig, os.path.join(outdir, "scaling_error.png"))
    # local exponent per g and n_max with both theories (top); the data's exponent with each theory's
    # lattice distortion removed, x_sim − x_theory + (4 − η_theory) (bottom)
    fig, axes = plt.subplots(2, len(gs), figsize=(3.0 * len(gs), 5.6), squeeze=False)
    for j, g in enumerate(sorted(gs)):
        top, bot = axes[0, j], axes[1, j]
        pts = sorted((p for p in done if p.g == g), key=lambda p: p.nmax)
        for p, c in zip(pts, _colors(len(pts))):
            n = np.arange(2, p.nmax)
            x, xe = p.exponent()
            top.errorbar(n, x, xe, marker="o", ls="none", color=c, label=f"sim, n_max = {p.nmax}")
            for nm, mk in (("SCE", "v"), ("SCSA", "^")):
                xt = local_exponent(p.theory[nm])
                top.plot(n, xt, color=c, **THEORY_STYLE[nm], label=f"{nm} lattice" if p is pts[-1] else None)
                bot.errorbar(n * (1.0 + 0.03 * (nm == "SCE")), x - xt + 4.0 - THEORY_ETA[nm], xe, marker=mk,
                             ls="none", color=c, label=f"via {nm}, n_max = {p.nmax}")
        for ax in (top, bot):
            ax.axhline(3.0, color="k", lw=0.6, ls=":", label="3 (η = 1, SCE)")
            ax.axhline(4.0 - ETA_SCSA, color="r", lw=0.6, ls=":", label="4 − 0.821 (SCSA)")
            ax.set_xscale("log", base=2)
            ax.set_xlabel("shell n")
            ax.set_title(f"g = {g:g}")
        top.axhline(4.0, color="0.5", lw=0.6, ls=":", label="4 (linear)")
        top.set_ylim(2.0, 4.8)
        bot.set_ylim(2.4, 4.4)
        top.set_ylabel("d ln Γ_stat / d ln n")
        bot.set_ylabel("x_sim − x_theory + 4 − η_theory")
        if j == 0:
            top.legend(loc="upper right", fontsize=5, ncol=2)
            bot.legend(loc="upper right", fontsize=5, ncol=2)
    _save(plt, fig, os.path.join(outdir, "scaling_exponent.png"))
    # sim/theory per shell
    fig, axes = plt.subplots(1, len(gs), figsize=(3.0 * len(gs), 3.0), squeeze=False)
    for ax, g in zip(axes[0], sorted(gs)):
        pts = sorted((p for p in done if p.g == g), key=lambda p: p.nmax)
        for p, c in zip(pts, _colors(len(pts))):
            n = np.arange(1, p.nmax + 1)
            for nm, mk in (("SCE", "o"), ("SCSA", "s")):
                rv, re = p.ratio(nm)
                ax.errorbar(n, rv, re, marker=mk, ms=2.5, lw=0.6, color=c,
                            label=f"{nm}, n_max = {p.nmax}", **{"ls": THEORY_STYLE[nm]["ls"]})
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("shell n")
        ax.set_ylabel("Γ_stat / Γ_theory")
        ax.set_title(f"g = {g:g}")
        if g == min(gs) and ax.get_legend_handles_labels()[0]:
            ax.legend(ncol=1)
    _save(plt, fig, os.path.join(outdir, "scaling_ratio.png"))


def _headline(points):
    """The η point: the smallest g at its largest finished n_max (None if nothing finished)."""
    done = [p for p in points if p.done]
    if not done:
        return None
    g0 = min(p.g for p in points)
    cand = [p for p in done if p.g == g0]
    return max(cand, key=lambda p: p.nmax) if cand else None


def report_text(points, gs, nmaxs, argv, elapsed, quick):
    done = [p for p in points if p.done]
    missing = [p for p in points if not p.done]
    cpu = sum(p.meta["wall_seconds"] for p in done)
    L = ["# The scaling study: Γ_stat against n_max, the theories' errors and the exponent η", ""]
    L.append(f"Command: `python -m validation report {' '.join(argv)}`" if argv else
             "Command: `python -m validation report --scaling --out DIR`")
    L += ["", f"Couplings g = {', '.join(f'{g:g}' for g in sorted(gs))}; cut-offs n_max = "
          f"{', '.join(str(n) for n in sorted(nmaxs))}{' (quick variant: tiny lattices, short chains)' if quick else ''}. "
          f"{len(done)} of {len(points)} runs finished; the chains' time {cpu:.0f} s "
          f"({cpu / 60:.1f} min), this invocation's wall time {elapsed:.0f} s."]
    if missing:
        L.append("Missing (not run within the budget; rerun the command to resume): "
                 + ", ".join(f"g = {p.g:g}, n_max = {p.nmax}" for p in missing) + ".")
    if not quick:
        L += ["", "Budget: about 25 CPU-min of an unloaded core on one worker (`--workers 1`, `nice -n 5`, on "
              "a shared 2-core machine), i.e. relative errors of Γ_stat at shell 1 of 2–7% (table below), "
              "not 1%: a 1% error at n_max = 128 needs about an hour of CPU per g. n_max = 256 is not in "
              "the budget (one trajectory there costs about 4× one at n_max = 128). The chain seconds "
              "below are wall-clock seconds of the chains on the shared machine."]
    L += ["", "## Method", "",
          "Statics: exact Hybrid Monte Carlo of exp(−2E) (`validation.sample`: SCSA mass, ε tuned in the "
          "burn-in and frozen; fixed chains × trajectories per (g, n_max), see `scaling_runs.csv`); "
          "Γ_stat = 1/(2⟨|ξ|²⟩) per shell round|n| = n with the chains' standard error. Theories: the "
          "first-order SCE (eq:disc integ eq) and the screened theory (SCSA) solved on the same box "
          "lattice, averaged over the same shells (harmonic means).",
          "",
          "Local exponent: the centred difference x_n = ln(Γ_{n+1}/Γ_{n−1})/ln((n+1)/(n−1)), the same "
          "for data and theories; its error is a delete-one-chain jackknife (the shells of one chain "
          "are correlated, the chains independent).",
          "",
          "η: the weighted least-squares slope s of ln(Γ_n/Γ_n^ref) on ln n over the fit range "
          f"{FIT_N_LO} <= n <= max({FIT_N_LO + 1}, n_max/4), η = η_ref − s, jackknife error across chains. "
          "Raw: Γ^ref = n⁴, η_ref = 0 (η = 4 − slope). Referenced to a theory: Γ^ref the SCSA (or SCE) "
          "lattice solution at the same g and n_max, η_ref its own η (0.821, or 1): the cut-off and "
          "lattice distortion the theory shares with the data cancels in the ratio. Finite-size "
          "effects: shells 1–2 (lattice discreteness) and n > n_max/4 (cut-off) are excluded, and the "
          "estimate is followed across n_max; the bare term g n⁴ is negligible in the fit range at the "
          "smallest g (g n/√(π/2) <= 0.03)."]
    # τ and errors
    L += ["", "## Runs: shell-1 error and integrated autocorrelation time τ₁", "",
          "| g | n_max | chains × traj. (+burn-in) | acceptance | ε | L | Γ_stat(1) | rel. err. | τ₁ | chain s |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in points:
        q = p.run.p
        head = f"| {p.g:g} | {p.nmax} | {q['chains']} × {q['trajectories']} (+{q['burn_in']}) |"
        if not p.done:
            L.append(head + " missing | | | | | | |")
            continue
        G, E = p.gamma()
        r = p.res
        L.append(head + f" {r.acceptance:.2f} | {r.eps:.3g} | {int(r.nleap)} | {G[0]:.4g} | {E[0] / G[0]:.1%} | "
                 f"{_fmt(r.tau_int[0], r.tau_int_err[0], 2)} | {p.meta['wall_seconds']:.0f} |")
    taus = [(p, p.res.tau_int[0]) for p in done if np.isfinite(p.res.tau_int[0])]
    if taus:
        lo, hi = min(taus, key=lambda t: t[1]), max(taus, key=lambda t: t[1])
        L += ["", f"τ₁ ranges over {lo[1]:.2f} (g = {lo[0].g:g}, n_max = {lo[0].nmax}) – {hi[1]:.2f} "
              f"(g = {hi[0].g:g}, n_max = {hi[0].nmax}): a factor {hi[1] / lo[1]:.2f} across the study "
              f"({'within' if hi[1] / lo[1] <= 2 else 'beyond'} a factor 2)."]
    # theory errors at shell 1
    L += ["", "## The theories' error at shell 1 against n_max", "",
          "Γ_theory/Γ_stat − 1 at shell 1 ([scaling_error.png](scaling_error.png); per shell: "
          "[scaling_ratio.png](scaling_ratio.png), `accuracy.csv`).", "",
          "| g | n_max | SCE | SCSA |", "| --- | --- | --- | --- |"]
    for p in done:
        L.append(f"| {p.g:g} | {p.nmax} | {_pct(*p.shell1_error('SCE'))} | {_pct(*p.shell1_error('SCSA'))} |")
    L += [""]
    for g in sorted(gs):
        pts = [p for p in done if p.g == g]
        if len(pts) >= 2:
            words = []
            for nm in ("SCE", "SCSA"):
                a, b = pts[0].shell1_error(nm), pts[-1].shell1_error(nm)
                d = abs(b[0]) - abs(a[0])
                trend = ("grows" if d > 0 else "shrinks") if abs(d) > 2 * math.hypot(a[1], b[1]) else \
                    "does not change beyond its error"
                words.append(f"the {nm}'s {trend} ({_pct(*a)} at n_max = {pts[0].nmax}, "
                             f"{_pct(*b)} at {pts[-1].nmax})")
            L.append(f"- g = {g:g}: " + "; ".join(words) + ".")
    # exponent and η
    L += ["", "## The local exponent and η", "",
          "[scaling_exponent.png](scaling_exponent.png): d ln Γ_stat / d ln n per g at each finished "
          "n_max, with the SCE and SCSA lattice exponents at the largest one and the lines 3 (η = 1, "
          "the SCE) and 4 − 0.821 (the SCSA).", "",
          "| g | n_max | fit n | η (raw, 4 − slope) | η (SCSA-referenced) | η (SCE-referenced) "
          "| SCSA-referenced, fit n up to n_max/2 |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for p in done:
        lo, hi = fit_range(p.nmax)
        L.append(f"| {p.g:g} | {p.nmax} | {lo}–{hi} | {_fmt(*p.eta('raw'))} | {_fmt(*p.eta('SCSA'))} | "
                 f"{_fmt(*p.eta('SCE'))} | {_fmt(*p.eta('SCSA', True))} ({'–'.join(map(str, fit_range(p.nmax, True)))}) |")
    L += ["", "Published values (this model: a 2-D sheet, one out-of-plane component, phonons integrated "
          "out):", "", "| method | η | reference |", "| --- | --- | --- |"]
    for name, v, e, ref in PUBLISHED_ETA:
        L.append(f"| {name} | {v:.3f}{f'({round(e * 1000)})' if e else ''} | {ref} |")
    h = _headline(points)
    L += ["", "## Summary", ""]
    if h is None:
        L.append("No run at the smallest g has finished: no η estimate yet.")
    else:
        v, e = h.eta("SCSA")
        vr, er = h.eta("raw")
        ve, ee = h.eta("SCE")
        lo, hi = fit_range(h.nmax)
        sig1 = (1.0 - v) / e if e > 0 else math.inf
        sigs = (v - ETA_SCSA) / e if e > 0 else math.inf
        L.append(f"η estimate (g = {h.g:g}, n_max = {h.nmax}, shells {lo}–{hi}, SCSA-referenced): "
                 f"**η = {_fmt(v, e)}** (raw {_fmt(vr, er)}, SCE-referenced {_fmt(ve, ee)}; the spread "
                 f"of the three is the systematic error of the cut-off treatment). The SCE's η = 1 is "
                 f"{sig1:.1f} standard errors away; the SCSA's 0.821 is {sigs:+.1f}.")
        L += ["", _verdict(h, done, v, e, sig1)]
        L.append("")
        for g in sorted(gs):
            pts = [p for p in done if p.g == g]
            if pts:
                L.append(f"- shell-1 error, g = {g:g}: SCE "
                         + ", ".join(f"{_pct(*p.shell1_error('SCE'))} (n_max {p.nmax})" for p in pts)
                         + "; SCSA " + ", ".join(f"{_pct(*p.shell1_error('SCSA'))} (n_max {p.nmax})" for p in pts)
                         + ".")
    return "\n".join(L) + "\n"


def _verdict(h, done, eta, eta_err, sig1) -> str:
    """The words on the SCE's η = 1 and on its statics across scales, from the numbers."""
    lo, hi = fit_range(h.nmax)
    x, _ = h.exponent()
    above = int(np.sum(x[lo - 2:hi - 1] > local_exponent(h.theory["SCE"])[lo - 2:hi - 1]))
    words = [f"In the fit range the data's local exponent lies above the SCE's lattice exponent at {above} of "
             f"{hi - lo + 1} shells."]
    if sig1 > 3:
        words.append(f"The data exclude the SCE's η = 1: with the lattice and cut-off distortion removed "
                     f"(bottom row of scaling_exponent.png), Γ_stat grows as n^(4 − η) with 4 − η = "
                     f"{4 - eta:.2f} ± {eta_err:.2f}, not as n³.")
    else:
        words.append("Within its error the estimate does not exclude the SCE's η = 1.")
    pts = sorted((p for p in done if p.g == h.g), key=lambda p: p.nmax)
    if len(pts) >= 2:
        def trend(name):
            e0, e1 = pts[0].shell1_error(name), pts[-1].shell1_error(name)
            return e0, e1, abs(e1[0]) - abs(e0[0]) > 2 * math.hypot(e0[1], e1[1])
        s0, s1, grows = trend("SCE")
        c0, c1, cgrows = trend("SCSA")
        span = f"n_max = {pts[0].nmax} to {pts[-1].nmax}"
        words.append(
            (f"The paper's statement that the first-order statics hold at all scales does not survive: at "
             f"g = {h.g:g} the SCE's shell-1 error grows as the nonlinear range widens, from {_pct(*s0)} to "
             f"{_pct(*s1)} over {span} (a wrong exponent makes the error grow with the range)"
             if grows else
             f"At g = {h.g:g} the SCE's shell-1 error does not grow beyond its error over {span} "
             f"({_pct(*s0)}, {_pct(*s1)})")
            + f"; the SCSA's is {'smaller' if abs(c1[0]) < abs(s1[0]) else 'not smaller'} and "
              f"{'also grows' if cgrows else 'does not grow beyond its error'} ({_pct(*c0)} to {_pct(*c1)}).")
    return " ".join(words)


def _load_points(runs, cache_dir):
    pts = []
    for r in runs:
        p = Point(r.g, r.nmax, r)
        k = RR.run_key(r)
        if RR._cached(cache_dir, k):
            p.meta = json.loads(read_checked(os.path.join(cache_dir, k + ".json")))
            p.res = RR.load_result(os.path.join(cache_dir, k + ".npz"))
            analyse_point(p, cache_dir)
        pts.append(p)
    return pts


def write_report(outdir, runs, gs, nmaxs, argv, elapsed, quick):
    """Write scaling.md, the figures and the tables from the finished runs in outdir/cache."""
    points = sorted(_load_points(runs, os.path.join(outdir, "cache")), key=lambda p: (p.g, p.nmax))
    write_tables(outdir, points)
    draw(outdir, points, gs, nmaxs)
    with open(os.path.join(outdir, "scaling.md"), "w") as fh:
        fh.write(report_text(points, gs, nmaxs, argv, elapsed, quick))
    return points


def build_scaling(outdir, gs, nmaxs, *, quick=False, workers=1, seed=2024, progress=True, argv=(),
                  executor=None):
    """Run (or load) every run of the plan one after the other and write the report; except with
    `quick`, the report is rewritten after each run (an interrupted study leaves a report of the
    finished runs). Returns the list of Point."""
    t0 = time.perf_counter()
    cache = os.path.join(outdir, "cache")
    os.makedirs(cache, exist_ok=True)
    runs = study_plan(gs, nmaxs, quick=quick, seed=seed)
    closer = lambda: None  # noqa: E731
    if executor is None:
        executor, closer = make_executor(workers, None)
    try:
        for r in runs:
            if not RR._cached(cache, RR.run_key(r)):
                RR.execute([r], cache, executor, parallel=False, progress=progress)
                if not quick:
                    write_report(outdir, runs, gs, nmaxs, list(argv), time.perf_counter() - t0, quick)
        points = write_report(outdir, runs, gs, nmaxs, list(argv), time.perf_counter() - t0, quick)
    finally:
        closer()
    return points


def run(args, argv=()) -> int:
    """The ``--scaling`` command for parsed report arguments; 0, or 2 with a one-line message."""
    gs = tuple(args.g) if args.g else (QUICK_G if args.quick else FULL_G)
    nmaxs = (args.nmax,) if args.nmax else (QUICK_NMAX if args.quick else FULL_NMAX)
    prog = "validation.report"
    if min(nmaxs) < 4:
        sys.stderr.write(f"{prog}: error: --scaling needs --nmax >= 4 (a local exponent), got {min(nmaxs)}\n")
        return 2
    if args.workers < 1:
        sys.stderr.write(f"{prog}: error: --workers must be >= 1, got {args.workers}\n")
        return 2
    if args.dry_run:
        for r in study_plan(gs, nmaxs, quick=args.quick, seed=args.seed):
            q = r.p
            print(f"sample g={r.g:<6g} nmax={r.nmax} chains={q['chains']} traj={q['trajectories']} "
                  f"burn={q['burn_in']} key={RR.run_key(r)}")
        return 0
    try:
        build_scaling(args.out, gs, nmaxs, quick=args.quick, workers=args.workers, seed=args.seed,
                      progress=not args.no_progress, argv=argv)
    except (ValueError, RuntimeError) as e:
        sys.stderr.write(f"{prog}: error: {e}\n")
        return 2
    return 0
