"""The dynamics map's page (`validation.report.dynamics`): dynamics.md from the analysed cells (the
verdict and coverage per cell, the largest scale refined, the shape of C(t), the variance the
control variate leaves, the dynamic exponent z beside 4 − η, the missing cells) and its figure."""
from __future__ import annotations

import csv
import math
import os

import numpy as np

from sce.accuracy import RESOLVED_MAX
from sce.accuracy import dynamic_verdict as verdict

from . import dynamics_plan as DP
from .dynamics_plan import DEPARTURE_K, TARGET_N1, TARGET_OTHER

__all__ = ["ETA_FILE", "LARGEST_DIR", "scaling_eta", "dynamic_exponent", "read_refined", "coverage", "draw", "page"]

#: the finite-size-scaling estimate of η the page compares z with (`validation.report.fss` writes it)
ETA_FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "reports", "scaling",
                        "eta_estimate.csv")


def scaling_eta(path=ETA_FILE):
    """(η, its total error) of the scaling study's finite-size-scaling estimate (`eta_estimate.csv`);
    None when the file is absent (an installed package without the committed reports) or unreadable."""
    try:
        with open(path, newline="") as fh:
            row = next(csv.DictReader(fh))
        eta, err = float(row["eta"]), float(row["err_total"])
    except (OSError, StopIteration, KeyError, ValueError):
        return None
    return (eta, err) if math.isfinite(eta) and math.isfinite(err) else None


def dynamic_exponent(rows, nmin=2.0):
    """z = d ln Γ_dyn / d ln|n| by weighted least squares over the classes nmin <= |n| <= n_max with
    finite Γ_dyn (errors of ln Γ_dyn from the rows, taken as independent): (z, error, classes used)."""
    nmax = max(r["nmax"] for r in rows)
    use = [r for r in rows if nmin <= r["n"] <= nmax and np.isfinite(r["gamma_dyn"]) and r["gamma_dyn"] > 0
           and np.isfinite(r["gamma_dyn_err"]) and r["gamma_dyn_err"] > 0]
    if len(use) < 3:
        return math.nan, math.nan, 0
    x = np.log([r["n"] for r in use])
    y = np.log([r["gamma_dyn"] for r in use])
    w = (np.array([r["gamma_dyn"] / r["gamma_dyn_err"] for r in use])) ** 2
    X = np.stack([np.ones_like(x), x], 1)
    cov = np.linalg.inv(X.T @ (w[:, None] * X))
    beta = cov @ X.T @ (w * y)
    chi2 = float(np.sum(w * (y - X @ beta) ** 2)) / max(len(use) - 2, 1)
    return float(beta[1]), float(math.sqrt(cov[1, 1] * max(chi2, 1.0))), len(use)


#: the largest-scale page beside the map (``--largest-scale``): its cells refine |n|² = 1
LARGEST_DIR = "largest"


def read_refined(path) -> dict:
    """{(g, n_max): the |n|² = 1 row} of a largest-scale page's dynamics_map.csv (numbers as floats,
    n_max, realizations and levels as ints); {} when there is none."""
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r.get("n2") == "1"]
    except OSError:
        return {}
    out = {}
    for r in rows:
        d = {k: (int(float(v)) if k in ("nmax", "n2", "realizations", "levels") else float(v) if v != "" else math.nan)
             for k, v in r.items()}
        out[(d["g"], d["nmax"])] = d
    return out


def coverage(rows, g, nmax, refined=None, cell=None):
    """(met, text) of the coverage goal of one cell: |n|² = 1 to <= TARGET_N1 (g = 0.01, 0.02,
    0.05 only; from the largest-scale page's row `refined` where that one is more precise), every
    class |n|² >= 2 with a finite ratio to <= TARGET_OTHER; with the cell, what meeting the latter
    would take where it is not met."""
    r1 = [r for r in rows if r["n2"] == 1]
    where = ""
    if refined is not None and r1 and refined["ratio_err"] < r1[0]["ratio_err"]:
        r1, where = [refined], f" in {LARGEST_DIR}/"
    others = [r for r in rows if r["n2"] >= 2 and np.isfinite(r["ratio"])]
    bad = [r for r in others if not r["ratio_err"] <= TARGET_OTHER]
    parts, met = [], True
    if g in (0.01, 0.02, 0.05) and r1:
        ok1 = r1[0]["ratio_err"] <= TARGET_N1
        met &= ok1
        parts.append(f"|n|²=1{where}: {r1[0]['ratio_err']:.3f} ({'met' if ok1 else 'not met'})")
    met &= not bad
    worst = max((r["ratio_err"] for r in others), default=math.nan)
    parts.append(f"|n|²>=2: {len(others) - len(bad)}/{len(others)} classes <= {TARGET_OTHER} (worst {worst:.3f})")
    if bad and cell is not None:
        parts.append(_cost_to_meet(cell, bad))
    return met, "; ".join(parts)


def _cost_to_meet(cell, bad) -> str:
    """What would bring the classes `bad` to TARGET_OTHER: the cheapest (R, L) of the most demanding
    class (`dynamics_plan.worst_class_plan`) and its projected core-s."""
    try:
        R, L = DP.worst_class_plan(cell.realizations, cell.levels, bad, TARGET_OTHER)
    except ValueError as e:
        return f"extrapolation error of |n|² = {e.args[0]} beyond {TARGET_OTHER} even with more levels"
    c = DP.Cell(**dict(cell.__dict__, realizations=R, levels=L))
    return f"to meet: R = {R}, L = {L}, {DP.cell_cost(c):.0f} core-s"


def _fmt(x, e):
    return "–" if not np.isfinite(x) else f"{x:.3f} ± {e:.3f}"


def draw(outdir, rows):
    """dynamics_ratio.png: Γ_dyn/Γ_stat and κ2/κ1² per class against |n|, one line per (g, n_max)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, q, lab in ((axes[0], "ratio", "Γ_dyn/Γ_stat (window [0, 2]/Γ_stat)"),
                       (axes[1], "relvar", "κ2/κ1² (relative variance of rates)")):
        for nmax, mk in ((4, "s"), (8, "o"), (16, "^")):
            for g in sorted({r["g"] for r in rows}):
                sel = [r for r in rows if r["g"] == g and r["nmax"] == nmax and np.isfinite(r[q])
                       and r[f"{q}_err"] < 0.1]
                if sel:
                    ax.errorbar([r["n"] for r in sel], [r[q] for r in sel], [r[f"{q}_err"] for r in sel],
                                marker=mk, ms=3, lw=0.8, capsize=1.5, label=f"g={g:g}, n_max={nmax}")
        ax.axhline(1.0 if q == "ratio" else 0.0, color="k", lw=0.6)
        ax.set_xscale("log")
        ax.set_xlabel("|n|")
        ax.set_ylabel(lab)
    if axes[0].get_legend_handles_labels()[0]:  # none when no class is resolved (a tiny run)
        axes[0].legend(fontsize=5, ncol=2)
    fig.tight_layout()
    fig.savefig(os.path.join(outdir, "dynamics_ratio.png"), dpi=110)
    plt.close(fig)


def _levels_text(cells) -> str:
    """'L = 3 at n_max = 4, 2 at n_max = 8' style: the levels of the cells, per n_max where they agree."""
    by = {}
    for c in cells:
        by.setdefault(c.nmax, set()).add(c.levels)
    parts = []
    for n in sorted(by):
        Ls = sorted(by[n])
        parts.append(f"{Ls[0]} at n_max = {n}" if len(Ls) == 1 else
                     f"{', '.join(map(str, Ls))} at n_max = {n} (per cell: the table's R, L)")
    return "L = " + "; ".join(parts)


def _variance_left(cells, rows_by_cell) -> list:
    """The page's table of the variance the control variate leaves (CSV columns ctl_var_*)."""
    cols = ["ctl_var_ratio"] + [f"ctl_var_{k}" for k in DEPARTURE_K]
    out = []
    for c in cells:
        rows = [r for r in rows_by_cell.get((c.g, c.nmax), []) if r.get("controlled")]
        if not rows:
            continue
        txt = []
        for col in cols:
            v = np.array([r[col] for r in rows], float)
            v = v[np.isfinite(v)]
            txt.append(f"{np.median(v):.3g} ({v.min():.2g}–{v.max():.2g})" if v.size else "–")
        one = next((r for r in rows if r["n2"] == 1), None)
        out.append(f"| {c.g:g} | {c.nmax} | {len(rows)} | "
                   + (f"{one['ctl_var_ratio']:.3g}" if one else "–") + " | " + " | ".join(txt) + " |")
    if not out:
        return []
    return (["", "## Variance left by the control variate", "",
             "Variance of the controlled estimate over that of the plain one from the same realizations "
             "(dt → 0 extrapolated, jackknife): of Γ_dyn/Γ_stat and of C(k/Γ_stat), k = 1, 2, 3 (CSV columns "
             "ctl_var_ratio, ctl_var_1 … 3); median over the controlled classes (smallest–largest).", "",
             "| g | n_max | classes | |n|² = 1, ratio | ratio | C(1/Γ) | C(2/Γ) | C(3/Γ) |",
             "|---|---|---|---|---|---|---|---|"] + out)


def _control_text(cells) -> str:
    """Which classes the cells measure with the control variate, in words."""
    every = [c for c in cells if c.control_all]
    if len(every) == len(cells):
        return "every |n|² class with the control variate (each companion at its screened-theory rate)"
    if not every:
        return "|n|² = 1 with the control variate"
    return (f"the control variate of every |n|² class in {len(every)} of the {len(cells)} cells "
            "(column controlled), of |n|² = 1 in the others")


def page(cells, rows_by_cell, missing, argv, wall, budget_s, measured=(0.0, 0.0), shown=(), refined=None) -> str:
    """dynamics.md: the verdicts per cell, the coverage, z, the table of |n|² = 1 and the missing cells."""
    L = ["# The dynamics map: is C(t) one exponential at every scale?", "",
         "Generated by `python -m validation report --dynamics " + " ".join(a for a in argv if a != "--dynamics")
         + "` (validation.report.dynamics; every verdict below is computed from the numbers in "
         "`dynamics_map.csv`).", "",
         f"Wall time of this generation: {wall / 60:.1f} min (cached cells only redraw). Budget of the "
         f"plan: {budget_s / 3600:.2f} CPU-hours projected by the report's cost model "
         f"(`validation.report.plan.MS_PER_UNIT`); the finished cells' runs took {measured[0]:.0f} s of wall time "
         f"(summed over the cells, each run on its --workers processes, on the machine that made the page) "
         f"against {measured[1]:.0f} core-s projected for them.", "",
         "Method: per cell, R HMC chains give the exact Γ_stat per |n|² class and each chain's final "
         "state starts one Langevin realization; the dynamics run at L coupled levels dt, dt/2, …, "
         "dt/2^(L−1) from one Brownian path (" + _levels_text(cells) + "; three or more check the observed "
         "order), dt = C/Γ_nl with C = 0.4 (g <= 0.02), 0.2 (g <= 0.2), 0.1 (above), capped at 0.05/Γ_1; "
         + _control_text(cells) + ". Values are the dt → 0 extrapolation 2Q(h) − Q(2h) from the "
         "two finest levels; errors are the jackknife over realizations ⊕ |extrapolated − finest level| "
         "⊕ the sampler's error of Γ_stat (the CSV's ratio_stat and ratio_extrap give the parts).", ""]
    L += ["## Verdict per cell", "", "| g | n_max | verdict | coverage goal |", "|---|---|---|---|"]
    for c in cells:
        rows = rows_by_cell.get((c.g, c.nmax))
        if rows is None:
            L.append(f"| {c.g:g} | {c.nmax} | missing (projected {DP.cell_cost(c):.0f} core-s) | – |")
            continue
        met, txt = coverage(rows, c.g, c.nmax, (refined or {}).get((c.g, c.nmax)), c)
        L.append(f"| {c.g:g} | {c.nmax} | {verdict(rows)} | {'met' if met else 'not met'}: {txt} |")
    if refined:
        L += ["", f"## The largest scale, refined ({LARGEST_DIR}/dynamics.md)", "",
              f"Γ_dyn/Γ_stat at |n|² = 1 (window [0, 2]/Γ_stat) from the cells of `{LARGEST_DIR}/`, run with the "
              "realizations and levels that the map's errors call for (`dynamics_plan.largest_plan`):", "",
              "| g | n_max | R, L | ratio [0,2] | statistical | extrapolation | goal <= 0.03 |", "|---|---|---|---|---|---|---|"]
        for (g, n), r in sorted(refined.items(), key=lambda kv: (kv[0][1], kv[0][0])):
            L.append(f"| {g:g} | {n} | {r['realizations']}, {r['levels']} | {_fmt(r['ratio'], r['ratio_err'])} | "
                     f"{r.get('ratio_stat', math.nan):.3f} | {r.get('ratio_extrap', math.nan):.3f} | "
                     f"{'met' if r['ratio_err'] <= TARGET_N1 else 'not met'} |")
    L += ["", "## |n|² = 1 (control variate) and the shape of C(t)", "",
          "| g | n_max | R | L | Γ_stat (HMC) | Γ_stat (run) | ratio [0,1] | ratio [0,2] | ratio [0,3] | e²C(2/Γ)−1 | κ2/κ1² | β | order |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cells:
        rows = rows_by_cell.get((c.g, c.nmax))
        if rows is None:
            continue
        r = rows[0]
        L.append(f"| {c.g:g} | {c.nmax} | {c.realizations} | {c.levels} | {_fmt(r['gamma_stat'], r['gamma_stat_err'])} | "
                 f"{_fmt(r['gamma_stat_run'], r['gamma_stat_run_err'])} | {_fmt(r.get('ratio_w1', math.nan), r.get('ratio_w1_err', math.nan))} | "
                 f"{_fmt(r['ratio'], r['ratio_err'])} | {_fmt(r.get('ratio_w3', math.nan), r.get('ratio_w3_err', math.nan))} | "
                 f"{_fmt(r['departure_2'], r['departure_2_err'])} | {_fmt(r['relvar'], r['relvar_err'])} | "
                 f"{_fmt(r['beta'], r['beta_err'])} | {_fmt(r['ratio_order'], r['ratio_order_err'])} |")
    L += ["", "## The largest classes: shape of C(t) at high |n|", "",
          "Error-weighted means over the classes with |n| >= n_max/2 (resolved: ratio error <= 0.05).", "",
          "| g | n_max | classes | ratio | κ2/κ1² | β |", "|---|---|---|---|---|---|"]
    for c in cells:
        rows = rows_by_cell.get((c.g, c.nmax))
        if rows is None:
            continue
        sel = [r for r in rows if r["n"] >= c.nmax / 2 and r["ratio_err"] <= RESOLVED_MAX]
        if not sel:
            continue
        cells_txt = []
        for q in ("ratio", "relvar", "beta"):
            s2 = [r for r in sel if np.isfinite(r[q]) and r[f"{q}_err"] > 0]
            w = np.array([1 / r[f"{q}_err"] ** 2 for r in s2])
            cells_txt.append(_fmt(float(np.sum(w * [r[q] for r in s2]) / np.sum(w)), float(1 / math.sqrt(np.sum(w))))
                             if s2 else "–")
        L.append(f"| {c.g:g} | {c.nmax} | {len(sel)} | " + " | ".join(cells_txt) + " |")
    L += _variance_left(cells, rows_by_cell)
    L += ["", "## Dynamic exponent", ""]
    have = [(c, rows_by_cell[(c.g, c.nmax)]) for c in cells if (c.g, c.nmax) in rows_by_cell]
    if have:
        best = min(have, key=lambda cr: (-cr[0].nmax, cr[0].g))
        z, ze, n = dynamic_exponent(best[1])
        fss = scaling_eta()
        eta_txt = ("4 − η = {:.3f} ± {:.3f} (η = {:.3f} ± {:.3f}, total error: the scaling study's finite-size-scaling "
                   "estimate, validation/reports/scaling/eta_estimate.csv)".format(4 - fss[0], fss[1], *fss)
                   if fss else "4 − η (the scaling study's estimate, validation/reports/scaling/eta_estimate.csv, is not "
                   "available here)")
        L += [f"z = d ln Γ_dyn/d ln|n| over the classes 2 <= |n| <= n_max at the smallest g of the largest "
              f"finished n_max (g = {best[0].g:g}, n_max = {best[0].nmax}, {n} classes, weighted least squares, "
              "errors scaled by √(χ²/dof) when above 1):", "",
              f"z = {z:.3f} ± {ze:.3f}", "",
              f"beside {eta_txt}, the SCE's 3 and the SCSA's 4 − 0.821 = 3.179.", ""]
        small, nxt = min(DP.FULL_G), 2 * best[0].nmax
        extra = DP.plan([small], [nxt])[0]
        L.append(f"A cell at g = {small:g}, n_max = {nxt} (the next lattice for z) would cost "
                 f"{DP.cell_cost(extra):.0f} core-s by the cost model.")
    if missing:
        instead = {(c.g, c.nmax, c.seed): alt for c, alt in shown}
        L += ["", "## Missing cells", "", "| g | n_max | planned R, L | projected core-s | shown instead |", "|---|---|---|---|---|"]
        for c in missing:
            alt = instead.get((c.g, c.nmax, c.seed))
            L.append(f"| {c.g:g} | {c.nmax} | {c.realizations}, {c.levels} | {DP.cell_cost(c):.0f} | "
                     + (f"the cached cell R = {alt.realizations}, L = {alt.levels} |" if alt else "– |"))
    L += ["", "Figure: `dynamics_ratio.png` (Γ_dyn/Γ_stat and κ2/κ1² per class against |n|).", ""]
    return "\n".join(L)
