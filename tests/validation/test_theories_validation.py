"""A theory registered from outside (`sce.theories.registered`) reaches validation without an edit
of it: the bridge's lines, the verdict's columns, the scaling study's references and the HMC mass
check all read the registry. The toy theory is Γ = 1.1 × the SCE's (lattice and continuum), so every
number it produces is known exactly from the SCE's."""
import json

import numpy as np
import pytest
from conftest import registered_theory

from sce import theories
from sce.continuous import solve_continuous
from sce.lattice import solve_lattice
from sce.solution import Solution
from validation import bridge
from validation.engine.runner import load_arrays
from validation.report.scaling_analysis import theory_shells
from validation.spec import _masses, build_sample_spec
from validation.verdict import compare, markdown, run_verdict, static_header, verdict_from_dict

C = 1.1


class _Scaled(Solution):
    """A solution whose Γ is C times another's: values, gamma and the lattice's shell array."""

    def __init__(self, sol):
        self.sol = sol
        self.residual, self.iterations = sol.residual, sol.iterations

    @property
    def grid(self):
        return self.sol.grid

    @property
    def values(self):
        return C * self.sol.values

    @property
    def shell(self):
        return C * self.sol.shell

    def gamma(self, *where):
        return C * self.sol.gamma(*where)


TOY = theories.Theory(
    "toy", "TOY", 1.0,
    continuous=lambda g, nmax, **kw: _Scaled(solve_continuous(g, nmax)),
    lattice=lambda g, nmax, lattice="box", **kw: _Scaled(solve_lattice(g, nmax, lattice)),
    description="1.1 times the SCE (a test theory)")


@pytest.fixture
def toy():
    yield from registered_theory(TOY)


def test_bridge_lines_of_a_registered_theory(toy):
    th = bridge.lattice_theories(0.5, 3)
    assert th["names"] == ("sce", "scsa", "toy")
    np.testing.assert_allclose(th["toy"], C * th["sce"], rtol=1e-15)
    ok = np.isfinite(th["sce_mode"])
    np.testing.assert_allclose(th["toy_mode"][ok], C * th["sce_mode"][ok], rtol=1e-15)
    assert np.isnan(th["toy_mode"][~ok]).all()
    lines, missing = bridge.all_theories(0.5, 3)
    assert list(lines) == ["SCE", "SCSA", "TOY"] and missing == {}
    # the harmonic means of C·Γ are C times those of Γ (shells and classes)
    np.testing.assert_allclose(lines["TOY"].shell_gamma, C * lines["SCE"].shell_gamma, rtol=1e-14)
    np.testing.assert_allclose(lines["TOY"].class_gamma, C * lines["SCE"].class_gamma, rtol=1e-14)


@pytest.mark.slow
def test_cached_theories_solve_an_outside_theory_every_time(toy, tmp_path):
    n = np.linspace(1.0, 3.0, 7)
    th, missing, cont = bridge.cached_theories(0.5, 3, str(tmp_path), n)
    assert list(th) == ["SCE", "SCSA", "TOY"] and missing == {}
    np.testing.assert_allclose(cont["TOY"], C * cont["SCE"], rtol=1e-14)
    np.testing.assert_allclose(cont["SCE"], solve_continuous(0.5, 3).gamma(n), rtol=1e-15)
    # the cache file holds the built-in theories only; the toy, not covered by the source hash, is solved again
    files = list(tmp_path.iterdir())
    assert len(files) == 1
    assert json.loads(str(load_arrays(str(files[0]))["meta"]))["names"] == ["SCE", "SCSA"]
    again, _, cont2 = bridge.cached_theories(0.5, 3, str(tmp_path), n)
    np.testing.assert_array_equal(again["SCE"].shell_gamma, th["SCE"].shell_gamma)
    np.testing.assert_array_equal(cont2["TOY"], cont["TOY"])
    theories.unregister("toy")
    try:
        plain, _, cont3 = bridge.cached_theories(0.5, 3, str(tmp_path), n)
        assert list(plain) == ["SCE", "SCSA"] and list(cont3) == ["SCE", "SCSA"]
    finally:
        theories.register(TOY)


def test_compare_with_three_theories_by_hand():
    sim, err = np.array([100.0, 95.0, 104.0, 109.0]), np.array([1.0, 1.0, 1.0, 4.0])
    th = {"sce": np.full(4, 100.5), "scsa": np.full(4, 90.0), "toy": np.full(4, 110.55)}
    c = compare(sim, err, th)
    np.testing.assert_allclose(c["ratio_toy"], sim / 110.55, rtol=1e-15)
    np.testing.assert_allclose(c["z_toy"], (sim - 110.55) / err, rtol=1e-15)
    assert list(c["closer"]) == ["SCE", "SCSA", "SCE", "TOY"]
    # z_mid between the two nearest, A before B in registry order: (sim - mid) sign(B - A) / err
    want = [(100.0 - 95.25) * -1 / 1.0,            # sce, scsa
            (95.0 - 95.25) * -1 / 1.0,             # sce, scsa
            (104.0 - 105.525) / 1.0,               # sce, toy
            (109.0 - 105.525) / 4.0]               # sce, toy
    np.testing.assert_allclose(c["z_mid"], want, rtol=1e-14)
    assert list(c["significant"]) == [True, False, False, False]
    # the older positional form is the same call with the two built-in theories
    two = compare(sim, err, th["sce"], th["scsa"])
    ref = compare(sim, err, {"sce": th["sce"], "scsa": th["scsa"]})
    assert list(two) == list(ref)
    for k in ref:
        np.testing.assert_array_equal(two[k], ref[k])


def test_verdict_has_a_column_per_registered_theory(toy):
    v = run_verdict([0.5], 3, time=0.3, realizations=2, levels=2, seed=5, workers=1)
    r = v.results[0]
    assert r.theories == ("sce", "scsa", "toy")
    st = r.static
    np.testing.assert_allclose(st["toy"], C * st["sce"], rtol=1e-15)
    np.testing.assert_allclose(st["ratio_toy"], st["ratio_sce"] / C, rtol=1e-14)
    np.testing.assert_allclose(r.theory("toy")["z"], (st["gamma0"] - C * st["sce"]) / st["err0"], rtol=1e-13)
    md = markdown(v)
    hdr = static_header(["SCE", "SCSA", "TOY"])
    assert "| " + " | ".join(hdr) + " |" in md and "Γ_TOY" in hdr and "sim/TOY" in hdr
    row1 = next(x for x in md.splitlines() if x.startswith("| 1 |"))
    assert len(row1.split("|")) == len(hdr) + 2
    assert row1.split("|")[1 + hdr.index("Γ_TOY")].strip() == f"{st['toy'][0]:.5g}"
    d = json.loads(json.dumps(v.to_dict()))
    assert d["results"][0]["theories"] == ["sce", "scsa", "toy"]
    assert markdown(verdict_from_dict(d)) == md
    # a saved verdict of a theory no longer registered still loads; its label is its key upper-cased
    theories.unregister("toy")
    try:
        assert markdown(verdict_from_dict(d)) == md
    finally:
        theories.register(TOY)


def test_scaling_references_include_a_registered_theory(toy, tmp_path):
    sh = theory_shells(0.5, 4, str(tmp_path))
    assert list(sh) == ["SCE", "SCSA", "TOY"]
    np.testing.assert_allclose(sh["TOY"], C * sh["SCE"], rtol=1e-14)
    np.testing.assert_allclose(sh["SCE"], solve_lattice(0.5, 4).shell, rtol=1e-12)


def test_mass_choices_are_registered_theories_the_engine_builds(toy):
    assert _masses() == ("sce", "scsa")   # the toy is registered, but the engine has no rates for it
    with pytest.raises(ValueError, match=r"mass must be one of \['sce', 'scsa'\], got 'toy'"):
        build_sample_spec(0.5, 4, mass="toy")
    assert build_sample_spec(0.5, 4, mass="sce").mass == "sce"
