"""The dynamics map (validation.report.dynamics): its per-class estimator on exact exponentials and
on the exact linear model, the window/departure/shape columns against an independent computation
from a C(t) array, the controlled-class mapping, the verdict wording, and the command line."""
import math

import numpy as np
import pytest

from validation.multilevel import simulate_levels
from validation.report import dynamics as D
from validation.report import dynamics_plan as DP
from validation.report import main

LAGS = np.linspace(0.0, 6.0, 121)


def rows_from_C(C_levels, R=3):
    """Per-realization level rows (R, L, 1 + nl, K) whose every realization has C_levels[l] (nl, K)
    and unit class variance (so the jackknife error is zero)."""
    C_levels = np.asarray(C_levels, float)
    L, nl, K = C_levels.shape
    Z = np.concatenate([np.full((L, 1, K), 1.0), C_levels], axis=1)
    return np.broadcast_to(Z, (R,) + Z.shape).copy()


def test_extrapolation_of_a_linearly_biased_exponential_is_exact():
    # level l decays at Γ(1 + b h_l): every quantity linear in h extrapolates to the dt -> 0 value
    gam, b = np.array([1.0, 2.5]), 0.3
    h = np.array([0.2, 0.1])
    C = [np.exp(-np.outer(LAGS, gam * (1 + b * hl))) for hl in h]
    est = D.class_estimates(rows_from_C(C), LAGS, gam)
    np.testing.assert_allclose(est["gamma_dyn_2"]["value"], gam, rtol=1e-10)
    np.testing.assert_allclose(est["gamma_dyn_2"]["fine"], gam * (1 + b * h[-1]), rtol=1e-10)
    np.testing.assert_allclose(est["relvar"]["value"], 0.0, atol=1e-10)
    np.testing.assert_allclose(est["beta"]["value"], 1.0, atol=1e-10)
    # e^k C(k/Γ) − 1 = e^{−k b h} − 1 per level, whose extrapolation is linear-exact to O(h²)
    want = 2 * np.expm1(-b * h[-1] * np.array(D.DEPARTURE_K)) - np.expm1(-b * h[0] * np.array(D.DEPARTURE_K))
    for i, k in enumerate(D.DEPARTURE_K):
        np.testing.assert_allclose(est[f"departure_{k}"]["value"], want[i], rtol=1e-8)


def test_window_departure_and_shape_columns_against_an_independent_computation():
    gam = np.array([1.3])
    t = LAGS
    C = (0.6 * np.exp(-t) + 0.4 * np.exp(-3.0 * t))[:, None]
    est = D.class_estimates(rows_from_C([C, C]), t, gam)
    lnC = np.log(C[:, 0])
    sp = np.r_[0.5, np.ones(len(t) - 1)] * (t[1] - t[0])   # fit_gamma's uniform-in-t weights
    for w in D.WINDOWS:
        m = t <= w / gam[0] + 1e-12
        slope = np.polyfit(t[m], lnC[m], 1, w=np.sqrt(sp[m]))[0]
        assert est[f"gamma_dyn_{w:g}"]["value"][0] == pytest.approx(-slope, rel=1e-9)
    for k in D.DEPARTURE_K:
        want = math.exp(k) * math.exp(np.interp(k / gam[0], t, lnC)) - 1
        assert est[f"departure_{k}"]["value"][0] == pytest.approx(want, rel=1e-9)
    m = t <= 2.0 / gam[0] + 1e-12
    (a, b), *_ = np.linalg.lstsq(np.stack([t[m], t[m] ** 2], 1), -lnC[m], rcond=None)
    assert est["relvar"]["value"][0] == pytest.approx(-2 * b / a**2, rel=1e-9)
    # the two-rate mixture: relative variance of the rates at t = 0 is 0.24 · 4 / 1.8² = 0.296
    assert 0.1 < est["relvar"]["value"][0] < 0.3
    m = (t > 0) & m
    beta = np.polyfit(np.log(t[m]), np.log(-lnC[m]), 1)[0]
    assert est["beta"]["value"][0] == pytest.approx(beta, rel=1e-9)
    assert est["beta"]["value"][0] < 0.99   # a mixture is stretched


def test_linear_model_one_exponential_within_errors_and_extrapolated_statics():
    # linear model: C(t) = exp(−g|n|⁴ t) and Γ_stat = g|n|⁴ exactly; Euler's Γ_stat is biased by −λdt/2
    g, n, dt = 1.0, 2, 1.0 / 64
    m = simulate_levels(g, n, levels=2, dt=dt, integrator="euler", linear=True, realizations=16, seed=5, time=16.0)
    lam = g * m.labels.astype(float) ** 2
    est = D.class_estimates(m.rows["levels"], m.lags, lam, normalise=m.rows["normalise"])
    ok = lam * dt < 0.3   # classes whose window holds enough lags
    for nm, want in (("gamma_run", lam), ("gamma_dyn_2", lam)):
        d = est[nm]
        z = (d["value"][ok] - want[ok]) / np.hypot(d["stat"][ok], 1e-3 * want[ok])
        assert np.all(np.abs(z) < 4), (nm, z)
    for nm in ("departure_1", "departure_2", "relvar"):
        d = est[nm]
        z = d["value"][ok] / d["stat"][ok]
        assert np.all(np.abs(z) < 4.5), (nm, z)
    # the coarse level's Γ_stat at the fastest resolved class is biased well beyond its error
    j = np.flatnonzero(ok)[-1]
    coarse = est["gamma_run"]["levels"][0, j]
    assert abs(coarse / lam[j] - 1) > abs(est["gamma_run"]["value"][j] / lam[j] - 1)


def _linear_cell(realizations, seed, T, gamma_err_rel):
    """(cell, cached arrays as `dynamics_plan.run_cell` saves them, exact rates) of the linear Euler
    model at g = 1, n_max = 2, dt = 1/64 with the control variate of every class; Γ_stat exact."""
    g, n, dt = 1.0, 2, 1.0 / 64
    m = simulate_levels(g, n, levels=2, dt=dt, integrator="euler", linear=True, realizations=realizations,
                        seed=seed, time=T, control_class="all")
    lam = g * m.labels.astype(float) ** 2
    data = dict(Z=m.rows["levels"], Z_normalise=m.rows["normalise"], Zc=m.rows["control"],
                control_lags=m.rows["control_lags"], control_classes=np.array(m.control_classes()),
                lags=m.lags, labels=m.labels, hmc_gamma=lam, hmc_gamma_err=gamma_err_rel * lam)
    return DP.Cell(g, n, 2, dt, T, 0.75 * T, realizations, 10, seed, control_all=True), data, lam


def test_control_variate_of_every_class_in_a_cell_is_unbiased_against_the_plain_estimate():
    # linear Euler model: the companions (exact AR(1) at the continuous rate) differ from the field's
    # Euler AR(1) by O(dt), so the controlled estimate has a small, nonzero variance; each class's
    # controlled ratio agrees with the plain one, with the exact 1 after dt -> 0, and is more precise
    cell, data, lam = _linear_cell(16, 5, 16.0, 1e-9)
    dt = cell.dt
    ctl = D.analyse_cell(cell, data)
    only1 = dict(data, Zc=data["Zc"][..., :1], control_classes=np.array([1]),
                 control_lags=data["control_lags"][:, 0][np.isfinite(data["control_lags"][:, 0])])
    only1["Zc"] = only1["Zc"][:, :, :only1["control_lags"].size + 1]
    plain = D.analyse_cell(cell, only1)
    assert [r["controlled"] for r in ctl] == [1] * len(lam) and [r["controlled"] for r in plain[1:]] == [0] * (len(lam) - 1)
    assert ctl[0]["ratio"] == plain[0]["ratio"]   # |n|^2 = 1 is controlled in both
    ok = lam * dt < 0.3
    for c, p, good in zip(ctl[1:], plain[1:], ok[1:]):
        if not good:
            continue
        assert abs(c["ratio"] - 1) < 4 * c["ratio_err"], (c["n2"], c["ratio"], c["ratio_err"])
        assert abs(c["ratio"] - p["ratio"]) < 4 * math.hypot(c["ratio_stat"], p["ratio_stat"]), (c["n2"], c, p)
        assert c["ratio_stat"] < p["ratio_stat"], (c["n2"], c["ratio_stat"], p["ratio_stat"])


def test_controlled_estimates_replace_their_class():
    gam = np.array([1.0, 2.0, 4.0])
    plain = D.class_estimates(rows_from_C([np.exp(-np.outer(LAGS, 0.8 * gam))] * 2), LAGS, gam)
    ctl = D.class_estimates(rows_from_C([np.exp(-np.outer(LAGS, gam[1:2]))] * 2), LAGS, gam[1:2])
    out = D.combine(plain, np.array([1, 2, 4]), {2: ctl})
    np.testing.assert_allclose(out["gamma_dyn_2"]["value"], [0.8, 2.0, 3.2], rtol=1e-10)
    np.testing.assert_allclose(plain["gamma_dyn_2"]["value"], [0.8, 1.6, 3.2], rtol=1e-10)  # not modified


def _row(n2, ratio, err):
    return dict(n2=n2, n=math.sqrt(n2), ratio=ratio, ratio_err=err, nmax=8)


def test_verdict_wording_from_synthetic_numbers():
    quasi = [_row(k, 1.0 + 0.005 * (-1) ** k, 0.01) for k in (1, 2, 4, 5, 8)]
    v = D.verdict(quasi)
    assert v.startswith("quasi-linear within 1.5 %")
    dep = [_row(1, 0.99, 0.02), _row(2, 0.98, 0.02), _row(4, 0.85, 0.01), _row(5, 0.85, 0.01), _row(8, 0.85, 0.01)]
    v = D.verdict(dep)
    assert v.startswith("C(t) departs from one exponential by 15.0 ± 0.6 % at |n| >= 2 ")
    assert D.verdict([_row(1, 0.5, 0.4)]).startswith("not resolved")


@pytest.mark.parametrize("argv, words", [
    (["--windows", "1,12"], "--windows must lie in (0, 10]"),
    (["--levels", "-1"], "--levels must be an integer >= 2"),
])
def test_bad_options_one_line_exit_2(argv, words, capsys, tmp_path):
    assert main(["--dynamics", "--out", str(tmp_path), "--dry-run"] + argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_window_not_a_positive_number_is_refused_by_the_parser(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(["--dynamics", "--out", str(tmp_path), "--windows", "0"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "expected finite numbers > 0" in err and "Traceback" not in err


def test_dry_run_prints_the_plan_and_its_cost(capsys, tmp_path):
    assert main(["--dynamics", "--out", str(tmp_path), "--dry-run", "--g", "0.05,1", "--nmax", "4"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    cells = DP.plan((0.05, 1.0), [4])
    assert len(out) == len(cells) + 1 and all(line.startswith("cell g=") for line in out[:-1])
    # the cost model by hand: R (T/dt)(2^L − 1) realization-steps at 0.3 ms (the area floor at
    # n_max = 4) plus R (trajectories + burn-in) × 8 forces at 0.5 × 0.3 ms
    want = sum(c.realizations * (math.ceil(c.time / c.dt) * (2 ** c.levels - 1) * 0.3e-3
                                 + (c.trajectories + 100) * 8 * 0.15e-3) for c in cells)
    assert out[-1].startswith(f"projected: {want:.0f} core-s")
    assert not (tmp_path / "dynamics.md").exists()


# ----------------------------------------------------------------------------- the largest-scale cells
def _map_csv(path, errs, r0=10, drop=None):
    """A dynamics_map.csv with the |n|² = 1 errors `errs` {(g, n_max): e} (and a |n|² = 2 row each)."""
    lines = ["g,nmax,n2,ratio_err,realizations"]
    for (g, n), e in errs.items():
        if (g, n) != drop:
            lines += [f"{g},{n},1,{e},{r0}", f"{g},{n},2,9.9,{r0}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_largest_plan_sizes_the_realizations_from_the_map_errors(tmp_path):
    """R = ceil(1.25 R0 (e0/0.03)²) per cell from that cell's |n|² = 1 error (never below R0), the map's
    other parameters, seeds apart from the map's, cheapest first."""
    errs = {(g, n): 0.05 + 0.01 * i + 0.02 * j for i, g in enumerate(DP.LARGEST_G) for j, n in enumerate(DP.NMAX)}
    errs[(0.05, 8)] = 0.001  # already below the target: R0 realizations
    cells = DP.largest_plan(_map_csv(tmp_path / "m.csv", errs))
    assert len(cells) == 6 and [DP.cell_cost(c) for c in cells] == sorted(DP.cell_cost(c) for c in cells)
    base = {(c.g, c.nmax): c for c in DP.plan(DP.LARGEST_G, list(DP.NMAX))}
    for c in cells:
        e0 = errs[(c.g, c.nmax)]
        assert c.realizations == max(10, math.ceil(1.25 * 10 * e0 ** 2 / 0.03 ** 2))
        b = base[(c.g, c.nmax)]
        assert (c.dt, c.time, c.levels, c.max_lag, c.trajectories) == (b.dt, b.time, b.levels, b.max_lag, b.trajectories)
        assert c.seed == b.seed + 500
    assert next(c for c in cells if (c.g, c.nmax) == (0.05, 8)).realizations == 10


def test_refine_keeps_a_cell_at_its_target_and_otherwise_takes_the_cheapest_levels():
    # at or below the target: unchanged, whatever the parts
    assert DP.refine(213, 2, 0.03, 0.03, 0.02, 0.02) == (213, 2)
    # only the total known: all of it statistical, the levels kept
    assert DP.refine(10, 2, 0.06, 0.03) == (math.ceil(1.25 * 10 * 4), 2)
    # with the parts: brute force over L = L0 … L0 + 2 of R (2^L − 1), the extrapolation halved per level
    for r0, L0, s, x in ((213, 2, 0.029, 0.050), (174, 2, 0.032, 0.0405), (300, 3, 0.0213, 0.0214), (50, 2, 0.1, 0.001)):
        e0 = math.hypot(s, x)
        opts = []
        for L in range(L0, L0 + 3):
            xl = x * 0.5 ** (L - L0)
            if xl < 0.03:
                R = max(r0, math.ceil(1.25 * r0 * s * s / (0.03 ** 2 - xl ** 2)))
                opts.append((R * (2 ** L - 1), R, L))
        R, L = DP.refine(r0, L0, e0, 0.03, s, x)
        assert (R * (2 ** L - 1), R, L) == min(opts)
        # the plan it makes reaches the target by the same error model
        assert math.hypot(s * math.sqrt(1.25 * r0 / R), x * 0.5 ** (L - L0)) <= 0.03 + 1e-12
    # the extrapolation at the target even with two more levels: refused with the number
    with pytest.raises(ValueError, match="extrapolation error of 0.2 stays above"):
        DP.refine(10, 2, 0.3, 0.03, 0.1, 0.2)


def test_largest_plan_from_a_map_with_the_error_parts_and_its_fixed_point(tmp_path):
    """A map with ratio_stat, ratio_extrap and levels: each cell refined by `refine`; a map whose cells
    all meet the target plans exactly its own cells (R and levels), so the page regenerates from cache."""
    def write(path, parts):
        lines = ["g,nmax,n2,ratio_err,ratio_stat,ratio_extrap,levels,realizations"]
        for (g, n), (s, x, L, R) in parts.items():
            lines += [f"{g},{n},1,{math.hypot(s, x)},{s},{x},{L},{R}", f"{g},{n},2,9.9,9.9,0,{L},{R}"]
        path.write_text("\n".join(lines) + "\n")
        return path

    parts = {(g, n): (0.029, 0.05 - 0.01 * i, 2 + (n == 4), 100 + n) for i, g in enumerate(DP.LARGEST_G) for n in DP.NMAX}
    cells = DP.largest_plan(write(tmp_path / "a.csv", parts))
    for c in cells:
        s, x, L, R = parts[(c.g, c.nmax)]
        assert (c.realizations, c.levels) == DP.refine(R, L, math.hypot(s, x), 0.03, s, x)
    met = {k: (0.02, 0.01, L + 1, 3 * R) for k, (s, x, L, R) in parts.items()}
    again = DP.largest_plan(write(tmp_path / "b.csv", met))
    assert {(c.g, c.nmax): (c.levels, c.realizations) for c in again} == {k: (v[2], v[3]) for k, v in met.items()}


def test_the_total_error_splits_into_its_statistical_and_extrapolation_parts():
    """ratio_err² = ratio_stat² + ratio_extrap² in every row of a cell, ratio_extrap the |Q_0 − Q(h)|
    of the main window (here a known linear bias: Γ(1 + b h) at h, h/2)."""
    gam = np.array([1.0, 2.0])
    h, b = np.array([0.2, 0.1]), 0.3
    Z = rows_from_C([np.exp(-np.outer(LAGS, gam * (1 + b * hl))) for hl in h], R=4)
    Z = Z * (1 + 0.01 * np.arange(4))[:, None, None, None]   # a spread of the class variance: a nonzero jackknife
    cell = DP.Cell(0.1, 2, 2, 0.1, 6.0, 6.0, 4, 10, 1)
    data = dict(labels=np.array([1, 2]), hmc_gamma=gam, hmc_gamma_err=0.01 * gam, Z=Z, lags=LAGS,
                Zc=Z[..., :1], control_lags=LAGS)
    rows = D.analyse_cell(cell, data)
    for r in rows:
        assert r["ratio_err"] == pytest.approx(math.hypot(r["ratio_stat"], r["ratio_extrap"]), rel=1e-12)
        assert r["ratio_extrap"] == pytest.approx(b * h[-1], rel=1e-8)
        assert r["ratio_stat"] > 0


def test_largest_scale_command_line(tmp_path, capsys, monkeypatch):
    errs = {(g, n): 0.1 for g in DP.LARGEST_G for n in DP.NMAX}
    m = _map_csv(tmp_path / "m.csv", errs)
    assert main(["--dynamics", "--out", str(tmp_path / "o"), "--dry-run", "--largest-scale", str(m)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 7 and all(f"R={math.ceil(1.25 * 10 * 0.1 ** 2 / 0.03 ** 2)} " in line for line in out[:-1])
    # a map without one of the cells, a missing file, and options the plan overrides: one line, exit 2
    for argv, words in ((["--largest-scale", str(_map_csv(tmp_path / "d.csv", errs, drop=(0.02, 8)))],
                         "has no |n|^2 = 1 row at g = 0.02, n_max = 8"),
                        (["--largest-scale", str(tmp_path / "none.csv")], "cannot read"),
                        (["--largest-scale", str(m), "--g", "0.1"], "--largest-scale sets its own cells")):
        assert main(["--dynamics", "--out", str(tmp_path / "o"), "--dry-run"] + argv) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
    # --cached-only runs nothing and lists every cell as missing
    monkeypatch.setattr(DP, "run_cell", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran a cell")))
    assert main(["--dynamics", "--out", str(tmp_path / "o"), "--largest-scale", str(m), "--cached-only",
                 "--no-progress"]) == 0
    md = (tmp_path / "o" / "dynamics.md").read_text()
    assert md.count("| missing (projected") == 6 and "## Missing cells" in md


def test_workers_run_the_cells_and_give_the_same_map(tmp_path, monkeypatch):
    """--workers N runs the cells' realizations on a process pool (it reaches run_cell), and the map
    is byte-identical to the in-process one."""
    seen = []
    real = DP.run_cell
    monkeypatch.setattr(DP, "run_cell", lambda c, cache, executor=None, progress=False: (
        seen.append(type(executor).__name__), real(c, cache, executor=executor, progress=progress))[1])
    maps = []
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        assert main(["--dynamics", "--tiny", "--g", "1", "--nmax", "4", "--workers", str(w), "--out", str(out),
                     "--no-progress"]) == 0
        maps.append((out / "dynamics_map.csv").read_bytes())
    assert seen == ["InlineExecutor", "ProcessPoolExecutor"], seen
    assert maps[0] == maps[1] and len(maps[0].splitlines()) > 2


def test_cached_only_shows_the_cached_cell_a_refinement_replaces(tmp_path, capsys):
    """--cached-only with a plan whose cell is not yet run: the page shows the cached cell of the
    same (g, n_max, seed) it replaces (its numbers, to the CSV's digits) and lists the planned one as
    missing with what is shown instead; a cell with no cached alternative stays missing."""
    out = tmp_path / "o"
    assert main(["--dynamics", "--tiny", "--g", "1", "--nmax", "4", "--out", str(out), "--no-progress"]) == 0
    first = (out / "dynamics_map.csv").read_text()
    (c,) = DP.plan([1.0], [4], tiny=True)
    bigger = DP.Cell(**dict(c.__dict__, realizations=c.realizations + 2))
    assert DP.cached_alternative(str(out / "cache"), bigger) == c
    assert DP.cached_alternative(str(out / "cache"), DP.Cell(**dict(c.__dict__, seed=c.seed + 1))) is None
    D.build(str(out), [bigger], run_missing=False, progress=False)
    assert (out / "dynamics_map.csv").read_text() == first
    md = (out / "dynamics.md").read_text()
    assert f"| 1 | 4 | {bigger.realizations}, {bigger.levels} |" in md
    assert f"the cached cell R = {c.realizations}, L = {c.levels} |" in md


def test_coverage_takes_the_largest_scale_page_where_it_is_more_precise(tmp_path):
    rows = [dict(_row(1, 0.93, 0.058), g=0.01), dict(_row(2, 0.9, 0.01), g=0.01)]
    full = [dict(r, **{k: 1.0 for k in D.HEAD + D.TAIL if k not in r}) for r in rows]
    full[0].update(ratio=0.94, ratio_err=0.025, ratio_stat=0.02, ratio_extrap=0.015, realizations=311, levels=4)
    D.write_csv(tmp_path / "m.csv", full)
    ref = D.read_refined(tmp_path / "m.csv")
    assert list(ref) == [(0.01, 8)] and ref[(0.01, 8)]["realizations"] == 311 and ref[(0.01, 8)]["ratio_err"] == 0.025
    met, txt = D.coverage(rows, 0.01, 8)
    assert not met and "|n|²=1: 0.058 (not met)" in txt
    met, txt = D.coverage(rows, 0.01, 8, dict(ref[(0.01, 8)]))
    assert met and "|n|²=1 in largest/: 0.025 (met)" in txt
    worse = dict(ref[(0.01, 8)], ratio_err=0.07)
    assert "|n|²=1: 0.058 (not met)" in D.coverage(rows, 0.01, 8, worse)[1]
    assert D.read_refined(tmp_path / "absent.csv") == {}


def test_scaling_eta_reads_the_finite_size_scaling_estimate(tmp_path):
    p = tmp_path / "eta_estimate.csv"
    p.write_text("eta,err_stat,err_syst,err_total,nmax_max,g_values,chains_min\n0.78,0.01,0.02,0.0224,128,0.001,4\n")
    assert D.scaling_eta(str(p)) == (0.78, 0.0224)
    assert D.scaling_eta(str(tmp_path / "absent.csv")) is None
    p.write_text("eta,err_total\n")
    assert D.scaling_eta(str(p)) is None


def test_coverage_states_what_meeting_the_class_goal_would_take():
    cell = DP.Cell(0.05, 8, 2, 1e-4, 8.0, 6.0, 10, 200, 1)
    rows = [dict(_row(2, 0.9, 0.04), ratio_stat=0.036, ratio_extrap=0.0174),
            dict(_row(5, 0.9, 0.01), ratio_stat=0.01, ratio_extrap=0.0)]
    met, txt = D.coverage(rows, 0.05, 8, cell=cell)
    R, L = DP.refine(10, 2, 0.04, D.TARGET_OTHER, 0.036, 0.0174)
    assert not met and f"to meet: R = {R}, L = {L}, " in txt and (R, L) != (10, 2)
    assert f"{DP.cell_cost(DP.Cell(**dict(cell.__dict__, realizations=R, levels=L))):.0f} core-s" in txt
    assert "to meet" not in D.coverage(rows[1:], 0.05, 8, cell=cell)[1]
    hopeless = [dict(rows[0], ratio_extrap=0.2, ratio_err=0.2)]
    assert "extrapolation error of |n|² = 2 beyond 0.02" in D.coverage(hopeless, 0.05, 8, cell=cell)[1]


def test_variance_left_by_the_control_variate_is_the_squared_error_ratio():
    # the columns ctl_var_* are (controlled stat / plain stat)^2 from the same realizations
    cell, data, lam = _linear_cell(12, 7, 12.0, 0.0)
    dt = cell.dt
    rows = D.analyse_cell(cell, data)
    plain = D.class_estimates(data["Z"], data["lags"], lam, normalise=True)
    for j, (r, z, t) in enumerate(zip(rows, *zip(*[(z, t) for _, z, t in D.control_classes(data["Zc"], data["control_lags"])]))):
        ctl = D.class_estimates(z, t, lam[j:j + 1], normalise=True)
        want = (ctl["departure_2"]["stat"][0] / plain["departure_2"]["stat"][j]) ** 2
        assert r["ctl_var_2"] == pytest.approx(want, rel=1e-12, nan_ok=True)
        want = (ctl["gamma_dyn_2"]["stat"][0] / plain["gamma_dyn_2"]["stat"][j]) ** 2
        assert r["ctl_var_ratio"] == pytest.approx(want, rel=1e-12, nan_ok=True)
    resolved = [r for r, l in zip(rows, lam) if l * dt < 0.3 and np.isfinite(r["ctl_var_ratio"])]
    assert resolved and all(r["ctl_var_ratio"] < 1 for r in resolved)   # the companions track the field


def _class_csv(path, cells, errs):
    """A dynamics_map.csv with classes |n|^2 = 2, 4, ... per cell: errs[(g, n_max)] = [(total, stat, extrap)]."""
    rows = []
    for c in cells:
        for i, (tot, st, ex) in enumerate(errs[(c.g, c.nmax)]):
            r = {k: 1.0 for k in D.HEAD + D.TAIL}
            r.update(g=c.g, nmax=c.nmax, n2=2 + 2 * i, ratio=0.9, ratio_err=tot, ratio_stat=st, ratio_extrap=ex,
                     realizations=c.realizations, levels=c.levels)
            rows.append(r)
    D.write_csv(path, rows)
    return path


def test_class_plan_sizes_the_cells_from_their_worst_class_and_keeps_those_that_meet(tmp_path):
    cells = DP.plan((0.05, 1.0), [4])
    errs = {(0.05, 4): [(0.03, 0.03, 0.0), (0.05, 0.045, 0.0218), (0.01, 0.01, 0.0)], (1.0, 4): [(0.015, 0.015, 0.0)]}
    csv_path = _class_csv(tmp_path / "m.csv", cells, errs)
    out = DP.class_plan(csv_path, cells, 0.02)
    assert out[1] == cells[1] and DP.cell_key(out[1]) == DP.cell_key(cells[1])   # met: the same cell, the same key
    R, L = DP.refine(cells[0].realizations, cells[0].levels, 0.05, 0.02, 0.045, 0.0218)
    assert (out[0].realizations, out[0].levels) == (R, L) and R > cells[0].realizations
    assert out[0].control_all == cells[0].control_all and out[0].seed == cells[0].seed
    assert DP.class_plan(csv_path, DP.plan((0.1,), [4]), 0.02) == DP.plan((0.1,), [4])   # not in the CSV: as planned
    # a refined cell that met the goal is the CSV's cell (its R, L), not the plan's: the page regenerates
    refined = [DP.Cell(**dict(cells[1].__dict__, realizations=32, levels=4))]
    again = DP.class_plan(_class_csv(tmp_path / "r.csv", refined, {(1.0, 4): [(0.015, 0.015, 0.0)]}), cells[1:], 0.02)
    assert again == refined
    with pytest.raises(ValueError, match="cannot read"):
        DP.class_plan(tmp_path / "none.csv", cells)


def test_budget_runs_the_cheapest_uncached_cells(tmp_path, monkeypatch, capsys):
    cells = DP.plan((0.05, 1.0, 5.0), [4], tiny=True)
    costs = sorted(cells, key=DP.cell_cost)
    assert DP.within_budget(cells, str(tmp_path), None) == set(cells)
    assert DP.within_budget(cells, str(tmp_path), DP.cell_cost(costs[0]) + 1e-9) == {costs[0]}
    assert DP.within_budget(cells, str(tmp_path), 0.5 * DP.cell_cost(costs[0])) == set()
    ran = []
    real = DP.run_cell
    monkeypatch.setattr(DP, "run_cell", lambda c, cache, executor=None, progress=False: (
        ran.append(c), real(c, cache, executor=executor, progress=progress))[1])
    budget_h = (DP.cell_cost(costs[0]) + 1e-6) / 3600
    out = tmp_path / "o"
    assert main(["--dynamics", "--tiny", "--g", "0.05,1,5", "--nmax", "4", "--out", str(out), "--no-progress",
                 "--budget", f"{budget_h:.10g}"]) == 0
    assert ran == [costs[0]]
    md = (out / "dynamics.md").read_text()
    assert md.count("| missing (projected") == 2
    assert "runs 1 of the uncached cells" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--refine", "m.csv"], "--refine goes with --dynamics"),
    (["--dynamics", "--budget", "0"], "--budget must be a positive number of core-hours"),
    (["--dynamics", "--refine", "none.csv"], "cannot read the class rows"),
])
def test_refine_and_budget_bad_input(argv, words, tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--dry-run", "--no-progress"] + argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
