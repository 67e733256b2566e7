"""The control variate of validation.engine.control: its exact expectation against direct sums of
the companion's covariance, its companion against the field where both are the same process (the
linear model at the companion's own rate), its unbiasedness as a statistical expectation with
stated errors, its gain on the nonlinear model, resume and worker independence, bad input."""
import numpy as np
import pytest

from validation import simulate
from validation.api import build_spec, control_rate_default
from validation.engine import control as CV
from validation.engine.lattice import CompactLattice


def test_pair_sums_equal_the_direct_sum():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 37, 3)) + 1j * rng.normal(size=(2, 37, 3))
    L = 20
    direct = np.array([[[np.sum((x[b, m:, e] * np.conj(x[b, :37 - m, e])).real) for e in range(3)]
                        for m in range(L + 1)] for b in range(2)])
    np.testing.assert_allclose(CV.pair_sums(x, L), direct, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("burn, x", [(0, -np.log(0.93)), (5, -np.log(0.93)), (0, 800.0)])  # x = 800: a = 0 in float64
def test_expected_pair_sums_equal_the_covariance_summed_directly(burn, x):
    # y_k = a^k y0 + sum_{l<k} a^{k-1-l} s w_l  =>  E[y_i y_j* | y0] = a^{i+j} |y0|^2 + s^2 sum_{l<min} a^{i+j-2-2l}
    a, s, every, N, L = np.exp(-x), 0.37, 3, 12, 7
    y0sq = np.array([[0.4, 2.5]])
    v = np.full(2, s * s / -np.expm1(-2 * x))

    def cov(i, j, y0):
        return a ** (i + j) * y0 + s * s * sum(a ** (i + j - 2 - 2 * l) for l in range(min(i, j)))

    k = [burn + j * every for j in range(N)]
    want = np.array([[sum(cov(k[j + m], k[j], y0) for j in range(N - m)) for y0 in y0sq[0]] for m in range(L + 1)])
    got = CV.expected_pair_sums(y0sq, x, v, every, burn, N, L)[0]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_class_entries_weights_are_the_class_average():
    lat = CompactLattice(5)
    x = np.random.default_rng(1).normal(size=lat.shape).ravel()
    for K in (1, 2, 5, 25):
        idx, w = CV.class_entries(lat, K)
        j = list(lat.classes).index(K)
        assert np.isclose(w @ x[idx], (lat.class_matrix[j] @ x) / lat.class_matrix[j].sum())
    with pytest.raises(ValueError, match="not a class"):
        CV.class_entries(lat, 3)


def _pair_sums(**kw):
    """The chunks' control pair sums of one run (validation.engine.ensemble)."""
    from validation.engine.ensemble import run_ensemble
    return [c["control"] for c in run_ensemble(build_spec(**kw))]


@pytest.mark.parametrize("kw", [
    dict(nmax=4, control_class=2, time=2.0),
    dict(nmax=3, control_class=1, time=1.0, burn_in=0.25, sample_every=2),
])
def test_companion_is_the_field_where_both_are_the_same_process(kw):
    """Linear model, etd (an exact step) and the companion's rate g K^2 = the mode's own: y == xi at
    every step, so P_xi == P_y at every lag (this checks the entries, the noise increment's
    amplitude and sign, and the series' times), and the estimate is E_y alone."""
    g = 0.5
    for part in _pair_sums(g=g, linear=True, realizations=2, seed=3, control_rate=g * kw["control_class"] ** 2, **kw):
        np.testing.assert_allclose(part["Ph"], part["Py"], rtol=1e-10, atol=1e-12 * float(part["Ph"][:, 0].max()))
    res = simulate(g, linear=True, realizations=2, seed=3, control_rate=g * kw["control_class"] ** 2, **kw)
    assert res.control.variance_ratio < 1e-18


def test_companion_on_the_strict_array_api():
    """The companion's engine path through array_api_strict (the standard and nothing else): the
    same-process check P_xi == P_y of the linear model at the mode's own rate."""
    for part in _pair_sums(g=0.5, nmax=3, linear=True, time=0.5, realizations=2, seed=3, control_class=1,
                           control_rate=0.5, backend="array_api_strict"):
        np.testing.assert_allclose(part["Ph"], part["Py"], rtol=1e-10, atol=1e-12 * float(part["Ph"][:, 0].max()))


def test_control_variate_is_unbiased_within_its_errors():
    """Linear model, companion at 1.25 x the mode's rate (so y != xi): the estimate of ρ(t) at the lags
    agrees with the exact e^{-g K^2 t} within its jackknife errors (|z| < 4 at every lag), and Γ_stat
    with g K^2. A wrong E_y (e.g. a^{2j} -> a^j in its transient) or a wrong noise amplitude fails."""
    g, K = 0.5, 1
    res = simulate(g, 3, linear=True, time=4.0, realizations=128, seed=11, control_class=K, control_rate=1.25 * g * K * K)
    c = res.control
    exact = np.exp(-g * K * K * c.lags)
    z = (c.C[1:] - exact[1:]) / c.C_err[1:]
    assert np.all(np.abs(z) < 4), np.abs(z).max()
    assert abs(c.gamma_static - g * K * K) < 4 * c.gamma_static_err


def test_control_variate_on_the_nonlinear_model_agrees_and_gains():
    res = simulate(0.5, 6, time=3.0, realizations=8, seed=5, control_class=1)
    c = res.control
    assert c.rate == pytest.approx(control_rate_default(0.5, 6, 1))
    comb = np.hypot(c.gamma_static_err, c.plain_gamma_static_err)
    assert abs(c.gamma_static - c.plain_gamma_static) < 4 * comb
    assert c.gamma_static_err < 0.5 * c.plain_gamma_static_err
    assert c.gamma_dynamic_err < 0.5 * c.plain_gamma_dynamic_err
    assert c.variance_ratio < 0.25


def test_resume_and_workers_give_identical_numbers(tmp_path):
    kw = dict(time=1.0, realizations=4, seed=2, control_class=1, batch=2)
    ref = simulate(0.5, 4, **kw)
    assert simulate(0.5, 4, checkpoint=str(tmp_path / "ck"), segment=64, stop_after_segments=2, **kw) is None
    again = simulate(0.5, 4, checkpoint=str(tmp_path / "ck"), segment=64, **kw)
    two = simulate(0.5, 4, workers=2, **kw)
    for other in (again, two):
        np.testing.assert_array_equal(other.control.C, ref.control.C)
        assert other.control.gamma_dynamic == ref.control.gamma_dynamic


def test_without_control_the_spec_hash_is_unchanged():
    from validation.engine.runner import spec_hash
    s = build_spec(0.5, 4, time=1.0)
    d = {k: v for k, v in s.__dict__.items() if not k.startswith("control_")}
    assert spec_hash(s) == spec_hash(d)
    assert spec_hash(build_spec(0.5, 4, time=1.0, control_class=1)) != spec_hash(s)


@pytest.mark.parametrize("kw, msg", [
    (dict(control_class=3), "control_class must be a"),
    (dict(control_class=-1), "control_class"),
    (dict(control_class=1.5), "control_class"),
    (dict(control_rate=1.0), "control_rate needs control_class"),
    (dict(control_class=1, control_rate=-1.0), "control_rate"),
    (dict(control_class=1, control_rate=float("nan")), "control_rate"),
    (dict(control_class=1, control_rate=1e-300), "control_rate"),
])
def test_bad_control_arguments(kw, msg):
    with pytest.raises(ValueError, match=msg):
        build_spec(0.5, 4, time=1.0, **kw)


def test_cli_control(capsys):
    from validation.cli import main
    assert main(["simulate", "--g", "0.5", "--nmax", "3", "--time", "0.5", "--realizations", "2", "--control",
                 "--no-progress"]) == 0
    assert "control variate, class |n|^2 = 1" in capsys.readouterr().out
    assert main(["simulate", "--g", "0.5", "--nmax", "3", "--control", "--target-class", "3", "--no-progress"]) == 2
    assert "control_class must be a |n|^2 class" in capsys.readouterr().err
