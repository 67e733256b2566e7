"""The numbers of a report, typed: per g the statics (per shell), the dynamics (per exact |n|²
class), the fits of eq:static fit and eq:Gamma fit, and the comparison with every solved theory.

Shells and classes are those of docs/numerics.md, "Shells and classes": shell k = the modes with
round(|n|) = k, class = the modes of one exact |n|². The C n³ + A n⁴ fit is
``sce.analysis.fit_cubic_quartic``, the heuristic A ``sce.analysis.heuristic_A``, the exponential
fits of C(t) ``validation.measure.fit_gamma``; this module only adds the fits' propagated errors
and χ², and the ratios between measured and predicted rates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sce.analysis import fit_cubic_quartic, heuristic_A

from ..engine.measure import fit_gamma

__all__ = ["QI_MAX_GDT", "Estimate", "CubicQuarticFit", "Statics", "Dynamics", "LargestScale", "PlainGrid",
           "TheoryComparison", "GResult", "Preference", "weighted_fit", "exponential_fit", "interp_columns", "analyse",
           "favour", "weighted_mean", "correlation_g"]

#: the initial-rate check −Ċ(0⁺) = Γ_stat is shown only where Γ_stat dt_sample <= this: the 3-point
#: slope on lags 0, dt_s, 2 dt_s has a relative truncation error ~ (Γ dt_s)²/3, and the ETD step
#: allows Γ dt >> 1 at large g
QI_MAX_GDT = 0.05


@dataclass(frozen=True)
class Estimate:
    """A measured value (array or number) and its standard error."""

    value: np.ndarray
    err: np.ndarray


@dataclass(frozen=True)
class CubicQuarticFit:
    """Γ ≈ C n³ + A n⁴ (eq:static fit, eq:Gamma fit) with the propagated data errors of C and A
    (no rescaling by χ²; NaN for relative least squares) and χ² per degree of freedom."""

    C: float
    A: float
    C_err: float
    A_err: float
    chi2_dof: float


@dataclass(frozen=True)
class Statics:
    """Per shell k = 1..n_max: Γ_stat = 1/(2 ⟨|ξ|²⟩) (eq:Gamma static) from `source` (HMC, or the
    Langevin run without HMC), the Langevin run's own Γ_stat, and their relative difference (the
    Langevin time-step bias, docs/numerics.md "Time-step bias"; None without HMC)."""

    shells: np.ndarray
    source: str
    gamma: Estimate
    variance: Estimate
    gamma_langevin: Estimate
    dt_bias: Estimate | None
    fit: CubicQuarticFit
    A_heuristic: float     # eq:A heuristic with the static fit's C


@dataclass(frozen=True)
class Dynamics:
    """Per exact |n|² class with |n| <= n_max (`select` picks them out of the run's classes).

    ratio = Γ_dyn/Γ_stat (same run); initial_ratio = −Ċ(0⁺)/Γ_stat, NaN where Γ_stat dt_sample >
    QI_MAX_GDT; departure[j − 1] = e^j C(j/Γ_stat) − 1 for j = 1, 2 (NaN where t = j/Γ_stat < 4
    dt_sample, unresolved by the lags); ratio_high = the error-weighted mean of `ratio` over
    |n| >= max(2, n_max/2), initial_mean that of `initial_ratio` over all classes.
    """

    n2: np.ndarray
    n: np.ndarray
    select: np.ndarray
    gamma_dyn: Estimate
    gamma_stat: Estimate
    gamma_initial: Estimate
    ratio: Estimate
    initial_ratio: Estimate
    dt_sample: float
    departure: tuple
    fit: CubicQuarticFit
    ratio_high: Estimate
    initial_mean: Estimate


@dataclass(frozen=True)
class LargestScale:
    """The |n|² = 1 class measured against the exact equilibrium: Γ_dyn of the Langevin run over
    Γ_stat of HMC (exact, no time-step bias), and the departure e² C(t) − 1 of C from the single
    exponential e^(−Γ_stat t) at t = 2/Γ_stat (HMC's Γ_stat). equilibrium: whether the Langevin run
    started from exact equilibrium states (else from the SCE Gaussian after a burn-in);
    realizations R and duration T of that run. control: whether Γ_dyn and C come from the control
    variate of the run (`validation.engine.control`); then plain_gamma_dyn is the estimate from the
    same series without it and variance_ratio the variance it leaves (NaN otherwise)."""

    equilibrium: bool
    realizations: int
    duration: float
    gamma_dyn: Estimate
    gamma_stat: Estimate
    ratio: Estimate
    departure: Estimate
    control: bool = False
    plain_gamma_dyn: Estimate | None = None
    variance_ratio: float = math.nan


@dataclass(frozen=True)
class PlainGrid:
    """The paper's numerical method (forward Euler on the plain (2n_max+1)² grid, validation.report.plan
    .plain_grid_run) against the exact equilibrium: per shell its Γ_stat and Γ_plain/Γ_HMC − 1."""

    dt: float
    gamma: Estimate
    deviation: Estimate


@dataclass(frozen=True)
class TheoryComparison:
    """One solved theory beside the simulation: its shell and class harmonic means, the fit to its
    shells, and sim/theory per shell (statics) and per class (dynamics)."""

    name: str
    lines: object          # validation.report_theory.TheoryLines (all classes)
    shell: np.ndarray
    cls: np.ndarray
    fit: CubicQuarticFit
    static_ratio: Estimate
    dynamic_ratio: Estimate

    def ratio(self, kind) -> Estimate:
        """sim/theory per shell (kind "s", statics) or per class (kind "d", dynamics)."""
        return self.static_ratio if kind == "s" else self.dynamic_ratio


@dataclass(frozen=True)
class GResult:
    """Everything the report says about one g."""

    g: float
    nmax: int
    regime: str
    lang: object
    lang_meta: dict
    hmc: object
    hmc_meta: dict
    missing: dict
    continuous: dict       # theory name -> Γ on the continuous curve's n grid (or None)
    statics: Statics
    dynamics: Dynamics
    theories: dict         # theory name -> TheoryComparison
    largest: LargestScale | None = None    # None without HMC
    plain: PlainGrid | None = None         # None where the plain-grid method was not run


# ------------------------------------------------------------------------------------------
def weighted_fit(n, gamma, sigma=None) -> CubicQuarticFit:
    """sce.analysis.fit_cubic_quartic on the points with finite Γ > 0, weighted by σ if every
    remaining σ is finite and > 0, else relative; NaN everywhere with fewer than two points."""
    n = np.asarray(n, float)
    gamma = np.asarray(gamma, float)
    ok = np.isfinite(gamma) & (gamma > 0)
    s = None if sigma is None else np.asarray(sigma, float)[ok]
    if s is not None and not (np.all(np.isfinite(s)) and np.all(s > 0)):
        s = None
    n, y = n[ok], gamma[ok]
    if n.size < 2:
        return CubicQuarticFit(*(math.nan,) * 5)
    fit = fit_cubic_quartic(n, y, s)
    w = y if s is None else s
    chi2 = float(np.sum(((fit(n) - y) / w) ** 2))
    Ce = Ae = math.nan
    if s is not None:
        M = np.stack([n**3, n**4], axis=1) / s[:, None]
        cov = np.linalg.inv(M.T @ M)
        Ce, Ae = float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))
    return CubicQuarticFit(fit.C, fit.A, Ce, Ae, chi2 / max(n.size - 2, 1))


def exponential_fit(t, C, gamma_ref, window):
    """(a, Γ) per column of ln C ≈ a − Γ t over window/Γ_ref: Γ is validation.measure.fit_gamma, a
    the intercept of that line through the centroid of the fitted lags (for drawing the fit).
    t (L,), C (L, K), gamma_ref (K,)."""
    t = np.asarray(t, float)
    gamma_ref = np.asarray(gamma_ref, float)
    G = fit_gamma(t, C, gamma_ref, window)
    sp = np.empty_like(t)   # the same uniform-in-t weights as fit_gamma
    sp[1:-1] = 0.5 * (t[2:] - t[:-2])
    sp[0] = 0.5 * (t[1] - t[0])
    sp[-1] = t[-1] - t[-2]
    lo, hi = window[0] / gamma_ref, window[1] / gamma_ref
    w = np.where((t[:, None] >= lo * (1 - 1e-12)) & (t[:, None] <= hi * (1 + 1e-12)) & (C > 0), sp[:, None], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.sum(w * (np.log(np.where(C > 0, C, 1.0)) + G * t[:, None]), axis=0) / np.sum(w, axis=0)
    return np.where(np.isfinite(G), a, np.nan), G


def interp_columns(t, C, t0):
    """C[:, k] at time t0[k] by linear interpolation in t (exactly np.interp per column); NaN where
    t0 is not finite or outside [t[0], t[-1]]. t (L,) increasing, C (L, K), t0 (K,)."""
    t0 = np.asarray(t0, float)
    inside = np.isfinite(t0) & (t[0] <= t0) & (t0 <= t[-1])
    x = np.where(inside, t0, t[0])
    j = np.clip(np.searchsorted(t, x, side="right") - 1, 0, t.size - 2)
    cols = np.arange(C.shape[1])
    y0, y1 = C[j, cols], C[j + 1, cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = (y1 - y0) / (t[j + 1] - t[j]) * (x - t[j]) + y0
    val = np.where(x == t[j], y0, np.where(x == t[j + 1], y1, lin))
    return np.where(inside, val, np.nan)


def weighted_mean(x, err) -> Estimate:
    """Inverse-variance weighted mean of the finite x and its standard error (NaN if none)."""
    w = 1 / err**2
    ok = np.isfinite(w) & np.isfinite(x)
    if not ok.any():
        return Estimate(math.nan, math.nan)
    return Estimate(np.sum(w[ok] * x[ok]) / np.sum(w[ok]), 1 / math.sqrt(np.sum(w[ok])))


def _ratio(a: Estimate, b: Estimate) -> Estimate:
    """a/b of two measured quantities, errors propagated as if independent (conservative)."""
    q = a.value / b.value
    return Estimate(q, np.abs(q) * np.hypot(a.err / a.value, b.err / b.value))


def _est(obj, name, sel=slice(None)):
    return Estimate(np.asarray(getattr(obj, name), float)[sel], np.asarray(getattr(obj, name + "_err"), float)[sel])


# ------------------------------------------------------------------------------------------
def _statics(g, nmax, L, H) -> Statics:
    src = H if H is not None else L
    gamma = _est(src, "shell_gamma_static")
    gl = _est(L, "shell_gamma_static")
    bias = None
    if H is not None:
        bias = Estimate(gl.value / gamma.value - 1.0,
                        np.hypot(gl.err / gamma.value, gl.value * gamma.err / gamma.value ** 2))
    shells = np.asarray(L.shells, float)
    fit = weighted_fit(shells, gamma.value, gamma.err)
    return Statics(shells, "HMC" if H is not None else "Langevin", gamma, _est(src, "shell_variance"), gl,
                   bias, fit, heuristic_A(g, nmax, fit.C)[0])


def _dynamics(nmax, L) -> Dynamics:
    n2 = np.asarray(L.classes, float)
    sel = np.sqrt(n2) <= nmax + 1e-9
    n = np.sqrt(n2[sel])
    gd = _est(L, "class_gamma_dynamic", sel)
    gs = _est(L, "class_gamma_static", sel)
    gi = _est(L, "class_gamma_initial", sel)
    dts = float(L.dt) * float(getattr(L, "sample_every", 1))
    resolved = gs.value * dts <= QI_MAX_GDT
    qi = _ratio(gi, gs)
    qi = Estimate(np.where(resolved, qi.value, np.nan), np.where(resolved, qi.err, np.nan))
    t = np.asarray(L.lags, float)
    C = np.asarray(L.class_C, float)[:, sel]
    Ce = np.asarray(L.class_C_err, float)[:, sel]
    dep = []
    for j in (1, 2):
        t0 = j / gs.value
        ok = t0 >= 4.0 * dts
        dep.append(Estimate(np.where(ok, interp_columns(t, C, t0) * math.e**j - 1.0, np.nan),
                            np.where(ok, interp_columns(t, Ce, t0) * math.e**j, np.nan)))
    q = _ratio(gd, gs)
    hi = n >= max(2.0, 0.5 * nmax)
    return Dynamics(n2[sel], n, sel, gd, gs, gi, q, qi, dts, tuple(dep), weighted_fit(n, gd.value, gd.err),
                    weighted_mean(q.value[hi], q.err[hi]), weighted_mean(qi.value, qi.err))


def _largest(L, lang_meta, H) -> LargestScale | None:
    """The |n|² = 1 class of Langevin run L against HMC result H (LargestScale)."""
    if H is None:
        return None
    j = int(np.flatnonzero(np.asarray(L.classes) == 1)[0])
    jh = int(np.flatnonzero(np.asarray(H.classes) == 1)[0])
    gs = _est(H, "class_gamma_static", slice(jh, jh + 1))
    control = int(np.asarray(getattr(L, "control_K", 0))) == 1
    if control:  # the control variate's estimates (validation.engine.control)
        gd = Estimate(np.atleast_1d(np.asarray(L.control_gamma_dynamic, float)),
                      np.atleast_1d(np.asarray(L.control_gamma_dynamic_err, float)))
        t = np.asarray(L.control_lags, float)
        Cs, Ces = (np.asarray(x, float)[:, None] for x in (L.control_C, L.control_C_err))
    else:
        gd = _est(L, "class_gamma_dynamic", slice(j, j + 1))
        t = np.asarray(L.lags, float)
        Cs, Ces = np.asarray(L.class_C, float)[:, j:j + 1], np.asarray(L.class_C_err, float)[:, j:j + 1]
    t0 = 2.0 / gs.value
    C = interp_columns(t, Cs, t0)
    Ce = interp_columns(t, Ces, t0)
    # C(t0) with t0 = 2/Γ_stat uncertain through Γ_stat: dC/dt0 ≈ −Γ C, δt0 = t0 δΓ/Γ
    dep = Estimate(math.e**2 * C - 1.0, math.e**2 * np.hypot(Ce, 2.0 * C * gs.err / gs.value))
    res = lang_meta.get("resolved", {})
    plain = vr = None
    if control:
        plain = Estimate(np.atleast_1d(np.asarray(L.control_plain_gamma_dynamic, float)),
                         np.atleast_1d(np.asarray(L.control_plain_gamma_dynamic_err, float)))
        vr = float(np.asarray(L.control_variance_ratio))
    return LargestScale("equilibrium" in res, int(L.realizations), float(L.steps) * float(L.dt), gd, gs,
                        _ratio(gd, gs), dep, control, plain, math.nan if vr is None else vr)


def _plain(P, H) -> PlainGrid | None:
    if P is None or H is None:
        return None
    gp, gh = _est(P, "shell_gamma_static"), _est(H, "shell_gamma_static")
    return PlainGrid(float(P.dt), gp, Estimate(gp.value / gh.value - 1.0,
                                               np.hypot(gp.err / gh.value, gp.value * gh.err / gh.value**2)))


def _compare(lines, st: Statics, dy: Dynamics) -> TheoryComparison:
    shell = lines.shell_gamma
    cls = lines.class_gamma[dy.select]
    return TheoryComparison(lines.name, lines, shell, cls, weighted_fit(st.shells, shell, None),
                            Estimate(st.gamma.value / shell, st.gamma.err / shell),
                            Estimate(dy.gamma_dyn.value / cls, dy.gamma_dyn.err / cls))


def analyse(g, nmax, regime, lang, lang_meta, hmc, hmc_meta, theories, missing, continuous, plain=None) -> GResult:
    """The typed numbers of one g from its Langevin result (dynamics), its HMC result (statics;
    None for Langevin statics), the solved theories (name -> TheoryLines) and, where run, the
    plain-grid Langevin result."""
    st = _statics(g, nmax, lang, hmc)
    dy = _dynamics(nmax, lang)
    comp = {name: _compare(th, st, dy) for name, th in theories.items()}
    return GResult(g, nmax, regime, lang, lang_meta, hmc, hmc_meta, missing, continuous, st, dy, comp,
                   _largest(lang, lang_meta, hmc), _plain(plain, hmc))


def correlation_g(results):
    """The result whose C(t) is shown (Fig. 2): the g closest to 0.5 in ln g."""
    return min(results, key=lambda gr: abs(math.log(gr.g / 0.5)))


# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Preference:
    """Per shell (statics) or class (dynamics): how often each of two theories is closer to the
    data by more than nsig data errors while their predictions differ by more than that, and
    the indices where the second one wins."""

    counts: dict
    second_wins: np.ndarray


def favour(gr: GResult, kind, names=("SCE", "SCSA"), nsig=2.0):
    """Which theory the data favour, kind "s" (statics per shell) or "d" (dynamics per class);
    None unless both theories were compared at this g."""
    a, b = names
    if a not in gr.theories or b not in gr.theories:
        return None
    ra, rb = gr.theories[a].ratio(kind), gr.theories[b].ratio(kind)
    fin = np.isfinite(ra.value) & np.isfinite(rb.value)
    da, db = np.abs(ra.value - 1), np.abs(rb.value - 1)
    # the larger of the two errors (the first where the second is not larger), 0 if the first is unknown
    sig = np.where(np.isfinite(ra.err), np.where(rb.err > ra.err, rb.err, ra.err), 0.0)
    clear = (np.abs(da - db) > nsig * sig) & (np.abs(ra.value - rb.value) > nsig * sig)
    wa, wb = fin & clear & (da < db), fin & clear & ~(da < db)
    return Preference({a: int(wa.sum()), b: int(wb.sum()), "neither": int((fin & ~clear).sum())},
                      np.flatnonzero(wb))
