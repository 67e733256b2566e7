"""Tests of validation.verdict (the simulation decides between SCE and SCSA).

Fast tests check the machinery on a tiny run (n_max = 3): the Richardson arithmetic and its error
propagation (against hand values and a Monte Carlo), the like-for-like theory shells and fits
(against an independent route through the simulator's own shell weights), the seeding, and the
table/JSON/CLI structure.  The slow test runs the real verdict (n_max = 8, g = 0.05 and 0.5,
~15 min on 2 cores) and asserts what those data show.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import process_umask
from validation import simulate
from validation.bridge import lattice_theories as theory, theory_dynamic
from validation.richardson import richardson
from validation.engine.lattice import CompactLattice
from validation.verdict import (STATIC_HEADER, compare, markdown, run_verdict, verdict_from_dict,
                                _extrapolate, main)

TINY = dict(nmax=3, time=0.4, realizations=4, levels=3, seed=11)


@pytest.fixture(scope="module")
def tiny():
    return run_verdict([0.5], workers=1, **TINY)


# --------------------------------------------------------------------------- arithmetic
def test_richardson_by_hand():
    g0, e0 = richardson(10.0, 0.3, 9.0, 0.4)
    assert g0 == pytest.approx(8.0, abs=1e-14)
    assert e0 == pytest.approx(math.sqrt(4 * 0.16 + 0.09), rel=1e-14)


def test_extrapolation_exact_on_polynomials():
    # Gamma(dt) = G0 + a dt (+ b dt^2): the 2-point Richardson is exact for the linear law, and
    # the curvature estimate equals its residual -2 b h^2 exactly for the quadratic one.
    h, G0, a, b = 1e-3, np.array([5.0, 70.0]), np.array([-300.0, 4e3]), np.array([2e4, -1e6])
    dts = h * 2.0 ** np.arange(3)
    e = np.full((3, 2), 0.1)
    lin = _extrapolate(G0 + a * dts[:, None], e)
    np.testing.assert_allclose(lin["gamma0"], G0, rtol=1e-13)
    np.testing.assert_allclose(lin["curvature"], 0.0, atol=1e-10)
    quad = _extrapolate(G0 + a * dts[:, None] + b * dts[:, None] ** 2, e)
    np.testing.assert_allclose(quad["gamma0"] - G0, -2 * b * h**2, rtol=1e-10)
    np.testing.assert_allclose(quad["curvature"], -2 * b * h**2, rtol=1e-10)
    np.testing.assert_allclose(quad["bias_h"], (a * h + 3 * b * h**2), rtol=1e-10)


def test_error_propagation_monte_carlo(rng):
    # Independent Gaussian errors on the three levels: the stated err0 and curvature_err are the
    # standard deviations of the estimators (N = 40000 draws: s.d. known to 0.35%; allow 2%).
    N = 40000
    sig = np.array([0.3, 0.5, 1.1])
    vals = 7.0 + sig[:, None] * rng.standard_normal((3, N))
    ex = _extrapolate(vals, np.broadcast_to(sig[:, None], (3, N)))
    assert np.std(ex["gamma0"]) == pytest.approx(ex["err0"][0], rel=0.02)
    assert np.std(ex["curvature"]) == pytest.approx(ex["curvature_err"][0], rel=0.02)
    assert np.std(ex["bias_h"]) == pytest.approx(ex["bias_h_err"][0], rel=0.02)
    assert ex["err0"][0] == pytest.approx(math.sqrt(4 * 0.09 + 0.25), rel=1e-14)


def test_compare_by_hand():
    c = compare([100.0, 95.0, 90.0, np.nan], [1.0, 1.0, 4.0, 1.0], [100.5] * 4, [90.0] * 4)
    np.testing.assert_allclose(c["ratio_sce"][:3], [100 / 100.5, 95 / 100.5, 90 / 100.5])
    np.testing.assert_allclose(c["ratio_scsa_err"][:3], [1 / 90, 1 / 90, 4 / 90])
    np.testing.assert_allclose(c["z_sce"][:3], [-0.5, -5.5, -10.5 / 4])
    np.testing.assert_allclose(c["z_scsa"][:3], [10.0, 5.0, 0.0])
    # midpoint 95.25, SCSA below SCE: z_mid = (mid - sim)/sigma
    np.testing.assert_allclose(c["z_mid"][:3], [-4.75, 0.25, 5.25 / 4])
    assert list(c["closer"]) == ["SCE", "SCSA", "SCSA", ""]
    assert list(c["significant"]) == [True, False, False, False]


# --------------------------------------------------------------------------- theory side
@pytest.mark.parametrize("g", [0.05, 0.5])
def test_theory_shells_like_for_like(g):
    # The solvers' .shell (harmonic mean over round|n| = k) must equal the simulator's own
    # shell average applied to the per-mode Gamma: 1/(shell_matrix @ (1/Gamma_n)).
    nmax = 3
    th = theory(g, nmax)
    lat = CompactLattice(nmax)
    for key in ("sce", "scsa"):
        inv = np.where(np.isfinite(th[f"{key}_mode"]), 1.0 / th[f"{key}_mode"], 0.0).ravel()
        np.testing.assert_allclose(th[key], 1.0 / (lat.shell_matrix @ inv), rtol=1e-12)
    assert np.all(th["scsa"] < th["sce"])  # screening lowers Gamma


def test_theory_dynamic_fit_exact_for_single_exponentials():
    # At n_max = 3 every |n|^2 class is one D4 orbit (one Gamma): the like-for-like fit of the
    # theory's C(t) = exp(-Gamma t) must return Gamma itself; a shell (mixed Gammas) must lie
    # between the smallest and largest Gamma of its modes.
    nmax = 3
    th = theory(0.5, nmax)
    lat = CompactLattice(nmax)
    gm = th["sce_mode"]
    lags = np.r_[np.arange(16), np.arange(8, 16) * 2, np.arange(8, 16) * 4] * 1e-3
    cls = 1.0 / (lat.class_matrix @ np.where(np.isfinite(gm), 1 / gm, 0).ravel())
    fit = theory_dynamic(gm, lat.class_matrix, lags, cls, (0.0, 2.0))
    ok = np.isfinite(fit)
    assert ok.sum() >= 5
    np.testing.assert_allclose(fit[ok], cls[ok], rtol=1e-9)
    sh = theory_dynamic(gm, lat.shell_matrix, lags, th["sce"], (0.0, 2.0))
    for k in range(nmax):
        sel = (lat.shell_index == k + 1) & np.isfinite(gm)
        if np.isfinite(sh[k]):
            assert gm[sel].min() * (1 - 1e-12) <= sh[k] <= gm[sel].max() * (1 + 1e-12)


# --------------------------------------------------------------------------- a tiny run
def test_tiny_run_is_the_simulator_extrapolated(tiny):
    r = tiny.results[0]
    st = r.static
    assert st["gamma"].shape == (3, 3) and list(r.shells) == [1, 2, 3]
    # the finest level is exactly a simulate() call with the documented seed derivation
    seed = int(np.random.SeedSequence(TINY["seed"]).spawn(3)[0].generate_state(1, np.uint64)[0])
    assert r.runs[0]["seed"] == seed
    ref = simulate(0.5, 3, dt=r.runs[0]["dt"], time=TINY["time"], realizations=4, seed=seed)
    np.testing.assert_array_equal(st["gamma"][0], ref.shell.gamma_static)
    np.testing.assert_array_equal(st["err"][0], ref.shell.gamma_static_err)
    assert [x["dt"] for x in r.runs] == [r.runs[0]["dt"] * 2**j for j in range(3)]
    # Richardson and its errors by hand from the stored levels
    np.testing.assert_allclose(st["gamma0"], 2 * st["gamma"][0] - st["gamma"][1], rtol=1e-14)
    np.testing.assert_allclose(st["err0"], np.sqrt(4 * st["err"][0] ** 2 + st["err"][1] ** 2), rtol=1e-14)
    np.testing.assert_allclose(st["curvature"], (-2 * st["gamma"][0] + 3 * st["gamma"][1] - st["gamma"][2]) / 3,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st["z_scsa"], (st["gamma0"] - st["scsa"]) / st["err0"], rtol=1e-13)
    th = theory(0.5, 3)
    np.testing.assert_allclose(st["sce"], th["sce"], rtol=0)
    np.testing.assert_allclose(st["scsa"], th["scsa"], rtol=0)
    d = r.dynamic_shell
    ext = d["extrapolated"]
    np.testing.assert_allclose(d["sim"][ext], (2 * d["gamma"][0] - d["gamma"][1])[ext], rtol=1e-14)
    np.testing.assert_array_equal(d["sim"][~ext], d["gamma"][0][~ext])


def test_tiny_run_independent_of_workers(tiny):
    two = run_verdict([0.5], workers=2, **TINY)
    a, b = tiny.results[0], two.results[0]
    np.testing.assert_array_equal(a.static["gamma"], b.static["gamma"])
    np.testing.assert_array_equal(a.dynamic_class["gamma"], b.dynamic_class["gamma"])


def test_markdown_and_json_structure(tiny):
    md = markdown(tiny, classes=True)
    lines = md.splitlines()
    hdr = "| " + " | ".join(STATIC_HEADER) + " |"
    i = lines.index(hdr)
    rows = lines[i + 2:i + 2 + 3]
    assert [row.split("|")[1].strip() for row in rows] == ["1", "2", "3"]
    assert all(len(row.split("|")) == len(STATIC_HEADER) + 2 for row in rows)
    assert "fit of ln C over 0/Γ_stat <= t <= 2/Γ_stat" in md
    d = json.loads(json.dumps(tiny.to_dict()))
    s = d["results"][0]["static"]
    for key in ("gamma0", "err0", "sce", "scsa", "ratio_sce", "ratio_scsa", "z_sce", "z_scsa", "closer",
                "significant", "curvature"):
        assert len(s[key]) == 3, key
    assert len(d["results"][0]["dynamic_class"]["sim"]) == len(CompactLattice(3).classes)


def test_cli_bad_input_exit_2():
    for args in (["--g", "x"], ["--quick", "--g", "-1"], ["--quick", "--levels", "1"],
                 ["--quick", "--g", "0.1,0.2", "--time", "1,2,3"]):
        p = subprocess.run([sys.executable, "-m", "validation", "verdict", *args], capture_output=True, text=True)
        assert p.returncode == 2, args
        assert p.stderr.count("\n") == 1 and p.stderr.startswith("python -m validation verdict: error:"), p.stderr


def test_out_path_checked_before_any_work_then_written(tmp_path, capsys, monkeypatch):
    """--out: a path that cannot be written is refused before the verdict runs (exit 2, one line);
    a good one is written atomically and named on stderr."""
    import validation.verdict as V

    ran = []
    monkeypatch.setattr(V, "run_verdict", lambda *a, **k: ran.append(1) or (_ for _ in ()).throw(AssertionError))
    for bad in (tmp_path / "missing" / "v.json", tmp_path, tmp_path / "v.csv"):
        with pytest.raises(SystemExit) as e:
            main(["--quick", "--g", "0.5", "--out", str(bad)])
        assert e.value.code == 2 and not ran
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--out" in err, err
    monkeypatch.undo()
    out = tmp_path / "v"
    assert main(["--quick", "--g", "0.5", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    cap = capsys.readouterr()
    d = json.loads((tmp_path / "v.json").read_text())
    assert d["settings"]["nmax"] == 3 and d["results"][0]["g"] == 0.5
    assert markdown(verdict_from_dict(d)) == cap.out.rstrip("\n")  # the file holds the run that was printed
    assert cap.err.strip().splitlines()[-1] == f"python -m validation.verdict: wrote {out}.json"
    assert (tmp_path / "v.json").stat().st_mode & 0o777 == 0o666 & ~process_umask()


def test_cli_quick_json(capsys):
    assert main(["--quick", "--g", "0.5", "--workers", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["settings"]["nmax"] == 3 and d["results"][0]["g"] == 0.5


def test_from_dict_roundtrip(tiny):
    # re-tabling a saved run re-derives every quantity from the stored per-level data
    d = json.loads(json.dumps(tiny.to_dict()))
    v = verdict_from_dict(d)
    assert markdown(v, classes=True) == markdown(tiny, classes=True)


# --------------------------------------------------------------------------- the real verdict
def _a(x):
    return np.array([np.nan if v is None else v for v in x], float)


SH = slice(1, 8)  # shells 2..8 (index k - 1)


def assert_verdict(d):
    """The statements the real data make (REAL_SETTINGS, seed 20261213).  Each is a claim about Γ_0 = 2Γ(h) − Γ(2h) ± σ_0 (and
    the 3-point value) that a changed simulator or theory can break."""
    res = {r["g"]: r for r in d["results"]}
    assert set(res) == {0.05, 0.5} and all(r["nmax"] == 8 for r in res.values())
    for g, r in res.items():
        st = r["static"]
        G0, E0 = _a(st["gamma0"]), _a(st["err0"])
        zmid, zmid3 = _a(st["z_mid"]), _a(st["z_mid_quad"])
        # precision reached: sigma_0 / Gamma_0 <= 2 % on shells 2..8 (about 1.5 % at shell 2)
        assert np.all(E0[SH] / G0[SH] < 0.02), (g, E0 / G0)
        # the SCE is never the significantly closer theory on shells 2..8 (2-point or 3-point)
        assert np.all(zmid[SH] > -2) and np.all(zmid3[SH] > -2), (g, zmid, zmid3)
        # the SCSA is within 3 sigma + a theory tolerance of 2.5 % (g = 0.05) / 1 % (g = 0.5)
        tol = 0.025 if g == 0.05 else 0.01
        rs, rse = _a(st["ratio_scsa"]), _a(st["ratio_scsa_err"])
        assert np.all(np.abs(rs[SH] - 1) < 3 * rse[SH] + tol), (g, rs)

    s05 = res[0.05]["static"]
    # g = 0.05: the finest step alone is biased high by ~1 % at shells 5..8 (bias(h) > 3 sigma):
    # the dt extrapolation is needed
    b = _a(s05["bias_h"]) / _a(s05["bias_h_err"])
    assert np.all(b[4:8] > 3), b
    # SCSA significantly closer on every shell 2..8, by both extrapolations
    assert np.all(_a(s05["z_mid"])[SH] > 2) and np.all(_a(s05["z_mid_quad"])[SH] > 2)
    # the SCE overestimates Gamma_stat by more than 8 % on shells 2..8 (sim/SCE = 0.71..0.89)
    assert np.all(_a(s05["ratio_sce"])[SH] + 2 * _a(s05["ratio_sce_err"])[SH] < 0.92)
    # ... and the SCSA overestimates it too, by ~1.5-2 %, significantly on shells 5..8
    assert np.all(_a(s05["z_scsa"])[4:8] < -3)

    s5 = res[0.5]["static"]
    # g = 0.5: SCSA significantly closer on shells 2, 3, 4, 6 (both extrapolations); SCE
    # overestimates by 1.6-7 % on shells 2..4
    for k in (2, 3, 4, 6):
        assert _a(s5["z_mid"])[k - 1] > 2 and _a(s5["z_mid_quad"])[k - 1] > 2, k
    assert np.all(_a(s5["ratio_sce"])[1:4] + 2 * _a(s5["ratio_sce_err"])[1:4] < 0.99)
    # on shells 5..8 both theories are within 0.6 % (SCE) and 0.2 % (SCSA) of the simulation
    assert np.all(np.abs(_a(s5["ratio_sce"])[4:8] - 1) < 0.006 + 2 * _a(s5["ratio_sce_err"])[4:8])
    assert np.all(np.abs(_a(s5["ratio_scsa"])[4:8] - 1) < 0.002 + 2 * _a(s5["ratio_scsa_err"])[4:8])

    # dynamics (fit window 0 <= t <= 2/Gamma_stat): g = 0.05 is not quasi-linear -- Gamma_dyn is
    # 8-12 % below Gamma_stat on shells 2..8 -- so both theories overestimate Gamma_dyn; SCSA closer.
    d05 = res[0.05]["dynamic_shell"]
    assert np.all(_a(d05["dyn_over_stat"])[SH] < 0.95)
    assert np.all(_a(d05["z_mid"])[SH] > 2)
    assert np.all(_a(d05["ratio_scsa"])[SH] + 2 * _a(d05["ratio_scsa_err"])[SH] < 0.98)
    # g = 0.5: Gamma_dyn/Gamma_stat within 3 % of 1 on shells 2..6, SCSA significantly closer there
    d5 = res[0.5]["dynamic_shell"]
    assert np.all(np.abs(_a(d5["dyn_over_stat"])[1:6] - 1) < 0.03)
    assert np.all(_a(d5["z_mid"])[1:6] > 2)


@pytest.mark.slow
def test_real_verdict():
    v = run_verdict([0.05, 0.5], workers=2)
    assert_verdict(json.loads(json.dumps(v.to_dict())))


# --------------------------------------------------------------------------- CLI options
def test_cli_dt_out_from_json_classes(tmp_path, capsys, monkeypatch):
    """--dt h: the levels are h, 2h and level 0 is simulate() at dt = h with the documented seed;
    --out writes the --json document; --from-json re-tables it (markdown or JSON) without
    simulating; --classes adds the per-|n|² table, one row per class."""
    from validation.verdict import QUICK_SETTINGS
    h = 2.0**-10
    out = tmp_path / "v.json"
    assert main(["--quick", "--g", "0.5", "--workers", "1", "--dt", repr(h), "--out", str(out), "--json"]) == 0
    printed = capsys.readouterr().out
    d = json.loads(out.read_text())
    assert json.loads(printed) == d
    r = d["results"][0]
    assert [x["dt"] for x in r["runs"]] == [h, 2 * h]
    q = QUICK_SETTINGS
    seed = int(np.random.SeedSequence(q["seed"]).spawn(q["levels"])[0].generate_state(1, np.uint64)[0])
    ref = simulate(0.5, q["nmax"], dt=h, time=q["time"], realizations=q["realizations"], seed=seed)
    np.testing.assert_array_equal(r["static"]["gamma"][0], ref.shell.gamma_static)
    np.testing.assert_allclose(r["static"]["gamma0"],
                               2 * ref.shell.gamma_static - np.array(r["static"]["gamma"][1]), rtol=1e-14)

    import validation.verdict as vmod
    calls = []
    monkeypatch.setattr(vmod, "simulate", lambda *a, **k: calls.append(a))
    assert main(["--from-json", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert main(["--from-json", str(out)]) == 0
    md = capsys.readouterr().out
    assert main(["--from-json", str(out), "--classes"]) == 0
    md_classes = capsys.readouterr().out
    assert calls == []  # re-tabling runs no simulation
    assert again["results"][0]["static"]["gamma0"] == r["static"]["gamma0"]
    row1 = next(x for x in md.splitlines() if x.startswith("| 1 |"))
    assert f"{r['static']['gamma'][0][0]:.5g}" in row1.split("|")[3]
    ncls = len(CompactLattice(q["nmax"]).classes)
    assert "Dynamic Γ_dyn per class" not in md and "Dynamic Γ_dyn per class" in md_classes
    tbl = md_classes.split("Dynamic Γ_dyn per class")[1].splitlines()
    rows = [x for x in tbl if x.startswith("| ") and x.split("|")[1].strip().isdigit()]
    assert [int(x.split("|")[1]) for x in rows] == list(CompactLattice(q["nmax"]).classes) and len(rows) == ncls
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit) as e:
        main(["--from-json", str(bad)])
    assert e.value.code == 2 and capsys.readouterr().err.count("\n") == 1
