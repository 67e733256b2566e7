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
    """The control pair sums of one run's realizations (validation.drivers.execute)."""
    from validation.drivers import LANGEVIN, execute
    d = execute(LANGEVIN, build_spec(**kw))
    return [{k: d[f"ctl_{k}"] for k in LANGEVIN.CONTROL_PER_REAL}]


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


@pytest.mark.slow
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
    (dict(control_class=33), "control_class must be a"),       # beyond 2 n_max² = 32
    (dict(control_class=10**40), "control_class must be a"),   # beyond int64 (found by the long fuzz profile)
    (dict(control_class=[1, 10**40]), "control_class must be a"),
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


# ---- the control variate of every class -------------------------------------------------------
def test_every_class_companion_is_the_field_for_the_linear_model():
    """control_class="all", linear model, etd, default rates g K^2 (each class's own): y == ξ for every
    class, so P_ξ == P_y at each class's lags; beyond them the arrays are NaN; each class's series
    spacing is its own power of 2 near 1/(32 g K^2 dt)."""
    from validation.drivers import LANGEVIN, execute
    g = 0.5
    spec = build_spec(g, 3, linear=True, time=1.0, realizations=2, seed=3, control_class="all")
    lat = CompactLattice(3)
    assert spec.control_class == tuple(int(k) for k in lat.classes)
    for K, e in zip(spec.control_class, spec.control_every):
        x = 1 / (32 * g * K * K * spec.dt)
        assert e == 1 if x < 1 else (x / 2 < e <= x and e & (e - 1) == 0)
    d = execute(LANGEVIN, spec)
    assert d["ctl_Ph"].shape[2] == len(lat.classes)
    for j, L in enumerate(spec.control_lags):
        Ph, Py = d["ctl_Ph"][:, :, j], d["ctl_Py"][:, :, j]
        np.testing.assert_allclose(Ph[:, :L + 1], Py[:, :L + 1], rtol=1e-10, atol=1e-12 * float(Ph[:, 0].max()))
        assert np.all(np.isnan(Ph[:, L + 1:])) and np.all(np.isfinite(Ph[:, :L + 1]))


@pytest.mark.slow
def test_every_class_control_variate_is_unbiased_for_the_linear_model():
    """Companions at 1.25 x each class's rate (y != ξ): every class's ρ(t) agrees with the exact
    e^{-g K^2 t} within its jackknife errors (|z| < 4.5 at every lag of every class), and Γ_stat with
    g K^2 (|z| < 4)."""
    g = 0.5
    lat = CompactLattice(3)
    rates = [1.25 * g * K * K for K in lat.classes]
    res = simulate(g, 3, linear=True, time=4.0, realizations=128, seed=11, control_class="all", control_rate=rates)
    assert sorted(res.control) == list(lat.classes)
    for K, c in res.control.items():
        exact = np.exp(-g * K * K * c.lags)
        z = (c.C[1:] - exact[1:]) / c.C_err[1:]
        assert np.all(np.abs(z) < 4.5), (K, np.abs(z).max())
        assert abs(c.gamma_static - g * K * K) < 4 * c.gamma_static_err, K


def test_every_class_control_variate_agrees_with_the_plain_estimate_on_the_nonlinear_model():
    """Every class: Γ_stat and Γ_dyn of the controlled and the plain estimate within 4 combined
    standard errors (Γ_dyn where the step resolves the class's decay: 3 lags in the fit window)."""
    res = simulate(0.5, 4, time=2.0, realizations=8, seed=5, control_class="all")
    from validation.spec import control_rates_default
    np.testing.assert_array_equal(res.control.rate, control_rates_default(0.5, 4, res.control.K))
    for K, c in res.control.items():
        for q in ("gamma_static", "gamma_dynamic"):
            if q == "gamma_dynamic" and 2 / c.gamma_static < 2 * (c.lags[1] - c.lags[0]):
                assert np.isnan(c.gamma_dynamic)
                continue
            comb = np.hypot(getattr(c, f"{q}_err"), getattr(c, f"plain_{q}_err"))
            assert abs(getattr(c, q) - getattr(c, f"plain_{q}")) < 4 * comb, (K, q)
    assert res.control[1].gamma_static_err < 0.5 * res.control[1].plain_gamma_static_err


def test_one_solve_gives_every_class_its_own_default_rate():
    from validation.spec import control_rates_default
    lat = CompactLattice(4)
    for linear in (False, True):
        many = control_rates_default(0.5, 4, lat.classes, linear)
        assert list(many) == [control_rate_default(0.5, 4, int(K), linear) for K in lat.classes]


@pytest.mark.slow
def test_a_class_of_all_is_the_one_class_run():
    """The companion, series and estimates of class K within "all" are those of a run of K alone."""
    kw = dict(time=1.0, realizations=3, seed=2, batch=2)
    every = simulate(0.5, 4, control_class="all", **kw)
    for K in (1, 5, 13):
        one = simulate(0.5, 4, control_class=K, **kw)
        c = every.control[K]
        np.testing.assert_allclose(c.C, one.control.C, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c.gamma_dynamic, one.control.gamma_dynamic, rtol=1e-12)
        assert one.control[K] is one.control and K in one.control and len(one.control) == 1
    with pytest.raises(KeyError):
        every.control[3]


def test_every_class_resume_and_workers_give_identical_numbers(tmp_path):
    kw = dict(time=1.0, realizations=4, seed=2, control_class=(1, 2, 8), batch=2)
    ref = simulate(0.5, 4, **kw)
    assert simulate(0.5, 4, checkpoint=str(tmp_path / "ck"), segment=64, stop_after_segments=3, **kw) is None
    again = simulate(0.5, 4, checkpoint=str(tmp_path / "ck"), segment=64, **kw)
    two = simulate(0.5, 4, workers=2, **kw)
    for other in (again, two):
        for f in ("C", "C_err", "gamma_dynamic", "variance_ratios", "plain_C"):
            np.testing.assert_array_equal(getattr(other.control, f), getattr(ref.control, f))


def test_variance_left_at_every_lag_is_that_of_the_per_realization_arrays(tmp_path):
    """variance_ratios has one value per lag, var(P_ξ − P_y + E_y)/var(P_ξ) across realizations,
    computed here from the per-realization arrays by the textbook formula; a file keeps it."""
    from validation.drivers import LANGEVIN, execute
    spec = build_spec(0.5, 3, time=1.0, realizations=6, seed=9, control_class="all")
    d = execute(LANGEVIN, spec)
    d["elapsed"] = 0.0
    res = LANGEVIN.reduce(spec, d)

    def var(x):
        return ((x - x.sum(0) / len(x)) ** 2).sum(0) / len(x)
    for j, K in enumerate(spec.control_class):
        L = spec.control_lags[j]
        Ph, Py, Ey = (d[k][:, :L + 1, j] for k in ("ctl_Ph", "ctl_Py", "ctl_Ey"))
        got = res.control[K].variance_ratios
        assert got.shape == (L + 1,) == res.control[K].lags.shape
        np.testing.assert_allclose(got, var(Ph - Py + Ey) / var(Ph), rtol=1e-9)
    res.save(str(tmp_path / "r.npz"))
    z = np.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(z["control_K"], spec.control_class)
    np.testing.assert_array_equal(z["control_variance_ratios"], res.control.variance_ratios)


@pytest.mark.parametrize("kw, msg", [
    (dict(control_class="al"), "control_class"),
    (dict(control_class=[]), "at least one"),
    (dict(control_class=[1, 3]), "control_class must be a"),
    (dict(control_class=[1, 2], control_rate=[1.0]), "one rate per class"),
    (dict(control_class=[1, 2], control_rate=[1.0, -2.0]), "control_rate"),
])
def test_bad_arguments_for_several_classes(kw, msg):
    with pytest.raises(ValueError, match=msg):
        build_spec(0.5, 4, time=1.0, **kw)


def test_too_many_series_values_or_too_little_memory_is_refused(monkeypatch):
    from validation import spec as S
    monkeypatch.setattr(S, "CONTROL_MAX_SERIES_VALUES", 1000)
    with pytest.raises(ValueError, match=r"values \(samples x entries, \d+ classes\) per realization"):
        build_spec(0.5, 4, time=1.0, control_class="all")
    monkeypatch.undo()
    seen, refuse = [], [True]

    def check(need, detail, lower):
        seen.append(need)
        if "control variate" in detail and refuse[0]:
            raise ValueError(detail)
    monkeypatch.setattr(S, "check_run_memory", check)
    with pytest.raises(ValueError, match="control variate's series of 14 classes"):
        build_spec(0.5, 4, time=1.0, control_class="all")
    # the estimate adds at least the series of every realization: 2 series x 16 bytes x samples x entries
    refuse[0] = False
    spec = build_spec(0.5, 4, time=1.0, control_class=1)
    values = (spec.steps // spec.control_every + 1) * len(CV.class_entries(CompactLattice(4), 1)[0])
    assert seen[-1] - seen[-2] >= 32 * spec.realizations * values



def test_every_class_companion_on_the_strict_array_api():
    """The companions of several classes (per-entry factors, one series per spacing) through
    array_api_strict: P_xi == P_y for the linear model at the classes' own rates."""
    from validation.drivers import LANGEVIN, execute
    d = execute(LANGEVIN, build_spec(0.5, 3, linear=True, time=0.5, realizations=2, seed=3, control_class="all",
                                     backend="array_api_strict"))
    ok = np.isfinite(d["ctl_Ph"])
    assert ok[:, :3].all()
    np.testing.assert_allclose(d["ctl_Ph"][ok], d["ctl_Py"][ok], rtol=1e-10, atol=1e-12 * np.abs(d["ctl_Ph"][ok]).max())
