"""Online measurements: the multiple-tau correlator against a brute-force one, the fits, and
the exact equilibrium identity -dC/dt(0+) = Gamma_stat in a nonlinear run."""
import numpy as np
import pytest

from validation import simulate
from validation.engine.measure import MultiTau, fit_gamma, initial_rate, levels_for


@pytest.mark.parametrize("block", [1, 8, 64])
def test_multitau_equals_brute_force(rng, block):
    T, B, m, p = 700, 2, 3, 8
    x = rng.standard_normal((T, B, m)) + 1j * rng.standard_normal((T, B, m))
    lev = levels_for(300, p)
    mt = MultiTau(lev, p, (B, m), block=block)
    for t in range(T):
        mt.add(x[t])
    lags = mt.lags()
    acc, cnt = mt.sums()
    for k, lag in enumerate(lags):
        # level of this entry: decimated samples are t = 0, 2^l, 2*2^l, ...
        lvl = 0 if k < p else 1 + (k - p) // (p // 2)
        step = 1 << lvl
        ts = np.arange(0, T, step)
        ts = ts[ts - lag >= 0]
        want = np.sum((x[ts - lag].conj() * x[ts]).real, axis=0)
        assert cnt[k] == len(ts)
        assert np.allclose(acc[k], want, rtol=1e-12, atol=1e-12)
    assert lags.max() >= 300


def test_multitau_state_resumes_mid_block(rng):
    """Cut anywhere (pending samples in the state), a resumed correlator gives the same sums bit
    for bit; reading the sums changes nothing."""
    T, shape, p = 300, (2, 5), 8
    x = rng.standard_normal((T,) + shape) + 1j * rng.standard_normal((T,) + shape)
    ref = MultiTau(6, p, shape, block=16)
    for t in range(T):
        ref.add(x[t])
        if t == 150:
            ref.sums()
    a = MultiTau(6, p, shape, block=16)
    for t in range(101):
        a.add(x[t])
    b = MultiTau(6, p, shape, {k: v.copy() for k, v in a.state().items()}, block=16)
    for t in range(101, T):
        b.add(x[t])
    for u, v in zip(ref.sums(), b.sums()):
        assert np.array_equal(u, v)
    with pytest.raises(ValueError, match="does not match"):
        MultiTau(6, p, (2, 4), b.state(), block=16)
    with pytest.raises(ValueError, match="another layout"):
        MultiTau(6, p, shape, {"buf": b.hist, "s": 3})


def test_fit_and_initial_rate_on_exact_exponentials():
    t = np.r_[np.arange(16), np.arange(8, 16) * 2, np.arange(8, 16) * 4] * 0.01
    gam = np.array([0.5, 3.0, 20.0])
    C = np.exp(-np.outer(t, gam))
    assert np.allclose(fit_gamma(t, C, gam, (0.0, 2.0)), gam, rtol=1e-12)
    assert np.allclose(initial_rate(0.01, C), gam, rtol=1e-12)
    # a sum of two exponentials (a shell mixing two Gamma's) is NOT fitted by either rate
    C2 = 0.5 * (np.exp(-t * 1.0) + np.exp(-t * 3.0))[:, None]
    g2 = fit_gamma(t, C2, np.array([2.0]), (0.0, 2.0))
    assert abs(initial_rate(0.01, C2)[0] - 2.0) < 0.03 and g2[0] < 2.0 * 0.97
    # too few lags in the window -> nan
    assert np.isnan(fit_gamma(t, C[:, 2:], np.array([2000.0]), (0.0, 2.0)))[0]


@pytest.mark.slow
def test_initial_decay_rate_equals_static_gamma():
    """-dC/dt(0+) = 1/(2<|xi_n|^2>) exactly in equilibrium (derivation in validation.engine.measure);
    the nonlinear simulation shows it within 4 s.e. plus the stated O(dt) allowance
    (Gamma dt)/4 relative, per |n|^2 class."""
    r = simulate(0.1, 4, time=4, realizations=16, seed=21, batch=16)
    gs, es = r.n2class.gamma_static, r.n2class.gamma_static_err
    gi, ei = r.n2class.gamma_initial, r.n2class.gamma_initial_err
    tol = 4 * np.hypot(es, ei) + 0.25 * gs * (gs * r.dt)
    assert np.all(np.abs(gi - gs) < tol), (gi - gs) / tol
    # and the test can fail: a wrong identity (no factor 2) is far off
    assert np.median(np.abs(gi - 2 * gs) / tol) > 5


def test_nonlinear_statics_differ_from_linear():
    """g = 0.1 is strongly nonlinear: Gamma_stat of shell 1 is far above g|n|^4 = 0.1."""
    r = simulate(0.1, 4, time=2, realizations=4, seed=3)
    assert r.shell.gamma_static[0] > 5 * 0.1
    assert np.all(np.isfinite(r.shell.gamma_static_err))


def test_short_runs_ratio_of_means_against_the_exact_linear_model():
    """The exact OU dynamics (linear model, Γ = g|n|⁴, equilibrium start) over T = 4.2/Γ_1: C(t) as a
    ratio of realization means (P_class) gives Γ_dyn of |n|² = 1 and 2 within 3.5σ of the exact
    rates, a shell's C the mode-weighted mean of its classes'; each realization's own normalised C(t) (the estimator without P_class),
    from the same data, overestimates Γ_dyn at |n|² = 1 by ≈ 0.8/(Γ T) ≈ 19 %, far beyond its error."""
    from validation import build_spec
    from validation.engine.lattice import CompactLattice
    from validation.engine.measure import summarize
    from validation.strategies import run_langevin

    spec = build_spec(1.0, 2, linear=True, time=4.2, burn_in=0.0, realizations=800, seed=3, dt=1 / 64, max_lag=3.0)
    d = run_langevin(spec)
    lat = CompactLattice(2)
    dts = spec.dt * spec.sample_every
    lags = d["lag_samples"] * dts
    new = summarize(lat, d["var"], d["C_class"], d["C_shell"], lags, dts, (0.0, 2.0), P_class_real=d["P_class"])
    old = summarize(lat, d["var"], d["C_class"], d["C_shell"], lags, dts, (0.0, 2.0))
    c, exact = new["class"], np.array([1.0, 4.0])
    z = (c.gamma_dynamic[:2] - exact) / c.gamma_dynamic_err[:2]
    assert np.all(np.abs(z) < 3.5), z
    # shell 1 (round|n| = 1) holds the classes |n|^2 = 1 and 2, four modes each over the full plane
    sh = new["shell"]
    assert sh.labels[0] == 1 and list(c.labels[:2]) == [1, 2]
    np.testing.assert_allclose(sh.C[:, 0], 0.5 * (c.C[:, 0] + c.C[:, 1]), rtol=1e-12)
    # C(0) = 1 and C within errors of e^{−Γt} at the lags of the window
    m = lags <= 2.0
    zc = (c.C[m, 0] - np.exp(-lags[m])) / np.where(c.C_err[m, 0] > 0, c.C_err[m, 0], 1.0)
    assert c.C[0, 0] == 1.0 and np.all(np.abs(zc) < 4), zc
    o = old["class"]
    assert (o.gamma_dynamic[0] - 1.0) > 0.1 and (o.gamma_dynamic[0] - 1.0) > 3 * o.gamma_dynamic_err[0]
