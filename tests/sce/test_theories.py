"""The theory registry `sce.theories`: its entries, its rules, and a theory registered from outside
showing up in `python -m sce.solve` (in-process) without any edit of the solver's command line."""
import json
import math

import numpy as np
import pytest
from conftest import registered_theory

from sce import theories
from sce.continuous import solve_continuous
from sce.lattice import solve_lattice
from sce.screened import solve_screened_lattice
from sce.solution import Solution
from sce.solve import main


class _Scaled(Solution):
    """A solution whose Γ is c times another's (continuum: n; lattice: a mode, or shell/axis arrays)."""

    def __init__(self, sol, c):
        self.sol, self.c = sol, c
        self.residual, self.iterations = sol.residual, sol.iterations

    @property
    def grid(self):
        return self.sol.grid

    def gamma(self, *where):
        return self.c * self.sol.gamma(*where)

    def __getattr__(self, name):  # shell, axis, ...: the lattice's per-shell arrays, scaled
        if name in ("shell", "axis"):
            return self.c * getattr(self.sol, name)
        raise AttributeError(name)


TOY = theories.Theory(
    "toy", "TOY", 1.0,
    continuous=lambda g, nmax, **kw: _Scaled(solve_continuous(g, nmax), 2.0),
    lattice=lambda g, nmax, lattice="box", **kw: _Scaled(solve_lattice(g, nmax, lattice), 2.0),
    description="twice the SCE (a test theory)")


@pytest.fixture
def toy():
    yield from registered_theory(TOY)


def test_builtin_entries():
    assert theories.names() == ("sce", "scsa") and theories.labels() == ("SCE", "SCSA")
    sce, scsa = theories.get("sce"), theories.get("scsa")
    # η of Γ ∝ n^{4−η}: the SCE's n³, the SCSA's 4/(1+√15) (Le Doussal & Radzihovsky)
    assert sce.exponent_eta == 1.0
    assert scsa.exponent_eta == pytest.approx(4 / (1 + 15**0.5), rel=1e-15) and round(scsa.exponent_eta, 3) == 0.821
    # the solvers are the package's own, numbers unchanged
    np.testing.assert_array_equal(sce.solve_continuous(0.1, 8, n_range=(1, 8)).gamma([1.0, 3.5]),
                                  solve_continuous(0.1, 8).gamma([1.0, 3.5]))
    np.testing.assert_array_equal(scsa.solve_lattice(0.5, 3).shell, solve_screened_lattice(0.5, 3).shell)
    assert theories.get("SCSA") is scsa  # a label names its theory too


def test_registry_rules():
    with pytest.raises(ValueError, match="already registered"):
        theories.register(theories.get("sce"))
    for bad in ("Toy", "both", "1x", "", "a-b"):
        with pytest.raises(ValueError, match="lower-case key"):
            theories.register(theories.Theory(bad, "X", 1.0, solve_continuous, solve_lattice))
    with pytest.raises(ValueError, match="label of its own"):
        theories.register(theories.Theory("sce2", "SCE", 1.0, solve_continuous, solve_lattice))
    with pytest.raises(ValueError, match=r"unknown theory 'nope' \(known: sce, scsa\)"):
        theories.get("nope")
    assert theories.names() == ("sce", "scsa")


def test_accuracy_reads_the_registry(toy):
    from sce.accuracy import THEORIES, measured_accuracy

    assert THEORIES == ("SCE", "SCSA")
    acc = measured_accuracy(0.1, 20, ("sce", "toy"), shells=[1])["theories"]
    assert list(acc) == ["SCE", "TOY"] and acc["SCE"]["measured"]
    assert not acc["TOY"]["measured"] and "no exact data" in acc["TOY"]["reason"]


def test_a_registered_theory_is_a_cli_choice(toy, capsys):
    assert main(["--g", "0.1", "--nmax", "6", "--theory", "toy", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = solve_lattice(0.1, 6)
    for m in out["modes"]:
        assert m["gamma_toy_continuous"] == pytest.approx(2 * m["gamma_continuous"], rel=1e-15)
        assert m["gamma_toy_discrete_shell"] == pytest.approx(2 * ref.shell[int(m["n"]) - 1], rel=1e-12)
    # the least squares are linear in Γ: twice the data, twice C and A, the same n_c
    assert out["toy"]["fit"]["C"] == pytest.approx(2 * out["fit"]["C"], rel=1e-12)
    assert out["toy"]["fit"]["A"] == pytest.approx(2 * out["fit"]["A"], rel=1e-12)
    assert main(["--g", "0.1", "--nmax", "6", "--theory", "toy"]) == 0
    text = capsys.readouterr().out
    assert "# TOY fit Γ_n ≈ C n³ + A n⁴" in text and "# SCE fit" not in text
    head = [l.split() for l in text.splitlines() if not l.startswith("#")][0]
    assert head[:3] == ["n", "TOY_cont", "1/(2Gamma)"] and "TOY_shell" in head
    # "both" is every registered theory
    assert main(["--g", "0.5", "--nmax", "3", "--theory", "both"]) == 0
    head = [l.split() for l in capsys.readouterr().out.splitlines() if not l.startswith("#")][0]
    assert head == ["n", "SCE_cont", "SCSA_cont", "TOY_cont", "SCE_shell", "SCSA_shell", "TOY_shell",
                    "SCSA/SCE", "TOY/SCE"]


def test_an_unregistered_theory_is_refused(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--g", "0.1", "--nmax", "6", "--theory", "toy"])
    assert e.value.code == 2 and "invalid choice: 'toy'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="theory must be one of"):
        from sce.solve import run
        run(g=0.1, nmax=6, theory="toy")
    assert math.isfinite(theories.get("scsa").exponent_eta)
