"""Numeric-robustness sweep of the solvers: γ = g·n_max from 0 to 1e12, n_max from 1 to 1e9 and ∞.

SCE: every continuous solve (``sce.solve_continuous``, eq:cont integ eq) and, for n_max <= 256,
every lattice solve on both lattices (``sce.solve_lattice``, eq:disc integ eq).  SCSA (``--screened``):
the screened lattice solver (``sce.screened.solve_screened_lattice``) on both lattices over the same
γ for n_max up to ``--screened-lattice-max``, at γ = 1 for the larger n_max of ``--screened-large``,
and at the first power of 2 n_max whose memory estimate the solver refuses; the continuum SCSA
(``sce.screened.solve_screened_continuous``) at a few (γ, n_max), n_max = ∞ included (there g > 0).
Every solve must converge to its stated tolerance or raise ``sce.ConvergenceError`` carrying its
residual; a solve the memory check refuses before it starts is listed as "refused".  For n_max = ∞
the column γ is g itself.  Prints one row per solve, then per theory the worst residual relative to
its tolerance and the slowest solve.  ``tests/sce/test_sce_sweep.py`` (slow) runs the SCE sweep.

    python benchmarks/sweep_solvers.py                  # the SCE sweep (lattice up to n_max = 256)
    python benchmarks/sweep_solvers.py --lattice-max 64
    python benchmarks/sweep_solvers.py --screened --no-sce   # the SCSA sweep only
"""
import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sce import ConvergenceError, solve_continuous, solve_lattice  # noqa: E402
from sce.continuous import GAMMA_C  # noqa: E402
from sce.checks import machine_memory  # noqa: E402
from sce.kernel import solve_memory  # noqa: E402
from sce.screened import solve_screened_continuous, solve_screened_lattice  # noqa: E402
from sce.screened_lattice import SCREENED_ARRAYS  # noqa: E402

GAMMAS = (0.0, 1e-6, 1e-3, 0.1, 0.5, GAMMA_C, 2.0, 10.0, 1e3, 1e6, 1e9, 1e12)
NMAXES = (1, 2, 3, 8, 20, 64, 256, 10**3, 10**5, 10**6, 10**9, math.inf)
#: the continuum SCSA's points (γ, n_max): a solve takes tens of seconds to minutes, so a few only
SCREENED_CONTINUOUS = ((0.0, 4), (1.0, 4), (1e12, 4), (0.1, 20), (1e-3, math.inf), (1.0, math.inf))
#: the stated tolerances (max relative residual) of the solvers' defaults
TOL = {"continuous": 1e-11, "box": 1e-12, "disk": 1e-12, "scsa-box": 1e-12, "scsa-disk": 1e-12,
       "scsa-continuous": 1e-10}
SOLVERS = {
    "continuous": solve_continuous,
    "box": lambda g, nmax: solve_lattice(g, nmax, "box"),
    "disk": lambda g, nmax: solve_lattice(g, nmax, "disk"),
    "scsa-box": lambda g, nmax: solve_screened_lattice(g, nmax, "box"),
    "scsa-disk": lambda g, nmax: solve_screened_lattice(g, nmax, "disk"),
    "scsa-continuous": solve_screened_continuous,
}


def one(kind, g, nmax):
    """(status, residual, iterations, seconds) of one solve; status "ok", "ConvergenceError" or
    "refused" (the solver's memory check, before anything is allocated; residual NaN)."""
    t0 = time.perf_counter()
    try:
        sol = SOLVERS[kind](g, nmax)
    except ConvergenceError as e:
        return "ConvergenceError", e.residual, e.iterations, time.perf_counter() - t0
    except ValueError as e:
        if "GiB" not in str(e):  # only the memory refusal is an expected outcome
            raise
        return "refused", math.nan, 0, time.perf_counter() - t0
    return "ok", sol.residual, sol.iterations, time.perf_counter() - t0


def _row(kind, gam, nmax):
    g = gam / nmax if math.isfinite(nmax) else gam
    status, res, it, dt = one(kind, g, nmax)
    return dict(solver=kind, gamma=gam, nmax=nmax, g=g, status=status, residual=res, tol=TOL[kind],
                iterations=it, seconds=dt)


def sweep(lattice_max=256, gammas=GAMMAS, nmaxes=NMAXES):
    """Rows (solver, γ, n_max, g, status, residual, tol, iterations, seconds) of the SCE sweep."""
    rows = []
    for nmax in nmaxes:
        for gam in gammas:
            kinds = ["continuous"] + (["box", "disk"] if math.isfinite(nmax) and nmax <= lattice_max else [])
            rows += [_row(kind, gam, nmax) for kind in kinds]
    return rows


def memory_limit_nmax(arrays=SCREENED_ARRAYS):
    """The smallest power of 2 n_max whose screened lattice solve the memory check refuses."""
    nmax = 1
    while solve_memory(nmax, arrays) <= machine_memory():
        nmax *= 2
    return nmax


def sweep_screened(lattice_max=64, large=(128, 256), gammas=GAMMAS, nmaxes=NMAXES, continuous=SCREENED_CONTINUOUS,
                   progress=None):
    """Rows of the SCSA sweep: both screened lattices over `gammas` × the `nmaxes` <= lattice_max,
    at γ = 1 for each n_max of `large`, and at the first power of 2 n_max the memory check refuses
    (`memory_limit_nmax`; refused before anything is allocated); then the continuum SCSA at the (γ,
    n_max) of `continuous`. progress(row) is called after each solve."""
    rows = []

    def add(kind, gam, nmax):
        rows.append(_row(kind, gam, nmax))
        if progress:
            progress(rows[-1])

    for nmax in (n for n in nmaxes if math.isfinite(n) and n <= lattice_max):
        for gam in gammas:
            for kind in ("scsa-box", "scsa-disk"):
                add(kind, gam, nmax)
    for nmax in large:
        for kind in ("scsa-box", "scsa-disk"):
            add(kind, 1.0, nmax)
    add("scsa-box", 1.0, memory_limit_nmax())
    for gam, nmax in continuous:
        add("scsa-continuous", gam, nmax)
    return rows


def _print_row(r):
    print(f"{r['solver']:>15} {r['gamma']:>10.3g} {r['nmax']:>10.3g} {r['g']:>10.3g} {r['status']:>16} "
          f"{r['residual']:>10.2e} {r['tol']:>7.0e} {r['iterations']:>5} {r['seconds']:>8.3f}", flush=True)


def _print_summary(label, rows):
    done = [r for r in rows if r["status"] != "refused"]
    worst = max(done, key=lambda r: r["residual"] / r["tol"])
    slow = max(done, key=lambda r: r["seconds"])
    failed = [r for r in done if r["status"] != "ok"]
    print(f"# {label}: {len(done)} solves, {len(failed)} ConvergenceError, {len(rows) - len(done)} refused (memory)")
    for name, r in (("worst residual", worst), ("slowest solve", slow)):
        print(f"# {label} {name}: {r['solver']} γ = {r['gamma']:.3g}, n_max = {r['nmax']:.3g}: residual "
              f"{r['residual']:.2e} (tol {r['tol']:.0e}), {r['seconds']:.3f} s, {r['status']}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lattice-max", type=int, default=256, help="largest n_max of the SCE lattice solves (default 256)")
    p.add_argument("--screened", action="store_true", help="also sweep the SCSA solvers")
    p.add_argument("--no-sce", action="store_true", help="skip the SCE sweep")
    p.add_argument("--screened-lattice-max", type=int, default=64,
                   help="largest n_max of the full γ sweep of the screened lattices (default 64)")
    p.add_argument("--screened-large", type=int, nargs="*", default=[128, 256],
                   help="larger n_max of the screened lattices, solved at γ = 1 only (default 128 256)")
    args = p.parse_args(argv)
    print(f"{'solver':>15} {'gamma':>10} {'n_max':>10} {'g':>10} {'status':>16} {'residual':>10} {'tol':>7} "
          f"{'iters':>5} {'seconds':>8}")
    summaries = []
    if not args.no_sce:
        rows = sweep(args.lattice_max)
        for r in rows:
            _print_row(r)
        summaries.append(("SCE", rows))
    if args.screened:
        summaries.append(("SCSA", sweep_screened(args.screened_lattice_max, args.screened_large, progress=_print_row)))
    for label, rows in summaries:
        _print_summary(label, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
