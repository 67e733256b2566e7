"""The scaling study: Γ_stat per shell against n_max, the theories' error at each n_max, and the
exponent η of the nonlinear regime.

    python -m validation report --scaling --out DIR [--quick] [--g LIST] [--nmax N] [--workers W]
                                [--seed S] [--dry-run] [--no-progress]

For every coupling g (eq:g definition) and cut-off n_max of the plan, exact equilibrium statics
from the chains of ``validation.sample`` (SCSA mass, ε tuned in the burn-in, fixed trajectories:
a ``"sample"`` run of `validation.report.cache`, cached in DIR/cache/ and resumable), beside the
first-order SCE (eq:disc integ eq) and the screened theory (SCSA) solved on the same lattice and
averaged over the same shells (``validation.bridge.cached_theories``). Writes DIR/scaling.md,
the figures ``scaling_error.png`` (each theory's shell-1 error against n_max),
``scaling_exponent.png`` (the local exponent) and ``scaling_ratio.png`` (sim/theory per shell), and
the tables ``scaling_runs.csv``, ``scaling_shells.csv``, ``scaling_eta.csv`` and ``accuracy.csv``
(columns g, nmax, n, theory, ratio, ratio_err), and the finite-size-scaling section of
``validation.report.fss`` (``eta_estimate.csv``, ``eta_blind.csv``, ``eta_fss.png``). The runs go one after the other and the report is
rewritten after each, so an interrupted study leaves a report of the finished runs with the others
marked as missing.

Estimators.

* Shells: round|n| = n over the box's full plane, Γ_stat and the theories' harmonic means over the
  same modes (docs/numerics.md, "Shells and classes"). Their uneven mode content makes even the
  linear model's shell exponent scatter about 4 by up to ±0.4 (n_max = 8), which is why the data's
  exponent is compared with the theories' at the same shell.
* Local exponent at shell n (2 <= n <= n_max − 1), the centred difference
  x_n = ln(Γ_{n+1}/Γ_{n−1}) / ln((n+1)/(n−1)) of the shell values; for the theories the same
  difference of their shell harmonic means. Γ of a power law c n^p gives x_n = p exactly.
* η from the slope s of a weighted least-squares line through ln(Γ_n/Γ_n^ref) against ln n over
  the fit range n_lo <= n <= n_hi (`fit_range`; weights 1/σ² of ln Γ_n): η = η_ref − s. With
  Γ^ref = n⁴, η_ref = 0 this is the raw estimate 4 − d ln Γ/d ln n; with Γ^ref the SCSA (SCE)
  lattice solution at the same g and n_max, η_ref = 4/(1+√15) (1), so the cut-off and lattice
  distortion that the reference theory shares with the data cancels in the ratio.
* Errors: the shells of one chain are correlated, the chains are independent, so every derived
  quantity (x_n, η) gets a delete-one-chain jackknife error (`jackknife`) from the chains' shell
  variances ⟨|ξ|²⟩ (Γ = 1/(2⟨|ξ|²⟩), eq:Gamma static). The ratio sim/theory carries the sampler's
  standard error of Γ_stat (the theory is exact).

Modules: this one (the plan, the runs, the command), ``scaling_analysis`` (the estimators, one
(g, n_max) point, the theories' shell values), ``scaling_text`` (tables, figures, scaling.md).
"""
from __future__ import annotations

import json
import os
import sys
import time

from ..engine.runner import make_executor, read_checked
from . import cache as RR
from . import fss
from .plan import REPORT_SEED
from .scaling_analysis import (ETA_SCSA, FIT_N_LO, PUBLISHED_ETA, THEORY_ETA, Point, analyse_point,
                               eta_estimate, fit_range, jackknife, local_exponent, theory_shells)
from .scaling_text import draw, headline, report_text, write_tables

__all__ = ["FULL_G", "FULL_NMAX", "QUICK_G", "QUICK_NMAX", "run_parameters", "study_plan", "load_points",
           "write_report", "build_scaling", "run", "ETA_SCSA", "THEORY_ETA", "PUBLISHED_ETA", "FIT_N_LO", "Point",
           "analyse_point", "eta_estimate", "fit_range", "jackknife", "local_exponent", "theory_shells", "headline"]

FULL_G = (0.001, 0.01, 0.1, 1.0)
FULL_NMAX = (16, 32, 64, 128)
QUICK_G = (0.01, 1.0)
QUICK_NMAX = (4, 6, 8)
#: suffix of the cache file that records a failed run (its reason; delete it to retry the run)
FAILED = ".failed"


def run_parameters(g, nmax, quick=False) -> dict:
    """Chains, measured trajectories, burn-in and HMC mass of the study's run at (g, n_max): a fixed
    rule (deterministic cache keys) for a relative error of Γ_stat at shell 1 of about 2% (n_max 16),
    3–4% (32), 5% (64, and 128 at the smallest g) and 7% (128, the other g). The mass is the SCSA's
    (the sampler's default) except at n_max >= 128, where it is the SCE's: the screened lattice solve
    behind the SCSA mass misses its tolerance there (g = 0.001). The chain is exact for either mass."""
    mass = "sce" if nmax >= 128 else "scsa"
    if quick:
        return dict(chains=3, trajectories=30, burn_in=10, mass=mass)
    if nmax <= 16:
        return dict(chains=8, trajectories=300, burn_in=50, mass=mass)
    if nmax <= 32:
        return dict(chains=6, trajectories=80, burn_in=25, mass=mass)
    if nmax <= 64 or g <= min(FULL_G):
        return dict(chains=4, trajectories=60, burn_in=20, mass=mass)
    return dict(chains=4, trajectories=30, burn_in=15, mass=mass)


def study_plan(gs, nmaxs, *, quick=False, seed=REPORT_SEED) -> list:
    """The runs in the order they are run: the smallest g (the one η is estimated from) at every
    n_max first, then the other g by n_max ascending, so that an interrupted study has finished
    what the η estimate and the small lattices need."""
    gs = sorted(set(float(g) for g in gs))
    nmaxs = sorted(set(int(n) for n in nmaxs))
    order = [(gs[0], n) for n in nmaxs] + [(g, n) for n in nmaxs for g in gs[1:]]
    return [RR.sample_run(g, n, seed=int(seed), role="scaling", **run_parameters(g, n, quick))
            for g, n in order]




def load_points(runs, cache_dir):
    pts = []
    for r in runs:
        p = Point(r.g, r.nmax, r)
        k = RR.run_key(r)
        if RR.cached_entry(cache_dir, k):
            p.meta = json.loads(read_checked(os.path.join(cache_dir, k + ".json")))
            p.res = RR.load_result(os.path.join(cache_dir, k + ".npz"))
            analyse_point(p, cache_dir)
        elif os.path.exists(os.path.join(cache_dir, k + FAILED)):
            with open(os.path.join(cache_dir, k + FAILED)) as fh:
                p.failed = fh.read().strip()
        pts.append(p)
    return pts


def write_report(outdir, runs, gs, nmaxs, argv, elapsed, quick):
    """Write scaling.md, the figures and the tables from the finished runs in outdir/cache."""
    points = sorted(load_points(runs, os.path.join(outdir, "cache")), key=lambda p: (p.g, p.nmax))
    write_tables(outdir, points)
    draw(outdir, points, gs, nmaxs)
    with open(os.path.join(outdir, "scaling.md"), "w") as fh:
        fh.write(report_text(points, gs, nmaxs, argv, elapsed, quick))
    fss.update_page(outdir)   # the finite-size-scaling section, from the tables just written
    return points


def build_scaling(outdir, gs, nmaxs, *, quick=False, workers=1, seed=REPORT_SEED, progress=True, argv=(),
                  executor=None):
    """Run (or load) every run of the plan one after the other and write the report; except with
    `quick`, the report is rewritten after each run (an interrupted study leaves a report of the
    finished runs). Returns the list of Point."""
    t0 = time.perf_counter()
    cache = os.path.join(outdir, "cache")
    os.makedirs(cache, exist_ok=True)
    runs = study_plan(gs, nmaxs, quick=quick, seed=seed)
    closer = lambda: None  # noqa: E731
    if executor is None:
        executor, closer = make_executor(workers, None)
    try:
        for r in runs:
            k = RR.run_key(r)
            if not RR.cached_entry(cache, k) and not os.path.exists(os.path.join(cache, k + FAILED)):
                try:
                    RR.execute([r], cache, executor, parallel=False, progress=progress)
                except (ArithmeticError, RuntimeError, ValueError) as e:  # reported; the others still run
                    with open(os.path.join(cache, k + FAILED), "w") as fh:
                        fh.write(f"{type(e).__name__}: {e}")
                    sys.stderr.write(f"validation.report: scaling run g = {r.g:g}, n_max = {r.nmax} failed: {e}\n")
                if not quick:
                    write_report(outdir, runs, gs, nmaxs, list(argv), time.perf_counter() - t0, quick)
        points = write_report(outdir, runs, gs, nmaxs, list(argv), time.perf_counter() - t0, quick)
    finally:
        closer()
    return points


def run(args, argv=()) -> int:
    """The ``--scaling`` command for parsed report arguments; 0, or 2 with a one-line message."""
    gs = tuple(args.g) if args.g else (QUICK_G if args.quick else FULL_G)
    nmaxs = (args.nmax,) if args.nmax else (QUICK_NMAX if args.quick else FULL_NMAX)
    prog = "validation.report"
    if min(nmaxs) < 4:
        sys.stderr.write(f"{prog}: error: --scaling needs --nmax >= 4 (a local exponent), got {min(nmaxs)}\n")
        return 2
    if args.workers < 1:
        sys.stderr.write(f"{prog}: error: --workers must be >= 1, got {args.workers}\n")
        return 2
    if args.dry_run:
        for r in study_plan(gs, nmaxs, quick=args.quick, seed=args.seed):
            q = r.p
            print(f"sample g={r.g:<6g} nmax={r.nmax} chains={q['chains']} traj={q['trajectories']} "
                  f"burn={q['burn_in']} key={RR.run_key(r)}")
        return 0
    try:
        build_scaling(args.out, gs, nmaxs, quick=args.quick, workers=args.workers, seed=args.seed,
                      progress=not args.no_progress, argv=argv)
    except (ValueError, RuntimeError) as e:
        sys.stderr.write(f"{prog}: error: {e}\n")
        return 2
    return 0
