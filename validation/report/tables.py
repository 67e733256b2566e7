"""The CSV tables of a report: statics per shell, dynamics per class, and every run."""
from __future__ import annotations

import csv
import math
import os

from . import cache as RR

__all__ = ["RUNS_HEADER", "write_csv", "runs_rows", "statics_table", "dynamics_table", "largest_table",
           "plain_grid_table", "write_tables"]

RUNS_HEADER = ["kind", "role", "g", "nmax", "integrator", "dealias", "dt", "steps", "realizations", "seed",
               "wall_seconds", "version", "key"]


def write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def runs_rows(plan_runs, results_by_key):
    """One row per run (columns RUNS_HEADER) from its resolved parameters and result metadata."""
    rows = []
    for r in plan_runs:
        k = RR.run_key(r)
        meta = results_by_key[k][1]
        sp = meta["resolved"]
        if r.kind == "langevin":
            method, dt, steps = (sp["integrator"] + "/" + sp["operator"], f"{sp['dt']:.4g}",
                                 f"{sp['steps']} (+{sp['burn_in_steps']})")
        elif r.kind == "sample":  # validation.sample: ε and L tuned in the burn-in
            method, dt, steps = (f"HMC {sp['mass']} mass, tuned", "ε tuned",
                                 f"{sp['trajectories']} (+{sp['burn_in']} traj.)")
        elif r.kind == "hmc":
            method, dt, steps = (f"HMC L={sp['nleap']}", f"ε={sp['eps']:g}",
                                 f"{sp['trajectories']}×{sp['nleap']} (+{sp['burn_in']} traj.)")
        else:
            raise ValueError(f"unknown run kind {r.kind!r}")
        role = (r.role + (", from equilibrium" if "equilibrium" in sp else "")
                + (f", control variate |n|² = {dict(sp['control'])['K']}" if "control" in sp else ""))
        rows.append([r.kind, role, f"{r.g:g}", r.nmax, method, sp["dealias"], dt, steps,
                     sp["chains"] if r.kind == "sample" else sp["realizations"],
                     sp["seed"], float(meta["wall_seconds"]), meta["version"], k])
    return rows


def statics_table(results, names):
    """(header, rows) of table_statics.csv: per g and shell, Γ_stat, the Langevin Γ_stat and
    each theory's shell value with sim/theory."""
    hdr = ["g", "n", "gamma_stat", "gamma_stat_err", "source", "gamma_stat_langevin", "gamma_stat_langevin_err"]
    for nm in names:
        hdr += [f"gamma_{nm}", f"ratio_{nm}", f"ratio_{nm}_err"]
    rows = []
    for gr in results:
        st = gr.statics
        for i, k in enumerate(st.shells):
            r = [gr.g, int(k), st.gamma.value[i], st.gamma.err[i], st.source, st.gamma_langevin.value[i],
                 st.gamma_langevin.err[i]]
            for nm in names:
                c = gr.theories[nm]
                r += [c.shell[i], c.static_ratio.value[i], c.static_ratio.err[i]]
            rows.append(r)
    return hdr, rows


def dynamics_table(results, names):
    """(header, rows) of table_dynamics.csv: per g and exact |n|² class, Γ_dyn, Γ_stat of the same
    run, their ratio, the initial rate, the departures from one exponential and each theory."""
    hdr = ["g", "n2", "gamma_dyn", "gamma_dyn_err", "gamma_stat", "gamma_stat_err", "ratio_dyn_stat",
           "ratio_dyn_stat_err", "gamma_initial", "gamma_initial_err", "dep1", "dep1_err", "dep2", "dep2_err"]
    for nm in names:
        hdr += [f"gamma_{nm}", f"ratio_dyn_{nm}", f"ratio_dyn_{nm}_err"]
    rows = []
    for gr in results:
        dy = gr.dynamics
        cols = (dy.gamma_dyn, dy.gamma_stat, dy.ratio, dy.gamma_initial) + dy.departure
        for j, n2 in enumerate(dy.n2):
            r = [gr.g, int(n2)]
            for e in cols:
                r += [e.value[j], e.err[j]]
            for nm in names:
                c = gr.theories[nm]
                r += [c.cls[j], c.dynamic_ratio.value[j], c.dynamic_ratio.err[j]]
            rows.append(r)
    return hdr, rows


def largest_table(results):
    """(header, rows) of table_largest.csv: per g the |n|² = 1 class against the exact Γ_stat."""
    hdr = ["g", "equilibrium_start", "realizations", "duration", "gamma_dyn", "gamma_dyn_err", "gamma_stat_hmc",
           "gamma_stat_hmc_err", "ratio_dyn_stat", "ratio_dyn_stat_err", "dep2", "dep2_err", "control_variate",
           "gamma_dyn_plain", "gamma_dyn_plain_err", "variance_ratio"]
    rows = []
    for gr in results:
        ls = gr.largest
        if ls is not None:
            plain = (ls.plain_gamma_dyn.value[0], ls.plain_gamma_dyn.err[0]) if ls.control else (math.nan, math.nan)
            rows.append([gr.g, int(ls.equilibrium), ls.realizations, ls.duration]
                        + [x for e in (ls.gamma_dyn, ls.gamma_stat, ls.ratio, ls.departure) for x in (e.value[0], e.err[0])]
                        + [int(ls.control), *plain, ls.variance_ratio])
    return hdr, rows


def plain_grid_table(results):
    """(header, rows) of table_plain_grid.csv: per g run and shell, the plain-grid Γ_stat and its
    relative deviation from the exact (HMC) one."""
    hdr = ["g", "n", "dt", "gamma_stat_plain", "gamma_stat_plain_err", "deviation", "deviation_err"]
    rows = []
    for gr in results:
        pg = gr.plain
        if pg is not None:
            for i, k in enumerate(gr.statics.shells):
                rows.append([gr.g, int(k), pg.dt, pg.gamma.value[i], pg.gamma.err[i], pg.deviation.value[i],
                             pg.deviation.err[i]])
    return hdr, rows


def write_tables(outdir, results, names, runs_table):
    """table_statics.csv, table_dynamics.csv, table_largest.csv, table_plain_grid.csv (where those
    were measured) and runs.csv in outdir."""
    write_csv(os.path.join(outdir, "table_statics.csv"), *statics_table(results, names))
    write_csv(os.path.join(outdir, "table_dynamics.csv"), *dynamics_table(results, names))
    for name, table in (("table_largest.csv", largest_table), ("table_plain_grid.csv", plain_grid_table)):
        hdr, rows = table(results)
        if rows:
            write_csv(os.path.join(outdir, name), hdr, rows)
    write_csv(os.path.join(outdir, "runs.csv"), RUNS_HEADER, runs_table)
