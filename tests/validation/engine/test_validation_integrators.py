"""Integrators: exact/known stationary variances of the linear model, blow-up detection, dt rules."""
import math
import re

import numpy as np
import pytest

from validation import build_spec, coarse_dt, simulate
from validation.engine.integrators import ETD, Euler, BlowUpError, paper_duration, pow2_below
from validation.engine.lattice import CompactLattice, gamma_sce
from validation.engine.model import FvKModel

G = 1.0
NMAX = 4


def _zscores(res, want):
    return (res.n2class.variance - want) / res.n2class.variance_err


def test_etd_linear_variance_is_exact():
    """--linear etd: <|xi_n|^2> = 1/(2 g|n|^4) per class, within 5 s.e. (R = 16, t-tails)."""
    r = simulate(G, NMAX, linear=True, dt=0.01, time=64, realizations=16, seed=11, batch=16)
    z = _zscores(r, 1.0 / (2 * G * r.n2class.labels.astype(float) ** 2))
    assert np.all(np.abs(z) < 5), z
    assert np.mean(z**2) < 3.0  # chi^2 per class ~ 1
    # and the linear correlation is exactly exponential: Gamma_dyn = g|n|^4 (resolved classes)
    ok = np.isfinite(r.n2class.gamma_dynamic)
    zd = (r.n2class.gamma_dynamic[ok] - G * r.n2class.labels[ok] ** 2.0) / r.n2class.gamma_dynamic_err[ok]
    assert ok.sum() >= 5 and np.all(np.abs(zd) < 5), zd


def test_euler_linear_discrete_variance():
    """--linear euler: the discrete-time variance 1/(lambda (2 - lambda dt)), not 1/(2 lambda)."""
    lam_max = G * (2 * NMAX**2) ** 2
    dt = 1.6 / lam_max  # the corner mode has lambda dt = 1.6: variance 5x the continuum one
    r = simulate(G, NMAX, linear=True, integrator="euler", dt=dt, time=16, realizations=16, seed=12,
                 batch=16)
    lam = G * r.n2class.labels.astype(float) ** 2
    z = _zscores(r, 1.0 / (lam * (2 - lam * dt)))
    assert np.all(np.abs(z) < 5), z
    assert np.mean(z**2) < 3.0
    zc = _zscores(r, 1.0 / (2 * lam))
    assert abs(zc[-1]) > 20  # the test can tell the discrete from the continuum variance


def test_blowup_names_a_safe_dt():
    lam_max = G * (2 * NMAX**2) ** 2
    with pytest.raises(BlowUpError, match="safe dt") as ei:
        simulate(G, NMAX, linear=True, integrator="euler", dt=2.5 / lam_max, steps=4096,
                 realizations=2, burn_in=0)
    safe = float(re.search(r"safe dt is ([0-9.eE+-]+)", str(ei.value)).group(1))
    assert safe * lam_max < 2  # linearly stable
    r = simulate(G, NMAX, linear=True, integrator="euler", dt=safe, steps=4096, realizations=2,
                 burn_in=0)
    assert np.all(np.isfinite(r.n2class.variance))


def test_state_turning_nonfinite_mid_run_is_a_blowup_naming_a_safe_dt():
    """etd/bare at 32x its safe dt: the explicit cubic force overflows within the first noise
    block, from a finite initial state inside the blow-up bound, and the field ends non-finite
    (NaN, which no size bound catches; the zero mode, a random walk, has no bound and stays
    finite). The ensemble raises BlowUpError naming a safe dt; at that dt the same run completes."""
    from validation.engine.ensemble import BLOWUP_FACTOR, _setup, init_chunk
    from validation.engine.noise import unit_noise

    g, n, dt = 0.1, 4, 0.032
    kw = dict(integrator="etd", operator="bare", steps=64, burn_in=0, realizations=1, seed=3)
    spec = build_spec(g, n, dt=dt, **kw)
    lat, model, stepper, v0 = _setup(spec)
    st = init_chunk(spec, 0, 1)
    xi = st["xi"].copy()
    bound = BLOWUP_FACTOR * v0
    bound[0, 0] = np.inf  # the zero mode is a random walk: no bound
    assert np.isfinite(xi).all() and np.all(np.abs(xi) ** 2 <= bound)
    w = unit_noise(np.random.default_rng(0), lat, 64)
    with np.errstate(all="ignore"):
        for k in range(64):
            stepper.step(xi, w[k][None])
    # the step itself made the state non-finite: NaN at every mode but the decoupled zero mode
    assert np.isnan(xi.ravel()[1:]).all() and np.isfinite(xi[0, 0, 0])
    with pytest.raises(BlowUpError, match="blew up at step 64") as ei:
        simulate(g, n, dt=dt, **kw)
    safe = float(re.search(r"safe dt is ([0-9.eE+-]+)", str(ei.value)).group(1))
    assert safe == pytest.approx(stepper.safe_dt(spec.gamma_explicit), rel=1e-3) and safe < dt / 16
    r = simulate(g, n, dt=safe, **kw)
    assert np.all(np.isfinite(r.shell.gamma_static))


def test_etd_single_step_is_exact_ou():
    """One linear ETD step: mean e^{-lambda dt} xi, increment variance (1 - e^{-2 lambda dt})/(2 lambda)."""
    model = FvKModel(2.0, 3, linear=True)
    dt = 0.003
    st = ETD(model, dt)
    lam = model.rate
    xi = np.ones((1,) + model.lattice.shape, complex)
    w = np.ones_like(xi)
    st.step(xi, w)
    want = np.exp(-lam * dt) + np.sqrt(np.where(lam > 0, -np.expm1(-2 * lam * dt) / (2 * np.where(lam > 0, lam, 1)), dt))
    assert np.allclose(xi[0], want, rtol=1e-14, atol=0)
    assert abs(xi[0, 0, 0] - (1 + math.sqrt(dt))) < 1e-15  # zero mode: a random walk


@pytest.mark.parametrize("g,n,want", [
    (0.5, 20, 2.0**-17),  # tau_min = 4/(20^3 x 41) = 1.2195e-5; 2^-17 = 7.63e-6 < it < 2^-16
    (0.0, 2, 0.25),       # tau_min = 4/2^3 = 0.5 exactly: strictly below is 0.25
    (0.25, 1, 1.0),       # tau_min = 4/(1 x 2) = 2 exactly: strictly below is 1
    (0.1, 8, 2.0**-10),   # tau_min = 4/(512 x 4.2) = 1.860e-3; 2^-10 = 9.77e-4
])
def test_euler_default_dt_is_the_paper_rule(g, n, want):
    """eq: tau min: tau_min = 4/(n_max^3 (1 + 4 g n_max)); the euler default dt is the largest
    power of 2 strictly below it (numbers worked out by hand above)."""
    assert Euler.default_dt(g, n, gamma_max=None, gamma_nl=None) == want  # the rule needs no rates
    assert build_spec(g, n, integrator="euler").dt == want


def test_paper_rules():
    g, n = 0.5, 20
    dt = Euler.default_dt(g, n, gamma_max=None, gamma_nl=None)
    assert dt == 2.0**-17
    T = paper_duration(g)  # tau_max = 2/3 -> 4 x 1
    assert T == 4.0
    assert paper_duration(1.0) == 4.0  # tau_max = 1/2: the smallest power of 2 above is 1
    assert paper_duration(5.0) == 1.0  # tau_max = 1/6 -> 1/4
    s = build_spec(g, n, integrator="euler")
    assert s.dt == dt and s.steps == math.ceil(T / dt)
    assert pow2_below(1.0) == 0.5 and pow2_below(1.0, strict=False) == 1.0


@pytest.mark.parametrize("g,n", [(0.01, 20), (0.1, 20), (0.5, 20), (5.0, 20), (0.05, 8), (0.0, 8)])
def test_etd_default_dt_rule(g, n):
    """The stated rule: the largest power of 2 <= C(gamma)/Gamma_nl, with Gamma_nl the largest explicit
    rate of the discrete SCE on this lattice (recomputed here from the lattice solver) and
    C = 0.1 clip((g n / 10)^(1/3), 1/4, 1)."""
    gam_nl = np.max(gamma_sce(g, n) - g * CompactLattice(n).n4)
    c = 0.1 * min(1.0, max(0.25, (g * n / 10.0) ** (1.0 / 3.0)))
    dt = build_spec(g, n).dt
    assert dt <= c / gam_nl < 2 * dt and math.log2(dt) == int(math.log2(dt))
    hc = coarse_dt(g, n)  # the unreduced rule (Richardson levels, report dynamics)
    assert hc <= 0.1 / gam_nl < 2 * hc and hc >= dt


def test_bad_arguments():
    for kw in (dict(g=-1.0, nmax=4), dict(g=1.0, nmax=0), dict(g=1.0, nmax=4, dt=0.0),
               dict(g=1.0, nmax=4, realizations=0), dict(g=1.0, nmax=4, integrator="rk4"),
               dict(g=1.0, nmax=4, dealias="none"), dict(g=0.0, nmax=4, linear=True),
               dict(g=1.0, nmax=4, steps=10, time=1.0), dict(g=1.0, nmax=4, steps=2)):
        with pytest.raises(ValueError):
            build_spec(**kw)


def test_richardson_removes_the_euler_bias():
    """Linear euler: Gamma_stat(dt) = lambda (1 - lambda dt/2) exactly linear in dt, so the
    extrapolation 2 G(dt/2) - G(dt) must give lambda = g|n|^4 (while plain euler at dt is off)."""
    lam_max = G * (2 * NMAX**2) ** 2
    dt = 1.2 / lam_max
    r = simulate(G, NMAX, linear=True, integrator="euler", dt=dt, time=8, realizations=16,
                 seed=13, batch=16, richardson=True)
    lam = G * r.n2class.labels.astype(float) ** 2
    z = (r.n2class.gamma_static - lam) / r.n2class.gamma_static_err
    assert np.all(np.abs(z) < 5), z
    coarse = r.extra["coarse"]["class"]
    zc = (coarse.gamma_static - lam) / coarse.gamma_static_err
    assert abs(zc[-1]) > 10  # the coarse run alone is biased: the test can fail
    assert r.dt == dt / 2
