"""The six figures of a report (figure numbers as in the paper's sec:simulations).

Fig. 1 the static structure factor with the fits of eq:static fit and the solved theories; Fig. 2
C_n(t) with exponential fits; Fig. 3 Γ_dyn with the fits of eq:Gamma fit; Fig. 4 Γ_dyn/Γ_stat, the
initial decay rate and the departure from one exponential; Fig. 5 C(g), A(g) with eq:A heuristic;
Fig. 6 sim/theory per shell and class.

Every figure goes through `_save`, which labels its log axes one way (`log_ticks`): plain numbers
where an axis spans less than a decade, mathtext powers 10^k elsewhere, never "2×10⁰".
"""
from __future__ import annotations

import os

import numpy as np

from sce import theories as _registry

from .analysis import correlation_g, exponential_fit
from .plan import FIT_WINDOW

__all__ = ["DPI", "THEORY_STYLE", "theory_styles", "continuum_style", "n_cont", "log_ticks", "fig_static", "fig_correlation", "fig_gamma_dyn",
           "fig_quasilinear", "fig_fit_parameters", "fig_accuracy", "draw_all"]

DPI = 100
THEORY_STYLE = {"SCE": dict(ls="--", lw=1.0), "SCSA": dict(ls="-.", lw=1.0)}
SCSA_CONTINUUM = (0, (1, 2, 4, 2))   # line style of the continuum SCSA
#: the continuum lines of the built-in theories: (style, legend word)
CONTINUUM_STYLE = {"SCE": (dict(ls=":", lw=0.9), "continuous"), "SCSA": (dict(ls=SCSA_CONTINUUM, lw=0.6), "continuum")}
#: dash patterns of theories registered from outside, in registration order
_MORE_DASHES = [(0, (5, 1, 1, 1, 1, 1)), (0, (3, 1)), (0, (1, 1)), (0, (6, 2, 1, 2))]
#: fit-parameter line colours of the built-in theories (others: the default cycle)
_FIT_COLOR = {"SCE": "g", "SCSA": "m"}


def theory_styles() -> dict:
    """{label: line style} of every theory registered in `sce.theories.THEORIES`, in its order: the
    built-in ones as in THEORY_STYLE, any other a dash pattern of its own."""
    out, more = {}, iter(_MORE_DASHES * 4)
    for t in _registry.THEORIES.values():
        out[t.label] = THEORY_STYLE.get(t.label) or dict(ls=next(more), lw=1.0)
    return out


def continuum_style(label) -> tuple:
    """(style, legend word) of a theory's continuum line."""
    return CONTINUUM_STYLE.get(label) or (dict(ls=theory_styles()[label]["ls"], lw=0.6), "continuum")


def n_cont(nmax):
    """The n grid of the continuous theory curves."""
    return np.linspace(1.0, float(nmax), 200)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "legend.fontsize": 8, "legend.frameon": True, "legend.framealpha": 0.85,
                         "axes.titlesize": 9, "lines.markersize": 3.5, "errorbar.capsize": 1.5})
    return plt


def _colors(n):
    cm = _plt().get_cmap("viridis")
    return [cm(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def _plain(v: float) -> str:
    """A tick value in mathtext: 0.5, 2, 40; m×10^k only beyond 1e-3 .. 1e4."""
    if v == 0 or 1e-3 <= abs(v) < 1e4:
        return f"$\\mathdefault{{{v:g}}}$"
    k = int(np.floor(np.log10(abs(v))))
    m = v / 10.0**k
    return f"$\\mathdefault{{10^{{{k}}}}}$" if np.isclose(m, 1.0) else f"$\\mathdefault{{{m:g}\\times10^{{{k}}}}}$"


def _plain_ticks(lo, hi):
    """At least three ticks in [lo, hi] (lo > 0, at most one power of ten inside): 1-2-5 multiples
    of powers of ten, else 1..9 multiples, else evenly spaced values."""
    ks = range(int(np.floor(np.log10(lo))), int(np.floor(np.log10(hi))) + 1)
    for subs in ((1, 2, 5), tuple(range(1, 10))):
        t = [m * 10.0**k for k in ks for m in subs if lo <= m * 10.0**k <= hi]
        if len(t) >= 3:
            return t
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    return [v for v in MaxNLocator(4).tick_values(lo, hi) if lo <= v <= hi]


def _decades_inside(lo, hi) -> int:
    """How many powers of ten lie in [lo, hi]."""
    return max(0, int(np.floor(np.log10(hi) + 1e-12)) - int(np.ceil(np.log10(lo) - 1e-12)) + 1)


def log_ticks(ax):
    """Label the log axes of ax: where fewer than two powers of ten are in view (any axis spanning
    less than a decade), plain tick labels (`_plain`) at 1-2-5 multiples; else mathtext 10^k at
    the decades. Minor ticks are never labelled."""
    from matplotlib import ticker  # noqa: PLC0415

    for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        if axis.get_scale() != "log":
            continue
        lo, hi = sorted(lim)
        if lo > 0 and _decades_inside(lo, hi) < 2:
            axis.set_major_locator(ticker.FixedLocator(_plain_ticks(lo, hi)))
            axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: _plain(v)))
        else:
            axis.set_major_locator(ticker.LogLocator(base=10))
            axis.set_major_formatter(ticker.LogFormatterMathtext(base=10))
        axis.set_minor_formatter(ticker.NullFormatter())


def _save(plt, fig, path):
    """Label the log axes (`log_ticks`), lay out, and write path (closing the figure); with path
    None return the figure instead (for inspection)."""
    for ax in fig.axes:
        log_ticks(ax)
    fig.tight_layout()
    if path is None:
        return fig
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return None


def _key(plt, **kw):
    return plt.Line2D([], [], color="k", **kw)


def fig_static(results, path):
    """Fig. 1: the static structure factor per shell and its compensated form with the theories; written to path (PNG), or returned with path None."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    drawn = set()  # theories with a continuum line
    for c, gr in zip(_colors(len(results)), results):
        st = gr.statics
        k, S = st.shells, st.variance
        ax[0].errorbar(k, S.value, yerr=S.err, fmt="o", color=c, label=f"$g = {gr.g:g}$")
        kk = np.linspace(1, k[-1], 200)
        ax[0].plot(kk, 1 / (2 * (st.fit.C * kk**3 + st.fit.A * kk**4)), "-", color=c, lw=0.8)
        # compensated panel: n^3 <|xi|^2> with the theories
        ax[1].errorbar(k, k**3 * S.value, yerr=k**3 * S.err, fmt="o", color=c)
        for name, style in theory_styles().items():
            if name in gr.theories:
                ax[1].plot(k, k**3 / (2 * gr.theories[name].shell), color=c, **style)
        kk = n_cont(gr.nmax)
        for name in theory_styles():
            if gr.continuous.get(name) is not None:
                ax[1].plot(kk, kk**3 / (2 * gr.continuous[name]), color=c, **continuum_style(name)[0])
                drawn.add(name)
    if results:
        nn = results[-1].statics.shells
        y0 = results[0].statics.variance.value[0]
        ax[0].plot(nn, y0 * nn**-3.0, "k--", lw=0.7, label=r"$\propto n^{-3}$")
        ax[0].plot(nn, y0 * nn**-4.0, "k:", lw=0.9, label=r"$\propto n^{-4}$")
    ax[0].set(xscale="log", yscale="log", xlabel=r"$n$ (shell)", ylabel=r"$\langle\xi_n\xi_{-n}\rangle$",
              title="(a) static structure factor, fits of eq:static fit")
    ax[0].legend(ncol=2)
    h = [_key(plt, marker="o", ls="", label="simulation")]
    for i, (name, style) in enumerate(theory_styles().items()):
        # the paper's theory (first) is always keyed; another where some g has it
        if i == 0 or any(name in gr.theories for gr in results):
            h.append(_key(plt, ls=style["ls"], label=f"{name}, discrete shell"))
        if i == 0 or name in drawn:
            cs, word = continuum_style(name)
            h.append(_key(plt, **(dict(ls=cs["ls"]) if i == 0 else cs), label=f"{name}, {word}"))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel=r"$n$ (shell)", ylabel=r"$n^3\langle\xi_n\xi_{-n}\rangle$",
              title="(b) compensated, with the solved theories")
    return _save(plt, fig, path)


def fig_correlation(gr, path, ns=(1, 2, 3, 4, 5)):
    """Fig. 2: C_n(t) of the classes |n|² = n² of one g, and its departure from one exponential; written to path (PNG), or returned with path None."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    L = gr.lang
    t = np.asarray(L.lags, float)
    n2all = np.asarray(L.classes, float)
    shown = [(n, int(np.flatnonzero(n2all == n * n)[0])) for n in ns if np.any(n2all == n * n)]
    cols = dict(zip(ns, _colors(len(ns))))
    idx = np.array([j for _, j in shown], dtype=int)
    C = np.asarray(L.class_C, float)[:, idx]
    Ce = np.asarray(L.class_C_err, float)[:, idx]
    Gs = np.asarray(L.class_gamma_static, float)[idx]
    a, G = exponential_fit(t, C, Gs, FIT_WINDOW)
    for i, (n, j) in enumerate(shown):
        c = cols[n]
        m = (t <= 3.0 / Gs[i]) & (C[:, i] > 0)
        ax[0].errorbar(t[m], C[m, i], yerr=Ce[m, i], fmt="o", color=c, label=f"$|n|^2 = {n * n}$")
        tt = np.linspace(0, 3.0 / Gs[i], 100)
        ax[0].plot(tt, np.exp(a[i] - G[i] * tt), "-", color=c, lw=0.9)
        # (b): C e^{Γ_stat t} vs Γ_stat t -- flat at 1 for one exponential with the exact initial slope
        x = Gs[i] * t[m]
        ax[1].errorbar(x, C[m, i] * np.exp(x), yerr=Ce[m, i] * np.exp(x), fmt="o", color=c)
        ax[1].plot(Gs[i] * tt, np.exp(a[i] - (G[i] - Gs[i]) * tt), "-", color=c, lw=0.9)
        for name, style in theory_styles().items():
            if name in gr.theories:
                gth = float(np.asarray(gr.theories[name].lines.class_gamma)[j])
                ax[0].plot(tt, np.exp(-gth * tt), color=c, **style)
                ax[1].plot(Gs[i] * tt, np.exp(-(gth - Gs[i]) * tt), color=c, **style)
    ax[0].set(yscale="log", xlabel=r"$\bar t$", ylabel=r"$C_n(t)$ (normalised, per exact $|n|^2$ class)",
              title=f"(a) $g = {gr.g:g}$: solid, exponential fit on "
                    r"$t\in[0, 2]/\Gamma^{\rm stat}$")
    ax[0].set_ylim(bottom=max(1e-3, ax[0].get_ylim()[0]))
    ax[0].legend()
    h = [_key(plt, ls="-", label="exponential fit")]
    h += [_key(plt, label=f"{nm}: $e^{{-\\Gamma_{{{nm}}} t}}$", **style)
          for nm, style in theory_styles().items() if nm in gr.theories]
    ax[1].legend(handles=h, handlelength=3)
    ax[1].axhline(1.0, color="k", lw=0.6)
    ax[1].set(yscale="log", xlabel=r"$\Gamma^{\rm stat}\, t$", ylabel=r"$C(t)\,e^{\Gamma^{\rm stat} t}$",
              title="(b) departure from one exponential\nwith the exact initial slope")
    return _save(plt, fig, path)


def fig_gamma_dyn(results, path):
    """Fig. 3: Γ_dyn per class with the fits of eq:Gamma fit, and compensated with the theories; written to path (PNG), or returned with path None."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    for c, gr in zip(_colors(len(results)), results):
        dy = gr.dynamics
        n, Gd = dy.n, dy.gamma_dyn
        ax[0].errorbar(n, Gd.value, yerr=Gd.err, fmt="o", color=c, label=f"$g = {gr.g:g}$")
        meas = np.isfinite(Gd.value)
        nn = np.linspace(1, n[meas].max() if meas.any() else n[-1], 200)  # the fit where there are data
        ax[0].plot(nn, dy.fit.C * nn**3 + dy.fit.A * nn**4, "-", color=c, lw=0.8)
        ax[1].errorbar(n, Gd.value / n**3, yerr=Gd.err / n**3, fmt="o", color=c)
        o = np.argsort(n)
        for name, style in theory_styles().items():
            if name in gr.theories:
                ax[1].plot(n[o], gr.theories[name].cls[o] / n[o] ** 3, color=c, **style)
    n = results[0].dynamics.n
    y0 = results[0].dynamics.gamma_dyn.value[0]
    ax[0].plot(n, y0 * n**3, "k--", lw=0.7, label=r"$\propto n^3$")
    ax[0].plot(n, y0 * n**4, "k:", lw=0.9, label=r"$\propto n^4$")
    ax[0].set(xscale="log", yscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)", ylabel=r"$\Gamma^{\rm dyn}$",
              title="(a) Fig. 3: decay rates, fits of eq:Gamma fit")
    ax[0].legend(ncol=2)
    h = [_key(plt, marker="o", ls="", label="simulation")]
    for i, (name, style) in enumerate(theory_styles().items()):
        if i == 0:
            h.append(_key(plt, ls=style["ls"], label=f"{name} (class harmonic mean)"))
        elif any(name in gr.theories for gr in results):
            h.append(_key(plt, ls=style["ls"], label=name))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel=r"$|n|$", ylabel=r"$\Gamma^{\rm dyn}/|n|^3$",
              title="(b) compensated, with the theories")
    return _save(plt, fig, path)


def _offset(i, count):
    """Small relative x offsets so that the error bars of different g do not overlap."""
    return 1 + 0.012 * (i - count / 2)


def fig_quasilinear(results, path):
    """Fig. 4: Γ_dyn/Γ_stat, the initial decay rate and the departure from one exponential; written to path (PNG), or returned with path None."""
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.0))
    for i, (c, gr) in enumerate(zip(_colors(len(results)), results)):
        dy = gr.dynamics
        n = dy.n * _offset(i, len(results))
        ax[0].errorbar(n, dy.ratio.value, yerr=dy.ratio.err, fmt="o", color=c, label=f"$g = {gr.g:g}$")
        ax[1].errorbar(n, dy.initial_ratio.value, yerr=dy.initial_ratio.err, fmt="o", color=c)
        ax[2].errorbar(n, dy.departure[1].value, yerr=dy.departure[1].err, fmt="o", color=c)
    for a in ax[:2]:
        a.axhline(1.0, color="k", lw=0.7)
    ax[2].axhline(0.0, color="k", lw=0.7)
    lo, hi = FIT_WINDOW
    ax[0].set(xscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)", ylabel=r"$\Gamma^{\rm dyn}/\Gamma^{\rm stat}$",
              title=f"(a) quasi-linearity, fit window $t\\in[{lo:g}, {hi:g}]/\\Gamma^{{\\rm stat}}$")
    ax[1].set(xscale="log", xlabel=r"$|n|$", ylabel=r"$-\dot C(0^+)/\Gamma^{\rm stat}$",
              title="(b) initial decay rate (exact identity: 1)")
    ax[2].set(xscale="log", xlabel=r"$|n|$", ylabel=r"$e^{2}\,C(2/\Gamma^{\rm stat}) - 1$",
              title=r"(c) departure from one exponential at $t = 2/\Gamma^{\rm stat}$")
    ax[0].legend(ncol=2)
    return _save(plt, fig, path)


def fig_fit_parameters(results, path):
    """Fig. 5: the fit parameters C(g) and A(g) with eq:A heuristic; written to path (PNG), or returned with path None."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.0))
    g = np.array([gr.g for gr in results])
    fs = [gr.statics.fit for gr in results]
    fd = [gr.dynamics.fit for gr in results]

    def col(fits, name):
        return np.array([getattr(f, name) for f in fits])

    ax[0].errorbar(g, col(fs, "C"), yerr=col(fs, "C_err"), fmt="b+", ms=6, label="static fit (eq:static fit)")
    ax[0].errorbar(g, col(fd, "C"), yerr=col(fd, "C_err"), fmt="ro", mfc="none", label="dynamic fit (eq:Gamma fit)")
    ax[1].errorbar(g, col(fs, "A"), yerr=col(fs, "A_err"), fmt="b+", ms=6, label="static fit")
    ax[1].errorbar(g, col(fd, "A"), yerr=col(fd, "A_err"), fmt="ro", mfc="none", label="dynamic fit")
    ax[1].plot(g, [gr.statics.A_heuristic for gr in results], "k-", lw=0.8,
               label=r"eq:A heuristic $g - 3C_{\rm stat}/(4n_{\max})$")
    for name, style in theory_styles().items():
        if all(name in gr.theories for gr in results):
            ft = [gr.theories[name].fit for gr in results]
            color = dict(color=_FIT_COLOR[name]) if name in _FIT_COLOR else {}
            ax[0].plot(g, col(ft, "C"), label=f"{name} (fit to its shells)", **color, **style)
            ax[1].plot(g, col(ft, "A"), label=f"{name}", **color, **style)
    ax[0].set(xscale="log", xlabel=r"$g$", ylabel=r"$C(g)$", title=f"(a) $C(g)$, $n_{{\\max}} = {results[0].nmax}$")
    ax[1].set(xscale="log", yscale="symlog", xlabel=r"$g$", ylabel=r"$A(g)$",
              title=r"(b) $A(g)$ (symlog: $A$ may be negative)")
    ax[1].set_yscale("symlog", linthresh=1e-2)
    for a in ax:
        a.legend()
    return _save(plt, fig, path)


def fig_accuracy(results, names, path):
    """Fig. 6: sim/theory per shell (statics) and per class (dynamics) for each theory; written to path (PNG), or returned with path None."""
    plt = _plt()
    ncol = max(1, len(names))
    fig, ax = plt.subplots(2, ncol, figsize=(5 * ncol, 7), squeeze=False)
    cols = _colors(len(results))
    for j, name in enumerate(names):
        for i, (c, gr) in enumerate(zip(cols, results)):
            if name not in gr.theories:
                continue
            off = _offset(i, len(results))
            rs, rd = gr.theories[name].static_ratio, gr.theories[name].dynamic_ratio
            ax[0, j].errorbar(gr.statics.shells * off, rs.value, yerr=rs.err, fmt="o-", lw=0.5,
                              color=c, label=f"$g = {gr.g:g}$")
            ax[1, j].errorbar(gr.dynamics.n * off, rd.value, yerr=rd.err, fmt="o", color=c)
        ax[0, j].set(xscale="log", xlabel=r"$n$ (shell)", ylabel=f"$\\Gamma^{{\\rm stat}}_{{\\rm sim}}/\\Gamma_{{\\rm {name}}}$ (discrete shell)",
                     title=f"statics vs {name}")
        ax[1, j].set(xscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)",
                     ylabel=f"$\\Gamma^{{\\rm dyn}}_{{\\rm sim}}/\\Gamma_{{\\rm {name}}}$ (class)", title=f"dynamics vs {name}")
        for a in ax[:, j]:
            a.axhline(1.0, color="k", lw=0.7)
        ax[0, j].legend(ncol=2)
    return _save(plt, fig, path)


def draw_all(outdir, results, names):
    """fig1_static.png ... fig6_accuracy.png in outdir."""
    p = lambda name: os.path.join(outdir, name)  # noqa: E731
    fig_static(results, p("fig1_static.png"))
    fig_correlation(correlation_g(results), p("fig2_correlation.png"))
    fig_gamma_dyn(results, p("fig3_gamma_dyn.png"))
    fig_quasilinear(results, p("fig4_quasilinearity.png"))
    fig_fit_parameters(results, p("fig5_fit_parameters.png"))
    fig_accuracy(results, names, p("fig6_accuracy.png"))
