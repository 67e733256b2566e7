"""The scaling study (validation.report.scaling): its --quick variant end to end, and its numbers
against independent paths.

The study's Γ_stat equals a direct ``validation.sample`` call with the same parameters (bit for
bit); the theories' local exponent equals a direct finite difference of the solver's own shell
values; the estimators are exact on power laws (the linear model's exponent 4, a synthetic η);
the jackknife reproduces the standard error of a mean; accuracy.csv has exactly the columns its
reader consumes and its ratios are the CSV's Γ_stat over the theory; a rerun runs nothing; an
unfinished run is marked missing; bad input is one line and exit status 2.
"""
from __future__ import annotations

import csv
import math
import os

import numpy as np
import pytest

import sce
from validation import sample
from validation.cli import main as cli_main
from validation.report import cache as RR
from validation.report import scaling as S


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("scaling"))
    rc = cli_main(["report", "--scaling", "--quick", "--out", out, "--workers", "1", "--no-progress"])
    assert rc == 0
    runs = S.study_plan(S.QUICK_G, S.QUICK_NMAX, quick=True)
    return out, runs, S.load_points(runs, os.path.join(out, "cache"))


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_quick_study_writes_its_files(study):
    out, runs, points = study
    for f in ("scaling.md", "scaling_error.png", "scaling_exponent.png", "scaling_ratio.png", "scaling_runs.csv",
              "scaling_shells.csv", "scaling_eta.csv", "accuracy.csv"):
        assert os.path.getsize(os.path.join(out, f)) > 0, f
    assert all(p.done for p in points) and len(points) == len(S.QUICK_G) * len(S.QUICK_NMAX)
    text = open(os.path.join(out, "scaling.md")).read()
    assert "missing" not in text.lower()
    h = S.headline(points)
    assert (h.g, h.nmax) == (min(S.QUICK_G), max(S.QUICK_NMAX))
    v, e = h.eta("SCSA")
    syst = (np.ptp([v, h.eta("raw")[0], h.eta("SCE")[0]])) / 2
    assert f"**η = {v:.3f} ± {e:.3f} (stat.) ± {syst:.3f} (syst.)**" in text
    for name, *_ in S.PUBLISHED_ETA:
        assert name in text


def test_gamma_static_is_a_direct_sample_call(study):
    out, runs, points = study
    p = next(p for p in points if p.nmax == 6 and p.g == min(S.QUICK_G))
    q = p.run.p
    direct = sample(p.g, p.nmax, chains=q["chains"], trajectories=q["trajectories"], burn_in=q["burn_in"],
                    seed=q["seed"], mass="scsa")
    np.testing.assert_array_equal(p.res.shell_gamma_static, direct.shell.gamma_static)
    np.testing.assert_array_equal(p.res.shell_gamma_static_err, direct.shell.gamma_static_err)
    np.testing.assert_array_equal(p.res.tau_int, direct.tau_int)
    # the chains' shell variances average to the sampler's shell variance
    np.testing.assert_allclose(p.res.chain_shell_variance.mean(0), direct.shell.variance, rtol=1e-13)


def test_theory_exponent_is_a_direct_finite_difference(study):
    out, runs, points = study
    rows = _csv(os.path.join(out, "scaling_shells.csv"))
    for p in points:
        shell = np.asarray(sce.solve_lattice(p.g, p.nmax, "box").shell, float)
        direct = [(math.log(shell[n]) - math.log(shell[n - 2])) / (math.log(n + 1) - math.log(n - 1))
                  for n in range(2, p.nmax)]
        np.testing.assert_allclose(S.local_exponent(p.theory["SCE"]), direct, rtol=1e-10)
        got = [float(r["x_SCE"]) for r in rows if float(r["g"]) == p.g and int(r["nmax"]) == p.nmax
               and r["x_SCE"] != ""]
        np.testing.assert_allclose(got, direct, rtol=1e-10)


def test_local_exponent_of_the_linear_model_is_four():
    n = np.arange(1, 41, dtype=float)
    np.testing.assert_allclose(S.local_exponent(0.3 * n**4), 4.0, rtol=0, atol=1e-12)
    # the SCE at large g tends to the linear model g|n|^4: its shell exponents equal those of the
    # linear model's shell harmonic means (a direct sum over the box's modes), which scatter about 4
    # by the uneven mode content of the shells round|n| = k
    nmax, g = 8, 1e6
    ks = np.arange(-nmax, nmax + 1)
    r = np.hypot(*np.meshgrid(ks, ks))
    lin = np.array([1.0 / np.mean(1.0 / (g * r[np.rint(r) == k] ** 4)) for k in range(1, nmax + 1)])
    x_lin = S.local_exponent(lin)
    x_sce = S.local_exponent(np.asarray(sce.solve_lattice(g, nmax, "box").shell, float))
    np.testing.assert_allclose(x_sce, x_lin, atol=1e-4)
    assert np.all(np.abs(x_lin - 4.0) < 0.45)


def test_jackknife_of_the_mean_is_its_standard_error():
    rng = np.random.default_rng(3)
    V = rng.exponential(size=(7, 5))
    est, err = S.jackknife(V, lambda G: 1.0 / (2.0 * G))  # fn(Γ) = the mean variance
    np.testing.assert_allclose(est, V.mean(0), rtol=1e-14)
    np.testing.assert_allclose(err, V.std(0, ddof=1) / np.sqrt(7), rtol=1e-12)


@pytest.mark.parametrize("ref", ["raw", "SCSA"])
def test_eta_estimate_is_exact_on_a_power_law(ref):
    nmax, eta = 32, 0.8
    n = np.arange(1, nmax + 1, dtype=float)
    gamma = 1.7 * n ** (4 - eta)
    V = np.tile(1.0 / (2.0 * gamma), (5, 1)) * (1.0 + 1e-3 * np.arange(5)[:, None])  # chains differ by a factor
    reference, eta_ref = (n**4, 0.0) if ref == "raw" else (0.2 * n ** (4 - S.ETA_SCSA), S.ETA_SCSA)
    v, e = S.eta_estimate(V, 0.01 * gamma, reference, eta_ref, *S.fit_range(nmax))
    assert abs(v - eta) < 1e-12 and e < 1e-12


def test_accuracy_csv_is_sim_over_theory(study):
    out, runs, points = study
    with open(os.path.join(out, "accuracy.csv"), newline="") as fh:
        assert next(csv.reader(fh)) == ["g", "nmax", "n", "theory", "ratio", "ratio_err"]
    acc = _csv(os.path.join(out, "accuracy.csv"))
    shells = _csv(os.path.join(out, "scaling_shells.csv"))
    assert len(acc) == 2 * len(shells) == 2 * len(S.QUICK_G) * sum(S.QUICK_NMAX)
    by = {(r["g"], r["nmax"], r["n"]): r for r in shells}
    for a in acc:
        s = by[(a["g"], a["nmax"], a["n"])]
        G, E, T = float(s["gamma_stat"]), float(s["gamma_stat_err"]), float(s[f"gamma_{a['theory']}"])
        assert float(a["ratio"]) == pytest.approx(G / T, rel=1e-12)
        assert float(a["ratio_err"]) == pytest.approx(E / T, rel=1e-12)


def test_tau_table_and_shell1_errors(study):
    out, runs, points = study
    rows = _csv(os.path.join(out, "scaling_runs.csv"))
    assert len(rows) == len(points)
    for r, p in zip(rows, points):
        assert float(r["tau1"]) == pytest.approx(p.res.tau_int[0], abs=1e-3)
        G = p.res.shell_gamma_static[0]
        assert float(r["rel_err1"]) == pytest.approx(p.res.shell_gamma_static_err[0] / G, abs=1e-4)
        v, e = p.shell1_error("SCE")
        assert v == pytest.approx(p.theory["SCE"][0] / G - 1.0, rel=1e-14)


@pytest.mark.slow
def test_rerun_is_cached_and_a_missing_run_is_marked(study, tmp_path):
    out, runs, points = study
    stamp = {f: os.path.getmtime(os.path.join(out, "cache", f)) for f in os.listdir(os.path.join(out, "cache"))}
    S.build_scaling(out, S.QUICK_G, S.QUICK_NMAX, quick=True, workers=1, progress=False)
    assert stamp == {f: os.path.getmtime(os.path.join(out, "cache", f)) for f in os.listdir(os.path.join(out, "cache"))}
    extra = S.study_plan(S.QUICK_G, (10,), quick=True)
    S.write_report(out, runs + extra, S.QUICK_G, S.QUICK_NMAX + (10,), [], 0.0, True)
    text = open(os.path.join(out, "scaling.md")).read()
    assert "Missing" in text and "n_max = 10" in text
    assert sum(r["status"] == "missing" for r in _csv(os.path.join(out, "scaling_runs.csv"))) == len(extra)


@pytest.mark.parametrize("args, words", [(["--nmax", "2"], "--nmax >= 4"), (["--workers", "0"], "--workers")])
def test_bad_input_is_one_line(args, words, tmp_path, capsys):
    assert cli_main(["report", "--scaling", "--out", str(tmp_path)] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_dry_run_lists_the_plan(tmp_path, capsys):
    assert cli_main(["report", "--scaling", "--dry-run", "--out", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(S.FULL_G) * len(S.FULL_NMAX)
    assert all(RR.run_key(r) in line for r, line in zip(S.study_plan(S.FULL_G, S.FULL_NMAX), lines))


def test_a_failed_run_is_recorded_and_the_others_still_run(tmp_path, monkeypatch):
    real = RR.execute

    def execute(runs, *a, **k):
        if runs[0].nmax == 4:
            raise RuntimeError("solver missed its tolerance")
        return real(runs, *a, **k)

    monkeypatch.setattr(RR, "execute", execute)
    points = S.build_scaling(str(tmp_path), (0.01,), (4, 5), quick=True, workers=1, progress=False)
    assert [(p.nmax, p.done) for p in points] == [(4, False), (5, True)]
    assert points[0].failed == "RuntimeError: solver missed its tolerance"
    text = open(tmp_path / "scaling.md").read()
    assert "g = 0.01, n_max = 4 (failed: RuntimeError: solver missed its tolerance)" in text
    assert [r["status"] for r in _csv(tmp_path / "scaling_runs.csv")] == ["failed", "done"]
    # a rerun does not retry a recorded failure
    monkeypatch.setattr(RR, "execute", lambda *a, **k: pytest.fail("reran a run"))
    S.build_scaling(str(tmp_path), (0.01,), (4, 5), quick=True, workers=1, progress=False)
