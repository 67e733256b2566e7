r"""How far each theory was measured to be from exact equilibrium data, at the user's g and n_max.

The data are shipped with the package (``sce/data/measured_accuracy.json``, read through
``importlib.resources``, so this works installed and from any directory); they are written by
``python -m validation.accuracy_data`` from the committed validation report (and the scaling study),
never typed in. Each measured point is a theory ("SCE": eq:disc integ eq; "SCSA": the screened
theory), a coupling g, a cut-off n_max and a shell n (the modes with round|n| = n on the
(2n_max+1)² box lattice, docs/numerics.md, "Shells and classes"), with the ratio

    r = Γ_stat(exact) / Γ_theory(shell) ± σ_r,

Γ_stat = 1/(2⟨|ξ_n|²⟩) (eq:Gamma static) from exact (Metropolis-corrected) sampling of the
equilibrium, Γ_theory the harmonic mean of the lattice theory's Γ_n over the same modes. The theory
overestimates Γ by X = 1/r − 1 (a negative X: it underestimates by |X|), σ_X = σ_r / r².

Rule between measured points (per theory and per shell; every interpolation is of r, then X is
derived from it):

* n_max: a measured n_max is used as it is; otherwise the two measured n_max adjacent to the user's
  (N₁ < n_max < N₂) and r linear in ln n_max between them; outside [smallest, largest measured n_max]
  "not measured".
* g, at each n_max so used: a measured g as it is; otherwise the two measured g adjacent to the
  user's at that n_max (g₁ < g < g₂) and r linear in ln g between them; outside the measured g
  range at that n_max (g = 0 included) "not measured".
* a shell is measured only where it is measured at every point the rule uses;
* the error of a combination r = Σ wᵢ rᵢ (weights wᵢ of the linear rules, Σ wᵢ = 1) is
  σ_r = √(Σ wᵢ² σᵢ²), the points being independent runs.
* n_max = ∞, a continuous-only solve (no lattice values shown) and the disk lattice are "not
  measured": the data compare the box lattice's shell values (a g or n_max outside the measured
  range is named first).

The dynamics (`measured_dynamics`): the dynamics map's Γ_dyn/Γ_stat per |n|² class (the dt → 0 decay
rate of the exact Langevin dynamics' C(t) over the window [0, 2]/Γ_stat, over the exact Γ_stat) at
the (g, n_max) cells the map ran; between cells not measured. Where two maps hold a class (the map and
its largest-scale refinement), the data file keeps the one with the smaller total error.

>>> from sce.accuracy import measured_accuracy
>>> acc = measured_accuracy(0.1, 20)
>>> acc["theories"]["SCE"]["shells"][0]["text"]          # doctest: +SKIP
'measured: SCE overestimates Γ at shell 1 by 48.27 ± 0.54 % (exact data, n_max = 20, g = 0.1)'
"""
from __future__ import annotations

import bisect
import functools
import json
import math
from importlib import resources

from . import theories as _theories

__all__ = ["DATA_FILE", "THEORIES", "AccuracyData", "load_data", "measured_accuracy", "measured_dynamics",
           "dynamic_verdict", "dynamics_summary", "overestimate", "percent_pm", "accuracy_lines", "DEPART_MIN", "RESOLVED_MAX"]

#: the shipped data file, inside the package ``sce.data``
DATA_FILE = "measured_accuracy.json"
#: the labels of the theories of ``sce.theories`` at import (the data's ``theory`` field), in the order
#: they are reported; ``measured_accuracy`` reads the registry itself, so a theory registered later is known
THEORIES = _theories.labels()


#: the interpolation rule in one sentence (the JSON's ``rule``)
RULE = ("per theory and shell: r = sim/theory at a measured (g, n_max) as measured; between measured points "
        "linear in ln g (adjacent measured g at each n_max used) and in ln n_max (adjacent measured n_max), "
        "only shells measured at every point used, errors sqrt(sum w_i^2 err_i^2); outside the measured "
        "g and n_max ranges not measured; X = 1/r - 1 is the fraction by which the theory overestimates Γ")


#: a class departs from one exponential when |Γ_dyn/Γ_stat − 1| > 3 errors and > DEPART_MIN; classes
#: with a total error above RESOLVED_MAX enter no verdict
DEPART_MIN = 0.02
RESOLVED_MAX = 0.05


class AccuracyData:
    """The measured points of one data file: ``header`` (its sources) and, per theory, a mapping
    (n_max, g) -> {shell n: (r, σ_r)}; ``dynamics`` (the dynamics map's header) and ``cells``, a
    mapping (n_max, g) -> [class rows: n2, n, ratio, ratio_err, beta, beta_err, realizations, source]."""

    def __init__(self, doc: dict):
        self.header = doc["header"]
        dyn = doc.get("dynamics") or {}
        self.dynamics = {k: v for k, v in dyn.items() if k != "cells"}
        self.cells = {(float(c["nmax"]), float(c["g"])): [dict(zip(c["columns"], row)) for row in c["rows"]]
                      for c in dyn.get("cells", ())}
        self.points: dict[str, dict[tuple[float, float], dict[int, tuple[float, float]]]] = {}
        for p in doc["points"]:
            shells = {int(n): (float(r), float(e)) for n, r, e in zip(p["n"], p["ratio"], p["ratio_err"])}
            self.points.setdefault(p["theory"], {})[(float(p["nmax"]), float(p["g"]))] = shells

    def nmax_values(self, theory: str) -> list[float]:
        return sorted({nm for nm, _ in self.points.get(theory, {})})

    def g_values(self, theory: str, nmax: float) -> list[float]:
        return sorted(g for nm, g in self.points.get(theory, {}) if nm == nmax)


@functools.lru_cache(maxsize=1)
def load_data() -> AccuracyData:
    """The shipped data (read once)."""
    text = resources.files("sce.data").joinpath(DATA_FILE).read_text(encoding="utf-8")
    return AccuracyData(json.loads(text))


def overestimate(ratio: float, ratio_err: float) -> tuple[float, float]:
    """(X, σ_X) with X = 1/r − 1, the fraction by which a theory overestimates Γ when r = sim/theory."""
    return 1.0 / ratio - 1.0, ratio_err / ratio**2


def percent_pm(x: float, err: float, digits: int = 2) -> str:
    """'100x ± 100err %' with the error rounded to ``digits`` significant figures."""
    x, err = 100.0 * x, 100.0 * err
    if not (math.isfinite(err) and err > 0):
        return f"{x:.3g} %"
    dec = min(6, max(0, digits - 1 - math.floor(math.log10(err))))
    return f"{x:.{dec}f} ± {err:.{dec}f} %"


def _bracket(values: list[float], x: float, what: str):
    """[(value, weight)] of the rule for x among the sorted measured ``values`` (linear in ln), or
    the reason it is not measured."""
    if x in values:
        return [(x, 1.0)], None
    i = bisect.bisect_left(values, x)
    if not values or i == 0 or i == len(values) or x <= 0:
        span = f"{values[0]:g}..{values[-1]:g}" if values else "none"
        return None, f"{what} = {x:g} is outside the measured range ({what} = {span})"
    lo, hi = values[i - 1], values[i]
    w = math.log(x / lo) / math.log(hi / lo)
    return [(lo, 1.0 - w), (hi, w)], None


def _how(used: list[tuple[float, float]], nmaxes: list[float]) -> str:
    """The provenance in words: exact data at one point, or the points interpolated between."""
    if len(used) == 1:
        nm, g = used[0]
        return f"exact data, n_max = {nm:g}, g = {g:g}"
    gs = " and ".join(f"{g:g}" for g in sorted({g for _, g in used}))
    ns = " and ".join(f"{nm:g}" for nm in nmaxes)
    if len(nmaxes) == 1:
        return f"interpolated in ln g between exact data at g = {gs}, n_max = {ns}"
    return f"interpolated in ln g and ln n_max between exact data at g = {gs}, n_max = {ns}"


def _sentence(theory: str, n: int, x: float, xe: float, how: str) -> str:
    verb = "overestimates" if x >= 0 else "underestimates"
    return f"measured: {theory} {verb} Γ at shell {n} by {percent_pm(abs(x), xe)} ({how})"


def _not_measured(theory, n, reason):
    return {"n": n, "ratio": None, "ratio_err": None, "overestimate": None, "overestimate_err": None,
            "how": None, "text": f"not measured: {theory} at shell {n} ({reason})"}


def measured_accuracy(g, nmax, theories=None, *, shells=None, lattice="box", data=None) -> dict:
    """The measured accuracy of each theory at coupling g and cut-off n_max (module docstring).

    shells : the shells n reported (default 1..n_max where measured, none where not).
    lattice : "box" (the data's lattice), "disk" or None (a continuous-only solve): not measured.
    data : an `AccuracyData` (default: the shipped file, `load_data`).
    theories : labels or names of ``sce.theories`` (default: every registered one); the result is keyed by label.

    Returns a strict-JSON-ready dict: ``g``, ``nmax``, ``rule``, ``data`` (the data file's
    header: its sources, date and version) and ``theories``: per theory ``measured`` (bool: some shell measured), ``reason`` (why
    not, or None) and ``shells``: per shell n, ``ratio`` and ``ratio_err`` (sim/theory), ``overestimate``
    and ``overestimate_err`` (X = 1/r − 1, a fraction), ``how`` (exact data or the points
    interpolated between) and ``text`` (one line); the numbers are None where not measured; and
    ``dynamics``, the measured Γ_dyn/Γ_stat at this (g, n_max) (`measured_dynamics`).
    ValueError for an unknown theory or lattice, or a g or n_max that is no coupling or cut-off.
    """
    data = load_data() if data is None else data
    g, nmax = float(g), float(nmax)
    if not (math.isfinite(g) and g >= 0):
        raise ValueError(f"g must be a finite number >= 0, got {g!r}")
    if not (nmax >= 1 and (math.isinf(nmax) or nmax.is_integer())):
        raise ValueError(f"n_max must be an integer >= 1 or inf, got {nmax!r}")
    if lattice not in ("box", "disk", None):
        raise ValueError(f"lattice must be 'box', 'disk' or None, got {lattice!r}")
    known = _theories.labels()
    theories = known if theories is None else tuple(theories)
    bad = [t for t in theories if t not in known and t not in _theories.names()]
    if bad:
        raise ValueError(f"theories must be among {known}, got {bad}")
    theories = [_theories.get(t).label for t in theories]
    out = {"g": g, "nmax": "inf" if math.isinf(nmax) else int(nmax), "rule": RULE,
           "data": data.header, "theories": {}}
    for t in theories:
        out["theories"][t] = _theory(data, t, g, nmax, shells, lattice)
    out["dynamics"] = measured_dynamics(g, nmax, lattice, data)
    return out


def _theory(data, theory, g, nmax, shells, lattice):
    reason, used, nm_used = None, [], []  # used: ((n_max, g), weight) of the rule
    if math.isinf(nmax):
        reason = "n_max = ∞: a continuous-only solve; the data are shell values on finite lattices"
    elif theory not in data.points:
        reason = "no exact data for this theory"
    else:
        nm_used, reason = _bracket(data.nmax_values(theory), nmax, "n_max")
        for nm, wn in nm_used or ():
            g_used, reason = _bracket(data.g_values(theory, nm), g, "g")
            if reason is not None:
                reason += f" at n_max = {nm:g}"
                break
            used += [((nm, gg), wn * wg) for gg, wg in g_used]
    if reason is None and lattice is None:
        reason = "a continuous-only solve: the data compare the lattice shell values"
    elif reason is None and lattice != "box":
        reason = "disk lattice: the data compare the box lattice's shell values"
    if shells is None:
        shells = range(1, int(nmax) + 1) if reason is None else ()
    shells = [int(n) for n in shells]
    if reason is not None:
        return {"measured": False, "reason": reason, "shells": [_not_measured(theory, n, reason) for n in shells]}
    how = _how([p for p, _ in used], [nm for nm, _ in nm_used])
    rows = []
    for n in shells:
        at = [data.points[theory][p].get(n) for p, _ in used]
        if n > nmax:
            rows.append(_not_measured(theory, n, f"shell {n} > n_max = {nmax:g}"))
            continue
        if any(v is None for v in at):
            rows.append(_not_measured(theory, n, f"no data for shell {n} at every point used: {how}"))
            continue
        if len(at) == 1:  # a measured point: its numbers as they are
            r, err = at[0]
        else:
            r = math.fsum(w * v[0] for (_, w), v in zip(used, at))
            err = math.sqrt(math.fsum((w * v[1]) ** 2 for (_, w), v in zip(used, at)))
        x, xe = overestimate(r, err)
        rows.append({"n": n, "ratio": r, "ratio_err": err, "overestimate": x, "overestimate_err": xe,
                     "how": how, "text": _sentence(theory, n, x, xe, how)})
    measured = any(row["ratio"] is not None for row in rows)
    return {"measured": measured, "reason": None if measured else "no shell measured", "shells": rows}


def dynamic_verdict(rows) -> str:
    """The words of one cell's dynamics verdict from its class rows (dicts with n, ratio, ratio_err;
    resolved classes only: total error of Γ_dyn/Γ_stat <= RESOLVED_MAX): "quasi-linear within X %"
    (X the largest |ratio − 1| + error), or "C(t) departs from one exponential by Y ± Z % at |n| >= n*"
    (Y the error-weighted mean of 1 − ratio over the resolved classes from the smallest departing |n| up)."""
    ok = [r for r in rows if math.isfinite(r["ratio"]) and math.isfinite(r["ratio_err"]) and r["ratio_err"] <= RESOLVED_MAX]
    if not ok:
        return "not resolved (no class with a ratio error <= %g)" % RESOLVED_MAX
    dep = [r for r in ok if abs(r["ratio"] - 1) > max(3 * r["ratio_err"], DEPART_MIN)]
    span = f"|n| = {min(r['n'] for r in ok):.3g} … {max(r['n'] for r in ok):.3g}"
    if not dep:
        x = max(abs(r["ratio"] - 1) + r["ratio_err"] for r in ok)
        return f"quasi-linear within {100 * x:.1f} % ({span}, {len(ok)} classes)"
    nstar = min(r["n"] for r in dep)
    sel = [r for r in ok if r["n"] >= nstar]
    w = [1 / r["ratio_err"] ** 2 for r in sel]
    m = math.fsum(wi * (1 - r["ratio"]) for wi, r in zip(w, sel)) / math.fsum(w)
    e = 1 / math.sqrt(math.fsum(w))
    return (f"C(t) departs from one exponential by {100 * m:.1f} ± {100 * e:.1f} % at |n| >= {nstar:.3g} "
            f"({len(dep)} of {len(ok)} resolved classes beyond 3σ; {span})")


def measured_dynamics(g, nmax, lattice="box", data=None) -> dict:
    """The measured Γ_dyn/Γ_stat of the exact dynamics at (g, n_max), where the dynamics map has that
    cell; "not measured" elsewhere (no interpolation: the map has a few cells, and the ratio depends on
    g and on |n|/n_max). Γ_dyn is the dt → 0 decay rate of C(t) over the window [0, 2]/Γ_stat, Γ_stat
    exact from the sampler; 1 at every class would be the paper's quasi-linear dynamics.

    Returns ``measured`` (bool), ``reason`` (why not, or None), ``g``, ``nmax``, ``classes`` (per |n|²
    class: n2, n, ratio, ratio_err, beta, beta_err, realizations, source: the map's file), ``verdict``
    (`dynamic_verdict`) and ``text`` (the lines `accuracy_lines` prints)."""
    data = load_data() if data is None else data
    g, nmax = float(g), float(nmax)
    out = {"g": g, "nmax": "inf" if math.isinf(nmax) else int(nmax), "measured": False, "reason": None,
           "classes": [], "verdict": None}
    rows = data.cells.get((nmax, g))
    if math.isinf(nmax):
        out["reason"] = "n_max = ∞: the dynamics are measured on finite lattices"
    elif lattice is None:
        out["reason"] = "a continuous-only solve: the dynamics map measures the box lattice's classes"
    elif lattice != "box":
        out["reason"] = "disk lattice: the dynamics map runs the box lattice"
    elif rows is None:
        out["reason"] = "the dynamics map has no cell at this (g, n_max); its cells: " + _cells_text(data.cells)
    if out["reason"] is not None:
        out["text"] = [f"Γ_dyn/Γ_stat: not measured ({out['reason']})"]
        return out
    sm = dynamics_summary(rows, nmax)
    out.update(measured=True, classes=[dict(r) for r in rows], verdict=sm["verdict"])
    first = sm["first"]
    text = [f"measured dynamics (exact data, g = {g:g}, n_max = {int(nmax)}, dt -> 0): Γ_dyn/Γ_stat at "
            f"|n|^2 = {first['n2']}: {first['ratio']:.3f} ± {first['ratio_err']:.3f} ({first['realizations']} "
            f"realizations, {first['source']})"]
    if sm["large"] is not None:
        m, e, k, lo, hi = sm["large"]
        text.append(f"  classes |n| >= n_max/2 ({k}): Γ_dyn/Γ_stat = {m:.3f} ± {e:.3f} "
                    f"(error-weighted mean), range {lo:.3f} … {hi:.3f}")
    text.append(f"  verdict: {out['verdict']}")
    out["text"] = text
    return out


def _cells_text(cells) -> str:
    """The map's cells in brief: n_max values with the same couplings together, a long list of g as
    its range and count ("n_max = 4, 8: g = 0.001 … 5 (11 values); n_max = 16: g = 0.001, 0.01")."""
    by = {}
    for nm, g in sorted(cells):
        by.setdefault(nm, []).append(g)
    groups = {}
    for nm, gs in by.items():
        groups.setdefault(tuple(gs), []).append(nm)
    parts = []
    for gs, nms in groups.items():
        gtxt = ", ".join(f"{g:g}" for g in gs) if len(gs) <= 5 else f"{gs[0]:g} … {gs[-1]:g} ({len(gs)} values)"
        parts.append("n_max = " + ", ".join(f"{int(n)}" for n in nms) + f": g = {gtxt}")
    return "; ".join(parts) or "none"


def dynamics_summary(rows, nmax) -> dict:
    """One dynamics cell in brief, from its class rows (dicts with n2, n, ratio, ratio_err, ascending
    |n|²): ``first`` (the |n|² = 1 row, or the smallest class), ``large`` (the resolved classes with
    |n| >= n_max/2: (error-weighted mean of Γ_dyn/Γ_stat, its error, count, smallest, largest), or None)
    and ``verdict`` (`dynamic_verdict`)."""
    big = [r for r in rows if r["n"] >= nmax / 2 and math.isfinite(r["ratio"]) and r["ratio_err"] <= RESOLVED_MAX]
    large = None
    if big:
        w = [1 / r["ratio_err"] ** 2 for r in big]
        large = (math.fsum(wi * r["ratio"] for wi, r in zip(w, big)) / math.fsum(w), 1 / math.sqrt(math.fsum(w)),
                 len(big), min(r["ratio"] for r in big), max(r["ratio"] for r in big))
    return {"first": rows[0], "large": large, "verdict": dynamic_verdict(rows)}


def _compact(x: float, err: float) -> str:
    """100x with the error in the last digit(s) in parentheses, the error to one significant figure:
    '48.3(5)'."""
    x, err = 100.0 * x, 100.0 * err
    dec = min(6, max(0, -math.floor(math.log10(err))))
    return f"{x:.{dec}f}({round(err * 10**dec):d})"


def accuracy_lines(acc: dict) -> list[str]:
    """The text of a `measured_accuracy` result: a title, per theory the first measured shell's
    sentence (or why it is not measured), then per measured theory X in % at every shell reported
    (error in the last digit in parentheses, '-' where not measured)."""
    date = acc["data"].get("date")
    lines = [f"measured accuracy (sce.accuracy): Γ_stat of exact equilibrium sampling over the theory's "
             f"lattice shell value, data of {date}; X = theory/sim − 1"]
    for t, v in acc["theories"].items():
        first = next((s for s in v["shells"] if s["ratio"] is not None), None)
        lines.append(first["text"] if first is not None else f"not measured: {t} ({v['reason']})")
    for t, v in acc["theories"].items():
        if v["measured"]:
            by = ", ".join(f"{s['n']}: " + ("-" if s["ratio"] is None else _compact(s["overestimate"], s["overestimate_err"]))
                           for s in v["shells"])
            lines.append(f"{t} X (%) by shell: {by}")
    if "dynamics" in acc:
        lines += acc["dynamics"]["text"]
    return lines
