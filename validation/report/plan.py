"""The runs of a report and their projected cost.

The plan is deterministic: every run's resolved parameters define its cache key
(``validation.report.cache.run_key``), so changing a number here invalidates the cache.
"""
from __future__ import annotations

import numpy as np

from ..api import EQUILIBRIUM_BURN_IN, coarse_dt, control_rate_default  # the HMC burn-in behind every equilibrium start
from . import cache as RR
from ..engine.integrators import tau_max
from ..engine.lattice import gamma_sce

__all__ = ["REPORT_SEED", "QUICK_G", "QUICK_NMAX", "FULL_G", "FULL_NMAX", "FIT_WINDOW", "MS_PER_UNIT", "EQUILIBRIUM_G",
           "EQUILIBRIUM_REALIZATIONS", "EQUILIBRIUM_DURATION", "EQUILIBRIUM_BATCH", "EQUILIBRIUM_BURN_IN", "PLAIN_GRID_G", "PLAIN_GRID_DT_DIVISOR", "plan",
           "gamma_1", "equilibrium_dynamics", "plain_grid_run", "equilibrium_cost", "projected_cost", "budget_prefix"]

#: the fixed base seed of the committed report and scaling study (their runs.csv state it per run);
#: the user-facing simulators default to seed 0 instead
REPORT_SEED = 2024
QUICK_G = (0.05, 0.5, 5.0)
QUICK_NMAX = 8
FULL_G = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
FULL_NMAX = 20
FIT_WINDOW = (0.0, 2.0)   # Γ_dyn fit window, units of 1/Γ_stat (the simulator's default)

#: cost of one work unit (``validation.report.cache.work_units``) in ms at n_max = 20 on an unshared
#: machine: a Langevin realization-step (ETD step, multiple-tau correlator and noise), an HMC force.
#: Other n_max scale it by the grid area (4 n_max + 1)², with a floor of 0.3 (Python overhead).
MS_PER_UNIT = {"langevin": 1.0, "hmc": 0.5}

#: g >= EQUILIBRIUM_G (full report): the dynamics run starts from exact equilibrium states (one HMC
#: chain per realization), R = EQUILIBRIUM_REALIZATIONS realizations of duration
#: EQUILIBRIUM_DURATION/Γ_1 (Γ_1 the SCE lattice rate of |n|² = 1, which overestimates the measured
#: rate, so a realization spans at least that many decay times). Sized for a standard error <= 0.10
#: of Γ_dyn/Γ_stat at |n|² = 1, from the error model s.e.(Γ_dyn)/Γ_dyn ≈ 1.2/sqrt(R T Γ_dyn)
#: (a pilot of 8 such realizations at g = 0.5, n_max = 20).
EQUILIBRIUM_G = 0.1
EQUILIBRIUM_REALIZATIONS = 20
EQUILIBRIUM_DURATION = 10.0
#: the most realizations per chunk of an equilibrium run: batched, a realization-step costs less
#: than unbatched at n_max = 20 (docs/numerics.md, "Measured costs and variances")
EQUILIBRIUM_BATCH = 10
#: the paper's numerical method (forward Euler on the plain 41 × 41 grid, n_max = 20) is run at
#: these g and its statics compared with the exact equilibrium
PLAIN_GRID_G = (0.1,)
#: its dt: validation.coarse_dt / PLAIN_GRID_DT_DIVISOR, the largest power-of-2 fraction of the
#: exact-dealiasing runs' step at which it is stable at g = 0.1 (at g = 0.01 and 0.05 it blows up at
#: every step down to coarse_dt/8; docs/numerics.md, "Gradient flow and equilibrium")
PLAIN_GRID_DT_DIVISOR = 4


def plan(gs, nmax, *, quick=False, seed=REPORT_SEED, statics="hmc", tiny=False, equilibrium_g=EQUILIBRIUM_G,
         equilibrium_realizations=EQUILIBRIUM_REALIZATIONS):
    """The runs of a report: per g a Langevin run (role "dynamics") and, for statics="hmc", an HMC
    run (role "statics"); in the full report also the paper's plain-grid method at PLAIN_GRID_G
    (`plain_grid_run`, role "plain grid").

    Langevin, g < EQUILIBRIUM_G (and every g of a quick or tiny plan): dt = validation.coarse_dt
    (its time-step bias of the statics is measured against HMC in the report; docs/numerics.md,
    "Time-step bias"), R = 4 realizations (one chunk each, so two workers stay busy), burn-in
    2 τ_max from the SCE Gaussian state, measured duration T per realization set by a budget S of
    realization-steps per g (S = 1.2e5 quick, 4e5 full): T = clip(S dt/R − burn-in, T_min, 32)
    with T_min = 2 (quick) or 1 (full); lags up to min(T/2, 6 τ_max). g >= equilibrium_g
    (default EQUILIBRIUM_G) in the full report: `equilibrium_dynamics` with equilibrium_realizations
    realizations. HMC: 4 chains, 600 (quick) or 2000 (full) trajectories
    after 50/100 burn-in trajectories, leapfrog ε = 0.2, L = 8. tiny: the equilibrium path too, at
    g >= max(equilibrium_g, 1), with 4 realizations of 4 τ_max and 20 burn-in trajectories per chain. Realization seeds: seed + 1000 i
    for the i-th g, + 1 for its HMC run, + 2 for the chains of its equilibrium states, + 3 for its
    plain-grid run. tiny: a smoke-test plan (very short runs) for the test suite.
    """
    full = not (quick or tiny)
    runs = []
    for i, g in enumerate(gs):
        s = seed + 1000 * i
        dt = coarse_dt(g, nmax)
        burn = 2.0 * tau_max(g)
        if full and g >= equilibrium_g:
            runs.append(equilibrium_dynamics(g, nmax, s, dt, realizations=equilibrium_realizations))
        elif tiny and g >= max(equilibrium_g, 1.0):  # the same path, smoke-test sized
            runs.append(equilibrium_dynamics(g, nmax, s, dt, realizations=4, duration=4.0 * tau_max(g) * gamma_1(g, nmax),
                                             burn_in=20))
        else:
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
    if full and nmax == FULL_NMAX:  # the paper's 41 × 41 grid
        runs += [plain_grid_run(g, nmax, seed + 1000 * i + 3) for i, g in enumerate(gs) if g in PLAIN_GRID_G]
    return runs


def gamma_1(g, nmax) -> float:
    """The SCE lattice rate of the |n|² = 1 modes (eq:disc integ eq)."""
    G = gamma_sce(g, nmax)
    return float(np.min(G[G > 0]))


def equilibrium_dynamics(g, nmax, seed, dt, *, realizations=EQUILIBRIUM_REALIZATIONS, duration=EQUILIBRIUM_DURATION,
                         burn_in=EQUILIBRIUM_BURN_IN):
    """The dynamics run of g >= EQUILIBRIUM_G: R = `realizations` realizations from exact equilibrium
    states (HMC with SCSA masses, `burn_in` trajectories, seed + 2), no burn-in of the Langevin run,
    duration T = `duration`/Γ_1 (`gamma_1`), lags up to T/2, chunks of min(EQUILIBRIUM_BATCH, ⌈R/2⌉)
    realizations (two workers busy; batched steps cost less per realization), and the control variate of |n|² = 1
    (`validation.engine.control`, companion rate `validation.api.control_rate_default`: the SCSA
    lattice rate)."""
    T = duration / gamma_1(g, nmax)
    return RR.langevin_run(g, nmax, time=T, burn_in=0.0, realizations=realizations, seed=seed,
                           dt=dt, max_lag=T / 2.0, fit_window=FIT_WINDOW, role="dynamics",
                           batch=min(EQUILIBRIUM_BATCH, -(-int(realizations) // 2)),
                           equilibrium=dict(burn_in=burn_in, seed=seed + 2, mass="scsa"),
                           control=dict(K=1, rate=control_rate_default(g, nmax, 1)))


def plain_grid_run(g, nmax, seed):
    """The paper's method (sec:simulations): forward Euler–Maruyama with the products on the plain
    (2n_max+1)² grid (dealias "aliased"), 4 realizations, burn-in 2 τ_max, 4 time units measured;
    the report compares its statics with the exact equilibrium (HMC). dt: the paper takes the
    largest power of 2 below its τ_min estimate and checks stability; at n_max = 20 that step
    blows up within 64 steps, and so does the exact-dealiasing runs' dt (validation.coarse_dt),
    so this run takes coarse_dt / PLAIN_GRID_DT_DIVISOR."""
    return RR.langevin_run(g, nmax, time=4.0, burn_in=2.0 * tau_max(g), realizations=4, seed=seed,
                           dt=coarse_dt(g, nmax) / PLAIN_GRID_DT_DIVISOR,
                           max_lag=1.0, fit_window=FIT_WINDOW, role="plain grid", integrator="euler",
                           dealias="aliased")


def equilibrium_cost(g, nmax) -> float:
    """Core-seconds (`projected_cost`) the equilibrium dynamics rule would cost at g."""
    return projected_cost([equilibrium_dynamics(g, nmax, 0, coarse_dt(g, nmax))])


def projected_cost(runs):
    """Projected core-seconds of a plan: work units × MS_PER_UNIT, scaled by the area of the
    grid the products are taken on ((4 n_max + 1)² exact, (2 n_max + 1)² aliased)."""
    tot = 0.0
    for r in runs:
        m = 4 if r.p.get("dealias", "exact") == "exact" else 2
        area = ((m * r.nmax + 1) / 81.0) ** 2
        tot += RR.work_units(r) * MS_PER_UNIT[r.kind] * 1e-3 * max(area, 0.3)
    return tot


def budget_prefix(items, costs, budget_s) -> list:
    """The leading items (in the given order) whose summed costs fit budget_s (None: all of them)."""
    out, spent = [], 0.0
    for item, cost in zip(items, costs):
        if budget_s is not None and spent + cost > budget_s:
            break
        spent += cost
        out.append(item)
    return out
