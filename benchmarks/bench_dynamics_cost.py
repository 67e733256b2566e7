"""Cost of Γ_dyn/Γ_stat at |n|^2 = 1 to a total error (default 0.03): the dynamics map's method
(coupled time-step levels from a large step, control variate, dt -> 0 extrapolation) against a
single-dt run at the default step rule, measured on a finished map cell.

The variances come from the cell's own realizations (a cell of the dynamics map's largest-scale page,
`validation.report.dynamics_plan.largest_plan`, read from its cache): per realization,

* plain, one level: the spread of the finest level's plain estimate (each realization's normalised
  C(t); what a single-dt run without the control variate measures). Its O(dt) bias is not in its
  error, and neither is the finite-run bias of a per-realization normalised C(t) (see the printed
  plain and controlled values);
* control, one level: the finest level's controlled estimate alone (a single-dt run with the
  control variate);
* the map's method: the controlled dt -> 0 extrapolation; its total error is the statistical part
  (∝ 1/√R) ⊕ the extrapolation term |Q_0 − Q(h)| (does not fall with R). Where that term is above
  the target, a last row projects the refinement's plan (`validation.report.dynamics_plan.refine`,
  without its safety margin: more levels, the term halved per level) from the same variance.

The per-step costs are timed in this run, on this machine (median of --repeats segments of 256
steps of one chunk of each spec, divided by its realizations): the default step's spec and each
coupled level's spec, with and without the control variate. CPU s = realizations needed x
(steps per realization x seconds per step + the sampler's seconds per initial state, one chain of
the cell's trajectories timed here). The ratio column is each method's CPU s over the single-dt baseline's.

usage: python benchmarks/bench_dynamics_cost.py [--g 0.01] [--nmax 8] [--target 0.03] [--repeats 3]
       [--map validation/reports/dynamics/largest/dynamics_map.csv]
       [--cache validation/reports/dynamics/largest/cache]
"""
import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, ".")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_multilevel import step_cost  # noqa: E402

from validation import build_spec, sampling  # noqa: E402
from validation.api import EQUILIBRIUM_BURN_IN  # noqa: E402
from validation.api import control_rate_default  # noqa: E402
from validation.multilevel import level_specs  # noqa: E402
from validation.report import dynamics as D  # noqa: E402
from validation.report import dynamics_plan as DP  # noqa: E402

MAP = "validation/reports/dynamics/largest/dynamics_map.csv"


def single_level(Z, lags, gamma, normalise):
    """The finest level alone as a one-level estimate: (value, jackknife error) of Γ_dyn/Γ_stat."""
    Zf = Z[:, -1:, ...]
    e = D.class_estimates(np.concatenate([Zf, Zf], axis=1), lags, gamma, normalise=normalise)["gamma_dyn_2"]
    return e["value"][0] / gamma[0], e["stat"][0] / gamma[0]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--g", type=float, default=0.01)
    p.add_argument("--nmax", type=int, default=8)
    p.add_argument("--target", type=float, default=0.03)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--map", default=MAP, help="the page's dynamics_map.csv (its cells are planned from it)")
    p.add_argument("--cache", default=None, help="the cells' cache (default: cache/ beside --map)")
    a = p.parse_args(argv)
    cache = a.cache or os.path.join(os.path.dirname(a.map), "cache")
    try:
        cells = [c for c in DP.largest_plan(a.map) if (c.g, c.nmax) == (a.g, a.nmax)]
    except ValueError as e:
        p.exit(2, f"{p.prog}: error: {e}\n")
    data = DP.load_cell(cache, cells[0]) if cells else None
    if data is None:
        p.exit(2, f"{p.prog}: error: no cached cell g = {a.g:g}, n_max = {a.nmax} in {cache}; make it with "
                  f"python -m validation report --dynamics --largest-scale {a.map} --out {os.path.dirname(a.map)}\n")
    c = cells[0]
    R = c.realizations
    gs = np.asarray(data["hmc_gamma"], float)[:1]
    ctl = D.class_estimates(data["Zc"], data["control_lags"], gs, normalise=True)["gamma_dyn_2"]
    s_ml, x_ml = ctl["stat"][0] / gs[0], abs(ctl["value"][0] - ctl["fine"][0]) / gs[0]
    v_plain, s_plain = single_level(data["Z"][..., :1], data["lags"], gs, False)
    v_ctl1, s_ctl1 = single_level(data["Zc"], data["control_lags"], gs, True)
    # the sampler's seconds per initial state (one chain of the cell's trajectories), timed here too
    t0 = time.perf_counter()
    sampling.sample(c.g, c.nmax, chains=1, trajectories=c.trajectories, burn_in=EQUILIBRIUM_BURN_IN, seed=c.seed)
    hmc_per_state = time.perf_counter() - t0

    # per-step costs, timed here: the default step (single dt) and the cell's coupled levels
    T, B = c.time, 4
    rate = control_rate_default(c.g, c.nmax, 1)
    costs = {}

    def per_real(specs):
        s = 0.0
        for sp in specs:
            key = (sp.dt, getattr(sp, "noise_substeps", 1), sp.control_class)
            if key not in costs:
                costs[key] = step_cost(sp, a.repeats)
            sec, chunk = costs[key]
            s += sec / chunk * math.ceil(T / sp.dt)
        return s

    default = build_spec(c.g, c.nmax, time=T, realizations=B)
    default_c = build_spec(c.g, c.nmax, time=T, realizations=B, control_class=1, control_rate=rate)
    coarse = build_spec(c.g, c.nmax, dt=c.dt, time=T, realizations=B, control_class=1, control_rate=rate)
    levels = level_specs(coarse, c.levels)
    t_def, t_defc, t_ml = per_real([default]), per_real([default_c]), per_real(levels)

    tgt = a.target
    rows = []
    # single dt, plain / control: statistical error only (their dt bias is not removed)
    for name, dt, s1, t in (("single dt, default step, plain", default.dt, s_plain, t_def),
                            ("single dt, default step, control", default.dt, s_ctl1, t_defc)):
        need = max(2, math.ceil(R * s1 ** 2 / tgt ** 2))
        rows.append((name, dt, t, R * s1 ** 2, "0", need, need * (t + hmc_per_state)))
    if x_ml < tgt:
        need = max(2, math.ceil(R * s_ml ** 2 / (tgt ** 2 - x_ml ** 2)))
        rows.append((f"map: {c.levels} coupled levels + control", c.dt, t_ml, R * s_ml ** 2, f"{x_ml:.3g}", need,
                     need * (t_ml + hmc_per_state)))
    else:
        rows.append((f"map: {c.levels} coupled levels + control", c.dt, t_ml, R * s_ml ** 2, f"{x_ml:.3g}", None, math.nan))
        # the refinement's plan (`dynamics_plan.refine`: more levels halve the extrapolation term), projected
        Rr, Lr = DP.refine(R, c.levels, math.hypot(s_ml, x_ml), tgt, s_ml, x_ml, safety=1.0)
        t_r = per_real(level_specs(coarse, Lr))
        rows.append((f"planned: {Lr} coupled levels + control", c.dt, t_r, R * s_ml ** 2,
                     f"{x_ml / 2 ** (Lr - c.levels):.3g}", Rr, Rr * (t_r + hmc_per_state)))

    print(f"g = {c.g:g}, n_max = {c.nmax}: Γ_dyn/Γ_stat at |n|^2 = 1, window [0, 2]/Γ_stat, target total error {tgt:g}; "
          f"variances from the cached cell (R = {R}, L = {c.levels}, coarse dt = {c.dt:.4g}, T = {T:.3g}); "
          f"per-step costs timed now")
    print(f"values: plain one level {v_plain:.3f} ± {s_plain:.3f}, controlled one level {v_ctl1:.3f} ± {s_ctl1:.3f}, "
          f"map dt -> 0 {ctl['value'][0] / gs[0]:.3f} ± {math.hypot(s_ml, x_ml):.3f} (stat {s_ml:.3f}, extrapolation {x_ml:.3f})")
    print(f"{'method':<40} {'dt':>10} {'s/real':>8} {'var/real':>9} {'extrap':>7} {'R needed':>9} {'CPU s':>9} {'ratio':>7}")
    base = rows[0][-1]
    for name, dt, t, var, x, need, cpu in rows:
        print(f"{name:<40} {dt:10.4g} {t:8.3g} {var:9.3g} {x:>7} {need if need else '-':>9} {cpu:9.4g} "
              f"{cpu / base:7.3g}")
    if x_ml >= tgt:
        print(f"the map's extrapolation term {x_ml:.3g} is not below the target at L = {c.levels}: the last row is "
              "projected from this cell's variance with the extrapolation term halved per added level (first order)")
    print(f"speed-up of the map's method over the single-dt plain run at equal error: {base / rows[-1][-1]:.3g}x; "
          f"over the single-dt run with the control variate: {rows[1][-1] / rows[-1][-1]:.3g}x")
    print(f"the cell's own record: {data['levels_seconds'] + data['hmc_seconds']:.0f} s of wall time for {R} realizations "
          f"on its run's worker processes (model here: {R * (t_ml + hmc_per_state):.0f} core-s)")
    print(f"CPU time of this benchmark: {time.process_time():.1f} s")


if __name__ == "__main__":
    main()
