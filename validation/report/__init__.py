"""The validation report: sec:simulations of the paper regenerated, with the solved SCE (and the
screened SCSA) drawn beside the simulation, and the theories' errors measured.

    python -m validation.report --out DIR [--quick] [--g LIST] [--nmax N] [--workers W]
                                [--scheduler ADDRESS] [--seed S] [--statics hmc|langevin]
                                [--dry-run] [--no-progress]

writes DIR/report.md, PNG figures and CSV tables beside it, and caches every simulation in
DIR/cache/ (keyed by its parameters: a rerun only redraws, an interrupted run resumes).

Contents (figure numbers as in the paper): Fig. 1 static structure factor (eq:static fit fits,
n^-3/n^-4 guides, SCE discrete-shell and continuous lines, SCSA); Fig. 2 C_n(t) at g = 0.5 with
exponential fits; Fig. 3 Γ_dyn (eq:Gamma fit); Fig. 4 Γ_dyn/Γ_stat per exact |n|² class with the
initial decay rate (= Γ_stat exactly) and the departure of C(t) from one exponential; Fig. 5
C(g), A(g) with eq:A heuristic; Fig. 6 the theories' accuracy, sim/theory per shell; a table of
every run. All verdicts in the text are generated from the numbers.

Simulations: dynamics from the Langevin simulator (``validation.simulate``, ETD with the SCE
operator, exact dealiasing, dt = ``validation.coarse_dt``); statics by default from exact Hybrid Monte
Carlo of the same equilibrium density exp(-2E) (``validation.report_hmc``: no time-step bias, and the
only way to reach a 5% error on Γ_stat at n = 1 for small g within the budget), with the Langevin
statics shown beside it as a check of the dynamics' dt bias (docs/numerics.md, "Time-step bias").

Modules: ``plan`` (the runs and their cache keys), ``analysis`` (the typed numbers), ``figures``,
``text`` (report.md), ``tables`` (the CSVs); this package runs them (:func:`build_report`) and is
the command line (:func:`main`).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

from sce.analysis import regime
from sce.theories import labels
from sce.cli_util import INTERRUPTED, ArgumentParser, HelpFormatter, output_directory, positive_number_list

from ..bridge import cached_theories
from ..engine.runner import InlineExecutor, make_executor

from . import cache as RR
from . import dynamics_headline
from .analysis import QI_MAX_GDT, GResult, analyse
from .figures import draw_all, n_cont
from .plan import REPORT_SEED, EQUILIBRIUM_G, EQUILIBRIUM_REALIZATIONS, FIT_WINDOW, FULL_G, FULL_NMAX, MS_PER_UNIT, QUICK_G, QUICK_NMAX, plan, projected_cost
from .tables import runs_rows, write_tables
from .text import report_text

__all__ = ["QUICK_G", "QUICK_NMAX", "FULL_G", "FULL_NMAX", "FIT_WINDOW", "QI_MAX_GDT", "MS_PER_UNIT",
           "GResult", "plan", "projected_cost", "analyse", "build_report", "add_arguments", "run", "main"]

PROG = "validation.report"


def build_report(outdir, gs, nmax, *, quick=False, workers=2, scheduler=None, seed=REPORT_SEED,
                 statics="hmc", progress=True, tiny=False, argv=(), executor=None, equilibrium_g=EQUILIBRIUM_G,
                 equilibrium_realizations=EQUILIBRIUM_REALIZATIONS):
    """Run (or load from DIR/cache) the plan, analyse, draw, write the CSVs and DIR/report.md.
    Returns the list of GResult, one per g."""
    t0 = time.perf_counter()
    os.makedirs(outdir, exist_ok=True)
    cache = os.path.join(outdir, "cache")
    runs = plan(gs, nmax, quick=quick, seed=seed, statics=statics, tiny=tiny, equilibrium_g=equilibrium_g,
                equilibrium_realizations=equilibrium_realizations)
    closer = lambda: None  # noqa: E731
    if executor is None:
        executor, closer = make_executor(workers, scheduler, tasks=sum(r.p["realizations"] for r in runs))
    try:
        parallel = not isinstance(executor, InlineExecutor)  # threads only help with real workers
        got = RR.execute(runs, cache, executor, parallel=parallel, progress=progress)
    finally:
        closer()
    results, missing_all = [], {}
    for g in gs:
        g = float(g)
        of_g = {r.role: got[RR.run_key(r)] for r in runs if r.g == g}
        L, Lm = of_g["dynamics"]
        H, Hm = of_g.get("statics", (None, None))
        P = of_g.get("plain grid", (None, None))[0]
        th, miss, cont = cached_theories(g, nmax, cache, n_cont(nmax))
        missing_all.update(miss)
        results.append(analyse(g, nmax, regime(g, nmax), L, Lm, H, Hm, th, miss, cont, P))
    names = [nm for nm in labels() if all(nm in gr.theories for gr in results)]
    missing_names = {nm: why for nm, why in missing_all.items() if nm not in names}
    draw_all(outdir, results, names)
    runs_table = runs_rows(runs, got)
    write_tables(outdir, results, names, runs_table)
    text = report_text(results, names, missing_names, runs_table, list(argv), time.perf_counter() - t0,
                       dynamics_block=dynamics_headline.lines(outdir))
    with open(os.path.join(outdir, "report.md"), "w") as fh:
        fh.write(text)
    return results


# ------------------------------------------------------------------------------------------
def add_arguments(p):
    """The report's options on parser p."""
    p.add_argument("--out", required=True, help="output directory (report.md, figures, cache/)")
    p.add_argument("--quick", action="store_true", help=f"g = {QUICK_G}, n_max = {QUICK_NMAX}, short runs")
    p.add_argument("--g", type=positive_number_list, default=None,
                   help=f"comma-separated couplings g (eq:g definition); default {FULL_G}")
    p.add_argument("--nmax", type=int, default=None, help=f"cut-off n_max >= 2; default {FULL_NMAX}")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--scheduler", default=None, help="dask.distributed scheduler address")
    p.add_argument("--seed", type=int, default=REPORT_SEED, help=f"base seed of the realizations (default {REPORT_SEED})")
    p.add_argument("--statics", choices=["hmc", "langevin"], default="hmc",
                   help="sampler of the statics: exact HMC (default) or the Langevin dynamics runs")
    p.add_argument("--equilibrium-from", type=float, default=EQUILIBRIUM_G, metavar="G",
                   help=f"start the dynamics from exact equilibrium states, sized to resolve |n|^2 = 1, at g >= G "
                        f"(default {EQUILIBRIUM_G:g}; smaller G costs the CPU-hours the report states: use "
                        "--scheduler)")
    p.add_argument("--equilibrium-realizations", type=int, default=EQUILIBRIUM_REALIZATIONS, metavar="N",
                   help=f"realizations of each equilibrium-started dynamics run (default {EQUILIBRIUM_REALIZATIONS}; "
                        "§ 4b of the report states how many resolve |n|^2 = 1)")
    p.add_argument("--dry-run", action="store_true", help="print the plan and its projected cost")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--tiny", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--scaling", action="store_true",
                   help="the scaling study instead (validation.report.scaling): Γ_stat against n_max, the "
                        "theories' shell-1 error and the exponent η; --nmax then selects one n_max")
    p.add_argument("--fss", action="store_true",
                   help="--scaling: the finite-size-scaling campaign of η (validation.report.fss_campaign): "
                        "g = 1e-4 … 3e-3 × n_max = 32 … 256, 16 chains each, planned from the measured costs")
    p.add_argument("--budget", type=float, default=None, metavar="CORE_HOURS",
                   help="--scaling --fss: run only the plan's first runs whose projected cost fits; --dynamics: "
                        "only the cheapest uncached cells that fit (the others shown as missing)")
    p.add_argument("--refine", default=None, metavar="MAP_CSV",
                   help="--dynamics: size each cell's realizations and levels so that its classes |n|^2 >= 2 reach a "
                        "total error of 0.02, from the errors of the map MAP_CSV (a dynamics_map.csv of these cells)")
    p.add_argument("--dynamics", action="store_true", help="the dynamics map instead (validation.report.dynamics)")
    p.add_argument("--levels", type=int, default=None, help="--dynamics: coupled dt levels per cell (>= 2)")
    p.add_argument("--windows", type=positive_number_list, default=None, help="--dynamics: fit windows, units 1/Γ_stat")
    p.add_argument("--largest-scale", default=None, metavar="MAP_CSV",
                   help="--dynamics: the cells g = 0.01, 0.02, 0.05 × n_max = 4, 8 with the realizations that bring "
                        "the |n|^2 = 1 ratio to a total error of 0.03, sized from the errors of the map MAP_CSV "
                        "(a dynamics_map.csv)")
    p.add_argument("--headline", action="store_true",
                   help="rewrite only the dynamics block of DIR/report.md's headline from the maps in DIR/dynamics/ "
                        "(no run; the block a report build writes)")
    p.add_argument("--cached-only", action="store_true",
                   help="--dynamics: write the page from the cached cells only (the others are listed as missing)")
    return p


def _fail(message) -> int:
    sys.stderr.write(f"{PROG}: error: {message}\n")
    return 2


def _print_plan(runs, workers):
    for r in runs:
        s = RR.resolved(r)
        print(f"{r.kind:8s} g={r.g:<6g} nmax={r.nmax} units={RR.work_units(r):.3g} "
              + (f"dt={s['dt']:.3g} steps={s['steps']} burn={s['burn_in_steps']} R={s['realizations']}"
                 if r.kind == "langevin" else f"traj={s['trajectories']} R={s['realizations']}"))
    cost = projected_cost(runs)
    print(f"projected: {cost:.0f} core-s ({MS_PER_UNIT['langevin']:g} ms per Langevin realization-step, "
          f"{MS_PER_UNIT['hmc']:g} ms per HMC force at n_max = 20 on an unshared machine, scaled by grid "
          f"area), i.e. {cost / max(workers, 1) / 60:.1f} min on {workers} workers")


def run(args, argv=()) -> int:
    """Run the report for parsed `args` (see add_arguments); argv is the command line quoted in
    report.md. Returns the exit status: 0, or 2 with a one-line message on stderr."""
    if not args.dry_run:
        try:
            output_directory("--out", args.out)  # before any work, not after it
        except ValueError as e:
            return _fail(e)
    if getattr(args, "headline", False):
        md = os.path.join(args.out, "report.md")
        try:
            changed = dynamics_headline.refresh(md, args.out)
        except ValueError as e:
            return _fail(e)
        sys.stderr.write(f"{md}: dynamics headline {'rewritten' if changed else 'unchanged'}\n")
        return 0
    if getattr(args, "fss", False) and not args.scaling:
        return _fail("--fss goes with --scaling")
    budget = getattr(args, "budget", None)
    if budget is not None and not (args.dynamics or getattr(args, "fss", False)):
        return _fail("--budget goes with --scaling --fss or --dynamics")
    if budget is not None and not (budget > 0 and math.isfinite(budget)):
        return _fail(f"--budget must be a positive number of core-hours, got {budget:g}")
    if getattr(args, "refine", None) and not args.dynamics:
        return _fail("--refine goes with --dynamics")
    if args.scaling and getattr(args, "fss", False):
        from . import fss_campaign
        return fss_campaign.run(args)
    if args.scaling:
        from . import scaling
        return scaling.run(args, argv)
    if args.dynamics:
        from . import dynamics
        return dynamics.run(args, argv)
    gs = args.g or (QUICK_G if args.quick or args.tiny else FULL_G)
    nmax = args.nmax or (QUICK_NMAX if args.quick or args.tiny else FULL_NMAX)
    if nmax < 2:
        return _fail(f"--nmax must be an integer >= 2, got {nmax}")
    if not args.equilibrium_from >= 0:
        return _fail(f"--equilibrium-from must be a number >= 0, got {args.equilibrium_from}")
    if args.equilibrium_realizations < 2:
        return _fail(f"--equilibrium-realizations must be an integer >= 2, got {args.equilibrium_realizations}")
    if args.workers < 1:
        return _fail(f"--workers must be >= 1, got {args.workers}")
    try:
        if args.dry_run:
            _print_plan(plan(gs, nmax, quick=args.quick, seed=args.seed, statics=args.statics, tiny=args.tiny,
                             equilibrium_g=args.equilibrium_from,
                             equilibrium_realizations=args.equilibrium_realizations), args.workers)
            return 0
        build_report(args.out, gs, nmax, quick=args.quick, workers=args.workers, scheduler=args.scheduler,
                     seed=args.seed, statics=args.statics, progress=not args.no_progress, tiny=args.tiny,
                     argv=argv, equilibrium_g=args.equilibrium_from,
                     equilibrium_realizations=args.equilibrium_realizations)
    except (ValueError, RuntimeError) as e:
        return _fail(e)
    sys.stderr.write(f"report written to {os.path.join(args.out, 'report.md')}\n")
    return 0


def interrupted_message(args) -> str:
    """What to say when the report is stopped by Ctrl-C: every finished run is cached, the
    unfinished ones checkpointed, in DIR/cache/."""
    return f"interrupted; rerun the same command to resume from {os.path.join(args.out, 'cache')}"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = ArgumentParser(prog=PROG, usage="python -m validation.report --out DIR [options]",
                       description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter)
    args = add_arguments(p).parse_args(argv)
    try:
        return run(args, argv)
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: {interrupted_message(args)}\n")
        return INTERRUPTED
