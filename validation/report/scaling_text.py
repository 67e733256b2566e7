"""The output of the scaling study (``validation.report.scaling``): its CSV tables, its three
figures and scaling.md, all generated from the finished points."""
from __future__ import annotations

import math
import os

import numpy as np

from . import cache as RR
from .figures import THEORY_STYLE, _colors, _plt, _save
from .scaling_analysis import ETA_SCSA, FIT_N_LO, PUBLISHED_ETA, THEORY_ETA, fit_range, local_exponent
from .tables import write_csv

__all__ = ["write_tables", "write_run_tables", "draw", "report_text", "headline"]


def _fmt(v, e, digits=3):
    return f"{v:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{v:.{digits}f}"


def _pct(v, e):
    return f"{100 * v:+.1f} ± {100 * e:.1f}%"


def write_tables(outdir, points):
    """scaling_runs.csv, scaling_shells.csv (`write_run_tables`), accuracy.csv and scaling_eta.csv."""
    done = write_run_tables(outdir, points)
    acc = []
    for p in done:
        for i in range(p.nmax):
            for nm in ("SCE", "SCSA"):
                rv, re = p.ratio(nm)
                acc.append([f"{p.g:g}", p.nmax, i + 1, nm, rv[i], re[i]])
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


def write_run_tables(outdir, points, prefix="scaling"):
    """PREFIX_runs.csv (one row per planned run, finished or not) and PREFIX_shells.csv (one row per
    shell of every finished run); returns the finished points."""
    done = [p for p in points if p.done]
    rows = []
    for p in points:
        if not p.done:
            rows.append([f"{p.g:g}", p.nmax, p.run.p["mass"], p.run.p["chains"], p.run.p["trajectories"],
                         p.run.p["burn_in"]] + [""] * 9 + ["failed" if p.failed else "missing", RR.run_key(p.run)])
            continue
        G, E = p.gamma()
        r = p.res
        rows.append([f"{p.g:g}", p.nmax, p.run.p["mass"], p.run.p["chains"], p.run.p["trajectories"],
                     p.run.p["burn_in"],
                     f"{r.acceptance:.3f}", f"{r.eps:.4g}", int(r.nleap), f"{r.tau_int[0]:.3f}",
                     f"{r.tau_int_err[0]:.3f}", f"{G[0]:.6g}", f"{E[0]:.3g}", f"{E[0] / G[0]:.4f}",
                     f"{p.meta['wall_seconds']:.1f}", "done", RR.run_key(p.run)])
    write_csv(os.path.join(outdir, f"{prefix}_runs.csv"),
              ["g", "nmax", "mass", "chains", "trajectories", "burn_in", "acceptance", "eps", "nleap", "tau1",
               "tau1_err", "gamma1", "gamma1_err", "rel_err1", "chain_seconds", "status", "key"], rows)
    shells = []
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
    write_csv(os.path.join(outdir, f"{prefix}_shells.csv"),
              ["g", "nmax", "n", "gamma_stat", "gamma_stat_err", "gamma_SCE", "gamma_SCSA", "x_sim", "x_sim_err",
               "x_SCE", "x_SCSA"], shells)
    return done


def _log2_axis(ax):
    from matplotlib.ticker import ScalarFormatter

    ax.set_xscale("log", base=2)
    ax.xaxis.set_major_formatter(ScalarFormatter())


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
        _log2_axis(ax)
        ax.set_xlabel("n_max")
        ax.set_ylabel(f"Γ_{nm}/Γ_stat − 1 at shell 1 (%)")
        ax.set_title(f"{nm}: shell-1 error against n_max")
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    _save(plt, fig, os.path.join(outdir, "scaling_error.png"))
    # local exponent per g and n_max with both theories (top); the data's exponent with each theory's
    # lattice distortion removed, x_sim − x_theory + (4 − η_theory), shells n <= n_max/2 (bottom)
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
                m = n <= p.nmax // 2   # beyond, the shells' errors swamp the panel
                bot.errorbar(n[m] * (1.0 + 0.03 * (nm == "SCE")), (x - xt)[m] + 4.0 - THEORY_ETA[nm], xe[m],
                             marker=mk, ls="none", color=c, label=f"via {nm}, n_max = {p.nmax}")
        for ax in (top, bot):
            ax.axhline(3.0, color="k", lw=0.6, ls=":", label="3 (η = 1, SCE)")
            ax.axhline(4.0 - ETA_SCSA, color="r", lw=0.6, ls=":", label="4 − 0.821 (SCSA)")
            _log2_axis(ax)
            ax.set_xlabel("shell n")
            ax.set_title(f"g = {g:g}")
        top.axhline(4.0, color="0.5", lw=0.6, ls=":", label="4 (linear)")
        top.set_ylim(2.0, 4.8)
        bot.set_ylim(2.4, 4.4)
        top.set_ylabel("d ln Γ_stat / d ln n")
        bot.set_ylabel("x_sim − x_theory + 4 − η_theory  (n <= n_max/2)")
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
        _log2_axis(ax)
        ax.set_xlabel("shell n")
        ax.set_ylabel("Γ_stat / Γ_theory")
        ax.set_title(f"g = {g:g}")
        if g == min(gs) and ax.get_legend_handles_labels()[0]:
            ax.legend(ncol=1)
    _save(plt, fig, os.path.join(outdir, "scaling_ratio.png"))


def headline(points):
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
    wall = sum(p.meta["elapsed_seconds"] for p in done)
    stamps = sorted(p.meta["finished_utc"] for p in done) or ["–"]
    first, last = stamps[0].replace("T", " ").rstrip("Z"), stamps[-1].replace("T", " ").rstrip("Z")
    L = ["# The scaling study: Γ_stat against n_max, the theories' errors and the exponent η", ""]
    L.append(f"Command: `python -m validation report {' '.join(argv)}`" if argv else
             "Command: `python -m validation report --scaling --out DIR`")
    L += ["", f"Couplings g = {', '.join(f'{g:g}' for g in sorted(gs))}; cut-offs n_max = "
          f"{', '.join(str(n) for n in sorted(nmaxs))}{' (quick variant: tiny lattices, short chains)' if quick else ''}. "
          f"{len(done)} of {len(points)} runs finished; their wall time {wall:.0f} s ({wall / 60:.1f} min; "
          f"the chains' own {cpu:.0f} s), finished {first} – {last} UTC; this invocation {elapsed:.0f} s."]
    if missing:
        L.append("Missing (not run within the budget; rerun the command to resume): "
                 + "; ".join(f"g = {p.g:g}, n_max = {p.nmax}" + (f" (failed: {p.failed})" if p.failed else "")
                             for p in missing) + ".")
    if not quick:
        rel = [p.res.shell_gamma_static_err[0] / p.res.shell_gamma_static[0] for p in done]
        span = f"{min(rel):.1%}–{max(rel):.1%}" if rel else "–"
        L += ["", "Budget: planned at about 25 CPU-min of an unloaded core on one worker (`--workers 1`, "
              "`nice -n 5`; the per-trajectory costs measured on this machine), run on a shared, loaded 2-core "
              f"machine; relative errors of Γ_stat at shell 1 of {span} (table below), not 1%: a 1% error at "
              "n_max = 128 needs about an hour of CPU per g. n_max = 256 is not run: one trajectory there "
              "costs about 4× one at n_max = 128, and the sampler's dense |n|²-class averaging matrix alone "
              "would need 23 GB (22026 classes × 131841 modes). The chain seconds below are wall-clock "
              "seconds of the chains on the shared machine."]
    L += ["", "## Method", "",
          "Statics: exact Hybrid Monte Carlo of exp(−2E) (`validation.sample`: SCSA mass — the SCE's at n_max = 128, where the screened lattice solve "
          "behind the SCSA mass misses its tolerance at g = 0.001 — ε tuned in the "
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
          "| g | n_max | mass | chains × traj. (+burn-in) | acceptance | ε | L | Γ_stat(1) | rel. err. | τ₁ "
          "| chain s |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for p in points:
        q = p.run.p
        head = f"| {p.g:g} | {p.nmax} | {q['mass']} | {q['chains']} × {q['trajectories']} (+{q['burn_in']}) |"
        if not p.done:
            L.append(head + (" failed" if p.failed else " missing") + " | | | | | | |")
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
              f"({'within' if hi[1] / lo[1] <= 2 else 'beyond'} a factor 2); per g, max/min over n_max: "
              + ", ".join(f"{factor:.2f} (g = {g:g})" for g, factor in _tau_factors(done)) + "."]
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
    h = headline(points)
    L += ["", "## Summary", ""]
    if h is None:
        L.append("No run at the smallest g has finished: no η estimate yet.")
    else:
        v, e = h.eta("SCSA")
        vr, er = h.eta("raw")
        ve, ee = h.eta("SCE")
        lo, hi = fit_range(h.nmax)
        syst = (max(v, vr, ve) - min(v, vr, ve)) / 2.0   # the cut-off treatment's spread
        big = max((p for p in done if p.g == max(q.g for q in done)), key=lambda p: p.nmax) \
            if max(p.g for p in done) > h.g else None
        tot = math.hypot(e, syst)
        sig1 = (1.0 - v) / tot if tot > 0 else math.inf
        L.append(f"η estimate (g = {h.g:g}, n_max = {h.nmax}, shells {lo}–{hi}, SCSA-referenced): "
                 f"**η = {v:.3f} ± {e:.3f} (stat.) ± {syst:.3f} (syst.)**, the systematic error half the "
                 f"spread of the three treatments of the cut-off (raw {_fmt(vr, er)}, SCSA-referenced "
                 f"{_fmt(v, e)}, SCE-referenced {_fmt(ve, ee)}); the statistical error is a jackknife over "
                 f"{h.run.p['chains']} chains, itself uncertain by about 1/√(2(R − 1)) = "
                 f"{1 / math.sqrt(2 * (h.run.p['chains'] - 1)):.0%}. "
                 f"With both errors combined ({tot:.3f}) the SCE's η = 1 is {sig1:.1f} standard errors away; "
                 "the published values lie at (in combined standard errors, + above this estimate): "
                 + ", ".join(f"{name} {val:.3f}{f'({round(err * 1000)})' if err else ''} "
                             f"{(val - v) / math.hypot(tot, err or 0.0):+.1f}σ"
                             for name, val, err, _ in PUBLISHED_ETA) + "."
                 + " The larger g do not measure η: their fit range is not in the nonlinear regime"
                 + (f" (at g = {big.g:g}, n_max = {big.nmax} the raw estimate is {big.eta('raw')[0]:.2f}, the "
                    f"linear model's being 0)" if big is not None else "")
                 + ", so a theory-referenced estimate there returns mostly the reference's own η.")
        L += ["", _verdict(h, done, v, tot, sig1)]
        L.append("")
        for g in sorted(gs):
            pts = [p for p in done if p.g == g]
            if pts:
                L.append(f"- shell-1 error, g = {g:g}: SCE "
                         + ", ".join(f"{_pct(*p.shell1_error('SCE'))} (n_max {p.nmax})" for p in pts)
                         + "; SCSA " + ", ".join(f"{_pct(*p.shell1_error('SCSA'))} (n_max {p.nmax})" for p in pts)
                         + ".")
    return "\n".join(L) + "\n"


def _tau_factors(done):
    """(g, max τ₁ / min τ₁ over the finished n_max) per g with at least two finite τ₁."""
    out = []
    for g in sorted({p.g for p in done}):
        t = [p.res.tau_int[0] for p in done if p.g == g and np.isfinite(p.res.tau_int[0])]
        if len(t) >= 2:
            out.append((g, max(t) / min(t)))
    return out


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
