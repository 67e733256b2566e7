"""`python -m sce.solve`'s physical answers: every theory's own fit, labelled; the crossover in words and
in SI units; the material columns for every --theory; and the --plot figure and its path checks."""
import json
import math
import re

import numpy as np
import pytest

from sce.analysis import crossover_note
from sce.physical import K_B
from sce.screened import solve_screened_continuous, solve_screened_lattice
from sce.solve import main, run


def _json(capsys, argv):
    assert main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _text(capsys, argv):
    assert main(argv) == 0
    return capsys.readouterr().out.splitlines()


def _lstsq(n, gam):
    """C, A of Γ ≈ C n³ + A n⁴ by relative least squares, solved here with numpy.linalg.lstsq."""
    n, gam = np.asarray(n, float), np.asarray(gam, float)
    (C, A), *_ = np.linalg.lstsq(np.stack([n**3, n**4], 1) / gam[:, None], np.ones_like(n), rcond=None)
    return C, A


def _numbers(line):
    return {k: float(v) for k, v in re.findall(r"\b(C|A) = (-?[\d.]+(?:e[-+]\d+)?)", line)}


@pytest.mark.slow
def test_scsa_fit_lines_are_the_scsa_own_fit():
    res = run(g=0.5, nmax=4, theory="scsa")
    out = res.data
    n = np.arange(1.0, 5.0)
    C, A = _lstsq(n, solve_screened_continuous(0.5, 4, n_range=(1.0, 4.0)).gamma(n))
    assert out["scsa"]["fit"]["C"] == pytest.approx(C, rel=1e-10) and out["scsa"]["fit"]["A"] == pytest.approx(A, rel=1e-10)
    Cd, Ad = _lstsq(n, solve_screened_lattice(0.5, 4).shell)
    assert out["scsa"]["fit_discrete"]["C"] == pytest.approx(Cd, rel=1e-10)
    assert out["scsa"]["fit_discrete"]["A"] == pytest.approx(Ad, rel=1e-10)
    assert abs(C / out["fit"]["C"] - 1) > 0.05  # the SCE's fit is another one
    lines = res.table().splitlines()
    cont = [l for l in lines if l.startswith("# SCSA fit Γ_n")]
    disc = [l for l in lines if l.startswith("# SCSA fit to the discrete shell values")]
    assert len(cont) == 1 and len(disc) == 1 and not [l for l in lines if "SCE fit" in l]
    assert _numbers(cont[0]) == pytest.approx({"C": C, "A": A}, rel=1e-5)
    assert _numbers(disc[0]) == pytest.approx({"C": Cd, "A": Ad}, rel=1e-5)
    assert f"n_c = |C/A| = {abs(C / A):.6g}" in cont[0]


def test_negative_A_is_no_crossover(capsys):
    """g = 0.01, n_max = 20: the fitted A < 0, so |C/A| (41.4) is the fit's zero, not a crossover."""
    from sce.continuous import solve_continuous
    from sce.lattice import solve_lattice

    n = np.arange(1.0, 21.0)
    C, A = _lstsq(n, solve_continuous(0.01, 20).gamma(n))
    Cd, Ad = _lstsq(n, solve_lattice(0.01, 20).shell)
    assert A < 0 and Ad < 0
    lines = _text(capsys, ["--g", "0.01", "--nmax", "20"])
    for start in ("# SCE fit Γ_n", "# SCE fit to the discrete"):
        (line,) = [l for l in lines if l.startswith(start)]
        assert "no crossover on this lattice (A < 0)" in line and "|C/A|" not in line
    (heur,) = [l for l in lines if l.startswith("# heuristic")]
    assert "no crossover on this lattice (A < 0)" in heur
    out = _json(capsys, ["--g", "0.01", "--nmax", "20"])
    for key in ("fit", "fit_discrete"):
        assert out[key]["n_c"] is None and out[key]["crossover"] == "no crossover on this lattice (A < 0)"
    assert out["fit"]["A"] == pytest.approx(A, rel=1e-8)


def test_crossover_beyond_the_cutoff(capsys):
    from sce.continuous import solve_continuous

    n = np.arange(1.0, 21.0)
    C, A = _lstsq(n, solve_continuous(0.1, 20).gamma(n))
    assert A > 0 and C / A > 20
    out = _json(capsys, ["--g", "0.1", "--nmax", "20"])
    assert out["fit"]["n_c"] == pytest.approx(C / A, rel=1e-8)
    assert out["fit"]["crossover"].endswith("beyond the lattice's cut-off n_max = 20")
    # on the lattice: g = 0.5, n_max = 4 has its SCE crossover at 3.9 < 4
    assert _json(capsys, ["--g", "0.5", "--nmax", "4"])["fit"]["crossover"] == "n_c = |C/A| = 3.89712"


def test_crossover_note_cases():
    assert crossover_note(1.0, 0.0, 20) == (None, "no crossover on this lattice (A = 0)")
    assert crossover_note(1.0, -0.5, math.inf) == (None, "no crossover (A < 0)")
    assert crossover_note(1.0, 0.5, 20) == (2.0, "n_c = |C/A| = 2")
    assert crossover_note(None, None, 1) == (None, "n_c = n/a")


@pytest.mark.parametrize("theory", [pytest.param(t, marks=pytest.mark.slow) for t in ("scsa", "both")])
def test_material_columns_for_every_theory(theory):
    """--material graphene keeps the material header and the SI columns under --theory scsa|both; the
    ⟨ξξ⟩ column is ℓ_ξ²/(2Γ) of each theory's Γ (eq:xi scaling), ℓ_ξ⁴ = 2 k_B T L²/((2π)⁴ E h), and
    the crossover's wavelength L/n_c and wavenumber 2π n_c/L agree with the table's q column."""
    res = run(material="graphene", nmax=64, theory=theory, n=[1, 2, 64], discrete=False)
    out, lines = res.data, res.table().splitlines()
    assert "# material: graphene" in lines
    fits = [l.split(" fit ")[0] for l in lines if re.match(r"# \w+ fit ", l)]
    assert fits == ["# SCSA"] if theory == "scsa" else fits == ["# SCE", "# SCSA"]  # each fit names its theory
    rows = [l for l in lines if not l.startswith("#")]
    head = re.split(r"\s{2,}", rows[0].strip())
    table = np.array([[float(x) for x in r.split()] for r in rows[1:]])
    L, T, E, h = 250e-9, 300.0, 2e12, 1e-10
    lxi2 = math.sqrt(2 * K_B * T * L**2 / ((2 * math.pi) ** 4 * E * h))
    q = table[:, head.index("q [1/m]")]
    np.testing.assert_allclose(q, 2 * math.pi * table[:, 0] / L, rtol=1e-6)
    names = ["scsa"] if theory == "scsa" else ["sce", "scsa"]
    for name in names:
        title = "<xi xi> [m^2]" if theory == "scsa" else f"<xi xi>_{name.upper()} [m^2]"
        key = "gamma_continuous" if name == "sce" else f"gamma_{name}_continuous"
        gam = np.array([m[key] for m in out["modes"]])
        np.testing.assert_allclose(table[:, head.index(title)], lxi2 / (2 * gam), rtol=1e-6)
        fit = out[name]["fit"] if name != "sce" else out["fit"]
        si = fit["crossover_si"]
        assert fit["n_c"] is not None and si["wavelength_m"] == pytest.approx(L / fit["n_c"], rel=1e-12)
        # q is linear in n: the table's q at n = 1 times n_c
        assert si["wavenumber_per_m"] == pytest.approx(q[0] * fit["n_c"], rel=1e-6)
        assert si["wavenumber_per_m"] * si["wavelength_m"] == pytest.approx(2 * math.pi, rel=1e-12)
        (line,) = [l for l in lines if l.startswith(f"# {name.upper()} fit Γ_n")]
        assert f"wavelength L/n_c = {si['wavelength_m']:.6g} m" in line
        assert f"wavenumber 2π n_c/L = {si['wavenumber_per_m']:.6g} 1/m" in line


# --------------------------------------------------------------------------- the --plot figure
def _drawn(fig):
    fig.canvas.draw()
    return fig


def _ticks(axis):
    """(value, text) of the labelled major ticks inside the axis' view."""
    lo, hi = sorted(axis.get_view_interval())
    return [(t.get_loc(), t.label1.get_text()) for t in axis.get_major_ticks()
            if t.label1.get_text() and lo <= t.get_loc() <= hi]


def test_plot_ticks_and_labels_are_mathtext():
    from sce import solve as cli

    for res in (cli.run(g=0.1, nmax=20), cli.run(g=0.001, nmax=1000, discrete=False)):
        fig = _drawn(cli.plot(res))
        left, right = fig.axes
        # the left panel's Γ/n³ lies above 1 (≥ √(π/2) ≈ 1.25): its y ticks are labelled there
        ys = _ticks(left.yaxis)
        assert len(ys) >= 3 and all(v > 1 for v, _ in ys)
        for ax in fig.axes:
            for axis in (ax.xaxis, ax.yaxis):
                labels = _ticks(axis)
                assert len(labels) >= 2 and all(t.startswith("$") and t.endswith("$") for _, t in labels)
            assert ax.get_xlabel() == r"mode number $n$"
        assert left.get_ylabel() == r"$\Gamma_n / n^3$" and "ξ" not in right.get_ylabel()
        assert "$" in right.get_ylabel()
    # on one axis every tick label carries the same number of decimals
    texts = [t for _, t in ys]
    assert len({len(t.split(".")[1]) if "." in t else 0 for t in texts}) == 1


def _vlines(fig):
    return {l.get_label(): l.get_xdata()[0] for l in fig.axes[0].get_lines() if l.get_label().startswith("$n_c")}


@pytest.mark.slow
def test_plot_marks_each_crossover_on_the_lattice():
    from sce import solve as cli

    res = cli.run(g=0.5, nmax=4, theory="both")
    v = _vlines(cli.plot(res))
    n_sce, n_scsa = res.data["fit"]["n_c"], res.data["scsa"]["fit"]["n_c"]
    assert n_sce < 4 and n_scsa < 4
    assert v == {f"$n_c = {n_sce:.3g}$ (SCE)": n_sce, f"$n_c = {n_scsa:.3g}$ (SCSA)": n_scsa}
    # beyond the cut-off (g = 0.1, n_max = 20: n_c = 23.2) or A < 0 (g = 0.01): no line
    assert _vlines(cli.plot(cli.run(g=0.1, nmax=20))) == {}
    assert _vlines(cli.plot(cli.run(g=0.01, nmax=20))) == {}


def _measured_artist(fig, panel=0):
    from sce.solve import PLOT_LINES

    return [c for c in fig.axes[panel].containers if c.get_label().startswith(PLOT_LINES["measured"])]


def test_plot_draws_the_exact_data_where_measured():
    """At (g, n_max) = (0.1, 20), a measured point, the exact Γ_stat = r Γ_shell per shell with its error
    σ_r Γ_shell, r = sim/theory of the shipped data (sce.accuracy) and Γ_shell the lattice SCE's; no
    such artist where the data do not cover (g, n_max) or without the lattice solve."""
    from sce import solve as cli
    from sce.accuracy import load_data
    from sce.lattice import solve_lattice

    fig = cli.plot(cli.run(g=0.1, nmax=20))
    (art,) = _measured_artist(fig)
    assert art.get_label() == "exact sampling (HMC)" and len(_measured_artist(fig, 1)) == 1
    shells = load_data().points["SCE"][(20.0, 0.1)]
    n = np.array(sorted(shells), float)
    r, e = np.array([shells[int(k)] for k in n]).T
    shell = solve_lattice(0.1, 20).shell[n.astype(int) - 1]
    x, y = art.lines[0].get_data()
    np.testing.assert_array_equal(x, n)
    np.testing.assert_allclose(y, r * shell / n**3, rtol=1e-10)
    seg = art.lines[2][0].get_segments()  # the error bars: from y − σ to y + σ
    np.testing.assert_allclose([s[1, 1] - s[0, 1] for s in seg], 2 * e * shell / n**3, rtol=1e-10)
    # interpolated in ln g between measured g at n_max = 20: drawn, and labelled so
    (art,) = _measured_artist(cli.plot(cli.run(g=0.03, nmax=20)))
    assert "interpolated" in art.get_label()
    for res in (cli.run(g=0.5, nmax=4), cli.run(g=0.1, nmax=20, discrete=False), cli.run(g=0.1, nmax=300)):
        assert _measured_artist(cli.plot(res)) == []


@pytest.mark.parametrize("path", ["/proc/x.png", "/nonexistent-dir/x.png", "x.svg", "{tmp}"])
def test_bad_plot_path_is_refused_before_solving(monkeypatch, capsys, tmp_path, path):
    from sce import solve as cli

    def no_solve(*a, **k):
        raise AssertionError("solved before the --plot path was checked")

    monkeypatch.setattr(cli, "run", no_solve)
    with pytest.raises(SystemExit) as e:
        cli.main(["--g", "0.1", "--nmax", "8", "--plot", path.format(tmp=tmp_path)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "--plot" in err and "Traceback" not in err


def test_read_only_plot_directory_is_refused(monkeypatch, capsys, tmp_path):
    import os

    from sce import solve as cli

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK) and os.geteuid() == 0:
            pytest.skip("root writes into a read-only directory")
        monkeypatch.setattr(cli, "run", lambda *a, **k: pytest.fail("solved first"))
        with pytest.raises(SystemExit) as e:
            cli.main(["--g", "0.1", "--plot", str(ro / "x.png")])
        assert e.value.code == 2 and "cannot write --plot" in capsys.readouterr().err
    finally:
        ro.chmod(0o700)


def test_plot_says_where_it_wrote(capsys, tmp_path):
    p = tmp_path / "fig.png"
    assert main(["--g", "0.5", "--nmax", "4", "--plot", str(p)]) == 0
    assert capsys.readouterr().err == f"wrote {p}\n" and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the probe of a good path leaves no file behind when the solve then fails
    q = tmp_path / "never.png"
    with pytest.raises(SystemExit):
        main(["--g", "-1", "--plot", str(q)])
    assert not q.exists()
