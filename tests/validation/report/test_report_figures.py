"""The report's figures and tables as a reader sees them: tick labels (no "×10^0" labels; plain
numbers on an axis with fewer than two powers of ten in view, e.g. any spanning less than a
decade, powers of ten elsewhere), titles inside the
figure, legible legends; an undefined value in a table prints "–"."""
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from validation import simulate
from validation.bridge import all_theories, continuous_gamma
from validation.report import figures as F
from validation.report import text as T
from validation.report.analysis import analyse

GS = (0.2, 0.5, 2.0)
NMAX = 4


@pytest.fixture(scope="module")
def results():
    """Tiny runs analysed as the report does (Langevin statics, the solved theories)."""
    out = []
    for i, g in enumerate(GS):
        res = simulate(g=g, nmax=NMAX, time=0.3, realizations=3, seed=10 + i)
        rec = {k: (v.item() if v.ndim == 0 else v) for k, v in res.to_record().items()}
        theories, missing = all_theories(g, NMAX)
        cont = {"SCE": continuous_gamma(g, NMAX, F.n_cont(NMAX))}
        out.append(analyse(g, NMAX, "test", SimpleNamespace(**rec), {}, None, {}, theories, missing, cont))
    return out


def _figures(results):
    names = list(results[0].theories)
    return {"fig1": F.fig_static(results, None), "fig2": F.fig_correlation(results[1], None),
            "fig3": F.fig_gamma_dyn(results, None), "fig4": F.fig_quasilinear(results, None),
            "fig5": F.fig_fit_parameters(results, None), "fig6": F.fig_accuracy(results, names, None)}


@pytest.fixture(scope="module")
def figs(results):
    import matplotlib.pyplot as plt

    out = _figures(results)
    for fig in out.values():
        fig.canvas.draw()
    yield out
    for fig in out.values():
        plt.close(fig)


def _labels(axis, minor=False):
    """The texts of the tick labels drawn inside the axis' view."""
    lo, hi = sorted(axis.get_view_interval())
    ticks = axis.get_minor_ticks() if minor else axis.get_major_ticks()
    locs = axis.get_minorticklocs() if minor else axis.get_majorticklocs()
    return [t.label1.get_text() for t, x in zip(ticks, locs)
            if lo <= x <= hi and t.label1.get_visible() and t.label1.get_text()]


def _value(label):
    """The number a mathtext tick label stands for ('$0.5$', '$10^{-2}$', '$2\\times10^{3}$')."""
    s = label.strip("$").replace("\\mathdefault", "").replace("{", "").replace("}", "").replace("−", "-")
    m = re.fullmatch(r"(?:([-0-9.]+)\\times)?10\^([-0-9]+)", s)
    if m:
        return float(m.group(1) or 1.0) * 10.0 ** int(m.group(2))
    return float(s)


def test_no_times_ten_to_the_zero_and_consistent_log_labels(figs):
    seen_plain = seen_power = False
    for name, fig in figs.items():
        for ax in fig.axes:
            for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
                labels = _labels(axis)
                assert not any("times10^{0}" in s.replace(" ", "") or "10^0" in s for s in labels), (name, labels)
                if axis.get_scale() != "log":
                    continue
                lo, hi = sorted((lo, hi))
                assert len(labels) >= 1, (name, labels)
                assert not _labels_minor(axis), (name, _labels_minor(axis))
                vals = [_value(s) for s in labels]
                # each label is at its tick: a label is the value it marks
                ticks = [t for t in axis.get_majorticklocs() if lo <= t <= hi]
                assert np.allclose(sorted(vals), sorted(ticks), rtol=1e-9), (name, labels, ticks)
                powers = [10.0**k for k in range(-12, 13) if lo <= 10.0**k <= hi]
                if hi / lo < 10:
                    assert len(powers) <= 1
                if len(powers) < 2:
                    seen_plain = True
                    assert len(labels) >= 3 and all("10^" not in s for s in labels), (name, labels)
                else:
                    seen_power = True
                    assert all(math.isclose(math.log10(v), round(math.log10(v))) for v in vals), (name, labels)
    assert seen_plain and seen_power  # both kinds of axis were checked


def _labels_minor(axis):
    return _labels(axis, minor=True)


def test_titles_and_labels_inside_the_figure(figs):
    for name, fig in figs.items():
        r = fig.canvas.get_renderer()
        box = fig.bbox
        for ax in fig.axes:
            for artist in (ax.title, ax.xaxis.label, ax.yaxis.label):
                if not artist.get_text():
                    continue
                e = artist.get_window_extent(r)
                assert box.x0 - 0.5 <= e.x0 and e.x1 <= box.x1 + 0.5, (name, artist.get_text(), e, box)
                assert box.y0 - 0.5 <= e.y0 and e.y1 <= box.y1 + 0.5, (name, artist.get_text(), e, box)
        # the titles of neighbouring panels do not overlap
        titles = [ax.title.get_window_extent(r) for ax in fig.axes if ax.title.get_text()]
        for i, a in enumerate(titles):
            for b in titles[i + 1:]:
                assert not a.overlaps(b), name


def test_legends_are_legible(figs):
    n = 0
    for name, fig in figs.items():
        for ax in fig.axes:
            leg = ax.get_legend()
            if leg is None:
                continue
            n += 1
            assert leg.get_frame_on(), name
            assert min(t.get_fontsize() for t in leg.get_texts()) >= 8, name
    assert n >= 6


def test_undefined_values_print_a_dash():
    assert T.pm(math.nan, math.nan) == "–"
    assert T.pm(math.nan, 0.1) == "–"
    assert T.pm(1.25, math.nan) == "1.25"
    assert T.pm(1.234, 0.05) == "1.234 ± 0.050"  # the error to two significant figures
    table = T.markdown_table(["g", "x", "y"], [["0.5", T.pm(math.nan, math.nan), math.nan], ["1", 2.0, None]])
    assert "nan" not in table.lower() and "None" not in table
    assert table.splitlines()[2] == "| 0.5 | – | – |"
    assert table.splitlines()[3] == "| 1 | 2.0 | – |"
