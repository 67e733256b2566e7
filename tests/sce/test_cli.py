"""The command line `python -m sce.solve`: output, JSON contract, plots and bad input."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sce.continuous import solve_continuous
from sce.solve import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "sce.solve", *args], capture_output=True, text=True)


def test_json_contract(capsys):
    assert main(["--g", "0.1", "--nmax", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["g"] == 0.1 and out["nmax"] == 20 and out["regime"] == "nonlinear"
    assert set(out["fit"]) >= {"C", "A", "n_c"} and set(out["heuristic"]) >= {"A", "n_c"}
    assert [m["n"] for m in out["modes"]] == list(range(1, 21))
    sol = solve_continuous(0.1, 20)
    for m in out["modes"]:
        assert m["gamma_continuous"] == pytest.approx(float(sol.gamma(m["n"])), rel=1e-14)
        assert m["structure_factor"] == pytest.approx(0.5 / m["gamma_continuous"], rel=1e-14)
        assert 3 <= m["local_exponent"] <= 4
    assert out["fit"]["n_c"] == pytest.approx(abs(out["fit"]["C"] / out["fit"]["A"]))
    assert out["heuristic"]["A"] == pytest.approx(0.1 - 3 * out["fit"]["C"] / 80)


def test_json_inf_and_n(capsys):
    assert main(["--g", "0.02", "--nmax", "inf", "--n", "1,10,100.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nmax"] == "inf"
    assert [m["n"] for m in out["modes"]] == [1, 10, 100.5]
    assert out["modes"][2]["gamma_continuous"] == pytest.approx(float(solve_continuous(0.02, math.inf).gamma(100.5)))


def test_table_output():
    r = run("--g", "0.1", "--nmax", "20")
    assert r.returncode == 0, r.stderr
    rows = [l.split() for l in r.stdout.splitlines() if not l.startswith("#")][1:]
    assert len(rows) == 20
    n = np.array([float(x[0]) for x in rows])
    np.testing.assert_allclose([float(x[1]) for x in rows], solve_continuous(0.1, 20).gamma(n), rtol=1e-9)
    assert "regime: nonlinear" in r.stdout


def test_plot(tmp_path):
    p = tmp_path / "g.png"
    r = run("--g", "0.5", "--nmax", "20", "--plot", str(p))
    assert r.returncode == 0, r.stderr
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args", [["--g", "-1"], ["--g", "nan"], ["--g", "inf"], ["--nmax", "20"], ["--g", "1", "--nmax", "0"],
                                  ["--g", "1", "--nmax", "2.5"], ["--g", "1", "--nmax", "abc"], ["--g", "1", "--n", "0"],
                                  ["--g", "1", "--n", "1,-2"], ["--g", "1", "--n", "x"], ["--g", "1", "--nmax", "5", "--n", "6"],
                                  ["--g", "1", "--plot", "/nonexistent-dir/x.png"], ["--g", "1", "--plot", "x.txt"],
                                  ["--g", "1", "--bogus"]])
def test_bad_input_exit_2(args):
    r = run(*args)
    assert r.returncode == 2
    assert r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_help_mentions_every_option():
    r = run("--help")
    assert r.returncode == 0
    for opt in ("--g", "--nmax", "--n", "--json", "--plot"):
        assert opt in r.stdout


def test_material_graphene(capsys):
    from sce.physical import make_sheet

    sheet = make_sheet("graphene")
    assert main(["--material", "graphene", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["g"] == pytest.approx(sheet.g) and out["nmax"] == sheet.nmax == 833
    assert out["regime"] == "intermediate" and "physical" in out
    r = run("--material", "graphene")
    assert r.returncode == 0, r.stderr
    assert "[m^2]" in r.stdout and "nmax = 833" in r.stdout


@pytest.mark.parametrize("args", [["--material", "unobtainium"], ["--g", "0.1", "--material", "graphene"],
                                  ["--E", "1e9", "--h", "1e-9", "--T", "300", "--L", "1e-6"],
                                  ["--material", "graphene", "--T", "nan"], ["--material", "aluminium", "--nu", "0.7"]])
def test_physical_bad_input_exit_2(args):
    r = run(*args)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_material_list():
    r = run("--material", "list")
    assert r.returncode == 0 and "graphene" in r.stdout and "aluminium" in r.stdout


def test_discrete_columns_json(capsys):
    from sce.lattice import solve_lattice

    assert main(["--g", "0.1", "--nmax", "8", "--json", "--n", "1,2,2.5,8"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["lattice"] == "box" and set(out["fit_discrete"]) >= {"C", "A", "n_c"}
    ls = solve_lattice(0.1, 8, "box")
    for m in out["modes"]:
        if m["n"] == 2.5:
            assert m["gamma_discrete_axis"] is None and m["gamma_discrete_shell"] is None
            continue
        k = int(m["n"])
        assert m["gamma_discrete_axis"] == pytest.approx(float(ls.gamma(k, 0)), rel=1e-10)
        assert m["gamma_discrete_shell"] == pytest.approx(float(ls.shell[k - 1]), rel=1e-10)
    # the discrete fit is the relative least-squares fit to the shell values
    from sce.analysis import fit_cubic_quartic

    f = fit_cubic_quartic(np.arange(1, 9.0), ls.shell)
    assert out["fit_discrete"]["C"] == pytest.approx(f.C) and out["fit_discrete"]["A"] == pytest.approx(f.A)


def test_discrete_disk_and_skips(capsys):
    assert main(["--g", "0.1", "--nmax", "6", "--lattice", "disk", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["lattice"] == "disk"
    assert main(["--g", "0.1", "--nmax", "6", "--no-discrete", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fit_discrete"] is None and out["modes"][0]["gamma_discrete_shell"] is None
    assert main(["--g", "0.1", "--nmax", "inf", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["lattice"] is None and out["modes"][0]["gamma_discrete_axis"] is None
    assert main(["--g", "0.1", "--nmax", "300", "--n", "1,2"]) == 0
    assert "--discrete runs it" in capsys.readouterr().out


@pytest.mark.slow
def test_theory_both_json(capsys):
    from sce.screened import solve_screened_lattice

    assert main(["--g", "0.5", "--nmax", "4", "--theory", "both", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["theory"] == "both"
    lat = solve_screened_lattice(0.5, 4, "box")
    for m in out["modes"]:
        k = int(m["n"])
        assert m["gamma_scsa_discrete_shell"] == pytest.approx(float(lat.shell[k - 1]), rel=1e-10)
        assert m["gamma_scsa_discrete_axis"] == pytest.approx(float(lat.axis[k - 1]), rel=1e-10)
        # screening lowers Γ: the SCSA lies below the SCE on every shell and in the continuum
        assert m["gamma_scsa_discrete_shell"] < m["gamma_discrete_shell"]
        assert m["gamma_scsa_continuous"] < m["gamma_continuous"]
    assert main(["--g", "0.5", "--nmax", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["theory"] == "sce"


def test_theory_bad_input():
    r = run("--g", "0", "--nmax", "inf", "--theory", "scsa")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = run("--g", "0.1", "--theory", "screened")
    assert r.returncode == 2


def test_python_core_is_what_the_cli_prints(capsys):
    from sce import solve as cli

    res = cli.run(g=0.3, nmax=12, n=[1, 2.5, 12], lattice="disk")
    assert main(["--g", "0.3", "--nmax", "12", "--n", "1,2.5,12", "--lattice", "disk", "--json"]) == 0
    printed = capsys.readouterr().out.strip()
    strip = lambda d: {k: v for k, v in d.items() if k != "discrete_note"}  # the note carries wall time
    assert strip(json.loads(printed)) == strip(json.loads(res.json()))
    assert res.data["modes"][1]["n"] == 2.5 and res.continuous.gamma(2.5) == res.data["modes"][1]["gamma_continuous"]
    assert res.table().splitlines()[-1].split()[0] == "12"
    for bad in (dict(g=-1), dict(g=0.1, nmax=2.5), dict(g=0.1, lattice="hex"), dict(g=0.1, theory="x"),
                dict(g=0.1, n=[0.0]), dict(g=0.1, nmax=5, n=[6]), dict()):
        with pytest.raises(ValueError):
            cli.run(**bad)


def test_no_cutoff_at_g0_is_strict_json_and_prints_no_inf():
    """n_c = |C/A| is infinite for A = 0: "inf" in the JSON (strict), n/a in the table."""
    r = run("--g", "0", "--nmax", "inf", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
    assert out["heuristic"] == {"A": 0.0, "n_c": "inf"}
    r = run("--g", "0", "--nmax", "inf")
    assert r.returncode == 0, r.stderr
    header = [l for l in r.stdout.splitlines() if l.startswith("# heuristic")][0]
    assert "n_c = n/a" in header and "inf" not in header and "nan" not in header


@pytest.mark.parametrize("args", [["--g", "1e308", "--nmax", "20"], ["--g", "1e297", "--nmax", "20", "--json"],
                                  ["--g", "1e290", "--nmax", "inf", "--n", "1,1e3"]])
def test_overflow_is_bad_input(args):
    r = run(*args)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "largest representable is 1e+300" in r.stderr
    assert "Warning" not in r.stderr and "did not converge" not in r.stderr


def test_largest_representable_scale_solves():
    r = run("--g", "1e294", "--nmax", "20", "--json")  # g*n_max^4 = 1.6e299
    assert r.returncode == 0 and r.stderr == ""
    out = json.loads(r.stdout)
    assert out["continuous"]["residual"] <= 1e-11 and out["discrete"]["residual"] <= 1e-12


def test_huge_nmax_costs_no_more_than_a_small_one():
    import time

    t0 = time.perf_counter()
    r = run("--g", "0.1", "--nmax", "100000000", "--json")
    dt = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "Euler–Maclaurin" in out["fit_points"] and dt < 20
    # C n³ + A n⁴ over 1..10⁸ is dominated by the n⁴ tail: A -> g, and C by the heuristic's n_c
    assert out["fit"]["A"] == pytest.approx(0.1, rel=1e-5)


def test_discrete_disk_numbers(capsys):
    """--lattice disk prints the disk lattice's solution, which differs from the box's."""
    from sce.lattice import solve_lattice

    assert main(["--g", "0.1", "--nmax", "6", "--lattice", "disk", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    disk, box = solve_lattice(0.1, 6, "disk"), solve_lattice(0.1, 6, "box")
    shell = np.array([m["gamma_discrete_shell"] for m in out["modes"]])
    axis = np.array([m["gamma_discrete_axis"] for m in out["modes"]])
    np.testing.assert_allclose(shell, disk.shell, rtol=1e-12)
    np.testing.assert_allclose(axis, disk.axis, rtol=1e-12)
    assert np.max(np.abs(shell / box.shell - 1)) > 1e-3 and np.max(np.abs(axis / box.axis - 1)) > 1e-3


def test_help_explains_every_option_of_the_parser():
    from sce.solve import build_parser

    r = run("--help")
    assert r.returncode == 0 and r.stderr == ""
    text = " ".join(r.stdout.split())
    actions = [a for a in build_parser()._actions if a.option_strings]
    assert len(actions) >= 19
    for a in actions:
        assert a.help and len(a.help.split()) >= 2, a.option_strings
        for opt in a.option_strings:
            assert opt in r.stdout, opt
        # the help text (argparse's %-expansion aside) is printed
        assert " ".join(a.help.split()[:3]) in text or "%(" in a.help, a.option_strings


def test_discrete_above_the_default_limit():
    """--discrete runs the lattice solve for n_max > 256 (skipped by default)."""
    from sce.solve import DISCRETE_DEFAULT_MAX
    from sce.lattice import solve_lattice

    nmax = DISCRETE_DEFAULT_MAX + 1
    r = run("--g", "10", "--nmax", str(nmax), "--discrete", "--n", f"1,2,{nmax}", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ls = solve_lattice(10.0, nmax, "box")
    assert out["discrete"]["residual"] <= 1e-12 and out["lattice"] == "box"
    for m in out["modes"]:
        assert m["gamma_discrete_shell"] == pytest.approx(float(ls.shell[int(m["n"]) - 1]), rel=1e-10)


@pytest.mark.slow
def test_theory_scsa_numbers(capsys):
    """--theory scsa prints the screened theory's values: the continuum solve and the lattice solve."""
    from sce.screened import solve_screened_continuous, solve_screened_lattice

    assert main(["--g", "0.5", "--nmax", "4", "--theory", "scsa", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    lat = solve_screened_lattice(0.5, 4, "box")
    cont = solve_screened_continuous(0.5, 4, n_range=(1.0, 4.0))
    for m in out["modes"]:
        k = int(m["n"])
        assert m["gamma_scsa_continuous"] == pytest.approx(float(cont.gamma(m["n"])), rel=1e-12)
        assert m["gamma_scsa_discrete_shell"] == pytest.approx(float(lat.shell[k - 1]), rel=1e-10)
    assert main(["--g", "0.5", "--nmax", "4", "--theory", "scsa"]) == 0
    rows = [l.split() for l in capsys.readouterr().out.splitlines() if not l.startswith("#")]
    assert rows[0][:3] == ["n", "SCSA_cont", "1/(2Gamma)"]
    for row, m in zip(rows[1:], out["modes"]):
        assert float(row[1]) == pytest.approx(m["gamma_scsa_continuous"], rel=1e-9)
        assert float(row[3]) == pytest.approx(m["gamma_scsa_discrete_shell"], rel=1e-9)


def test_alpha_rate_columns(capsys):
    """With --alpha the table and the JSON carry the decay rate Γ_n/τ̄ in 1/s, τ̄ = α L³/((2π)² √(2 k_B T E h))
    (eq:t scaling), here from the formula with k_B = 1.380649e-23 J/K."""
    si = dict(E="1e9", h="1e-6", kappa="3e-12", T="300", L="1e-3", a="1e-5", alpha="2.0")
    argv = [x for k, v in si.items() for x in (f"--{k}", v)] + ["--n", "1,5,50"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    tau = 2.0 * 1e-3**3 / ((2 * math.pi) ** 2 * math.sqrt(2 * 1.380649e-23 * 300 * 1e9 * 1e-6))
    gam = np.array([m["gamma_continuous"] for m in out["modes"]])
    rates = out["physical"]["outputs"]["decay_rate"]
    assert rates["unit"] == "1/s"
    np.testing.assert_allclose(rates["values"], gam / tau, rtol=1e-12)
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    head = [l for l in lines if not l.startswith("#")][0]
    assert head.endswith("rate [1/s]")
    rows = [l.split() for l in lines if not l.startswith("#")][1:]
    np.testing.assert_allclose([float(r[-1]) for r in rows], gam / tau, rtol=1e-6)


def test_version_matches_the_package_and_pyproject():
    import pathlib
    import tomllib

    import sce

    r = run("--version")
    assert r.returncode == 0
    meta = tomllib.loads((pathlib.Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())
    assert r.stdout.strip() == f"sce-solve {sce.__version__}" and sce.__version__ == meta["project"]["version"]


def test_readme_example_table_is_what_the_cli_prints():
    """README.md's "What `python -m sce.solve` prints" block: every row it shows is printed digit for
    digit (a row cut with '...' up to the cut), every header line too (wall time aside)."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = readme.split("## What `python -m sce.solve` prints", 1)[1].split("```text", 1)[1].split("```", 1)[0]
    lines = block.strip().splitlines()
    assert lines[0].startswith("$ python -m sce.solve ")
    r = run(*lines[0].split()[4:])
    assert r.returncode == 0, r.stderr
    printed = r.stdout.splitlines()
    # a converged solve's residual is round-off: its digits differ between CPUs (the same numpy
    # prints 7.9e-14 or 8.0e-14), so each printed one is checked below the solvers' 1e-12 instead
    residual = re.compile(r"residual (\d\.\de[-+]\d+)")
    assert all(float(x) < 1e-12 for l in printed for x in residual.findall(l))
    wall = lambda l: residual.sub("residual R", re.sub(r"\d+\.\d+ s\b", "T s", l))
    heads = [l for l in lines[1:] if l.startswith("#")]
    assert heads and [wall(l) for l in heads] == [wall(l) for l in printed if l.startswith("#")]
    table = {l.split()[0]: l.split() for l in printed if not l.startswith("#")}
    shown = [l.split() for l in lines[1:] if not l.startswith("#") and l.strip() != "..."]
    assert len(shown) >= 5
    for row in shown:
        cut = row.index("...") if "..." in row else len(row)
        assert row[:cut] == table[row[0]][:cut], row[0]


def _lines(fig):
    """{(panel, label): (x, y)} of a figure's labelled lines."""
    return {(i, l.get_label()): (np.asarray(l.get_xdata(), float), np.asarray(l.get_ydata(), float))
            for i, ax in enumerate(fig.axes) for l in ax.get_lines()}


@pytest.mark.slow
def test_plot_draws_what_the_table_shows(tmp_path):
    """The plotted lines, read back from the Figure, are the JSON numbers: the SCE curve, the discrete
    shell values, and with --theory both the SCSA's continuum and shell values."""
    from sce import solve as cli

    res = cli.run(g=0.5, nmax=4, theory="both")
    fig = cli.plot(res, tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = _lines(fig)
    modes = res.data["modes"]
    n = np.array([m["n"] for m in modes])
    for key, label in (("gamma_discrete_shell", "sce_shell"), ("gamma_scsa_continuous", "scsa"),
                       ("gamma_scsa_discrete_shell", "scsa_shell")):
        gam = np.array([m[key] for m in modes])
        x0, y0 = lines[(0, cli.PLOT_LINES[label])]
        x1, y1 = lines[(1, cli.PLOT_LINES[label])]
        np.testing.assert_array_equal(x0, n)
        np.testing.assert_allclose(y0, gam / n**3, rtol=1e-15)
        np.testing.assert_allclose(y1, 0.5 / gam, rtol=1e-15)
    x, y = lines[(0, cli.PLOT_LINES["sce"])]
    assert x[0] == 1 and x[-1] == 4
    np.testing.assert_allclose(y * x**3, solve_continuous(0.5, 4).gamma(x), rtol=1e-14)
    # the curve passes through the table's continuous values
    np.testing.assert_allclose(np.interp(n, x, y * x**3), [m["gamma_continuous"] for m in modes], rtol=1e-3)
    # the SCE alone: no SCSA lines; without the discrete solve no shell markers
    labels = {k[1] for k in _lines(cli.plot(cli.run(g=0.5, nmax=4, discrete=False)))}
    others = {cli.PLOT_LINES[k] for k in ("sce_shell", "scsa", "scsa_shell")}
    assert cli.PLOT_LINES["sce"] in labels and not labels & others
    # tick labels are mathtext numbers
    fig.canvas.draw()
    ticks = [t.get_text() for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    assert ticks and all(t.startswith("$") and t.endswith("$") for t in ticks)
