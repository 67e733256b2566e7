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
