"""The validation report: its numbers, its exact sampler, its cache and executors.

The fit, interpolation, preference and averaging helpers of validation.report.analysis against
independent computations, the HMC sampler against the exact linear stationary state and against
a finite-difference gradient, resume
identity, a tiny end-to-end report whose files and numbers are checked (theory columns against
an independent solve, sim/theory ratios against the CSV, the words against the table, HMC
statics against the Langevin statics within their errors, the exact initial-slope identity),
a cached rerun that runs no simulation and reproduces every number, a dask LocalCluster giving
the same numbers as the process pool, the CLI's bad-input handling, and the --quick report
itself, end to end in a subprocess.
"""
from __future__ import annotations

import csv
import importlib
import math
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from pathlib import Path

from validation import report as REP
from validation.report import analysis as AN
from validation.engine import sampler as H
from validation.report import cache as RR
from validation.engine.runner import InlineExecutor
from validation.engine.lattice import CompactLattice as Lattice
from validation.bridge import harmonic_means, sce_lines

ROOT = str(Path(__file__).resolve().parents[3])
PNG = b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------------------------------
def test_weighted_fit_recovers_exact_and_matches_analysis():
    from sce.analysis import fit_cubic_quartic

    n = np.arange(1, 21, dtype=float)
    C, A = 1.3, -0.02
    y = C * n**3 + A * n**4
    f = AN.weighted_fit(n, y, 0.01 * y)
    assert abs(f.C - C) < 1e-10 and abs(f.A - A) < 1e-12 and f.chi2_dof < 1e-16
    # with noise and relative weights: the same estimator as sce.analysis
    rng = np.random.default_rng(3)
    yn = y * (1 + 0.03 * rng.standard_normal(n.size))
    f = AN.weighted_fit(n, yn, None)
    ref = fit_cubic_quartic(n, yn)
    assert abs(f.C - ref.C) < 1e-10 * abs(ref.C) and abs(f.A - ref.A) < 1e-10 * abs(ref.C)
    assert math.isnan(f.C_err) and math.isnan(f.A_err)  # no data errors, no propagated errors
    # χ²/dof of relative least squares against a direct sum
    assert abs(f.chi2_dof - np.sum(((f.C * n**3 + f.A * n**4 - yn) / yn) ** 2) / 18) < 1e-12 * f.chi2_dof
    # propagated errors: against the spread over many noisy refits (statistical, 20% tolerance
    # on a standard deviation estimated from 400 fits: its own s.e. is ~3.5%)
    s = 0.02 * y
    fits = [AN.weighted_fit(n, y + s * rng.standard_normal(n.size), s) for _ in range(400)]
    assert abs(np.std([f.C for f in fits]) / fits[0].C_err - 1) < 0.2
    assert abs(np.std([f.A for f in fits]) / fits[0].A_err - 1) < 0.2


def test_weighted_fit_drops_unusable_points():
    n = np.arange(1, 9, dtype=float)
    y = 0.7 * n**3 + 0.1 * n**4
    bad = y.copy()
    bad[[2, 5]] = [np.nan, -1.0]  # a missing and a non-positive Γ are left out of the fit
    sig = 0.01 * y
    f, ref = AN.weighted_fit(n, bad, sig), AN.weighted_fit(np.delete(n, [2, 5]), np.delete(y, [2, 5]),
                                                            np.delete(sig, [2, 5]))
    assert (f.C, f.A, f.C_err, f.A_err) == (ref.C, ref.A, ref.C_err, ref.A_err)
    # a non-finite σ among the kept points: relative least squares instead
    sig[0] = np.nan
    assert math.isnan(AN.weighted_fit(n, y, sig).C_err)
    assert all(math.isnan(x) for x in vars(AN.weighted_fit(n[:1], y[:1], sig[:1])).values())


def test_interp_columns_is_np_interp_per_column(rng):
    t = np.cumsum(rng.uniform(0.1, 1.0, 12))
    C = rng.standard_normal((12, 7))
    t0 = np.array([t[0], t[3], 0.5 * (t[4] + t[5]), t[-1], t[0] - 1, t[-1] + 1, np.nan])
    got = AN.interp_columns(t, C, t0)
    for k in range(4):
        assert got[k] == np.interp(t0[k], t, C[:, k])  # bit for bit
    assert np.all(np.isnan(got[4:]))


def test_exponential_fit_exact_and_against_polyfit(rng):
    t = np.concatenate([np.arange(16) * 0.05, 0.8 + np.arange(1, 9) * 0.1])  # uneven, like multiple-tau lags
    G, a = np.array([1.5, 4.0]), np.array([-0.1, 0.2])
    C = np.exp(a - G * t[:, None])
    fa, fG = AN.exponential_fit(t, C, G, (0.0, 2.0))
    assert np.allclose(fG, G, rtol=1e-12) and np.allclose(fa, a, atol=1e-12)
    # noisy: the same line as an independent weighted polyfit of ln C over the window
    Cn = C * np.exp(0.02 * rng.standard_normal(C.shape))
    fa, fG = AN.exponential_fit(t, Cn, G, (0.0, 2.0))
    sp = np.gradient(t)  # half the distance to the two neighbours; the first lag half, the last full spacing
    sp[0] *= 0.5
    for k in range(2):
        m = t <= 2.0 / G[k]
        slope, icpt = np.polyfit(t[m], np.log(Cn[m, k]), 1, w=np.sqrt(sp[m]))
        assert abs(fG[k] + slope) < 1e-10 * G[k] and abs(fa[k] - icpt) < 1e-10


def test_weighted_mean_exact():
    m = AN.weighted_mean(np.array([1.0, 4.0, np.nan, 7.0]), np.array([1.0, 2.0, 1.0, np.inf]))
    assert abs(m.value - (1 + 4 / 4) / (1 + 1 / 4)) < 1e-15 and abs(m.err - (1 + 1 / 4) ** -0.5) < 1e-15
    assert all(math.isnan(x) for x in (AN.weighted_mean(np.array([np.nan]), np.array([1.0])).value,
                                       AN.weighted_mean(np.array([1.0]), np.array([np.nan])).err))


def _pair(ra, ea, rb, eb):
    """A GResult stand-in with SCE and SCSA static ratios (ra ± ea, rb ± eb) per shell."""
    from types import SimpleNamespace

    th = {nm: AN.TheoryComparison(nm, None, None, None, None, AN.Estimate(np.array(r, float), np.array(e, float)),
                                  None) for nm, r, e in (("SCE", ra, ea), ("SCSA", rb, eb))}
    return SimpleNamespace(theories=th)


def test_favour_counts():
    # shell 1: SCE closer by far; 2: SCSA closer by far; 3: the predictions differ by < 2σ;
    # 4: SCSA is unknown; 5: the SCE error unknown (0 is used), SCSA closer
    gr = _pair([1.0, 0.5, 1.01, 1.0, 0.9], [0.01, 0.01, 0.01, 0.01, np.nan],
               [0.5, 1.0, 1.0, np.nan, 1.0], [0.01, 0.01, 0.01, 0.01, 0.01])
    p = AN.favour(gr, "s")
    assert p.counts == {"SCE": 1, "SCSA": 2, "neither": 1}
    assert list(p.second_wins) == [1, 4]
    one = _pair([1.0], [0.1], [1.0], [0.1])
    del one.theories["SCSA"]
    assert AN.favour(one, "s") is None


def test_harmonic_means_against_direct_loop():
    nmax, g = 5, 0.7
    lat = Lattice(nmax)
    rng = np.random.default_rng(1)
    # any positive per-mode Γ with the lattice's Hermitian symmetry Γ_n = Γ_-n
    full = {}
    for nx in range(-nmax, nmax + 1):
        for ny in range(-nmax, nmax + 1):
            if (nx, ny) != (0, 0) and (-nx, -ny) not in full:
                full[(nx, ny)] = g * (nx * nx + ny * ny) ** 2 + rng.uniform(0.5, 2.0)
    for (nx, ny), v in list(full.items()):
        full[(-nx, -ny)] = v
    arr = np.full((2 * nmax + 1,) * 2, np.nan)
    for (nx, ny), v in full.items():
        arr[nx + nmax, ny + nmax] = v
    comp = Lattice(nmax).from_full_plane(arr)
    assert comp[1, 0] == full[(1, 0)] and comp[-1, 3] == full[(-1, 3)] and comp[0, 0] == 0
    sh, cl = harmonic_means(comp, nmax)
    for k in range(1, nmax + 1):
        vals = [v for (nx, ny), v in full.items() if round(math.hypot(nx, ny)) == k]
        assert abs(sh[k - 1] - len(vals) / sum(1 / v for v in vals)) < 1e-12 * sh[k - 1]
    for j, n2 in enumerate(lat.classes):
        vals = [v for (nx, ny), v in full.items() if nx * nx + ny * ny == n2]
        assert abs(cl[j] - len(vals) / sum(1 / v for v in vals)) < 1e-12 * cl[j]


def test_sce_lines_match_solver_shells():
    from sce.lattice import solve_lattice

    th = sce_lines(0.3, 6)
    sol = solve_lattice(0.3, 6)
    assert np.allclose(th.shell_gamma, sol.shell, rtol=1e-12)  # independent shell averaging


# ------------------------------------------------------------------------------------------
def test_hmc_force_is_minus_gradient_of_energy(rng):
    """dE along a Hermitian direction δ equals -Σ w Re(conj(F) δ) (the force is −∂E/∂conj(ξ) with
    the rfft layout weights w, docs/numerics.md "rfft layout weights")."""
    lat, model, mass, v0 = H._setup(0.2, 4, "exact")
    from validation.engine.noise import gaussian_field

    q = gaussian_field(rng, lat, v0)[None]
    q[..., 0, 0] = 0
    d = gaussian_field(rng, lat, v0)[None]
    d[..., 0, 0] = 0
    h = 1e-5
    dE = (model.energy(q + h * d) - model.energy(q - h * d))[0] / (2 * h)
    F = H._force(model, lat, q)
    pred = -np.sum(lat.weight * (np.conj(F) * d).real)
    assert abs(dE - pred) < 1e-7 * max(1.0, abs(pred))


def test_hmc_linear_model_exact_variance():
    """Linear model: ⟨|ξ_n|²⟩ = 1/(2g|n|⁴) exactly; per class z-scores from 16 chains."""
    g, nmax = 1.0, 3
    spec = dict(g=g, nmax=nmax, dealias="exact", linear=True, seed=5, realizations=16,
                eps=0.3, nleap=5, burn_in=10)
    states = [H.run_chain(spec, H.init_chain(spec, r), 210) for r in range(16)]
    out = H.summarize_chains(spec, states)
    lat = Lattice(nmax)
    exact = g * lat.classes.astype(float) ** 2
    z = (out["class_gamma_static"] - exact) / out["class_gamma_static_err"]
    assert np.all(np.abs(z) < 4.5), z
    assert np.mean(z**2) < 2.5
    assert 0.5 < out["acceptance"] <= 1.0


def test_hmc_resume_is_identical(tmp_path):
    run = RR.hmc_run(0.5, 3, trajectories=60, burn_in=5, realizations=3, seed=9, eps=0.25, nleap=4)
    key = RR.run_key(run)
    ex = InlineExecutor()
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    for dd in (a, b):
        os.makedirs(dd)
    board = RR.ProgressBoard([run], [key], enabled=False)
    assert RR._drive_hmc(run, key, a, ex, board, segment=20, stop_after=2) is None
    assert os.path.isdir(os.path.join(a, key + ".ckpt"))
    RR._drive_hmc(run, key, a, ex, board, segment=20)
    RR._drive_hmc(run, key, b, ex, RR.ProgressBoard([run], [key], enabled=False), segment=20)
    ra, rb = RR.load_result(os.path.join(a, key + ".npz")), RR.load_result(os.path.join(b, key + ".npz"))
    for f in ("shell_gamma_static", "class_gamma_static", "mode_variance", "acceptance"):
        assert np.array_equal(getattr(ra, f), getattr(rb, f))


# ------------------------------------------------------------------------------------------
PM = re.compile(r"(-?[0-9.]+(?:e-?\d+)?) ± ([0-9.]+(?:e-?\d+)?)")


def _table_rows(md, header_start):
    lines = md.splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith(header_start))
    rows = []
    for ln in lines[i + 2:]:
        if not ln.startswith("|"):
            break
        rows.append([c.strip() for c in ln.strip("|").split("|")])
    return rows


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


TINY_G = (0.5, 5.0)  # g = 5 runs the equilibrium path (§ 4b, the control variate), g = 0.5 the plain one


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("report"))
    REP.build_report(out, TINY_G, 4, tiny=True, workers=2, progress=False, argv=["--tiny"])
    return out


def test_tiny_report_files(tiny_report):
    names = ["report.md", "table_statics.csv", "table_dynamics.csv", "runs.csv"] + [
        f"fig{i}_{s}.png" for i, s in enumerate(
            ["static", "correlation", "gamma_dyn", "quasilinearity", "fit_parameters", "accuracy"], 1)]
    for nm in names:
        assert os.path.getsize(os.path.join(tiny_report, nm)) > 100, nm
    for nm in names[4:]:
        with open(os.path.join(tiny_report, nm), "rb") as fh:
            assert fh.read(8) == PNG
        assert os.path.getsize(os.path.join(tiny_report, nm)) < 400_000
    md = open(os.path.join(tiny_report, "report.md")).read()
    for sec in ["## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6.", "## 7.", "## 8."]:
        assert sec in md
    for nm in names[4:]:
        assert f"]({nm})" in md


def test_tiny_report_statics_numbers(tiny_report):
    from sce.lattice import solve_lattice

    md = open(os.path.join(tiny_report, "report.md")).read()
    rows = _csv(os.path.join(tiny_report, "table_statics.csv"))
    assert len(rows) == len(TINY_G) * 4
    for g in TINY_G:
        sol = solve_lattice(g, 4)  # independent: the solver's own shell averages
        rs = [r for r in rows if float(r["g"]) == g]
        gs = np.array([float(r["gamma_stat"]) for r in rs])
        ge = np.array([float(r["gamma_stat_err"]) for r in rs])
        gsce = np.array([float(r["gamma_SCE"]) for r in rs])
        ratio = np.array([float(r["ratio_SCE"]) for r in rs])
        assert np.all(np.isfinite(ge)) and np.all(ge > 0)
        assert np.allclose(gsce, sol.shell, rtol=1e-9)
        assert np.allclose(ratio, gs / gsce, rtol=1e-12)
        assert ge[0] / gs[0] < 0.05  # the report's bar: 5 % s.e. on Γ_stat at n = 1
    # the §6 markdown table parses and agrees with the CSV
    tab = _table_rows(md, "| g | shell n | Γ_stat (sim)")
    assert tab
    for r in tab:
        g, k = float(r[0]), int(r[1])
        m = PM.fullmatch(r[4])
        assert m, r
        val, err = float(m.group(1)), float(m.group(2))
        assert math.isfinite(err) and err > 0
        c = next(x for x in rows if float(x["g"]) == g and int(x["n"]) == k)
        dec = len(m.group(1).split(".")[1]) if "." in m.group(1) else 0
        assert abs(val - float(c["ratio_SCE"])) <= 0.5001 * 10.0**-dec  # printed rounding only
        assert abs(err - float(c["ratio_SCE_err"])) <= 0.5001 * 10.0**-dec
    # the words are generated from the numbers: the shell-1 sentence at g = 0.5
    r1 = next(x for x in rows if float(x["g"]) == 0.5 and int(x["n"]) == 1)
    rat, e = float(r1["ratio_SCE"]), float(r1["ratio_SCE_err"])
    m = re.search(r"\*\*g = 0\.5\*\*.*?the SCE (overestimates|underestimates|agrees)", md)
    assert m
    if m.group(1) != "agrees":
        m2 = re.search(r"\*\*g = 0\.5\*\*.*?the SCE \w+ Γ_stat at shell 1 by ([0-9.]+) ± ([0-9.]+) %", md)
        assert abs(float(m2.group(1)) - 100 * abs(1 / rat - 1)) < 0.06 * 100 * abs(1 / rat - 1) + 0.05
        assert (m.group(1) == "overestimates") == (rat < 1)
        assert abs(rat - 1) > 2 * e


def test_tiny_report_langevin_agrees_with_hmc_and_initial_slope(tiny_report):
    """Two samplers of one equilibrium: Langevin Γ_stat vs exact HMC at g = 0.5 (dt bias
    below the errors here), and the exact identity −Ċ(0⁺) = Γ_stat where Γ dt <= 0.05."""
    rows = [r for r in _csv(os.path.join(tiny_report, "table_statics.csv")) if float(r["g"]) == 0.5]
    a = np.array([float(r["gamma_stat"]) for r in rows])
    ae = np.array([float(r["gamma_stat_err"]) for r in rows])
    b = np.array([float(r["gamma_stat_langevin"]) for r in rows])
    be = np.array([float(r["gamma_stat_langevin_err"]) for r in rows])
    z = (a - b) / np.hypot(ae, be)
    assert np.all(np.abs(z) < 4), z
    dyn = [r for r in _csv(os.path.join(tiny_report, "table_dynamics.csv")) if float(r["g"]) == 0.5]
    dt = float(next(r for r in _csv(os.path.join(tiny_report, "runs.csv"))
                    if r["kind"] == "langevin" and float(r["g"]) == 0.5)["dt"])
    zs = []
    for r in dyn:
        gi, gie, gs = float(r["gamma_initial"]), float(r["gamma_initial_err"]), float(r["gamma_stat"])
        if gs * dt <= REP.QI_MAX_GDT and gie > 0:
            zs.append((gi - gs) / math.hypot(gie, float(r["gamma_stat_err"])))
    assert len(zs) >= 3
    assert np.all(np.abs(zs) < 4), zs


def test_tiny_report_runs_table(tiny_report):
    import sce

    rows = _csv(os.path.join(tiny_report, "runs.csv"))
    assert [r["kind"] for r in rows] == ["langevin", "hmc"] * len(TINY_G)
    for r in rows:
        assert r["version"] == sce.__version__ and float(r["wall_seconds"]) > 0
        assert int(r["realizations"]) == 4 and r["dealias"] == "exact"
    md = open(os.path.join(tiny_report, "report.md")).read()
    for r in rows:
        assert r["key"] in md


def test_runs_rows_of_every_kind():
    """A sampler run (validation.sample) is described by its own parameters (chains, tuned ε), not
    as a fixed-ε HMC run; the control variate of an equilibrium run is named in its role."""
    TB = importlib.import_module("validation.report.tables")
    RRm = importlib.import_module("validation.report.cache")
    runs = [RRm.sample_run(0.1, 8, trajectories=50, burn_in=10, chains=3, seed=1),
            RRm.hmc_run(0.1, 8, trajectories=50, burn_in=10, realizations=2, seed=1),
            RRm.langevin_run(0.5, 4, time=1.0, burn_in=0.0, realizations=2, seed=1,
                             equilibrium=dict(burn_in=5, seed=2, mass="scsa"), control=dict(K=1, rate=1.0))]
    got = {RRm.run_key(r): (None, dict(resolved=RRm.resolved(r), wall_seconds=1.0, version="v")) for r in runs}
    rows = [TB.runs_display(r) for r in TB.runs_rows(runs, got)]
    assert rows[0][4] == "HMC scsa mass, tuned" and rows[0][8] == 3 and rows[0][7] == "50 (+10 traj.)"
    assert rows[1][4] == "HMC L=8" and rows[1][8] == 2
    assert rows[2][1] == "dynamics, from equilibrium, control variate |n|² = 1"


def test_cached_rerun_runs_nothing_and_is_identical(tiny_report, monkeypatch):
    before = {nm: open(os.path.join(tiny_report, nm)).read()
              for nm in ("table_statics.csv", "table_dynamics.csv", "runs.csv", "report.md")}

    def boom(*a, **k):
        raise AssertionError("a cached report must not simulate")

    monkeypatch.setattr(RR, "_drive_langevin", boom)
    monkeypatch.setattr(RR, "_drive_hmc", boom)
    REP.build_report(tiny_report, TINY_G, 4, tiny=True, workers=1, progress=False, argv=["--tiny"])
    for nm, txt in before.items():
        new = open(os.path.join(tiny_report, nm)).read()
        if nm == "report.md":  # only the generation line (date, wall time) may differ
            txt, new = ("\n".join(x.splitlines()[3:]) for x in (txt, new))
        assert new == txt, nm


def test_report_build_writes_the_dynamics_block_that_headline_rewrites(tiny_report, tmp_path, monkeypatch):
    """With a dynamics map in DIR/dynamics/, a (cached) build's report.md carries the headline block, and
    it is the block `--headline` writes into the report built without it: one generator."""
    from validation.report import dynamics_headline as DH
    d = tmp_path / "rep"
    shutil.copytree(tiny_report, d)
    (d / "dynamics").mkdir()
    (d / "dynamics" / "dynamics_map.csv").write_text(
        "g,nmax,n2,ratio,ratio_err,beta,beta_err,realizations\n0.5,4,1,0.9,0.01,1,0.01,10\n0.5,4,4,0.8,0.01,1,0.01,10\n")
    plain = (d / "report.md").read_text()
    assert DH.BEGIN not in plain
    monkeypatch.setattr(RR, "_drive_langevin", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    monkeypatch.setattr(RR, "_drive_hmc", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran")))
    REP.build_report(str(d), TINY_G, 4, tiny=True, workers=1, progress=False, argv=["--tiny"])
    built = (d / "report.md").read_text()
    assert DH.BEGIN in built and "at g = 0.5 (0.900 ± 0.010)" in built
    (d / "plain.md").write_text(plain)
    assert DH.refresh(d / "plain.md", d)
    assert "\n".join((d / "plain.md").read_text().splitlines()[3:]) == "\n".join(built.splitlines()[3:])


@pytest.mark.slow
def test_dask_localcluster_same_numbers(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    runs = [RR.langevin_run(0.5, 3, time=0.3, burn_in=0.1, realizations=3, seed=4, max_lag=0.1),
            RR.hmc_run(0.5, 3, trajectories=30, burn_in=5, realizations=3, seed=5)]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2) as ex:
        a = RR.execute(runs, str(tmp_path / "pool"), ex, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl, distributed.Client(cl) as client:
        client.run(lambda p=ROOT: sys.path.insert(0, p))
        b = RR.execute(runs, str(tmp_path / "dask"), client.get_executor(), progress=False)
    import json

    skip = {"wall_seconds", "elapsed_seconds"}  # timings
    for k in a:
        ra, rb = vars(a[k][0]), vars(b[k][0])
        assert ra.keys() == rb.keys()
        for f in ra:
            if f in skip:
                continue
            x, y = ra[f], rb[f]
            if f == "summary_json":
                x, y = json.loads(x), json.loads(y)
                x.pop("wall_seconds"), y.pop("wall_seconds")
                assert x == y
            else:
                assert np.array_equal(np.asarray(x), np.asarray(y),
                                      equal_nan=np.asarray(x).dtype.kind in "fc"), f


@pytest.mark.parametrize("args", [["--g", "abc"], ["--g", "-1"], ["--nmax", "1"], ["--workers", "0"]])
def test_cli_bad_input(tmp_path, args):
    p = subprocess.run([sys.executable, "-m", "validation.report", "--out", str(tmp_path / "x"), *args],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "error" in p.stderr


@pytest.mark.slow
def test_quick_report(tmp_path):
    """The --quick report end to end: its files, and Γ_stat at n = 1 within the 5 % bar (the slow set:
    about 90 s; the default suite runs the --tiny report end to end, test_tiny_report_files)."""
    out = str(tmp_path / "q")
    p = subprocess.run([sys.executable, "-m", "validation.report", "--quick", "--out", out, "--no-progress"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    rows = _csv(os.path.join(out, "table_statics.csv"))
    assert {float(r["g"]) for r in rows} == set(REP.QUICK_G)
    for r in rows:
        if int(r["n"]) == 1:
            assert 0 < float(r["gamma_stat_err"]) < 0.05 * float(r["gamma_stat"])
    md = open(os.path.join(out, "report.md")).read()
    for g in REP.QUICK_G:
        assert f"**g = {g:g}**" in md


def test_scheduler_without_dask_is_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import now raises ImportError
    rc = REP.main(["--out", str(tmp_path / "x"), "--tiny", "--nmax", "3", "--g", "1",
                   "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "dask" in err


@pytest.mark.slow
def test_damaged_cache_entry_is_reported_and_recomputed(tiny_report, tmp_path, capsys):
    """A truncated cached run and a corrupted theory entry: each reported in one line, recomputed (never
    used), and the tables come out as before."""
    import shutil
    out = str(tmp_path / "again")
    shutil.copytree(tiny_report, out)
    cache = os.path.join(out, "cache")
    runs = sorted(f for f in os.listdir(cache) if f.endswith(".npz") and not f.startswith("theory_"))
    theory = sorted(f for f in os.listdir(cache) if f.startswith("theory_"))
    with open(os.path.join(cache, runs[0]), "r+b") as fh:
        fh.truncate(os.path.getsize(fh.name) // 2)
    with open(os.path.join(cache, theory[0]), "r+b") as fh:
        fh.seek(-20, os.SEEK_END)
        fh.write(b"\0" * 20)
    capsys.readouterr()
    REP.build_report(out, TINY_G, 4, tiny=True, workers=1, progress=False, argv=["--tiny"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if "damaged" in ln]
    assert len(err) == 2 and runs[0][:-4] in err[0] + err[1], err
    for nm in ("table_statics.csv", "table_dynamics.csv"):
        with open(os.path.join(tiny_report, nm)) as a, open(os.path.join(out, nm)) as b:
            assert a.read() == b.read(), nm


# ------------------------------------------------------------------------------------------
# the largest scale from exact equilibrium starts, and the paper's plain-grid method
def test_equilibrium_plan_rule():
    PL = importlib.import_module("validation.report.plan")

    runs = PL.plan((0.05, 0.5), 20)
    dyn = {r.g: r for r in runs if r.role == "dynamics"}
    assert "equilibrium" not in dyn[0.05].p and dyn[0.05].p["burn_in"] > 0
    p = dyn[0.5].p
    assert p["burn_in"] == 0.0 and p["realizations"] == PL.EQUILIBRIUM_REALIZATIONS
    assert p["time"] == pytest.approx(PL.EQUILIBRIUM_DURATION / PL.gamma_1(0.5, 20), rel=1e-15)
    assert dict(p["equilibrium"]) == dict(burn_in=PL.EQUILIBRIUM_BURN_IN, seed=2024 + 1000 + 2, mass="scsa")
    # Γ_1 is the SCE rate of the |n|² = 1 modes
    from sce.lattice import solve_lattice
    assert PL.gamma_1(0.5, 20) == pytest.approx(float(solve_lattice(0.5, 20).gamma(1, 0)), rel=1e-9)
    # the plain-grid runs: the paper's grid only, euler on the aliased grid at a fraction of the dynamics' dt
    runs = PL.plan((0.05, 0.1), 20)
    plain = [r for r in runs if r.role == "plain grid"]
    assert [r.g for r in plain] == [0.1] == list(PL.PLAIN_GRID_G)
    assert plain[0].p["integrator"] == "euler" and plain[0].p["dealias"] == "aliased"
    dyn01 = next(r for r in runs if r.role == "dynamics" and r.g == 0.1)
    assert plain[0].p["dt"] == dyn01.p["dt"] / PL.PLAIN_GRID_DT_DIVISOR
    assert not [r for r in PL.plan((0.05,), 8) if r.role == "plain grid"]
    # a smaller --equilibrium-from moves g = 0.05 to the equilibrium rule, with a stated cost
    r = next(r for r in PL.plan((0.05,), 20, equilibrium_g=0.01) if r.role == "dynamics")
    assert "equilibrium" in r.p
    assert PL.equilibrium_cost(0.05, 20) == pytest.approx(PL.projected_cost([r]), rel=1e-12)


def test_equilibrium_run_starts_from_the_samplers_states(tmp_path):
    """The run's initial states are the final states of an independent validation.sample call with
    the same parameters (one chain per realization), and nothing is burnt in."""
    import validation
    from validation.api import coarse_dt

    r = RR.langevin_run(0.5, 3, time=0.5, burn_in=0.0, realizations=3, seed=5, dt=coarse_dt(0.5, 3),
                        max_lag=0.25, equilibrium=dict(burn_in=20, seed=7, mass="scsa"))
    states = RR.equilibrium_states(r, InlineExecutor(), str(tmp_path / "st"))
    ref = validation.sample(0.5, 3, chains=3, trajectories=1, burn_in=20, seed=7, mass="scsa")
    assert np.array_equal(states["states"], ref.states)
    res, meta = RR.execute([r], str(tmp_path / "c"), InlineExecutor(), parallel=False, progress=False)[RR.run_key(r)]
    assert res.burn_in_steps == 0 and meta["resolved"]["equilibrium"]["seed"] == 7
    direct = validation.simulate(0.5, 3, time=0.5, realizations=3, seed=5, dt=coarse_dt(0.5, 3), max_lag=0.25,
                                 initial=states)
    assert np.array_equal(res.class_variance, direct.n2class.variance)
    # the equilibrium parameters are part of the key
    r2 = RR.langevin_run(0.5, 3, time=0.5, burn_in=0.0, realizations=3, seed=5, dt=coarse_dt(0.5, 3),
                         max_lag=0.25, equilibrium=dict(burn_in=20, seed=8, mass="scsa"))
    assert RR.run_key(r2) != RR.run_key(r)
    with pytest.raises(ValueError, match="burn-in"):
        RR.langevin_run(0.5, 3, time=0.5, burn_in=1.0, realizations=3, seed=5, equilibrium=dict(burn_in=20, seed=8,
                                                                                                 mass="scsa"))


def _ns(**kw):
    from types import SimpleNamespace
    return SimpleNamespace(**kw)


def test_largest_scale_ratio_and_departure_exact():
    """A C(t) that is exactly e^(−Γ' t): departure = e^(2(1 − Γ'/Γ)) − 1 at t = 2/Γ (Γ from HMC)."""
    t = np.linspace(0.0, 5.0, 5001)
    gp, gh = 0.8, 1.0
    L = _ns(classes=np.array([1, 2]), class_gamma_dynamic=np.array([0.8, 3.0]),
            class_gamma_dynamic_err=np.array([0.05, 0.1]), lags=t,
            class_C=np.stack([np.exp(-gp * t), np.exp(-3 * t)], 1), class_C_err=np.full((t.size, 2), 0.01),
            realizations=20, steps=1000, dt=0.01)
    H = _ns(classes=np.array([1, 2]), class_gamma_static=np.array([gh, 3.1]),
            class_gamma_static_err=np.array([0.02, 0.05]))
    ls = AN._largest(L, {"resolved": {"equilibrium": {}}}, H)
    assert ls.equilibrium and ls.realizations == 20 and ls.duration == pytest.approx(10.0)
    assert ls.ratio.value[0] == pytest.approx(0.8, rel=1e-15)
    assert ls.ratio.err[0] == pytest.approx(0.8 * math.hypot(0.05 / 0.8, 0.02), rel=1e-12)
    assert ls.departure.value[0] == pytest.approx(math.exp(2 * (1 - gp / gh)) - 1, rel=1e-6)
    C2 = math.exp(-2 * gp / gh)
    assert ls.departure.err[0] == pytest.approx(math.e**2 * math.hypot(0.01, 2 * C2 * 0.02), rel=1e-6)
    assert AN._largest(L, {}, None) is None


def test_plain_grid_deviation():
    P = _ns(dt=1e-3, shell_gamma_static=np.array([1.1, 4.0]), shell_gamma_static_err=np.array([0.1, 0.2]))
    H = _ns(shell_gamma_static=np.array([1.0, 5.0]), shell_gamma_static_err=np.array([0.01, 0.05]))
    pg = AN._plain(P, H)
    assert np.allclose(pg.deviation.value, [0.1, -0.2], rtol=1e-14)
    assert np.allclose(pg.deviation.err, [math.hypot(0.1, 1.1 * 0.01), math.hypot(0.2 / 5, 4 * 0.05 / 25)], rtol=1e-14)


def _cached_dynamics(report_dir, g):
    """The cached record of the dynamics run of g in a report directory."""
    import json
    from validation.engine.runner import read_checked
    from validation.report.cache import load_result
    cache = os.path.join(report_dir, "cache")
    for name in sorted(os.listdir(cache)):
        if name.endswith(".json"):
            meta = json.loads(read_checked(os.path.join(cache, name)))
            if meta.get("role") == "dynamics" and float(meta.get("g", -1)) == g:
                return load_result(os.path.join(cache, name[:-5] + ".npz"))
    raise AssertionError(f"no cached dynamics run of g = {g}")


def test_tiny_report_largest_scale_section(tiny_report):
    """g = 5 of the tiny report runs the equilibrium path: its § 4b row equals table_largest.csv,
    which equals Γ_dyn (Langevin) over Γ_stat (HMC) of table_dynamics / the HMC run."""
    md = open(os.path.join(tiny_report, "report.md")).read()
    assert "## 4b." in md
    rows = _csv(os.path.join(tiny_report, "table_largest.csv"))
    by_g = {float(r["g"]): r for r in rows}
    assert int(by_g[5.0]["equilibrium_start"]) == 1 and int(by_g[0.5]["equilibrium_start"]) == 0
    for g, r in by_g.items():
        d = next(x for x in _csv(os.path.join(tiny_report, "table_dynamics.csv"))
                 if float(x["g"]) == g and int(x["n2"]) == 1)
        if int(r["control_variate"]):  # the equilibrium run's control-variate estimate, from its cached record
            rec = _cached_dynamics(tiny_report, g)
            assert float(r["gamma_dyn"]) == float(rec.control_gamma_dynamic)
            assert float(r["gamma_dyn_plain"]) == float(rec.control_plain_gamma_dynamic)
            assert 0 <= float(r["variance_ratio"]) == float(rec.control_variance_ratio)
        else:
            assert float(r["gamma_dyn"]) == float(d["gamma_dyn"])
        assert float(r["ratio_dyn_stat"]) == pytest.approx(float(r["gamma_dyn"]) / float(r["gamma_stat_hmc"]), rel=1e-14)
    assert [int(by_g[g]["control_variate"]) for g in (0.5, 5.0)] == [0, 1]
    tab = _table_rows(md, "| g | start |")
    assert [float(x[0]) for x in tab] == [0.5, 5.0]
    for x in tab:
        m = PM.fullmatch(x[7])
        q = float(by_g[float(x[0])]["ratio_dyn_stat"])
        assert m and abs(float(m.group(1)) - q) <= 0.5001 * 10.0**-len(m.group(1).split(".")[1])
    # a g whose error exceeds the bar is called unresolved, with the realizations it needs: R (s.e./0.10)²
    # where it ran the equilibrium rule (its cost: that many realizations at the rule's cost per realization)
    PL = importlib.import_module("validation.report.plan")
    for x, g in ((x, float(x[0])) for x in tab):
        r = by_g[g]
        se = float(r["ratio_dyn_stat_err"])
        if se > 0.10:
            assert f"g = {g:g}: not resolved" in md
            if int(r["equilibrium_start"]):
                n = max(8, int(r["realizations"]) * (se / 0.10) ** 2)  # at least 8 for a reliable error
                cost = PL.equilibrium_cost(g, 4) * n / PL.EQUILIBRIUM_REALIZATIONS / 3600
                assert f"g = {g:g} (s.e. {se:.2g}) needs about {math.ceil(n)} equilibrium realizations, " \
                       f"{cost:.2g} core-hours" in md
