"""Speed, memory and efficiency of the HMC sampler (validation.engine.sampler), at g = 0.01.

Table 1, per n_max (each size in its own process, so that its peak memory is its own), one chain,
ε and L tuned in the burn-in (toward acceptance 0.8) and then frozen:
  M          the real-space grid side (exact dealiasing, docs/numerics.md "Exact dealiasing")
  eps, L     the frozen leapfrog step and steps; acc = acceptance of the measured trajectories
  s/traj     CPU seconds per trajectory (the process's CPU time: on a shared machine the wall
             clock also counts waits for a core), median over blocks; wall/traj the same in wall
             clock; s/force = s/traj / L (a trajectory is L forces: the end point's energy comes
             from the last force's transforms)
  tau1       integrated autocorrelation time of the shell-1 variance, in trajectories (Sokal window,
             `validation.engine.sampler.integrated_time`; short series: a rough value); not
             measured at the largest sizes (--no-tau-above), whose runs are too short for it
  T(1%)      projected wall time to a 1 % relative error of Γ_stat at shell 1 on one core:
             tau1 · (std/mean of the shell-1 series)² / 0.01² trajectories × s/traj (CPU)
  peak MB    resource.getrusage maximum resident set size of that process
Then the fitted power p of s/force and s/traj ∝ (N log N)^p, N = M² grid points.
Table 2 (--langevin, default on): the Langevin simulator against the sampler at g = 0.01,
n_max = 20 (--langevin-nmax), the simulator's default dt: R realizations started from the sampler's
equilibrium states (no burn-in) run for --langevin-time; the relative standard error of Γ_stat at
shell 1 from their spread, extrapolated to 1 % with error ∝ 1/sqrt(time), gives the Langevin CPU
time to 1 %; the ratio to the sampler's T(1%) is the sampler's speed-up. T·err² of a time average
grows with T up to its asymptote (positive autocorrelation), so from a run not much longer than
the correlation time 1/(2Γ_1) the extrapolation, and the ratio, are lower bounds (T Γ_1 is
printed); the error from R realizations has R - 1 degrees of freedom.
Table 3 (--masses): the SCE and SCSA mass matrices at g = 0.01, n_max = 20 (and --masses-nmax):
τ_int of shell 1 and independent samples per second, 1/(tau1 · s/traj), on one chain each.

usage: python benchmarks/bench_sampler.py [--nmax 16,32,64,128,256] [--g 0.01] [--mass scsa|sce]
       [--no-langevin] [--langevin-time 0.5] [--masses] [--masses-nmax 20] [--no-scaling]
"""
import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation.engine import sampler  # noqa: E402
from validation.engine.model import grid_size  # noqa: E402

#: (burn-in, blocks, trajectories per block) by n_max: about 5 CPU-minutes for 16..256
PLAN = {16: (150, 8, 50), 20: (150, 8, 50), 32: (120, 6, 40), 64: (100, 5, 20), 128: (80, 4, 10),
        256: (16, 2, 2)}


def one(g, nmax, mass, plan, tau=True):
    burn, blocks, per = plan
    spec = dict(g=g, nmax=nmax, dealias="exact", mass=mass, seed=1, realizations=1, eps=None, nleap=None,
                burn_in=burn, tune=True)
    st = sampler.init_chain(spec, 0)
    st = sampler.run_chain(spec, st, burn)
    times, cpus = [], []
    for _ in range(blocks):
        t0, c0 = time.perf_counter(), time.process_time()
        st = sampler.run_chain(spec, st, per)
        times.append((time.perf_counter() - t0) / per)
        cpus.append((time.process_time() - c0) / per)
    series = st["series"][None]
    tau, tau_err = sampler.integrated_time(series[..., :1]) if tau else ([math.nan], [math.nan])
    s1 = series[0, :, 0]
    t_traj = statistics.median(cpus)
    n_traj = tau[0] * (s1.std() / s1.mean()) ** 2 / 0.01**2
    return dict(nmax=nmax, mass=mass, M=grid_size(nmax, "exact"), eps=st["eps"], nleap=st["nleap"],
                acc=st["accepted"] / st["nsamp"], s_traj=t_traj, s_force=t_traj / st["nleap"],
                wall_traj=statistics.median(times),
                tau1=float(tau[0]), tau1_err=float(tau_err[0]), t1pct=n_traj * t_traj,
                peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def child(g, nmax, mass, tau=True):
    out = subprocess.run([sys.executable, __file__, "--child", f"{g},{nmax},{mass},{int(tau)}"],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def langevin(g, nmax, mass, time_, realizations, hmc):
    """Table 2: the Langevin wall time to 1 % at shell 1 against the sampler's (row `hmc`)."""
    from validation import sample, simulate  # noqa: PLC0415
    eq = sample(g, nmax, chains=realizations, trajectories=20, burn_in=100, seed=2, mass=mass)
    states = dict(states=eq.states, g=eq.g, nmax=eq.nmax, dealias=eq.dealias, seed=eq.seed)
    c0 = time.process_time()
    res = simulate(g, nmax, time=time_, initial=states, seed=3)
    cpu = time.process_time() - c0  # one core: every realization stepped in this process
    gam = res.shell.gamma_static[0]
    rel = res.shell.gamma_static_err[0] / gam
    t1 = cpu * (rel / 0.01) ** 2
    x = 2.0 * gam * time_  # T over the correlation time 1/(2Γ_1) of |ξ_1|² (quasi-linear: C(t)² = e^{-2Γt})
    t1_exp = t1 / (1.0 - (1.0 - math.exp(-x)) / x)  # var of a T-mean of an exponentially correlated series
    print(f"# Langevin vs HMC at g = {g}, n_max = {nmax}: Langevin dt = {res.dt:.3g}, {res.steps} steps "
          f"(time {time_:g}, 2 T Γ_1 = {x:.2g}) x {res.realizations} realizations from HMC equilibrium states, "
          f"one core, CPU seconds; T(1%): the 1/sqrt(time) extrapolation (a lower bound), and corrected for an "
          f"exponential autocorrelation of |ξ_1|² with time 1/(2Γ_1)")
    print(f"{'method':>9} {'CPU s':>9} {'rel.err Γ1':>11} {'T(1%) s':>10} {'exp-corr.':>10}")
    print(f"{'langevin':>9} {cpu:9.1f} {rel:11.3g} {t1:10.3g} {t1_exp:10.3g}")
    print(f"{'hmc':>9} {'':>9} {'':>11} {hmc['t1pct']:10.3g}")
    print(f"# ratio Langevin/HMC time to 1 %: {t1 / hmc['t1pct']:.3g}x (lower bound), "
          f"{t1_exp / hmc['t1pct']:.3g}x (exponential autocorrelation)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nmax", default="16,32,64,128,256")
    ap.add_argument("--g", type=float, default=0.01)
    ap.add_argument("--mass", choices=["sce", "scsa"], default="scsa", help="the mass matrix of tables 1 and 2")
    ap.add_argument("--no-tau-above", type=int, default=128, help="no tau1 (hence no T(1%%)) above this n_max")
    ap.add_argument("--no-langevin", action="store_true")
    ap.add_argument("--langevin-nmax", type=int, default=20)
    ap.add_argument("--langevin-time", type=float, default=0.5)
    ap.add_argument("--langevin-realizations", type=int, default=4)
    ap.add_argument("--masses", action="store_true")
    ap.add_argument("--masses-nmax", default="20")
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--child", default=None)
    a = ap.parse_args()
    if a.child:
        g, nmax, mass, tau = a.child.split(",")
        nmax = int(nmax)
        print(json.dumps(one(float(g), nmax, mass, PLAN.get(nmax, (300, 10, 100)), bool(int(tau)))))
        return
    if not a.no_scaling:
        rows = [child(a.g, int(n), a.mass, int(n) <= a.no_tau_above) for n in a.nmax.split(",")]
        print(f"# HMC sampler, g = {a.g}, mass {a.mass}, exact dealiasing, one chain on one core; load average "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(f"{'nmax':>5} {'M':>5} {'eps':>7} {'L':>4} {'acc':>5} {'s/traj':>9} {'wall/traj':>9} {'s/force':>9} "
              f"{'tau1':>11} {'T(1%) s':>9} {'peak MB':>8}")
        for r in rows:
            tau = f"{r['tau1']:6.2f}±{r['tau1_err']:<4.2f}" if math.isfinite(r["tau1"]) else f"{'-':>11}"
            print(f"{r['nmax']:5d} {r['M']:5d} {r['eps']:7.4f} {r['nleap']:4d} {r['acc']:5.2f} {r['s_traj']:9.4f} "
                  f"{r['wall_traj']:9.4f} {r['s_force']:9.2e} {tau} {r['t1pct']:9.3g} {r['peak_mb']:8.0f}")
        if len(rows) > 1:
            x = np.log([r["M"] ** 2 * math.log(r["M"] ** 2) for r in rows])
            for key in ("s_force", "s_traj"):
                p = np.polyfit(x, np.log([r[key] for r in rows]), 1)[0]
                print(f"# fitted power: {key} ∝ (N log N)^{p:.2f}, N = M²")
    if not a.no_langevin:
        langevin(a.g, a.langevin_nmax, a.mass, a.langevin_time, a.langevin_realizations,
                 child(a.g, a.langevin_nmax, a.mass))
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
