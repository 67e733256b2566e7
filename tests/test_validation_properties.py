"""Properties of `build_spec`, `simulate` and ``python -m validation simulate`` over their inputs:
the linear model's default rules against its exact solution, and fuzzed arguments (hypothesis):
either a valid result (strict JSON, finite numbers where promised) or a one-line message with
exit status 2 (ValueError in the API), never a traceback, a warning or a NaN where a number is
promised."""
import math

import numpy as np
import pytest

from validation import build_spec, simulate


# --------------------------------------------------------------------------------------
# the linear model: its defaults follow from the exactness of the etd step


def test_linear_default_dt_and_burn_in():
    """etd --linear: dt = the largest power of 2 <= 0.1 / max(g n_max^4, 1 + g), no burn-in."""
    s = build_spec(1.0, 6, linear=True, time=40)
    assert s.dt == 2.0**-14 and s.burn_in_steps == 0 and s.steps == 40 * 2**14
    for g, nmax in ((1.0, 6), (0.3, 2), (1e-6, 3), (5e-324, 1), (50.0, 4)):
        dt = build_spec(g, nmax, linear=True).dt
        bound = 0.1 / max(g * nmax**4, 1 + g)
        assert math.log2(dt) == int(math.log2(dt)) and dt <= bound < 2 * dt
    # the rules of the other integrators and of the nonlinear model keep their burn-in
    assert build_spec(1.0, 6, linear=True, integrator="euler").burn_in_steps > 0
    assert build_spec(1.0, 6).burn_in_steps > 0


def test_linear_defaults_reproduce_the_exact_solution():
    """With the default dt and no burn-in the linear run is exact: <|xi_n|^2> = 1/(2 g|n|^4) and
    C_n(t) = exp(-g|n|^4 t) per |n|^2 class, within 5 standard errors."""
    g = 1.0
    r = simulate(g, 3, linear=True, time=16, realizations=8, seed=5)
    assert r.burn_in_steps == 0
    n4 = r.n2class.labels.astype(float) ** 2
    z = (r.n2class.variance - 1.0 / (2 * g * n4)) / r.n2class.variance_err
    assert np.all(np.abs(z) < 5), z
    ok = np.isfinite(r.n2class.gamma_dynamic)
    assert ok.all()  # the default dt resolves every class's decay
    zd = (r.n2class.gamma_dynamic - g * n4) / r.n2class.gamma_dynamic_err
    assert np.all(np.abs(zd) < 5), zd
