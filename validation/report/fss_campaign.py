"""The finite-size-scaling campaign of η: exact statics at the small couplings and large lattices
the estimate of `validation.report.fss` needs, with 16 chains each, planned from the measured
per-trajectory costs before anything runs.

    python -m validation report --scaling --fss --out DIR [--g LIST] [--nmax N] [--budget CORE_HOURS]
                                [--workers W] [--seed S] [--dry-run] [--no-progress]

Runs (`campaign_plan`): g in FSS_G (the bare term g k⁴ negligible over the fit range) × n_max in
FSS_NMAX, each a ``"sample"`` run of `validation.report.cache` (cached in DIR/cache/, checkpointed
per segment, resumable) of FSS_CHAINS chains, the cheap lattices first. ``--budget`` runs the plan's
prefix whose projected cost fits (the rest stays planned); ``--dry-run`` prints each run's projected
core-seconds and memory and the total.

Sizing. The scaling study's estimate at g = 0.001 (4 chains × 60 measured trajectories per run)
has a statistical error of 0.016 (``eta_estimate.csv``, err_stat). The error falls as 1/√(chains ×
trajectories) at a fixed τ_int, and η's statistical error is that of the central (smallest) g
alone (the other couplings enter its systematic budget), so ETA_STAT = 0.003 needs
240 (0.016/0.003)² ≈ 6830 trajectories per run: FSS_CHAINS = 16 chains of FSS_TRAJECTORIES = 430.

Cost (`trajectory_seconds`): core-seconds per trajectory of one chain at each n_max, measured by the
finished runs of DIR's tables (``scaling_runs.csv``, ``fss_runs.csv``: chain seconds / (chains ×
(trajectories + burn-in)), the smallest g at each n_max); an n_max beyond the measured ones is
extrapolated with the cost ratio of the two largest measured sizes per doubling.

Output: ``fss_runs.csv`` and ``fss_shells.csv`` (the scaling study's columns) from the finished runs,
then the finite-size-scaling section of scaling.md, whose shells are those of ``scaling_shells.csv``
with the campaign's replacing them at the same (g, n_max) (`validation.report.fss.read_all_shells`).
"""
from __future__ import annotations

import csv
import math
import os
import sys
import time

from ..checks import sample_memory
from ..engine.runner import make_executor
from . import cache as RR
from . import fss
from .plan import REPORT_SEED, budget_prefix

__all__ = ["FSS_G", "FSS_NMAX", "FSS_CHAINS", "FSS_TRAJECTORIES", "ETA_STAT", "run_parameters", "campaign_plan",
           "trajectory_seconds", "projected_seconds", "run_costs", "within_budget", "build_campaign", "run"]

FSS_G = (1e-4, 3e-4, 1e-3, 3e-3)
FSS_NMAX = (32, 64, 128, 256)
FSS_CHAINS = 16
FSS_TRAJECTORIES = 430
#: the statistical error of η the trajectories are sized for (module docstring)
ETA_STAT = 0.003
#: role of the campaign's runs in the cache (part of their keys: apart from the study's own runs)
ROLE = "fss"


def run_parameters(g, nmax) -> dict:
    """Chains, measured trajectories, burn-in and HMC mass of a campaign run (the burn-in and mass
    rule of the scaling study: the SCE's mass at n_max >= 128, where the screened lattice solve
    behind the SCSA's misses its tolerance)."""
    return dict(chains=FSS_CHAINS, trajectories=FSS_TRAJECTORIES, burn_in=25 if nmax <= 32 else 20,
                mass="sce" if nmax >= 128 else "scsa")


def campaign_plan(gs=FSS_G, nmaxs=FSS_NMAX, *, seed=REPORT_SEED) -> list:
    """The campaign's runs in the order they run: n_max ascending, the smallest g first at each."""
    gs = sorted({float(g) for g in gs})
    nmaxs = sorted({int(n) for n in nmaxs})
    return [RR.sample_run(g, n, seed=int(seed), role=ROLE, **run_parameters(g, n)) for n in nmaxs for g in gs]


def _runs_rows(outdir):
    rows = []
    for name in ("scaling_runs.csv", "fss_runs.csv"):
        try:
            with open(os.path.join(outdir, name), newline="") as fh:
                rows += [r for r in csv.DictReader(fh) if r.get("status") == "done" and r.get("chain_seconds")]
        except OSError:
            pass
    return rows


def trajectory_seconds(outdir) -> dict:
    """{n_max: core-seconds per trajectory of one chain} measured by the finished runs in DIR's
    tables (the smallest g at each n_max); {} when none is finished."""
    best = {}
    for r in _runs_rows(outdir):
        n, g = int(r["nmax"]), float(r["g"])
        per = float(r["chain_seconds"]) / (int(r["chains"]) * (int(r["trajectories"]) + int(r["burn_in"])))
        if n not in best or g < best[n][0]:
            best[n] = (g, per)
    return {n: v[1] for n, v in sorted(best.items())}


def projected_seconds(run, per_trajectory: dict) -> float:
    """Projected core-seconds of a run from `trajectory_seconds` (beyond the largest measured n_max:
    the two largest sizes' cost ratio per doubling; ValueError without two measured sizes)."""
    n = run.nmax
    if n in per_trajectory:
        per = per_trajectory[n]
    else:
        sizes = sorted(per_trajectory)
        if len(sizes) < 2 or n < sizes[-1]:
            raise ValueError(f"no measured per-trajectory cost at n_max = {n} to plan from "
                             f"(measured: {', '.join(map(str, sizes)) or 'none'})")
        a, b = sizes[-2], sizes[-1]
        per_doubling = (per_trajectory[b] / per_trajectory[a]) ** (1.0 / math.log2(b / a))
        per = per_trajectory[b] * per_doubling ** math.log2(n / b)
    p = run.p
    return per * p["chains"] * (p["trajectories"] + p["burn_in"])


def run_costs(runs, cache_dir, per_trajectory) -> list:
    """Projected core-seconds of each run (`projected_seconds`; a finished run costs nothing)."""
    return [0.0 if RR.cached_entry(cache_dir, RR.run_key(r)) else projected_seconds(r, per_trajectory) for r in runs]


def within_budget(runs, cache_dir, per_trajectory, budget_s) -> list:
    """The plan's prefix whose projected cost (finished runs cost nothing) fits budget_s (None: all)."""
    return budget_prefix(runs, run_costs(runs, cache_dir, per_trajectory), budget_s)


def build_campaign(outdir, runs, plan=None, *, workers=1, progress=True):
    """Run (or load) the runs one after the other, then write fss_runs.csv, fss_shells.csv and the
    finite-size-scaling section of scaling.md from every finished run of `plan` (default: the runs)."""
    from .scaling import load_points
    from .scaling_text import write_run_tables

    cache = os.path.join(outdir, "cache")
    os.makedirs(cache, exist_ok=True)
    executor, closer = make_executor(workers, None)
    try:
        for r in runs:
            if not RR.cached_entry(cache, RR.run_key(r)):
                RR.execute([r], cache, executor, parallel=False, progress=progress)
    finally:
        closer()
    points = sorted(load_points(runs if plan is None else plan, cache), key=lambda p: (p.g, p.nmax))
    write_run_tables(outdir, points, prefix="fss")
    fss.update_page(outdir)
    return points


def _fail(msg) -> int:
    sys.stderr.write(f"validation.report: error: {msg}\n")
    return 2


def run(args) -> int:
    """``--scaling --fss``; 0, or 2 with one line."""
    gs = tuple(args.g) if args.g else FSS_G
    nmaxs = (args.nmax,) if args.nmax else FSS_NMAX
    budget = getattr(args, "budget", None)
    if min(nmaxs) < 4:
        return _fail(f"--fss needs --nmax >= 4, got {min(nmaxs)}")
    runs = campaign_plan(gs, nmaxs, seed=args.seed)
    cache = os.path.join(args.out, "cache")
    per = trajectory_seconds(args.out)
    try:
        costs = run_costs(runs, cache, per)
    except ValueError as e:
        return _fail(f"{e}: run the scaling study in {args.out} first")
    if args.dry_run:
        for r, c in zip(runs, costs):
            q = r.p
            mem = sample_memory(r.nmax, q["chains"], q["trajectories"], q["burn_in"], args.workers, q["mass"], False)
            print(f"sample g={r.g:<6g} nmax={r.nmax:<4d} chains={q['chains']} traj={q['trajectories']} "
                  f"burn={q['burn_in']} core-s={c:.0f} memory={mem / 2**30:.2f} GiB key={RR.run_key(r)}"
                  + (" (cached)" if c == 0.0 else ""))
        total = sum(costs)
        print(f"projected: {total:.0f} core-s = {total / 3600:.1f} CPU-hours "
              f"({total / 3600 / max(args.workers, 1):.1f} h on {args.workers} workers); per-trajectory costs "
              f"measured at n_max = {', '.join(map(str, per))} in {args.out}")
        return 0
    todo = budget_prefix(runs, costs, None if budget is None else budget * 3600.0)
    if len(todo) < len(runs):
        sys.stderr.write(f"validation.report: --budget {budget:g} core-hours runs {len(todo)} of {len(runs)} runs; "
                         "the others stay planned\n")
    t0 = time.perf_counter()
    try:
        build_campaign(args.out, todo, runs, workers=args.workers, progress=not args.no_progress)
    except (ValueError, RuntimeError, ArithmeticError) as e:
        return _fail(e)
    sys.stderr.write(f"validation.report: fss campaign: {len(todo)} runs in {time.perf_counter() - t0:.0f} s\n")
    return 0
