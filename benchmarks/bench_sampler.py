"""Speed, memory and efficiency of the HMC sampler (validation.engine.sampler), at g = 0.01.

Table 1, per n_max (each size in its own process, so that its peak memory is its own), one chain,
ε and L tuned in the burn-in (toward acceptance 0.8) and then frozen:
  M          the real-space grid side (exact dealiasing, docs/numerics.md "Exact dealiasing")
  eps, L     the frozen leapfrog step and steps; acc = acceptance of the measured trajectories
  s/traj     seconds per trajectory, median over blocks; s/force = s/traj / (L + 1.5) (a trajectory
             is L forces and about half a force for the energy)
  tau1       integrated autocorrelation time of the shell-1 variance, in trajectories (Sokal window,
             `validation.engine.sampler.integrated_time`; short series: a rough value)
  T(1%)      projected wall time to a 1 % relative error of Γ_stat at shell 1 on one core:
             tau1 · (std/mean of the shell-1 series)² / 0.01² trajectories × s/traj
  peak MB    resource.getrusage maximum resident set size of that process
Then the fitted power p of s/force ∝ (N log N)^p, N = M² grid points.
Table 2 (--masses): the SCE and SCSA mass matrices at g = 0.01, n_max = 20 (and --masses-nmax):
τ_int of shell 1 and independent samples per second, 1/(tau1 · s/traj), on one chain each.

usage: python benchmarks/bench_sampler.py [--nmax 16,32,64,128] [--g 0.01] [--mass scsa|sce] [--masses]
       [--masses-nmax 20] [--no-scaling]
"""
import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation.engine import sampler  # noqa: E402
from validation.engine.model import grid_size  # noqa: E402

#: (burn-in, blocks, trajectories per block) by n_max: about 10 CPU-minutes for 16..128
PLAN = {16: (150, 8, 50), 32: (120, 6, 40), 64: (100, 5, 20), 128: (80, 4, 10), 256: (60, 3, 5)}


def one(g, nmax, mass, plan):
    burn, blocks, per = plan
    spec = dict(g=g, nmax=nmax, dealias="exact", mass=mass, seed=1, realizations=1, eps=None, nleap=None,
                burn_in=burn, tune=True)
    st = sampler.init_chain(spec, 0)
    st = sampler.run_chain(spec, st, burn)
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        st = sampler.run_chain(spec, st, per)
        times.append((time.perf_counter() - t0) / per)
    series = st["series"][None]
    tau, tau_err = sampler.integrated_time(series[..., :1])
    s1 = series[0, :, 0]
    t_traj = statistics.median(times)
    n_traj = tau[0] * (s1.std() / s1.mean()) ** 2 / 0.01**2
    return dict(nmax=nmax, mass=mass, M=grid_size(nmax, "exact"), eps=st["eps"], nleap=st["nleap"],
                acc=st["accepted"] / st["nsamp"], s_traj=t_traj, s_force=t_traj / (st["nleap"] + 1.5),
                tau1=float(tau[0]), tau1_err=float(tau_err[0]), t1pct=n_traj * t_traj,
                peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def child(g, nmax, mass):
    out = subprocess.run([sys.executable, __file__, "--child", f"{g},{nmax},{mass}"], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nmax", default="16,32,64,128")
    ap.add_argument("--g", type=float, default=0.01)
    ap.add_argument("--mass", choices=["sce", "scsa"], default="scsa", help="the mass matrix of table 1")
    ap.add_argument("--masses", action="store_true")
    ap.add_argument("--masses-nmax", default="20")
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--child", default=None)
    a = ap.parse_args()
    if a.child:
        g, nmax, mass = a.child.split(",")
        nmax = int(nmax)
        print(json.dumps(one(float(g), nmax, mass, PLAN.get(nmax, (300, 10, 100)))))
        return
    if not a.no_scaling:
        rows = [child(a.g, int(n), a.mass) for n in a.nmax.split(",")]
        print(f"# HMC sampler, g = {a.g}, mass {a.mass}, exact dealiasing, one chain on one core")
        print(f"{'nmax':>5} {'M':>5} {'eps':>7} {'L':>4} {'acc':>5} {'s/traj':>9} {'s/force':>9} "
              f"{'tau1':>11} {'T(1%) s':>9} {'peak MB':>8}")
        for r in rows:
            print(f"{r['nmax']:5d} {r['M']:5d} {r['eps']:7.4f} {r['nleap']:4d} {r['acc']:5.2f} {r['s_traj']:9.4f} "
                  f"{r['s_force']:9.2e} {r['tau1']:6.2f}±{r['tau1_err']:<4.2f} {r['t1pct']:9.3g} {r['peak_mb']:8.0f}")
        if len(rows) > 1:
            x = np.log([r["M"] ** 2 * math.log(r["M"] ** 2) for r in rows])
            for key in ("s_force", "s_traj"):
                p = np.polyfit(x, np.log([r[key] for r in rows]), 1)[0]
                print(f"# fitted power: {key} ∝ (N log N)^{p:.2f}, N = M²")
    if a.masses:
        print(f"# mass matrices at g = {a.g}: tau1 and independent shell-1 samples per second (one chain)")
        print(f"{'nmax':>5} {'mass':>5} {'eps':>7} {'L':>4} {'acc':>5} {'s/traj':>9} {'tau1':>11} {'indep/s':>9}")
        for n in a.masses_nmax.split(","):
            for mass in ("sce", "scsa"):
                r = child(a.g, int(n), mass)
                print(f"{r['nmax']:5d} {mass:>5} {r['eps']:7.4f} {r['nleap']:4d} {r['acc']:5.2f} {r['s_traj']:9.4f} "
                      f"{r['tau1']:6.2f}±{r['tau1_err']:<4.2f} {1 / (r['tau1'] * r['s_traj']):9.3g}")


if __name__ == "__main__":
    main()
