"""Cost of Γ_dyn/Γ_stat at |n|^2 = 1 to a given error: coupled time-step levels against one dt.

At g = 0.01, n_max = 8 (defaults) each method runs a pilot of R realizations over a short time
(same seed, same burn-in) and gives the jackknife variance per realization of its estimate of
the ratio Γ_dyn/Γ_stat at |n|^2 = 1 (R x s.e.^2):

* single dt at the default step (the etd rule, C = ETD.dt_constant), errors from realizations
  (its O(dt) bias is not in its error);
* coupled levels (validation.multilevel), 2 or 3, from the default step or from the larger coarse
  step C = --big-c (0.1), extrapolated 2 X(h) - X(2h) (the O(dt) bias removed);
* each with and without the control variate of class 1 (validation.engine.control).

Cost per realization: the steps of every level times the per-step cost of its kind of step
(plain, or combining k finer increments), each the median of --repeats timings of one segment
of one chunk, divided by the chunk's realizations. Printed per method: dt (coarse), cost per
realization, variance per realization, realizations needed for the error --error (0.03),
projected CPU seconds and its ratio to the single-dt baseline. The pilot's duration is short: the
projection is for runs of the pilot's duration (variances per realization scale alike with it).

Then the largest stable step at small g (--stab-g, n_max as above): for C = 0.1, 0.2, ... the step
dt = the largest power of 2 <= C / Γ_nl run coupled with dt/2 (a short run, 2 realizations): it
blows up, or its Γ_stat at the top class |n|^2 = 2 n_max^2 is biased, estimated as
2 (X(dt) - X(dt/2)) / X (order 1; the coupled difference has a tiny error), by more than 2 %.

usage: python benchmarks/bench_multilevel.py [--quick] [--g 0.01] [--nmax 8] [--realizations 4]
       [--time 0.25] [--error 0.03] [--big-c 0.1] [--repeats 3] [--stab-g 0.01 0.05]
"""
import argparse
import math
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation import BlowUpError, build_spec  # noqa: E402
from validation.strategies import run_langevin  # noqa: E402
from validation.engine import ensemble  # noqa: E402
from validation.engine.integrators import ETD, pow2_below  # noqa: E402
from validation.engine.lattice import CompactLattice  # noqa: E402
from validation.multilevel import (control_rows, estimate_levels, level_rows, level_specs, rows_normalise,  # noqa: E402
                                   simulate_levels)

WINDOW = (0.0, 2.0)


def step_cost(spec, repeats):
    """Median seconds per step of one chunk of spec (one segment of 256 steps, `repeats` times)."""
    st = ensemble.init_task(spec, 0)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ensemble.run_segment(spec, st, 256)
        ts.append((time.perf_counter() - t0) / 256)
    return float(np.median(ts)), st["count"]


def method(g, nmax, dt, L, control, a, costs):
    """(cost per realization s, variance per realization of the ratio at |n|^2 = 1, dts)."""
    kw = dict(dt=dt, time=a.time, burn_in=a.time / 2, realizations=a.realizations, seed=a.seed,
              control_class=1 if control else 0)
    base = build_spec(g, nmax, **kw)
    specs = level_specs(base, max(L, 2))[-L:] if L > 1 else [base]
    datas = [run_langevin(s) for s in specs]
    lat = CompactLattice(nmax)
    if control:
        rows, lags, norm = [control_rows(d) for d in datas], np.arange(datas[0]["ctl_Ph"].shape[1]) * base.dt * base.control_every, True
    else:
        rows, lags, norm = ([level_rows(lat, d) for d in datas], datas[0]["lag_samples"] * base.dt * base.sample_every,
                            all(rows_normalise(d) for d in datas))
    if L == 1:  # one level: estimate_levels needs two; the level's own values are those of either
        rows = rows * 2
    e = estimate_levels(np.stack(rows, axis=1), lags, WINDOW, normalise=norm)["ratio"]
    err = e.levels_err[-1][0] if L == 1 else e.extrapolated_err[0]
    cost = 0.0
    for s in specs:
        key = (s.dt, getattr(s, "noise_substeps", 1), control)
        if key not in costs:
            costs[key] = step_cost(s, a.repeats)
        c, B = costs[key]
        cost += c * s.total_steps / B
    return cost, a.realizations * err**2, [s.dt for s in specs]


def largest_stable(g, nmax, a):
    """Rows (C, dt, outcome) of the stability scan (module docstring)."""
    gnl = build_spec(g, nmax, realizations=2).gamma_nl
    rows = []
    for C in (0.1, 0.2, 0.4, 0.8, 1.6):
        dt = pow2_below(C / gnl, strict=False)
        try:
            m = simulate_levels(g, nmax, levels=2, dt=dt, time=a.time, burn_in=a.time / 2, realizations=2, seed=a.seed)
        except BlowUpError:
            rows.append((C, dt, "blows up", math.nan))
            continue
        e = m.estimates["gamma_static"]
        bias = 2 * e.difference[0][-1] / e.extrapolated[-1]
        rows.append((C, dt, "biased > 2 %" if abs(bias) > 0.02 else "ok", bias))
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="pilots of 4 realizations over t = 0.25 (a few minutes)")
    p.add_argument("--g", type=float, default=0.01)
    p.add_argument("--nmax", type=int, default=8)
    p.add_argument("--realizations", type=int, default=None)
    p.add_argument("--time", type=float, default=None)
    p.add_argument("--error", type=float, default=0.03)
    p.add_argument("--big-c", type=float, default=0.1)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--stab-g", type=float, nargs="*", default=[0.01, 0.05])
    a = p.parse_args(argv)
    a.realizations = a.realizations or (4 if a.quick else 8)
    a.time = a.time or (0.25 if a.quick else 1.0)
    g, n = a.g, a.nmax
    s0 = build_spec(g, n, realizations=2)
    dt0, big = s0.dt, pow2_below(a.big_c / s0.gamma_nl, strict=False)
    methods = [("single dt, default step", dt0, 1, False), ("single dt + control", dt0, 1, True),
               ("coupled 2 levels", dt0, 2, False), ("coupled 2 levels + control", dt0, 2, True),
               (f"coupled 2 levels, C = {a.big_c:g}", big, 2, False),
               (f"coupled 2 levels, C = {a.big_c:g} + control", big, 2, True),
               (f"coupled 3 levels, C = {a.big_c:g}", big, 3, False),
               (f"coupled 3 levels, C = {a.big_c:g} + control", big, 3, True)]
    if not a.quick:
        methods.insert(4, ("coupled 3 levels", dt0, 3, False))
    print(f"g = {g}, n_max = {n}, default C = {ETD.dt_constant(g, n):.3g} (dt {dt0:.3g}); pilots: R = {a.realizations}, "
          f"t = {a.time} (+{a.time / 2} burn-in); ratio Γ_dyn/Γ_stat at |n|^2 = 1, target error {a.error}")
    print(f"{'method':<36} {'dt':>9} {'s/real':>8} {'var/real':>9} {'R needed':>9} {'CPU s':>9} {'ratio':>7}")
    costs, base_cpu = {}, None
    for name, dt, L, ctl in methods:
        cost, var, dts = method(g, n, dt, L, ctl, a, costs)
        need = max(2, math.ceil(var / a.error**2))
        cpu = need * cost
        base_cpu = base_cpu or cpu
        print(f"{name:<36} {dts[0]:9.3g} {cost:8.3g} {var:9.3g} {need:9d} {cpu:9.3g} {cpu / base_cpu:7.3g}", flush=True)
    print(f"\nlargest stable step (n_max = {n}; coupled dt, dt/2 over t = {a.time}, 2 realizations; bias of Γ_stat at |n|^2 = {2 * n * n})")
    print(f"{'g':>6} {'C':>5} {'dt':>10} {'bias':>9}  outcome")
    for gs in a.stab_g:
        for C, dt, out, bias in largest_stable(gs, n, a):
            print(f"{gs:6g} {C:5g} {dt:10.3g} {bias:9.3g}  {out}", flush=True)
    print(f"CPU time of this benchmark: {time.process_time():.1f} s")


if __name__ == "__main__":
    main()
