"""The runs of a report and their projected cost.

The plan is deterministic: every run's resolved parameters define its cache key
(``validation.report.cache.run_key``), so changing a number here invalidates the cache.
"""
from __future__ import annotations

from ..api import coarse_dt
from . import cache as RR
from ..engine.integrators import tau_max

__all__ = ["QUICK_G", "QUICK_NMAX", "FULL_G", "FULL_NMAX", "FIT_WINDOW", "MS_PER_UNIT", "plan",
           "projected_cost"]

QUICK_G = (0.05, 0.5, 5.0)
QUICK_NMAX = 8
FULL_G = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
FULL_NMAX = 20
FIT_WINDOW = (0.0, 2.0)   # Γ_dyn fit window, units of 1/Γ_stat (the simulator's default)

#: cost of one work unit (``validation.report.cache.work_units``) in ms at n_max = 20 on an unshared
#: machine: a Langevin realization-step (ETD step, multiple-tau correlator and noise), an HMC force.
#: Other n_max scale it by the grid area (4 n_max + 1)², with a floor of 0.3 (Python overhead).
MS_PER_UNIT = {"langevin": 1.0, "hmc": 0.5}


def plan(gs, nmax, *, quick=False, seed=2024, statics="hmc", tiny=False):
    """The runs of a report: per g a Langevin run (role "dynamics") and, for statics="hmc", an HMC
    run (role "statics").

    Langevin: dt = validation.coarse_dt (its time-step bias of the statics is measured against HMC
    in the report; docs/numerics.md, "Time-step bias"), R = 4 realizations (one chunk each, so two
    workers stay busy), burn-in 2 τ_max from the SCE Gaussian state, measured duration T per
    realization set by a budget S of realization-steps per g (S = 1.2e5 quick, 4e5 full):
    T = clip(S dt/R − burn-in, T_min, 32) with T_min = 2 (quick) or 1 (full); lags up to
    min(T/2, 6 τ_max). HMC: 4 chains, 600 (quick) or 2000 (full) trajectories after 50/100
    burn-in trajectories, leapfrog ε = 0.2, L = 8. Realization seeds: seed + 1000 i for
    the i-th g, + 1 for its HMC run. tiny: a smoke-test plan (very short runs) for the test suite.
    """
    runs = []
    for i, g in enumerate(gs):
        s = seed + 1000 * i
        dt = coarse_dt(g, nmax)
        burn = 2.0 * tau_max(g)
        if tiny:
            T, burn, R = 4.0 * tau_max(g), 2.0 * tau_max(g), 4
        else:
            R = 4
            budget = 1.2e5 if quick else 4e5
            tmin = 2.0 if quick else 1.0
            T = min(max(budget * dt / R - burn, tmin), 32.0)
        max_lag = min(T / 2.0, 6.0 * tau_max(g))
        runs.append(RR.langevin_run(g, nmax, time=T, burn_in=burn, realizations=R, seed=s, dt=dt,
                                    max_lag=max_lag, fit_window=FIT_WINDOW, role="dynamics"))
        if statics == "hmc":
            ntraj, nburn = (300, 20) if tiny else ((600, 50) if quick else (2000, 100))
            runs.append(RR.hmc_run(g, nmax, trajectories=ntraj, burn_in=nburn, realizations=4,
                                   seed=s + 1, eps=0.2, nleap=8, role="statics"))
    return runs


def projected_cost(runs):
    """Projected core-seconds of a plan: work units × MS_PER_UNIT, scaled by the grid area."""
    tot = 0.0
    for r in runs:
        area = ((4 * r.nmax + 1) / 81.0) ** 2
        tot += RR.work_units(r) * MS_PER_UNIT[r.kind] * 1e-3 * max(area, 0.3)
    return tot
