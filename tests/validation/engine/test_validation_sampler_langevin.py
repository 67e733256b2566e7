"""The exact sampler against the Langevin dynamics: two independent routes to the same statics.

`validation.sample` (Metropolis-corrected HMC of exp(−2E), no time-step bias) and the Langevin
simulator (`validation.simulate`, ETD1) with its O(dt) bias removed by Richardson extrapolation
(``richardson=True``: 2 X(dt/2) − X(dt); docs/numerics.md, "Time-step bias" and "Gradient flow and
equilibrium") must give the same Γ_stat per shell (docs/numerics.md, "Shells and classes") within
their combined errors.

Criterion: z_k = (Γ_Langevin,k − Γ_HMC,k) / √(σ_L,k² + σ_H,k²) per shell k = 1..n_max, and
max_k |z_k| < 4 (the runs are independent; for Gaussian errors a false alarm over 8 shells has
probability ~5e-4). The Langevin runs use the verdict's coarse step h = `validation.coarse_dt` (and
h/2): at n_max = 8, g = 0.05 the plain run at h is biased by several of these errors, so the test
also checks that replacing the extrapolation by the plain run fails the criterion there; at g = 0.5
the bias at h is below the errors, and that g checks the agreement only.
"""
from __future__ import annotations

import numpy as np
import pytest

from validation import coarse_dt, sample, simulate

#: the pass criterion: max over shells of |z| below this
Z_MAX = 4.0


def _z(sim, sim_err, exact, exact_err):
    return (np.asarray(sim) - exact) / np.hypot(sim_err, exact_err)


def _compare(g, nmax, *, time, realizations, trajectories, seed, chains=4):
    """(z of the Richardson statics, z of the plain run at h) per shell against the sampler."""
    ex = sample(g, nmax, chains=chains, trajectories=trajectories, burn_in=100, seed=seed)
    lg = simulate(g, nmax, dt=coarse_dt(g, nmax), time=time, realizations=realizations, seed=seed + 1,
                  richardson=True)
    plain = lg.extra["coarse"]["shell"]
    h, he = ex.shell.gamma_static, ex.shell.gamma_static_err
    assert np.all(np.isfinite(he)) and np.all(he > 0)
    return (_z(lg.shell.gamma_static, lg.shell.gamma_static_err, h, he),
            _z(plain.gamma_static, plain.gamma_static_err, h, he))


@pytest.mark.slow
def test_sampler_against_richardson_langevin_small():
    """A fast variant: n_max = 4, g = 0.5 (agreement only: the bias at h is below these errors)."""
    z, _ = _compare(0.5, 4, time=2.0, realizations=4, trajectories=300, seed=11)
    assert z.shape == (4,) and np.abs(z).max() < Z_MAX, z


@pytest.mark.slow
@pytest.mark.parametrize("g", [0.05, 0.5])
def test_sampler_against_richardson_langevin_nmax8(g):
    # 8 chains: the sampler's MCSE (from the ESS, not the spread of 4 chains) must be small enough
    # that the plain run's bias stands out of the combined error
    z, z_plain = _compare(g, 8, time=8.0, realizations=8, trajectories=1000, seed=3, chains=8)
    assert z.shape == (8,) and np.abs(z).max() < Z_MAX, z
    if g == 0.05:  # the plain run's O(dt) bias is above the errors: without the extrapolation it fails
        assert np.abs(z_plain).max() > Z_MAX, z_plain
