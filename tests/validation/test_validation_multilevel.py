"""Coupled time-step levels (validation.multilevel, validation.engine.noise.substep_weights): the
combined noise has the exact OU variance of the coarse step; the finest level is a plain run bit for
bit; every level agrees with an independent run at its step; the extrapolation removes Euler's O(dt)
bias of the linear model, whose continuous-time answer is exact; the coupled difference's variance
is far below that of independent runs; workers and resume give the same numbers; bad input."""
import numpy as np
import pytest

from validation import simulate
from validation.cli import main
from validation.engine.backend import resolve
from validation.engine.lattice import CompactLattice
from validation.engine.noise import coarse_unit_noise, noise_stream, substep_weights, unit_noise_levels
from validation.multilevel import estimate_levels, simulate_levels


@pytest.mark.parametrize("k", [2, 4])
def test_combined_noise_is_the_ou_increment_of_the_coarse_step(k):
    # the coarse step's exact OU noise: sum_j e^{-lam h (k-j)} s_h w_j, of variance s_dt^2
    lam, dt = np.array([0.0, 0.3, 7.0, 400.0]), 0.05
    h = dt / k
    s_h = np.sqrt(np.where(lam > 0, -np.expm1(-2 * lam * h) / (2 * np.where(lam > 0, lam, 1)), h))
    s_dt = np.sqrt(np.where(lam > 0, -np.expm1(-2 * lam * dt) / (2 * np.where(lam > 0, lam, 1)), dt))
    c = substep_weights(lam, dt, k)
    for j in range(k):
        np.testing.assert_allclose(c[j] * s_dt, np.exp(-lam * h * (k - 1 - j)) * s_h, rtol=1e-13)
    np.testing.assert_allclose((c**2).sum(0), 1.0, rtol=1e-13)
    w = np.random.default_rng(0).normal(size=(3 * k, 2, 4))
    want = np.stack([sum(c[j] * w[i * k + j] for j in range(k)) for i in range(3)])
    np.testing.assert_allclose(coarse_unit_noise(w, c), want, rtol=1e-13)


def test_level_noise_on_array_api_strict_equals_numpy():
    strict, lat = resolve("array_api_strict"), CompactLattice(3)
    c = substep_weights(np.asarray(lat.n4, float) * 0.2, 0.01, 2).astype(complex)
    ss = np.random.SeedSequence(4).spawn(2)
    host = unit_noise_levels([noise_stream(s) for s in ss], lat, 8, c)
    dev = unit_noise_levels([noise_stream(s) for s in ss], lat, 8, strict.asarray(c), strict)
    np.testing.assert_array_equal(strict.to_host(dev), host)
    fine = [noise_stream(s) for s in ss]  # the same numbers a plain run draws, two blocks of them
    w = np.concatenate([unit_noise_levels(fine, lat, 8), unit_noise_levels(fine, lat, 8)])
    np.testing.assert_array_equal(host, coarse_unit_noise(w, c))


ETD = dict(realizations=4, seed=3, time=1.0)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("array_api_strict", marks=pytest.mark.slow)])
def test_fine_level_is_a_plain_run_bit_for_bit(backend):
    g, n = 0.3, 2 if backend == "numpy" else 1
    m = simulate_levels(g, n, levels=3, backend=backend, **ETD)
    f = m.results[-1]
    plain = simulate(g, n, dt=m.dts[-1], steps=f.steps, burn_in=f.burn_in_steps * f.dt, sample_every=4,
                     realizations=4, seed=3, backend=backend)
    np.testing.assert_array_equal(plain.mode.variance, f.mode.variance)
    np.testing.assert_array_equal(plain.n2class.C, f.n2class.C)
    assert m.dts == (4 * m.dts[-1], 2 * m.dts[-1], m.dts[-1])
    np.testing.assert_array_equal(m.results[0].lags, f.lags)  # every level samples at the same times


@pytest.mark.slow
def test_levels_agree_with_independent_runs_at_their_step():
    g, n, kw = 0.5, 3, dict(realizations=16, time=4.0)
    m = simulate_levels(g, n, levels=2, seed=1, **kw)
    for res in m.results:
        ind = simulate(g, n, dt=res.dt, seed=2, **kw)
        for a, b in ((res.n2class.gamma_static, ind.n2class.gamma_static),
                     (res.n2class.gamma_dynamic, ind.n2class.gamma_dynamic)):
            ea, eb = (res.n2class.gamma_static_err, ind.n2class.gamma_static_err) if a is res.n2class.gamma_static \
                else (res.n2class.gamma_dynamic_err, ind.n2class.gamma_dynamic_err)
            z = (a - b) / np.hypot(ea, eb)
            z = z[np.isfinite(z)]
            assert z.size >= 5 and np.max(np.abs(z)) < 4.5, z


def test_extrapolation_removes_the_euler_bias_of_the_linear_model():
    # linear model: Γ_stat = g|n|^4 and C(t) = exp(-g|n|^4 t) exactly; Euler's Γ_stat(dt) = λ(1 - λ dt/2)
    g, n, dt = 1.0, 2, 1.0 / 64
    m = simulate_levels(g, n, levels=3, dt=dt, integrator="euler", linear=True, realizations=16, seed=5,
                        time=16.0)
    lam = g * m.labels.astype(float) ** 2
    gs = m.estimates["gamma_static"]
    sel = (m.labels >= 4) & (lam * dt <= 0.4)  # |n|^2 = 4, 5: a bias of 12-20 %
    z0 = (gs.extrapolated - lam) / gs.extrapolated_err
    zc = (gs.levels[0] - lam) / gs.levels_err[0]
    assert np.all(np.abs(z0[sel]) < 4) and np.all(zc[sel] < -10), (z0[sel], zc[sel])
    v = m.estimates["variance"]
    zv = (v.extrapolated - 1 / (2 * lam)) / v.extrapolated_err
    assert np.all(np.abs(zv[sel]) < 4), zv[sel]
    # C(t) over t <= 1/λ (Richardson leaves O(λ^3 dt^2 t), far below the errors): within errors of the
    # exact e^{−λt} at |n|^2 = 1, 2 and at the biased classes |n|^2 = 4, 5, where the coarse level's
    # C(t) (Euler: e^{−λt(1 + λdt/2)}) is not
    C = m.estimates["C"]
    for j in np.flatnonzero(((m.labels >= 1) & (m.labels <= 2)) | sel):
        t = m.lags
        w = (t > 0) & (t <= 1.0 / lam[j])
        exact = np.exp(-lam[j] * t[w])
        z = (C.extrapolated[w, j] - exact) / C.extrapolated_err[w, j]
        assert np.all(np.abs(z) < 4), z
        if sel[j]:
            zc = (C.levels[0][w, j] - exact) / C.levels_err[0][w, j]
            assert np.max(np.abs(zc)) > 4, zc   # the bound the extrapolation meets
    # the order Euler's bias has: 1, from the third level
    o = gs.order[sel]
    assert np.all(np.abs(o - 1.0) < np.maximum(4 * gs.order_err[sel], 0.05)), (o, gs.order_err[sel])


def test_coupled_difference_varies_far_less_than_independent_runs():
    # measured at this case: variance ratios 1e-6 (statics) and 3e-5 .. 1e-2 (Γ_dyn, median 3e-4)
    m = simulate_levels(0.3, 3, levels=2, realizations=8, seed=2, time=2.0, dt=1.0 / 256)
    for q in ("gamma_static", "gamma_dynamic", "ratio"):
        r = m.estimates[q].variance_ratio
        r = r[np.isfinite(r)]
        assert r.size >= 5 and np.median(r) < 1e-2 and np.all(r < 0.2), (q, r)


def test_estimate_levels_on_independent_levels_has_ratio_one():
    # a check of the estimator alone: levels without any coupling give var(D) = var X_c + var X_f
    rng = np.random.default_rng(0)
    Z = 1.0 + 0.1 * rng.normal(size=(4000, 2, 3, 2))
    e = estimate_levels(Z, np.array([0.0, 0.1]), (0.0, 2.0), normalise=True)["variance"]
    np.testing.assert_allclose(e.variance_ratio, 1.0, atol=0.08)
    Z[:, 1] = Z[:, 0]  # identical levels: the difference has no variance at all
    e = estimate_levels(Z, np.array([0.0, 0.1]), (0.0, 2.0), normalise=True)["variance"]
    np.testing.assert_allclose(e.variance_ratio, 0.0, atol=1e-20)


@pytest.mark.slow
def test_levels_are_bit_identical_across_workers_and_resume(tmp_path):
    kw = dict(levels=2, realizations=4, seed=7, time=1.0, batch=2, segment=64)
    a = simulate_levels(0.3, 2, workers=1, **kw)
    b = simulate_levels(0.3, 2, workers=2, **kw)
    ck = str(tmp_path / "ck")
    assert simulate_levels(0.3, 2, checkpoint=ck, stop_after_segments=1, **kw) is None
    c = simulate_levels(0.3, 2, checkpoint=ck, **kw)
    for x in (b, c):
        for q in ("gamma_static", "gamma_dynamic", "C"):
            np.testing.assert_array_equal(a.estimates[q].levels, x.estimates[q].levels)
            np.testing.assert_array_equal(a.estimates[q].extrapolated, x.estimates[q].extrapolated)


@pytest.mark.parametrize("bad", [1, -1, 2.5, "x", True])
def test_bad_levels_are_a_value_error(bad):
    with pytest.raises(ValueError, match="levels must be an integer >= 2"):
        simulate_levels(0.3, 2, levels=bad, realizations=2, time=0.1)


@pytest.mark.parametrize("bad", ["1", "-1", "2.5", "x"])
def test_cli_bad_levels_exit_2_with_one_line(bad, capsys):
    with pytest.raises(SystemExit) as e:
        rc = main(["simulate", "--g", "0.3", "--nmax", "2", f"--levels={bad}", "--no-progress"])
        raise SystemExit(rc)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--levels" in err[0] or "levels must be" in err[0], err


@pytest.mark.slow
def test_cli_levels_json_has_the_extrapolation_and_order(capsys):
    import json
    rc = main(["simulate", "--g", "0.3", "--nmax", "2", "--levels", "3", "--realizations", "4", "--time", "1",
               "--no-progress", "--json"])
    s = json.loads(capsys.readouterr().out)
    m = simulate_levels(0.3, 2, levels=3, realizations=4, time=1.0)
    row = s["classes"][0]
    assert rc == 0 and row["n2"] == 1 and len(s["dts"]) == 3
    assert row["gamma_dynamic"] == m.estimates["gamma_dynamic"].extrapolated[0]
    assert row["ratio_order"] == pytest.approx(m.estimates["ratio"].order[0], nan_ok=True)


def test_control_variate_through_the_levels_is_unbiased_for_the_linear_model():
    # linear etd at Γ_c = g K^2: exact at any dt, so every level and the extrapolation have Γ_stat = g K^2
    g, K = 0.5, 2
    m = simulate_levels(g, 3, levels=2, linear=True, realizations=8, seed=4, time=4.0, control_class=K)
    e = m.control["gamma_static"]
    assert e.extrapolated.shape == (1,) and np.all(np.isfinite(e.levels_err))
    assert abs(e.extrapolated[0] - g * K * K) < 4 * e.extrapolated_err[0] + 1e-12, (e.extrapolated, e.extrapolated_err)
    p = m.estimates["gamma_static"]
    j = list(m.labels).index(K)
    assert abs(p.extrapolated[j] - e.extrapolated[0]) < 4 * np.hypot(p.extrapolated_err[j], e.extrapolated_err[0])


def test_control_variate_of_every_class_through_the_levels():
    # several classes: each its own series spacing and lags; class K's estimates equal a run that
    # controls K alone (the same companion, the same series), and every class is unbiased (linear:
    # Γ_stat = g K^2 exactly at any dt) and agrees with the plain estimate
    g, n = 0.5, 3
    kw = dict(levels=2, linear=True, realizations=8, seed=4, time=4.0)
    m = simulate_levels(g, n, control_class="all", **kw)
    labels = list(m.labels)
    e = m.control["gamma_static"]
    assert e.extrapolated.shape == (len(labels),) and m.control["C"].extrapolated.shape[-1] == len(labels)
    K = np.asarray(labels, float)
    z = (e.levels - g * K**2) / e.levels_err
    assert np.all(np.isfinite(z)) and np.max(np.abs(z)) < 4.5, z
    assert abs(np.mean(z)) < 4 / np.sqrt(z.size)
    p = m.estimates["gamma_static"]
    d = (p.extrapolated - e.extrapolated) / np.hypot(p.extrapolated_err, e.extrapolated_err)
    assert np.max(np.abs(d)) < 4.5, d
    one = simulate_levels(g, n, control_class=2, **kw)
    j = labels.index(2)
    for q in ("gamma_static", "gamma_dynamic", "ratio"):
        np.testing.assert_allclose(m.control[q].levels[:, j], one.control[q].levels[:, 0], rtol=1e-12)
        np.testing.assert_allclose(m.control[q].extrapolated_err[j], one.control[q].extrapolated_err[0], rtol=1e-10)
    nl = one.control["C"].extrapolated.shape[0]
    np.testing.assert_allclose(m.control["C"].extrapolated[:nl, j], one.control["C"].extrapolated[:, 0], rtol=1e-12)
    assert np.all(np.isnan(m.control["C"].extrapolated[nl:, j]))


def test_cli_levels_print_the_control_variate_of_every_class(capsys):
    import json
    argv = ["simulate", "--g", "0.5", "--nmax", "3", "--levels", "2", "--realizations", "2", "--time", "1",
            "--control", "all", "--no-progress"]
    assert main(argv + ["--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    m = simulate_levels(0.5, 3, levels=2, realizations=2, time=1.0, control_class="all")
    assert [r["n2"] for r in s["control"]] == [int(k) for k in m.labels] == m.control_classes()
    for j, r in enumerate(s["control"]):
        assert r["ratio"] == m.control["ratio"].extrapolated[j]
        assert r["gamma_static_err"] == m.control["gamma_static"].extrapolated_err[j]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "control variate (companion per class):" in out
    assert len(out.split("control variate")[1].strip().splitlines()) == 2 + len(m.labels)
