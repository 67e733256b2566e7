"""The figure of `python -m sce.solve --plot`: Γ(n) and the structure factor of every shown theory,
its crossover n_c marked, and the shipped exact data (`sce.accuracy`) where they cover (g, n_max).
"""
from __future__ import annotations

import math

import numpy as np

from . import theories as _theories
from .result_keys import column as _column, fits as _fits, gamma_key as _key, shown as _shown

#: labels of the --plot lines (``plot``): one per drawn quantity, the same in both panels; a registered
#: theory NAME draws "LABEL continuous" and "LABEL discrete shell" (``plot_label``)
PLOT_LINES = {"sce": "SCE continuous", "sce_shell": "SCE discrete shell", "scsa": "SCSA continuous",
              "scsa_shell": "SCSA discrete shell", "measured": "exact sampling (HMC)"}


def plot_label(name, shell=False):
    """The --plot label of theory ``name``'s continuous curve (or, with ``shell``, its shell markers)."""
    key = f"{name}_shell" if shell else name
    return PLOT_LINES.get(key) or f"{_theories.get(name).label} {'discrete shell' if shell else 'continuous'}"


def _measured_points(out):
    """(n, Γ_stat, σ, label) of the exact equilibrium data of ``out["measured_accuracy"]`` (``sce.accuracy``'s
    rule says where they are measured): Γ_stat = r Γ_shell with r = sim/theory of a shown theory's lattice
    shell values; None where nothing is measured or no lattice shell values were solved."""
    acc = out.get("measured_accuracy")
    if acc is None or out.get("discrete") is None:
        return None
    for name in _shown(out.get("theory", "sce")):
        block = acc["theories"].get(_theories.get(name).label)
        if not (block and block["measured"]):
            continue
        shell = {int(m["n"]): m[_key(name, "discrete_shell")] for m in out["modes"]
                 if m.get(_key(name, "discrete_shell")) is not None}
        rows = [(s["n"], s["ratio"] * shell[s["n"]], s["ratio_err"] * shell[s["n"]], s["how"])
                for s in block["shells"] if s["ratio"] is not None and s["n"] in shell]
        if rows:
            n, gam, err, how = zip(*rows)
            label = PLOT_LINES["measured"] + ("" if how[0].startswith("exact data") else ", interpolated in g, n_max")
            return np.array(n, float), np.array(gam), np.array(err), label
    return None


def _log_ticks(axis, lo, hi):
    """Readable ticks on a log axis over [lo, hi], labels in mathtext: 10^k over two decades or more,
    else the 1-2-5 values inside (or finer 'nice' values on a narrow range) written out."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogFormatterSciNotation, LogLocator, MaxNLocator, NullFormatter

    decades = math.log10(hi / lo)
    if decades >= 2:
        axis.set_major_locator(LogLocator(base=10, numticks=12))
        axis.set_major_formatter(LogFormatterSciNotation())
        axis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=12))
    else:
        k = np.arange(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
        ticks = [v for v in (np.outer(10.0**k, [1, 2, 5]).ravel()) if lo <= v <= hi]
        if len(ticks) < 3:
            ticks = [v for v in MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi) if lo <= v <= hi]
        # one number of decimals for all (2.00, 2.25, not 2, 2.25)
        dec = max((len(f"{v:.6g}".split(".")[1]) if "." in f"{v:.6g}" else 0) for v in ticks) if ticks else 0
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"${v:.{dec}f}$"))
    axis.set_minor_formatter(NullFormatter())


def plot(result, path=None):
    r"""Draw what the table of a ``run`` result shows: Γ/n³ (left) and ⟨ξ_n ξ_−n⟩ = 1/(2Γ) (right) on log
    axes — each shown theory's continuum values (the SCE as a curve, another theory at the printed n),
    its discrete shell values as markers when the discrete solve ran, its crossover n_c (eq:crossover def)
    as a vertical line where one lies on the lattice, and the exact equilibrium data of ``sce.accuracy``
    with error bars where they cover (g, n_max) — with the √(π/2) line and n⁻³, n⁻⁴ guides.  Line
    labels are ``PLOT_LINES`` / ``plot_label``.  Saves a PNG to ``path`` (if given) and returns the
    ``matplotlib.figure.Figure``."""
    from matplotlib.figure import Figure

    out, sol = result.data, result.continuous
    modes = out["modes"]
    n_tab = np.array([m["n"] for m in modes])
    nm = out["nmax"]
    top = float(nm) if nm != "inf" else float(n_tab.max())
    ng = np.geomspace(min(1.0, float(n_tab.min())), top, 400)
    gg = sol.gamma(ng)
    shown = _shown(out.get("theory", "sce"))
    series, vlines = [], []
    for i, name in enumerate(shown):
        c = "C0" if name == "sce" else f"C{(3, 2, 4, 5, 6)[(i - 1) % 5] if 'sce' in shown else 3}"
        if name == "sce":
            series.append((plot_label(name), ng, gg, dict(c=c, lw=1.8)))
        else:
            series.append((plot_label(name), n_tab, _column(modes, name, "continuous"),
                           dict(c=c, marker=".", ms=5, lw=1.4)))
        shell = _column(modes, name, "discrete_shell")
        on = np.isfinite(shell)
        if out.get("discrete") is not None and on.any():
            series.append((plot_label(name, shell=True), n_tab[on], shell[on],
                           dict(c=c, ls="none", marker="o" if name == "sce" else "s", ms=5, mfc="none", mew=1.2)))
        n_c = _fits(out, name)[0]["n_c"]
        if n_c is not None and n_c <= top:
            vlines.append((n_c, rf"$n_c = {n_c:.3g}$ ({_theories.get(name).label})", c))
    meas = _measured_points(out)
    fig = Figure(figsize=(11, 5.2))
    ax = fig.subplots(1, 2)
    for label, x, y, style in series:
        ax[0].loglog(x, y / x**3, label=label, **style)
        ax[1].loglog(x, 0.5 / y, label=label, **style)
    if meas is not None:
        x, y, e, label = meas
        style = dict(fmt="D", c="k", ms=3.5, capsize=2, elinewidth=1, zorder=5, label=label)
        ax[0].errorbar(x, y / x**3, yerr=e / x**3, **style)
        ax[1].errorbar(x, 0.5 / y, yerr=0.5 * e / y**2, **style)
    ax[0].axhline(math.sqrt(math.pi / 2), ls=":", c="k", lw=1, label=r"$\sqrt{\pi/2}$")
    # the guides a factor 3 above the curve's ends: on the curve an n⁻³ guide would hide under an SCE at Γ ∝ n³
    ax[1].loglog(ng, 1.5 / gg[0] * (ng / ng[0]) ** -3, "--", c="gray", lw=1, label=r"$\propto n^{-3}$")
    ax[1].loglog(ng, 1.5 / gg[-1] * (ng / ng[-1]) ** -4, ":", c="gray", lw=1, label=r"$\propto n^{-4}$")
    for a in ax:
        for x, label, c in vlines:
            a.axvline(x, ls="-.", c=c, lw=1, alpha=0.8, label=label)
    ax[0].set_ylabel(r"$\Gamma_n / n^3$", fontsize=12)
    ax[1].set_ylabel(r"$\langle \xi_n \xi_{-n} \rangle = 1/(2\Gamma_n)$", fontsize=12)
    for a in ax:
        a.set_xlabel(r"mode number $n$", fontsize=12)
        a.set_xlim(ng[0] / 1.08, top * 1.08)
        a.autoscale_view()
        _log_ticks(a.xaxis, *a.get_xlim())
        _log_ticks(a.yaxis, *a.get_ylim())
        a.tick_params(labelsize=10, which="both")
        a.grid(True, which="major", lw=0.4, alpha=0.4)
    # one legend for both panels, below them, where it hides no data
    handles = {}
    for a in ax:
        for h, label in zip(*a.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=min(len(handles), 5), fontsize=9,
               frameon=False)
    gs = f"{out['g']:g}".replace("e", r"\times10^{") + ("}" if "e" in f"{out['g']:g}" else "")
    nms = r"\infty" if nm == "inf" else str(nm)
    fig.suptitle(rf"$g = {gs}$, $n_{{\max}} = {nms}$ ({out['regime']} regime)", fontsize=12)
    fig.tight_layout(rect=(0, 0.055 * math.ceil(len(handles) / 5) + 0.01, 1, 1))
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig
