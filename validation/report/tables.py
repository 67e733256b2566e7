"""The CSV tables of a report: statics per shell, dynamics per class, and every run."""
from __future__ import annotations

import csv
import math
import os

from . import cache as RR

__all__ = ["RUNS_HEADER", "write_csv", "runs_rows", "runs_display", "statics_table", "dynamics_table", "largest_table",
           "plain_grid_table", "write_tables"]

#: the columns of runs.csv: numbers in numeric columns (empty where a column does not apply),
#: annotations in their own columns. dt: the Langevin time step; eps: the fixed leapfrog step of an
#: hmc run (a sample run tunes it: eps_tuned); steps and burn_in: time steps (langevin) or
#: trajectories (hmc, sample: unit), nleap leapfrog steps per trajectory of an hmc run.
RUNS_HEADER = ["kind", "role", "from_equilibrium", "control_class", "g", "nmax", "integrator", "dealias", "dt",
               "eps", "eps_tuned", "steps", "burn_in", "unit", "nleap", "realizations", "seed", "wall_seconds",
               "version", "key"]


def write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def runs_rows(plan_runs, results_by_key) -> list[dict]:
    """One row per run ({column of RUNS_HEADER: value}) from its resolved parameters and result metadata."""
    rows = []
    for r in plan_runs:
        k = RR.run_key(r)
        meta = results_by_key[k][1]
        sp = meta["resolved"]
        row = dict.fromkeys(RUNS_HEADER, "")
        if r.kind == "langevin":
            row.update(integrator=sp["integrator"] + "/" + sp["operator"], dt=float(sp["dt"]), steps=int(sp["steps"]),
                       burn_in=int(sp["burn_in_steps"]), unit="steps")
        elif r.kind == "sample":  # validation.sample: ε and L tuned in the burn-in
            row.update(integrator=f"HMC {sp['mass']} mass", eps_tuned=True, steps=int(sp["trajectories"]),
                       burn_in=int(sp["burn_in"]), unit="trajectories")
        elif r.kind == "hmc":
            row.update(integrator="HMC", eps=float(sp["eps"]), eps_tuned=False, steps=int(sp["trajectories"]),
                       burn_in=int(sp["burn_in"]), unit="trajectories", nleap=int(sp["nleap"]))
        else:
            raise ValueError(f"unknown run kind {r.kind!r}")
        row.update(kind=r.kind, role=r.role, from_equilibrium="equilibrium" in sp,
                   control_class=int(dict(sp["control"])["K"]) if "control" in sp else "",
                   g=float(r.g), nmax=int(r.nmax), dealias=sp["dealias"],
                   realizations=int(sp["chains"] if r.kind == "sample" else sp["realizations"]),
                   seed=int(sp["seed"]), wall_seconds=float(meta["wall_seconds"]), version=meta["version"], key=k)
        rows.append(row)
    return rows


def runs_display(row: dict) -> list:
    """A runs.csv row in words, for the report's runs table: kind, role (with its start and
    control variate), g, n_max, method, dealiasing, step size, steps (+burn-in), realizations, seed,
    wall seconds, version, key."""
    role = (row["role"] + (", from equilibrium" if row["from_equilibrium"] else "")
            + (f", control variate |n|² = {row['control_class']}" if row["control_class"] != "" else ""))
    if row["kind"] == "langevin":
        method, step, steps = row["integrator"], f"{row['dt']:.4g}", f"{row['steps']} (+{row['burn_in']})"
    elif row["eps_tuned"]:
        method, step, steps = row["integrator"] + ", tuned", "ε tuned", f"{row['steps']} (+{row['burn_in']} traj.)"
    else:
        method, step = f"{row['integrator']} L={row['nleap']}", f"ε={row['eps']:g}"
        steps = f"{row['steps']}×{row['nleap']} (+{row['burn_in']} traj.)"
    return [row["kind"], role, f"{row['g']:g}", row["nmax"], method, row["dealias"], step, steps,
            row["realizations"], row["seed"], f"{row['wall_seconds']:.1f}", row["version"], row["key"]]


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
    write_csv(os.path.join(outdir, "runs.csv"), RUNS_HEADER, [[r[h] for h in RUNS_HEADER] for r in runs_table])
