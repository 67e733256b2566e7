"""The finite-size-scaling estimator of η (validation.report.fss): exact on its own model, calibrated
on the theories' lattice solutions (solved here, not read from the tables), its stated total error
checked by a blind test over seeds, and the committed tables it is applied to.

Blind-test tolerance: with an honest total error, a seed lands within one error with probability
>= 0.68 and within two with >= 0.95; over 20 seeds P(at most 9 within one) ≈ 0.01 and
P(at most 16 within two) ≈ 0.016, so the test asks for >= 10 and >= 17 of 20.
"""
from __future__ import annotations

import csv
import os

import numpy as np
import pytest

from validation.report import fss
from validation.report.scaling_analysis import ETA_SCSA, THEORY_ETA, theory_shells

TABLES = os.path.join(os.path.dirname(__file__), "..", "..", "..", "validation", "reports", "scaling")
G0 = 0.001


@pytest.fixture(scope="module")
def committed():
    return fss.read_shells(os.path.join(TABLES, "scaling_shells.csv"))


def _theory_sizes(committed, nmaxs, tmp_path_factory):
    """Sizes at g = G0 with both theories solved afresh and the measured relative errors."""
    cache = str(tmp_path_factory.mktemp("theory"))
    out = {}
    for n in nmaxs:
        th = theory_shells(G0, n, cache)
        out[n] = {"SCSA": th["SCSA"], "SCE": th["SCE"], "rel_err": committed[G0][n]["rel_err"],
                  "gamma": th["SCSA"]}
    return {G0: out}


def test_exact_on_its_own_model():
    eta, b, c, omega = 0.8, 0.3, -0.4, 1.0
    sizes = {}
    for j, n in enumerate((16, 32, 64)):
        k = np.arange(1, n + 1, dtype=float)
        sizes[n] = {"gamma": (1.0 + 0.2 * j) * k ** (4 - eta) * (1 + b * k**-omega + c * (k / n) ** 2),
                    "rel_err": np.full(n, 0.02)}
    f = fss.fit_fss(sizes, 0.0, omega)
    assert abs(f.eta - eta) < 1e-8 and abs(f.b - b) < 1e-7 and abs(f.c - c) < 1e-7 and f.chi2 < 1e-12
    np.testing.assert_allclose([f.amp[n] for n in (16, 32, 64)], [1.0, 1.2, 1.4], rtol=1e-8)
    # the scan picks the true ω by its χ²
    best, fits = fss.fit_scan(sizes, 0.0)
    assert best.omega == omega and all(g.chi2 > 1e-6 for g in fits if g.omega != omega)
    # the fitted model's local exponent is the finite difference of its ln Γ
    k = np.linspace(3, 30, 50)
    lnG = lambda k: (4 - eta) * np.log(k) + np.log1p(b * k**-omega + c * (k / 64) ** 2)  # noqa: E731
    np.testing.assert_allclose(fss.model_exponent(f, k, 64), (lnG(k * 1.0001) - lnG(k / 1.0001)) / (2 * np.log(1.0001)),
                               rtol=1e-6)


def test_window_rule_admits_only_the_small_coupling(committed):
    # the rule, checked directly: at g = 0.001 the bare fraction stays below 0.1 to k = 64 at n_max = 128
    s = committed[G0][128]
    k = np.arange(1, 129)
    m = fss.window_mask(k, s["gamma"], G0, 128, fss.CENTRAL)
    assert k[m].min() == 3 and k[m].max() == 64
    assert [g for g in sorted(committed) if fss.admitted(committed[g], g)] == [G0]


@pytest.mark.parametrize("theory", ["SCSA", "SCE"])
def test_calibration_on_the_theories_lattice_solutions(committed, theory, tmp_path_factory):
    """The estimator on each theory's own lattice shells at n_max = 16, 32, 64 returns its exact η
    within its stated total error."""
    by_g = _theory_sizes(committed, (16, 32, 64), tmp_path_factory)
    exact = {G0: {n: dict(s, gamma=s[theory]) for n, s in by_g[G0].items()}}
    e = fss.estimate(exact)
    assert abs(e.eta - THEORY_ETA[theory]) <= e.err_total
    assert THEORY_ETA["SCSA"] == pytest.approx(0.821, abs=5e-4) == ETA_SCSA


@pytest.mark.slow
def test_blind_coverage_of_the_stated_error(committed, tmp_path_factory):
    by_g = _theory_sizes(committed, (16, 32, 64), tmp_path_factory)
    for theory in ("SCSA", "SCE"):
        rows = np.array(fss.blind_test(by_g, theory, range(20)))
        dev = np.abs(rows[:, 0] - THEORY_ETA[theory])
        assert (dev <= rows[:, 1]).sum() >= 10 and (dev <= 2 * rows[:, 1]).sum() >= 17, (theory, dev, rows[:, 1])
    # the noise is the stated one: seeded and bit-identical on a rerun, relative spread = rel_err
    a, b = fss.synthetic(by_g, "SCSA", 5), fss.synthetic(by_g, "SCSA", 5)
    np.testing.assert_array_equal(a[G0][64]["gamma"], b[G0][64]["gamma"])
    z = (a[G0][64]["gamma"] / by_g[G0][64]["SCSA"] - 1) / by_g[G0][64]["rel_err"]
    assert abs(z.std() - 1) < 4 / np.sqrt(2 * z.size)


@pytest.mark.slow
def test_calibration_and_blind_test_at_all_sizes(committed, tmp_path_factory):
    """The same at n_max = 16..128 (the committed study's sizes): the theories solved afresh."""
    by_g = _theory_sizes(committed, (16, 32, 64, 128), tmp_path_factory)
    for theory in ("SCSA", "SCE"):
        np.testing.assert_allclose(by_g[G0][128][theory], committed[G0][128][theory], rtol=1e-9)
        e = fss.estimate({G0: {n: dict(s, gamma=s[theory]) for n, s in by_g[G0].items()}})
        assert abs(e.eta - THEORY_ETA[theory]) <= e.err_total
        rows = np.array(fss.blind_test(by_g, theory, range(20)))
        dev = np.abs(rows[:, 0] - THEORY_ETA[theory])
        assert (dev <= rows[:, 1]).sum() >= 10 and (dev <= 2 * rows[:, 1]).sum() >= 17


def test_budget_adds_in_quadrature_and_the_tables_match(committed):
    e = fss.estimate(committed)
    assert e.err_syst == pytest.approx(np.sqrt(sum(v**2 for v in e.budget.values())), rel=1e-12)
    assert e.err_total == pytest.approx(np.hypot(e.err_stat, e.err_syst), rel=1e-12)
    # the k_max term is, by its definition, half the difference of two independent fits
    alt = fss.fit_scan(committed[G0], G0, fss.VARIANTS["k_max"][0])[0]
    assert e.budget["k_max"] == pytest.approx(abs(alt.eta - e.eta) / 2, rel=1e-12)

    with open(os.path.join(TABLES, "eta_estimate.csv"), newline="") as fh:
        row = next(csv.DictReader(fh))
    assert float(row["eta"]) == pytest.approx(e.eta, abs=1e-9) and float(row["err_total"]) == pytest.approx(
        e.err_total, abs=1e-9)


def test_line_fit_is_exact_on_a_power_law_ratio():
    n = 64
    k = np.arange(1, n + 1, dtype=float)
    s = {n: {"SCSA": 2.0 * k ** (4 - ETA_SCSA), "gamma": 0.7 * k ** (4 - 0.77), "rel_err": np.full(n, 0.03)}}
    v, e, chi2, dof = fss.line_eta(s, n, 3, 32)
    assert abs(v - 0.77) < 1e-12 and chi2 < 1e-20 and dof == 28


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    assert fss.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scaling_shells.csv" in err


def test_statistical_error_is_the_scatter_over_noise():
    """The fit covariance's error of η equals the scatter of η over independent noise draws (40 seeds:
    the sample standard deviation is uncertain by 1/√78 ≈ 11 %, the tolerance is ±30 %)."""
    eta, omega = 0.8, 1.0
    base = {}
    for n in (16, 32, 64):
        k = np.arange(1, n + 1, dtype=float)
        base[n] = {"model": k ** (4 - eta) * (1 + 0.3 * k**-omega - 0.4 * (k / n) ** 2), "rel_err": np.full(n, 0.03)}
    got = []
    for seed in range(40):
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        sizes = {n: {"gamma": s["model"] * np.exp(s["rel_err"] * rng.standard_normal(n)), "rel_err": s["rel_err"]}
                 for n, s in base.items()}
        f = fss.fit_fss(sizes, 0.0, omega)
        got.append((f.eta, f.err))
    got = np.array(got)
    assert 0.7 < got[:, 0].std(ddof=1) / got[:, 1].mean() < 1.3
    assert abs(got[:, 0].mean() - eta) < 3 * got[:, 1].mean() / np.sqrt(40)
