"""The six figures of a report (figure numbers as in the paper's sec:simulations).

Fig. 1 the static structure factor with the fits of eq:static fit and the solved theories; Fig. 2
C_n(t) with exponential fits; Fig. 3 Γ_dyn with the fits of eq:Gamma fit; Fig. 4 Γ_dyn/Γ_stat, the
initial decay rate and the departure from one exponential; Fig. 5 C(g), A(g) with eq:A heuristic;
Fig. 6 sim/theory per shell and class.
"""
from __future__ import annotations

import os

import numpy as np

from .analysis import correlation_g, exponential_fit
from .plan import FIT_WINDOW

__all__ = ["DPI", "THEORY_STYLE", "n_cont", "fig_static", "fig_correlation", "fig_gamma_dyn",
           "fig_quasilinear", "fig_fit_parameters", "fig_accuracy", "draw_all"]

DPI = 100
THEORY_STYLE = {"SCE": dict(ls="--", lw=1.0), "SCSA": dict(ls="-.", lw=1.0)}
SCSA_CONTINUUM = (0, (1, 2, 4, 2))   # line style of the continuum SCSA


def n_cont(nmax):
    """The n grid of the continuous theory curves."""
    return np.linspace(1.0, float(nmax), 200)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "legend.fontsize": 6, "axes.titlesize": 9,
                         "lines.markersize": 3.5, "errorbar.capsize": 1.5})
    return plt


def _colors(n):
    cm = _plt().get_cmap("viridis")
    return [cm(x) for x in np.linspace(0.0, 0.9, max(n, 1))]


def _save(plt, fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _key(plt, **kw):
    return plt.Line2D([], [], color="k", **kw)


def fig_static(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    any_cscsa = False
    for c, gr in zip(_colors(len(results)), results):
        st = gr.statics
        k, S = st.shells, st.variance
        ax[0].errorbar(k, S.value, yerr=S.err, fmt="o", color=c, label=f"g = {gr.g:g}")
        kk = np.linspace(1, k[-1], 200)
        ax[0].plot(kk, 1 / (2 * (st.fit.C * kk**3 + st.fit.A * kk**4)), "-", color=c, lw=0.8)
        # compensated panel: n^3 <|xi|^2> with the theories
        ax[1].errorbar(k, k**3 * S.value, yerr=k**3 * S.err, fmt="o", color=c)
        for name, style in THEORY_STYLE.items():
            if name in gr.theories:
                ax[1].plot(k, k**3 / (2 * gr.theories[name].shell), color=c, **style)
        kk = n_cont(gr.nmax)
        if gr.continuous.get("SCE") is not None:
            ax[1].plot(kk, kk**3 / (2 * gr.continuous["SCE"]), ":", color=c, lw=0.9)
        if gr.continuous.get("SCSA") is not None:
            ax[1].plot(kk, kk**3 / (2 * gr.continuous["SCSA"]), color=c, ls=SCSA_CONTINUUM, lw=0.6)
            any_cscsa = True
    if results:
        nn = results[-1].statics.shells
        y0 = results[0].statics.variance.value[0]
        ax[0].plot(nn, y0 * nn**-3.0, "k--", lw=0.7, label=r"$\propto n^{-3}$")
        ax[0].plot(nn, y0 * nn**-4.0, "k:", lw=0.9, label=r"$\propto n^{-4}$")
    ax[0].set(xscale="log", yscale="log", xlabel="n (shell)", ylabel=r"$\langle\xi_n\xi_{-n}\rangle$",
              title="(a) static structure factor, fits of eq:static fit")
    ax[0].legend(ncol=2)
    h = [_key(plt, marker="o", ls="", label="simulation"), _key(plt, ls="--", label="SCE, discrete shell"),
         _key(plt, ls=":", label="SCE, continuous")]
    if any("SCSA" in gr.theories for gr in results):
        h.append(_key(plt, ls="-.", label="SCSA, discrete shell"))
    if any_cscsa:
        h.append(_key(plt, ls=SCSA_CONTINUUM, lw=0.6, label="SCSA, continuum"))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel="n (shell)", ylabel=r"$n^3\langle\xi_n\xi_{-n}\rangle$",
              title="(b) compensated, with the solved theories")
    _save(plt, fig, path)


def fig_correlation(gr, path, ns=(1, 2, 3, 4, 5)):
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
        ax[0].errorbar(t[m], C[m, i], yerr=Ce[m, i], fmt="o", color=c, label=f"|n|² = {n * n}")
        tt = np.linspace(0, 3.0 / Gs[i], 100)
        ax[0].plot(tt, np.exp(a[i] - G[i] * tt), "-", color=c, lw=0.9)
        # (b): C e^{Γ_stat t} vs Γ_stat t -- flat at 1 for one exponential with the exact initial slope
        x = Gs[i] * t[m]
        ax[1].errorbar(x, C[m, i] * np.exp(x), yerr=Ce[m, i] * np.exp(x), fmt="o", color=c)
        ax[1].plot(Gs[i] * tt, np.exp(a[i] - (G[i] - Gs[i]) * tt), "-", color=c, lw=0.9)
        for name, style in THEORY_STYLE.items():
            if name in gr.theories:
                gth = float(np.asarray(gr.theories[name].lines.class_gamma)[j])
                ax[0].plot(tt, np.exp(-gth * tt), color=c, **style)
                ax[1].plot(Gs[i] * tt, np.exp(-(gth - Gs[i]) * tt), color=c, **style)
    ax[0].set(yscale="log", xlabel=r"$\bar t$", ylabel=r"$C_n(t)$ (normalised, per exact $|n|^2$ class)",
              title=f"(a) Fig. 2, g = {gr.g:g}: solid = exponential fit on t in [0, 2]/Γ_stat")
    ax[0].set_ylim(bottom=max(1e-3, ax[0].get_ylim()[0]))
    ax[0].legend()
    h = [_key(plt, ls="-", label="exponential fit")]
    h += [_key(plt, label=f"{nm}: $e^{{-\\Gamma_{{{nm}}} t}}$", **style)
          for nm, style in THEORY_STYLE.items() if nm in gr.theories]
    ax[1].legend(handles=h, handlelength=3)
    ax[1].axhline(1.0, color="k", lw=0.6)
    ax[1].set(yscale="log", xlabel=r"$\Gamma^{stat} t$", ylabel=r"$C(t)\,e^{\Gamma^{stat} t}$",
              title="(b) departure from the single exponential with the exact initial slope")
    _save(plt, fig, path)


def fig_gamma_dyn(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    for c, gr in zip(_colors(len(results)), results):
        dy = gr.dynamics
        n, Gd = dy.n, dy.gamma_dyn
        ax[0].errorbar(n, Gd.value, yerr=Gd.err, fmt="o", color=c, label=f"g = {gr.g:g}")
        meas = np.isfinite(Gd.value)
        nn = np.linspace(1, n[meas].max() if meas.any() else n[-1], 200)  # the fit where there are data
        ax[0].plot(nn, dy.fit.C * nn**3 + dy.fit.A * nn**4, "-", color=c, lw=0.8)
        ax[1].errorbar(n, Gd.value / n**3, yerr=Gd.err / n**3, fmt="o", color=c)
        o = np.argsort(n)
        for name, style in THEORY_STYLE.items():
            if name in gr.theories:
                ax[1].plot(n[o], gr.theories[name].cls[o] / n[o] ** 3, color=c, **style)
    n = results[0].dynamics.n
    y0 = results[0].dynamics.gamma_dyn.value[0]
    ax[0].plot(n, y0 * n**3, "k--", lw=0.7, label=r"$\propto n^3$")
    ax[0].plot(n, y0 * n**4, "k:", lw=0.9, label=r"$\propto n^4$")
    ax[0].set(xscale="log", yscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)", ylabel=r"$\Gamma^{dyn}$",
              title="(a) Fig. 3: decay rates, fits of eq:Gamma fit")
    ax[0].legend(ncol=2)
    h = [_key(plt, marker="o", ls="", label="simulation"), _key(plt, ls="--", label="SCE (class harmonic mean)")]
    if any("SCSA" in gr.theories for gr in results):
        h.append(_key(plt, ls="-.", label="SCSA"))
    ax[1].legend(handles=h, handlelength=3)
    ax[1].set(xscale="log", yscale="log", xlabel=r"$|n|$", ylabel=r"$\Gamma^{dyn}/|n|^3$",
              title="(b) compensated, with the theories")
    _save(plt, fig, path)


def _offset(i, count):
    """Small relative x offsets so that the error bars of different g do not overlap."""
    return 1 + 0.012 * (i - count / 2)


def fig_quasilinear(results, path):
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.0))
    for i, (c, gr) in enumerate(zip(_colors(len(results)), results)):
        dy = gr.dynamics
        n = dy.n * _offset(i, len(results))
        ax[0].errorbar(n, dy.ratio.value, yerr=dy.ratio.err, fmt="o", color=c, label=f"g = {gr.g:g}")
        ax[1].errorbar(n, dy.initial_ratio.value, yerr=dy.initial_ratio.err, fmt="o", color=c)
        ax[2].errorbar(n, dy.departure[1].value, yerr=dy.departure[1].err, fmt="o", color=c)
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
    _save(plt, fig, path)


def fig_fit_parameters(results, path):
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
               label=r"eq:A heuristic $g - 3C_{stat}/(4n_{max})$")
    for name, style in THEORY_STYLE.items():
        if all(name in gr.theories for gr in results):
            ft = [gr.theories[name].fit for gr in results]
            color = "g" if name == "SCE" else "m"
            ax[0].plot(g, col(ft, "C"), color=color, label=f"{name} (fit to its shells)", **style)
            ax[1].plot(g, col(ft, "A"), color=color, label=f"{name}", **style)
    ax[0].set(xscale="log", xlabel="g", ylabel="C(g)", title=f"(a) C(g), n_max = {results[0].nmax}")
    ax[1].set(xscale="log", yscale="symlog", xlabel="g", ylabel="A(g)",
              title="(b) A(g) (symlog: A may be negative)")
    ax[1].set_yscale("symlog", linthresh=1e-2)
    for a in ax:
        a.legend()
    _save(plt, fig, path)


def fig_accuracy(results, names, path):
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
                              color=c, label=f"g = {gr.g:g}")
            ax[1, j].errorbar(gr.dynamics.n * off, rd.value, yerr=rd.err, fmt="o", color=c)
        ax[0, j].set(xscale="log", xlabel="n (shell)", ylabel=f"Γ_stat(sim) / Γ({name}, discrete shell)",
                     title=f"statics vs {name}")
        ax[1, j].set(xscale="log", xlabel=r"$|n|$ (exact $|n|^2$ class)",
                     ylabel=f"Γ_dyn(sim) / Γ({name}, class)", title=f"dynamics vs {name}")
        for a in ax[:, j]:
            a.axhline(1.0, color="k", lw=0.7)
        ax[0, j].legend(ncol=2)
    _save(plt, fig, path)


def draw_all(outdir, results, names):
    """fig1_static.png ... fig6_accuracy.png in outdir."""
    p = lambda name: os.path.join(outdir, name)  # noqa: E731
    fig_static(results, p("fig1_static.png"))
    fig_correlation(correlation_g(results), p("fig2_correlation.png"))
    fig_gamma_dyn(results, p("fig3_gamma_dyn.png"))
    fig_quasilinear(results, p("fig4_quasilinearity.png"))
    fig_fit_parameters(results, p("fig5_fit_parameters.png"))
    fig_accuracy(results, names, p("fig6_accuracy.png"))
