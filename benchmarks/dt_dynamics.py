"""Time-step bias of the dynamics: Γ_dyn at |n|^2 = 1 and at the largest |n| under dt halving.

For each g (n_max = 20 by default): equilibrium initial states from the HMC sampler
(validation.engine.sampler, exact dealiasing), then Langevin runs from those states (no burn-in)
at dt and dt/2 with the same seed:

* |n|^2 = 1 at the default (statics) dt of the etd rule and at half of it, over --steps1 steps at the
  default dt, or with --decays X over X/Γ_1 (Γ_1 the SCE rate); --control measures it with the
  control variate of validation.engine.control (much smaller errors at the same cost);
* the largest class |n|^2 = 2 n_max^2 (the corner modes) at dt_top = the largest power of 2
  <= 0.1/Γ_top (Γ_top the SCE rate there; at the default dt its C(t) is not resolved, Γ_top dt
  of order 1 or more) and at dt_top/2, over 40/Γ_top.

Printed per (g, class): dt, Γ_stat ± s.e., Γ_dyn ± s.e. (fit window 0..2/Γ_stat), the relative
change of Γ_dyn from dt/2 to dt with its error (the two runs treated as independent), and the
stepping wall seconds; at the end the process's CPU time. Runs are short: the errors are stated, and at |n|^2 = 1 the run spans only part of
1/Γ_1 at small g, so the fit there sees the initial part of C(t) only.
usage: python benchmarks/dt_dynamics.py [--g 0.01 0.1 0.5] [--nmax 20] [--realizations 8]
       [--steps1 4096 | --decays X] [--control] [--no-top] [--trajectories 100] [--workers 1]
"""
import argparse
import math
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation import build_spec, simulate  # noqa: E402
from validation.engine import sampler  # noqa: E402
from validation.engine.integrators import pow2_below  # noqa: E402
from validation.engine.lattice import CompactLattice, gamma_sce  # noqa: E402


def equilibrium_states(g, nmax, R, trajectories, seed):
    """R independent HMC chains, `trajectories` each: their final states as a states mapping."""
    # L eps = 1.6, about a quarter period of every mode (the sampler's mass), accepted at n_max = 20
    spec = dict(g=g, nmax=nmax, dealias="exact", seed=seed, realizations=R, eps=0.08, nleap=20,
                burn_in=0, trajectories=trajectories)  # burn_in 0: every trajectory counts in the acceptance
    sts = [sampler.run_chain(spec, sampler.init_chain(spec, r), trajectories) for r in range(R)]
    acc = sum(s["accepted"] for s in sts) / max(1, R * trajectories)
    return dict(states=np.stack([s["q"][0] for s in sts]), g=g, nmax=nmax, dealias="exact", seed=seed), acc


def row(res, k2):
    if res.control is not None and res.control.K == k2:
        c = res.control
        return (c.gamma_static, c.gamma_static_err, c.gamma_dynamic, c.gamma_dynamic_err, res.extra["chunk_step_seconds"])
    c = res.n2class
    i = int(np.searchsorted(c.labels, k2))
    return (c.gamma_static[i], c.gamma_static_err[i], c.gamma_dynamic[i], c.gamma_dynamic_err[i],
            res.extra["chunk_step_seconds"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--g", type=float, nargs="+", default=[0.01, 0.1, 0.5])
    ap.add_argument("--nmax", type=int, default=20)
    ap.add_argument("--realizations", type=int, default=8)
    ap.add_argument("--steps1", type=int, default=4096, help="steps at the default dt of the |n|^2 = 1 runs")
    ap.add_argument("--decays", type=float, default=None, help="|n|^2 = 1 runs of X/Γ_1 instead of --steps1 (lags up to half of it: X >= 6 covers the fit window)")
    ap.add_argument("--control", action="store_true", help="|n|^2 = 1 with the control variate")
    ap.add_argument("--no-top", action="store_true", help="skip the largest class")
    ap.add_argument("--trajectories", type=int, default=100, help="HMC trajectories per chain")
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    n, R = a.nmax, a.realizations
    top = 2 * n * n
    lat = CompactLattice(n)
    print(f"# Γ_dyn under dt halving; n_max = {n}, R = {R} realizations from HMC equilibrium states "
          f"({a.trajectories} trajectories per chain), etd/sce, exact dealiasing, fit window (0, 2)/Γ_stat")
    print(f"{'g':>6} {'|n|^2':>6} {'dt':>10} {'Γdt':>7} {'T':>8} {'Γ_stat':>10} {'±':>8} {'Γ_dyn':>10} {'±':>8} "
          f"{'Γ_dyn(dt)/Γ_dyn(dt/2)-1':>24} {'±':>7} {'step_s':>7}")
    for g in a.g:
        t0 = time.process_time()
        init, acc = equilibrium_states(g, n, R, a.trajectories, seed=11)
        hmc_cpu = time.process_time() - t0
        gam_top = float(gamma_sce(g, n)[lat.n2 == top].mean())
        dt1 = build_spec(g, n).dt
        dt_top = pow2_below(0.1 / gam_top, strict=False)
        gam_1 = float(gamma_sce(g, n)[lat.n2 == 1].mean())
        T1 = a.steps1 * dt1 if a.decays is None else a.decays / gam_1
        cases = [(1, dt1, T1)] + ([] if a.no_top else [(top, dt_top, 40.0 / gam_top)])
        for k2, dt, T in cases:
            rows = []
            for h in (dt, dt / 2):
                res = simulate(g, n, dt=h, time=T, initial=init, seed=5, workers=a.workers,
                               control_class=1 if (a.control and k2 == 1) else 0, max_lag=T / 2 if (k2 == 1 and a.decays) else None)
                rows.append(row(res, k2))
            (d1, de1), (d2, de2) = rows[0][2:4], rows[1][2:4]
            rel = d1 / d2 - 1.0
            rel_err = abs(d1 / d2) * math.hypot(de1 / d1, de2 / d2)
            for h, (s, e, d, de, c) in ((dt, rows[0]), (dt / 2, rows[1])):
                print(f"{g:6g} {k2:6d} {h:10.3g} {s * h:7.2g} {T:8.3g} {s:10.5g} {e:8.2g} {d:10.5g} {de:8.2g} "
                      f"{rel if h == dt else float('nan'):24.4f} {rel_err if h == dt else float('nan'):7.3f} {c:7.1f}",
                      flush=True)
        print(f"# g = {g}: HMC acceptance {acc:.2f}, {hmc_cpu:.1f} CPU s", flush=True)
    print(f"# total {time.process_time() / 60:.1f} CPU-minutes in this process"
          + (" (the workers' own not counted)" if a.workers > 1 else ""))


if __name__ == "__main__":
    main()
