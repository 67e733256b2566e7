r"""The simulation decides: first-order SCE or screened SCSA, shell by shell.

Runs the simulator (eq:langevin equ nondim, `validation.simulate`; box lattice, exact
dealiasing, ETD1 with the SCE linear operator) at n_max = 8 for each g, extrapolates the static
Γ_stat = 1/(2⟨|ξ|²⟩) per shell (eq:Gamma static; shell k = round|n| = k over the full plane,
docs/numerics.md, "Shells and classes") to dt → 0, and compares it with the two lattice theories
on the same modes (`validation.bridge.lattice_theories`), one per theory registered in
`sce.theories.THEORIES` when the verdict runs; the built-in ones:

* SCE  — eq:disc integ eq, ``sce.lattice.solve_lattice(g, nmax, "box").shell``;
* SCSA — the RPA-screened equations, ``sce.screened.solve_screened_lattice``.

Both ``.shell`` values are the harmonic mean of Γ_n over the shell, which is what the
simulation's shell-averaged structure factor measures. Results, JSON and tables hold one entry
per theory, keyed by its registry name (``sce``, ``scsa``: the JSON keys ``sce``, ``ratio_sce``,
``z_sce``, ...); tables and ``closer`` show its label.

Time-step bias (docs/numerics.md, "Time-step bias"): ETD1 with the nonlinear term explicit has
an O(dt) bias of Γ_stat. Each g is run at ``levels`` time steps dt_j = h·2^j (j = 0..levels−1;
h = `validation.coarse_dt`, the default rule without its small-γ reduction, unless given), each
with independent seeds, and the two finest are combined by Richardson extrapolation
(`validation.richardson`)

    Γ_0 = 2Γ(h) − Γ(2h),   σ_0 = √(4σ_h² + σ_2h²)          (independent runs),

which removes the O(dt) term.  With levels = 3 the coarser pair gives a second extrapolation
Γ_0' = 2Γ(2h) − Γ(4h); for Γ(dt) = Γ_0 + a dt + b dt², Γ_0' − Γ_0 = −6bh² and the residual
O(dt²) error of Γ_0 is −2bh² = (Γ_0' − Γ_0)/3, reported as ``curvature`` (with its error) so
the claim "the extrapolation is good to within its error" is itself checked by the data.

Verdict per shell: ratios sim/theory with errors (the theories are exact numbers:
σ(ratio) = σ_0/Γ_theory), deviations z = (sim − theory)/σ_0, the closer theory, and whether
the preference is significant at 2σ. The preference is between the two theories closest to the
simulation, A and B in registry order (with the two built-in theories: A = SCE, B = SCSA): the
simulation is on B's side of the midpoint (Γ_A + Γ_B)/2 by z_mid = (Γ_0 − mid)·sign(Γ_B − Γ_A)/σ_0
(> 0: B closer); the preference is significant when |z_mid| > 2.

Dynamics: the simulator's fitted Γ_dyn (least squares of ln C over the stated window
fit_window[0]/Γ_stat <= t <= fit_window[1]/Γ_stat, jackknife errors), per shell and per exact
|n|² class, extrapolated the same way where both fine levels resolve it (else the finest run's
value, flagged ``extrapolated = False``).  Each theory's dynamic prediction is taken as
C_n(t) = exp(−Γ_n t) (the paper's quasi-linear form; for the SCSA this is an assumption), and —
like for like — averaged over the same modes with the same weights as the simulation and fitted
with the same routine on the same lags and window (a shell mixes several Γ_n, so its fitted rate
is not the harmonic mean).

Seeds: SeedSequence(seed).spawn(len(g)·levels), one child per (g, dt) run, turned into the
run's integer seed; the simulator spawns its realizations from it, so results do not depend on
the number of workers.

CLI::

    python -m validation verdict [--g 0.05,0.5] [--nmax 8] [--workers 2] [--quick]
        [--time T[,T2]] [--realizations R] [--dt H] [--levels 3] [--seed S] [--classes] [--json]
        [--out FILE.json] [--from-json FILE.json] [--no-progress]

prints markdown tables (``--json``: one JSON document).  ``--quick`` is a seconds-long smoke run.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from sce import theories as _registry
from sce.cli_util import (INTERRUPTED, ArgumentParser, HelpFormatter, dumps, json_value, number_list, output_file,
                          wrote)

from .api import coarse_dt, simulate
from .bridge import lattice_theories, theory_dynamic
from .engine.lattice import CompactLattice
from .engine.runner import write_atomic
from .richardson import richardson

__all__ = ["REAL_TIME", "VERDICT_SEED", "QUICK_SEED", "verdict_from_dict", "compare", "run_verdict", "GVerdict",
           "Verdict", "REAL_SETTINGS", "QUICK_SETTINGS", "static_header", "dyn_header", "markdown", "add_arguments",
           "run", "main"]

# The settings of the real verdict and of the smoke run.  Real: R = 16
# realizations (two batches of 8, so two workers are busy) per dt level, 3 levels h, 2h, 4h with h
# = validation.coarse_dt (the simulator's default rule at γ >= 10), of T = 24 (g = 0.05) and 56
# (g = 0.5) time units each, i.e. 384 and 896 per level.  g = 0.5 gets more: its h is 4x larger
# (cheaper) and the two theories differ less there (their differences and the cost are in
# docs/numerics.md, "Measured costs and variances").  Other g: T = 32.
REAL_TIME = {0.05: 24.0, 0.5: 56.0}
REAL_TIME_OTHER = 32.0
#: the fixed seed of the real verdict (the run its slow test asserts on)
VERDICT_SEED = 20261213
#: the fixed seed of the smoke run
QUICK_SEED = 1
REAL_SETTINGS = dict(nmax=8, time=None, realizations=16, levels=3, seed=VERDICT_SEED)
QUICK_SETTINGS = dict(nmax=3, time=0.5, realizations=4, levels=2, seed=QUICK_SEED)


# ---------------------------------------------------------------------------------------------
def _label(name) -> str:
    """The display label of a theory key (a key no longer registered: upper-cased)."""
    try:
        return _registry.get(name).label
    except ValueError:
        return str(name).upper()


def compare(sim, err, theories, *legacy) -> dict:
    """Per-entry comparison of a simulated Γ ± σ with exact theory values.

    theories : mapping name -> values (the order is the registry's); ``compare(sim, err, sce, scsa)``
        with the two built-in theories' values positionally is the older form of the same call.

    Returns arrays: per theory ratio_NAME, ratio_NAME_err and z_NAME ((sim − theory)/σ); closer
    (the label of the nearest theory, '' if undefined), z_mid (between the two theories nearest
    to sim, A before B in ``theories``: > 0 on B's side of their midpoint, in σ) and significant
    (|z_mid| > 2).
    """
    if not isinstance(theories, Mapping):
        theories = dict(zip(("sce", "scsa"), (theories, *legacy)))
    names = list(theories)
    sim, err = np.asarray(sim, float), np.asarray(err, float)
    T = np.array([np.broadcast_to(np.asarray(theories[n], float), sim.shape) for n in names])  # (N, ...)
    out = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, t in zip(names, T):
            out.update({f"ratio_{n}": sim / t, f"ratio_{n}_err": err / t})
        out.update({f"z_{n}": (sim - t) / err for n, t in zip(names, T)})
        # the two nearest theories per entry (ties: the earlier registered first; NaN last)
        near = np.argsort(np.abs(sim[None] - T), axis=0, kind="stable")
        if len(names) >= 2:
            ia, ib = np.minimum(near[0], near[1]), np.maximum(near[0], near[1])
            ga, gb = np.take_along_axis(T, ia[None], 0)[0], np.take_along_axis(T, ib[None], 0)[0]
            mid = 0.5 * (ga + gb)
            z_mid = (sim - mid) * np.sign(gb - ga) / err
        else:
            z_mid = np.full(sim.shape, np.nan)
        out["z_mid"] = z_mid
    ok = np.isfinite(sim) & np.isfinite(err) & (err > 0)
    labels = np.array([_label(n) for n in names])
    out["closer"] = np.where(~ok, "", labels[near[0]])
    out["significant"] = ok & (np.abs(z_mid) > 2.0)
    return out


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GVerdict:
    """The verdict at one g.  Arrays are per shell k = 1..nmax (``shells``) or per |n|² class.

    runs : per dt level (finest first) dict(dt, steps, burn_in_steps, realizations, seed,
        wall_seconds).  static : dict with gamma (levels, K) / err per level, gamma0/err0 (the
        Richardson value from the two finest levels), bias_h = Γ(h) − Γ_0 estimate of the finest
        run's O(dt) bias = Γ(2h) − Γ(h) (with error), curvature/curvature_err (levels = 3: the
        residual O(dt²) error of Γ_0), per theory NAME its values (key NAME) and the `compare`
        arrays.  dynamic_shell, dynamic_class : the same for Γ_dyn plus ``extrapolated`` (bool) and
        the theories' fitted rates.  classes : |n|² of each class, class_shell its round|n|.
        theories : the theory names compared, in registry order; theory_residual : name -> the
        lattice solver's residual.  `theory` gives one theory's numbers as a mapping.
    """

    g: float
    nmax: int
    fit_window: tuple
    runs: list
    shells: np.ndarray
    classes: np.ndarray
    class_shell: np.ndarray
    static: dict = field(repr=False)
    dynamic_shell: dict = field(repr=False)
    dynamic_class: dict = field(repr=False)
    theory_residual: dict = field(default_factory=dict)
    theories: tuple = ("sce", "scsa")

    def theory(self, name, block="static") -> dict:
        """One theory's numbers in ``block`` ("static", "dynamic_shell", "dynamic_class"): dict(gamma,
        ratio, ratio_err, z) (gamma: the theory's value, or its like-for-like fitted rate)."""
        d = getattr(self, block)
        return dict(gamma=d[name], ratio=d[f"ratio_{name}"], ratio_err=d[f"ratio_{name}_err"], z=d[f"z_{name}"])

    def to_dict(self) -> dict:
        """Strict JSON values (sce.cli_util.json_value: NaN -> None, ±inf -> "inf"/"-inf")."""
        return json_value(dict(g=self.g, nmax=self.nmax, fit_window=list(self.fit_window), runs=self.runs,
                         shells=self.shells, classes=self.classes, class_shell=self.class_shell,
                         static=self.static, dynamic_shell=self.dynamic_shell,
                         dynamic_class=self.dynamic_class, theory_residual=self.theory_residual,
                         theories=list(self.theories)))


@dataclass(frozen=True)
class Verdict:
    """All g values; ``wall_seconds`` is the elapsed time of the whole verdict."""

    results: list
    settings: dict
    wall_seconds: float
    converged: bool = True
    message: str = "ok"

    def to_dict(self) -> dict:
        return dict(settings=self.settings, wall_seconds=self.wall_seconds,
                    results=[r.to_dict() for r in self.results])


def _extrapolate(vals, errs):
    """Richardson from the finest two levels (rows 0, 1 = h, 2h); with a third level (4h) the
    curvature check and the 3-point (O(dt²)-exact) value (8Γ(h) − 6Γ(2h) + Γ(4h))/3 = Γ_0 − curvature."""
    vals, errs = np.asarray(vals, float), np.asarray(errs, float)
    g0, e0 = richardson(vals[1], errs[1], vals[0], errs[0])
    out = dict(gamma=vals, err=errs, gamma0=g0, err0=e0,
               bias_h=vals[1] - vals[0], bias_h_err=np.hypot(errs[0], errs[1]))
    if len(vals) >= 3:
        g1, e1 = richardson(vals[2], errs[2], vals[1], errs[1])
        # Γ_0' − Γ_0 = (2Γ(2h) − Γ(4h)) − (2Γ(h) − Γ(2h)) = −2Γ(h) + 3Γ(2h) − Γ(4h)
        out["curvature"] = (g1 - g0) / 3.0
        out["curvature_err"] = np.sqrt(4 * errs[0]**2 + 9 * errs[1]**2 + errs[2]**2) / 3.0
        out["gamma0_quad"] = (8 * vals[0] - 6 * vals[1] + vals[2]) / 3.0
        out["err0_quad"] = np.sqrt(64 * errs[0]**2 + 36 * errs[1]**2 + errs[2]**2) / 3.0
    return out


def _static_block(G, E, theories) -> dict:
    """Per-level static Γ (levels, K) ± E -> extrapolations and the comparison with the theories
    (mapping name -> values)."""
    st = _extrapolate(G, E)
    theories = {n: np.asarray(v, float) for n, v in theories.items()}
    st.update(theories)
    st.update(compare(st["gamma0"], st["err0"], theories))
    if "gamma0_quad" in st:
        q = compare(st["gamma0_quad"], st["err0_quad"], theories)
        st.update(z_mid_quad=q["z_mid"], closer_quad=q["closer"], significant_quad=q["significant"])
    return st


def _dyn_block(G, E, fits, dyn_over_stat) -> dict:
    """Per-level Γ_dyn -> extrapolated where the two finest levels resolve it, else the finest;
    compared with the theories' fitted rates (mapping name -> values)."""
    d = _extrapolate(G, E)
    ext = np.isfinite(d["gamma0"]) & np.isfinite(d["err0"])
    d["extrapolated"] = ext
    d["sim"] = np.where(ext, d["gamma0"], d["gamma"][0])
    d["sim_err"] = np.where(ext, d["err0"], d["err"][0])
    fits = {n: np.asarray(v, float) for n, v in fits.items()}
    d.update(fits)
    d.update(compare(d["sim"], d["sim_err"], fits))
    d["dyn_over_stat"] = np.asarray(dyn_over_stat, float)
    return d


def _arr(x):
    """A JSON list (None = NaN, "inf"/"-inf" strings) as a float array of the same shape."""
    return np.array([np.nan if v is None else float(v) for v in np.ravel(x)], float).reshape(np.shape(x))


def verdict_from_dict(d: dict) -> Verdict:
    """Rebuild a Verdict from its ``to_dict()``/--json form, re-deriving every derived quantity
    from the stored per-level simulation data and theory values (so a saved run can be re-tabled)."""
    res = []
    for r in d["results"]:
        names = tuple(r.get("theories", ("sce", "scsa")))  # a document without the list: the two built-ins
        st = r["static"]
        static = _static_block(_arr(st["gamma"]), _arr(st["err"]), {n: _arr(st[n]) for n in names})
        dyn = {}
        for name in ("shell", "class"):
            x = r[f"dynamic_{name}"]
            dyn[name] = _dyn_block(_arr(x["gamma"]), _arr(x["err"]), {n: _arr(x[n]) for n in names},
                                   _arr(x["dyn_over_stat"]))
        res.append(GVerdict(g=r["g"], nmax=r["nmax"], fit_window=tuple(r["fit_window"]), runs=r["runs"],
                            shells=np.asarray(r["shells"]), classes=np.asarray(r["classes"]),
                            class_shell=np.asarray(r["class_shell"]), static=static,
                            dynamic_shell=dyn["shell"], dynamic_class=dyn["class"],
                            theory_residual=r.get("theory_residual", {}), theories=names))
    return Verdict(results=res, settings=d["settings"], wall_seconds=d["wall_seconds"])


def run_verdict(g_values=(0.05, 0.5), nmax=8, *, time=None, realizations=16, dt=None, levels=3,
                seed=VERDICT_SEED, workers=2, fit_window=(0.0, 2.0), progress=False) -> Verdict:
    """Run the simulator at `levels` time steps per g and compare with every registered theory
    (module doc).

    time : measured duration per realization and per dt level (after the simulator's burn-in
    2/(1+g)); one number, or one per g; None: REAL_TIME per g.
    dt : the finest step h (default: `validation.coarse_dt` for each g; the extrapolation removes
        the O(dt) bias that the default rule's small-γ reduction exists for, at less cost).
    """
    g_values = [float(g) for g in (g_values if np.ndim(g_values) else [g_values])]
    for g in g_values:
        if not (math.isfinite(g) and g > 0):
            raise ValueError(f"g must be finite and > 0, got {g!r}")
    if int(levels) != levels or levels < 2:
        raise ValueError(f"levels must be an integer >= 2, got {levels!r}")
    if int(realizations) != realizations or realizations < 2:
        raise ValueError(f"realizations must be an integer >= 2 (errors need >= 2), got {realizations!r}")
    if time is None:
        time = [REAL_TIME.get(g, REAL_TIME_OTHER) for g in g_values]
    times = [float(x) for x in (time if np.ndim(time) else [time] * len(g_values))]
    if len(times) != len(g_values):
        raise ValueError(f"time needs one value or one per g ({len(g_values)}), got {len(times)}")
    if not all(math.isfinite(x) and x > 0 for x in times):
        raise ValueError(f"time must be > 0, got {time!r}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    levels = int(levels)
    lat = CompactLattice(int(nmax))
    children = np.random.SeedSequence(int(seed)).spawn(len(g_values) * levels)
    t0 = _time.perf_counter()
    out = []
    for ig, g in enumerate(g_values):
        h = coarse_dt(g, nmax) if dt is None else float(dt)
        th = lattice_theories(g, nmax)
        names = th["names"]
        res, runs = [], []
        for j in range(levels):
            run_seed = int(children[ig * levels + j].generate_state(1, np.uint64)[0])
            r = simulate(g, nmax, dt=h * 2.0**j, time=times[ig], realizations=int(realizations),
                         seed=run_seed, workers=int(workers), fit_window=tuple(fit_window),
                         progress=progress)
            res.append(r)
            runs.append(dict(dt=r.dt, steps=r.steps, burn_in_steps=r.burn_in_steps,
                             realizations=r.realizations, seed=run_seed, integrator=r.integrator,
                             operator=r.operator, dealias=r.dealias, wall_seconds=r.elapsed_seconds))
        st = _static_block(np.array([r.shell.gamma_static for r in res]),
                           np.array([r.shell.gamma_static_err for r in res]), {n: th[n] for n in names})
        fine = res[0]
        dyn = {}
        for name, mat, stats in (("shell", lat.shell_matrix, [r.shell for r in res]),
                                 ("class", lat.class_matrix, [r.n2class for r in res])):
            ref = stats[0].gamma_static
            dyn[name] = _dyn_block(
                np.array([x.gamma_dynamic for x in stats]), np.array([x.gamma_dynamic_err for x in stats]),
                {n: theory_dynamic(th[f"{n}_mode"], mat, fine.lags, ref, fit_window) for n in names},
                # quasi-linearity Γ_dyn/Γ_stat, both measured on the finest run
                stats[0].gamma_dynamic / ref)
        out.append(GVerdict(g=g, nmax=int(nmax), fit_window=tuple(float(x) for x in fit_window),
                            runs=runs, shells=lat.shells.copy(), classes=lat.classes.copy(),
                            class_shell=lat.class_shell.copy(), static=st, dynamic_shell=dyn["shell"],
                            dynamic_class=dyn["class"],
                            theory_residual={n: th[f"{n}_residual"] for n in names}, theories=names))
    settings = dict(g=g_values, nmax=int(nmax), time=times, realizations=int(realizations),
                    dt=dt, levels=levels, seed=int(seed), workers=int(workers),
                    fit_window=list(fit_window), lattice="box", dealias="exact", integrator="etd")
    return Verdict(results=out, settings=settings, wall_seconds=_time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------
def _pm(x, e, nd=4):
    if not math.isfinite(x):
        return "nan"
    return f"{x:.{nd}g} ± {e:.2g}" if math.isfinite(e) else f"{x:.{nd}g}"


def _per_theory(labels, *forms):
    return [f.format(L) for f in forms for L in labels]


def static_header(labels) -> list:
    """The static table's columns for theories with these labels (one column per theory and quantity)."""
    return (["k", "Γ_stat(sim, dt→0)", "Γ(h)", "bias(h)/σ"] + _per_theory(labels, "Γ_{}", "sim/{}", "z_{}")
            + ["closer", "z_mid", "2σ", "3-pt Γ_0", "z_mid(3-pt)"])


def dyn_header(labels) -> list:
    """The dynamic table's columns ("{key}": k or |n|²)."""
    return (["{key}", "Γ_dyn(sim)", "dt→0", "Γ_dyn/Γ_stat(h)"] + _per_theory(labels, "{} fit", "sim/{}", "z_{}")
            + ["closer", "z_mid", "2σ"])


#: the columns with the two built-in theories
STATIC_HEADER = static_header(("SCE", "SCSA"))
DYN_HEADER = dyn_header(("SCE", "SCSA"))


def _row(cells):
    return "| " + " | ".join(cells) + " |"


def markdown(v: Verdict, classes: bool = False) -> str:
    """The verdict as markdown: per g, the static table, the dynamic shell table (and classes)."""
    L = []
    s = v.settings
    names = v.results[0].theories if v.results else ("sce", "scsa")
    tlabels = [_label(n) for n in names]
    static_hdr, dyn_hdr = static_header(tlabels), dyn_header(tlabels)
    L.append(f"# Verdict: simulation vs {' vs '.join(tlabels)} (n_max = {s['nmax']}, box, exact dealiasing, "
             f"ETD1/SCE operator)")
    times = ", ".join(f"{x:g}" for x in s["time"])
    L.append(f"R = {s['realizations']} realizations x T = {times} (per g) per dt level, {s['levels']} levels "
             f"(h, 2h{', 4h' if s['levels'] > 2 else ''}), seed {s['seed']}, wall {v.wall_seconds:.0f} s")
    for r in v.results:
        st = r.static
        L.append("")
        dts = ", ".join(f"{x['dt']:.4g}" for x in r.runs)
        L.append(f"## g = {r.g:g}   (dt = {dts}; Richardson 2Γ(h) − Γ(2h))")
        if "curvature" in st:
            c, ce = st["curvature"], st["curvature_err"]
            L.append("Residual O(dt²) error of the extrapolation per shell (from the 4h run): " +
                     ", ".join(f"{k}: {a:+.2g}±{b:.1g}" for k, a, b in zip(r.shells, c, ce)))
        L.append("")
        L.append("Static Γ_stat per shell:")
        L.append("")
        L.append(_row(static_hdr))
        L.append(_row(["---"] * len(static_hdr)))
        for i, k in enumerate(r.shells):
            L.append(_row([
                str(k), _pm(st["gamma0"][i], st["err0"][i], 5), _pm(st["gamma"][0][i], st["err"][0][i], 5),
                f"{st['bias_h'][i] / st['bias_h_err'][i]:+.2f}"]
                + _theory_cells(st, names, i, 5, 4) + [st["closer"][i],
                f"{st['z_mid'][i]:+.1f}", "yes" if st["significant"][i] else "no"]
                + ([_pm(st["gamma0_quad"][i], st["err0_quad"][i], 5), f"{st['z_mid_quad'][i]:+.1f}"]
                   if "gamma0_quad" in st else ["", ""])))
        blocks = [("shell", "k", r.dynamic_shell, r.shells)]
        if classes:
            blocks.append(("class", "|n|²", r.dynamic_class, r.classes))
        for name, key, d, labels in blocks:
            L.append("")
            L.append(f"Dynamic Γ_dyn per {name} (fit of ln C over {r.fit_window[0]:g}/Γ_stat <= t <= "
                     f"{r.fit_window[1]:g}/Γ_stat; theories: C_n = exp(−Γ_n t) averaged and fitted alike; "
                     f"dt→0 = 'yes' if Richardson-extrapolated, else the finest run):")
            L.append("")
            hdr = [dyn_hdr[0].format(key=key)] + dyn_hdr[1:]
            L.append(_row(hdr))
            L.append(_row(["---"] * len(hdr)))
            for i, k in enumerate(labels):
                if not math.isfinite(d["sim"][i]):
                    L.append(_row([str(k), "nan (unresolved)"] + [""] * (len(hdr) - 2)))
                    continue
                L.append(_row([
                    str(k), _pm(d["sim"][i], d["sim_err"][i]), "yes" if d["extrapolated"][i] else "no",
                    f"{d['dyn_over_stat'][i]:.3f}"]
                    + _theory_cells(d, names, i, 4, 3) + [d["closer"][i],
                    f"{d['z_mid'][i]:+.1f}", "yes" if d["significant"][i] else "no"]))
    L.append("")
    if len(tlabels) == 2:
        side = (f"z_mid > 0: the simulation lies on the {tlabels[1]} side of the midpoint of the two theories "
                f"({tlabels[1]} closer), < 0: {tlabels[0]} side")
    else:
        side = ("z_mid: the midpoint statistic of the two theories nearest to the simulation, > 0 on the side "
                "of the later-listed one")
    L.append(f"z = (sim − theory)/σ; {side}; '2σ' = |z_mid| > 2. bias(h)/σ = (Γ(2h) − Γ(h))/σ, "
             "the finest run's O(dt) bias in units of its error. 3-pt Γ_0 = (8Γ(h) − 6Γ(2h) + Γ(4h))/3 "
             "(exact to O(dt²); larger error), z_mid(3-pt) its midpoint statistic.")
    return "\n".join(L)


def _theory_cells(d, names, i, nd_value, nd_ratio) -> list:
    """Row i's theory columns of block d: the values, then sim/theory ± error, then z, per theory."""
    return ([f"{d[n][i]:.{nd_value}g}" for n in names]
            + [f"{d[f'ratio_{n}'][i]:.{nd_ratio}f} ± {d[f'ratio_{n}_err'][i]:.{nd_ratio}f}" for n in names]
            + [f"{d[f'z_{n}'][i]:+.1f}" for n in names])


# ---------------------------------------------------------------------------------------------
DESCRIPTION = "Simulation vs first-order SCE vs screened SCSA per shell."


def add_arguments(p: argparse.ArgumentParser):
    """The verdict's options on parser p (the `validation` CLI's subcommand, or its own)."""
    r, q = REAL_SETTINGS, QUICK_SETTINGS
    p.add_argument("--g", type=number_list, default=[0.05, 0.5], help="comma-separated g values (default: 0.05,0.5)")
    p.add_argument("--nmax", type=int, default=None,
                   help=f"modes |n_x|,|n_y| <= n_max (default: {r['nmax']}; {q['nmax']} with --quick)")
    p.add_argument("--workers", type=int, default=2, help="processes (results do not depend on it)")
    p.add_argument("--quick", action="store_true",
                   help=f"a seconds-long smoke run (n_max = {q['nmax']}, time {q['time']:g}, {q['realizations']} "
                        f"realizations, {q['levels']} levels, seed {q['seed']}, unless given)")
    p.add_argument("--time", type=number_list, default=None,
                   help="duration per realization and dt level: one value or one per g (comma-separated; default: "
                        f"per g, {', '.join(f'{t:g} at g = {g:g}' for g, t in REAL_TIME.items())}, "
                        f"{REAL_TIME_OTHER:g} otherwise)")
    p.add_argument("--realizations", type=int, default=None,
                   help=f"independent realizations per run (default: {r['realizations']}; {q['realizations']} with --quick)")
    p.add_argument("--dt", type=float, default=None, help="finest dt h (default: the largest power of 2 <= 0.1/Gamma_nl)")
    p.add_argument("--levels", type=int, default=None,
                   help=f"dt levels h, 2h, 4h, ... (>= 2; default: {r['levels']}; {q['levels']} with --quick)")
    p.add_argument("--seed", type=int, default=None,
                   help=f"root seed of the runs (default: {r['seed']}; {q['seed']} with --quick)")
    p.add_argument("--classes", action="store_true", help="also print the per-|n|² dynamic table")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of markdown tables")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the JSON document to this file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--progress", action="store_true", help=argparse.SUPPRESS)  # the former spelling: the default now
    p.add_argument("--from-json", default=None, metavar="FILE",
                   help="re-table a saved run (--out/--json) instead of simulating")


def run(a) -> int:
    """Run the verdict for parsed options `a`; a user's mistake raises ValueError."""
    base = dict(QUICK_SETTINGS if a.quick else REAL_SETTINGS)
    for k in ("nmax", "time", "realizations", "levels", "seed"):
        if getattr(a, k) is not None:
            base[k] = getattr(a, k)
    if a.from_json:
        try:
            with open(a.from_json) as fh:
                v = verdict_from_dict(json.load(fh))
        except (OSError, ValueError, KeyError) as e:
            raise ValueError(f"cannot read {a.from_json}: {e}") from None
        print(dumps(v.to_dict()) if a.json else markdown(v, classes=a.classes))
        return 0
    if not a.g:
        raise ValueError("--g needs at least one value")
    if int(base["nmax"]) < 1:
        raise ValueError(f"nmax must be >= 1, got {base['nmax']}")
    if a.workers < 1:
        raise ValueError(f"workers must be >= 1, got {a.workers}")
    if a.dt is not None and not (math.isfinite(a.dt) and a.dt > 0):
        raise ValueError(f"dt must be > 0, got {a.dt}")
    out = output_file("--out", a.out, (".json",), ".json") if a.out else None  # before any work
    t = base["time"]
    if t is None:  # the real settings: per-g durations
        t = [REAL_TIME.get(g, REAL_TIME_OTHER) for g in a.g]
    elif np.ndim(t) and len(t) == 1:
        t = t[0]
    v = run_verdict(a.g, base["nmax"], time=t, realizations=base["realizations"],
                    dt=a.dt, levels=base["levels"], seed=base["seed"], workers=a.workers,
                    progress=not a.no_progress)
    if out:
        write_atomic(out, (dumps(v.to_dict()) + "\n").encode())
        wrote(out, getattr(a, "prog", None))
    if a.json:
        sys.stdout.write(dumps(v.to_dict()) + "\n")
    else:
        print(markdown(v, classes=a.classes))
    return 0


def main(argv=None) -> int:
    """``python -m validation.verdict`` (the same as ``python -m validation verdict``)."""
    p = ArgumentParser(prog="python -m validation.verdict", description=DESCRIPTION, formatter_class=HelpFormatter)
    add_arguments(p)
    p.set_defaults(prog=p.prog)
    a = p.parse_args(argv)
    try:
        return run(a)
    except ValueError as e:
        p.error(str(e))
    except KeyboardInterrupt:
        p.exit(INTERRUPTED, f"{p.prog}: interrupted; the verdict keeps no checkpoint: a rerun starts over\n")


if __name__ == "__main__":
    sys.exit(main())
