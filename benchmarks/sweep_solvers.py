"""Numeric-robustness sweep of the SCE solvers: γ = g·n_max from 0 to 1e12, n_max from 1 to 1e9 and ∞.

Every continuous solve (``sce.solve_continuous``, eq:cont integ eq) and, for n_max <= 256, every
lattice solve on both lattices (``sce.solve_lattice``, eq:disc integ eq) must converge to its stated
tolerance or raise ``sce.ConvergenceError`` carrying its residual.  For n_max = ∞ the column γ is g
itself.  Prints one row per solve, then the worst residual relative to its tolerance and the slowest
solve.  ``tests/test_sce_sweep.py`` (slow) runs the same sweep.

    python benchmarks/sweep_solvers.py                  # the full sweep (lattice up to n_max = 256)
    python benchmarks/sweep_solvers.py --lattice-max 64
"""
import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sce import ConvergenceError, solve_continuous, solve_lattice  # noqa: E402
from sce.continuous import GAMMA_C  # noqa: E402

GAMMAS = (0.0, 1e-6, 1e-3, 0.1, 0.5, GAMMA_C, 2.0, 10.0, 1e3, 1e6, 1e9, 1e12)
NMAXES = (1, 2, 3, 8, 20, 64, 256, 10**3, 10**5, 10**6, 10**9, math.inf)
#: the stated tolerances (max relative residual) of the solvers' defaults
TOL = {"continuous": 1e-11, "box": 1e-12, "disk": 1e-12}


def one(kind, g, nmax):
    """(status, residual, iterations, seconds) of one solve; status "ok" or "ConvergenceError"."""
    t0 = time.perf_counter()
    try:
        sol = solve_continuous(g, nmax) if kind == "continuous" else solve_lattice(g, nmax, kind)
    except ConvergenceError as e:
        return "ConvergenceError", e.residual, e.iterations, time.perf_counter() - t0
    return "ok", sol.residual, sol.iterations, time.perf_counter() - t0


def sweep(lattice_max=256, gammas=GAMMAS, nmaxes=NMAXES):
    """Rows (solver, γ, n_max, g, status, residual, tol, iterations, seconds) of the sweep."""
    rows = []
    for nmax in nmaxes:
        for gam in gammas:
            g = gam / nmax if math.isfinite(nmax) else gam
            kinds = ["continuous"] + (["box", "disk"] if math.isfinite(nmax) and nmax <= lattice_max else [])
            for kind in kinds:
                status, res, it, dt = one(kind, g, nmax)
                rows.append(dict(solver=kind, gamma=gam, nmax=nmax, g=g, status=status, residual=res, tol=TOL[kind],
                                 iterations=it, seconds=dt))
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lattice-max", type=int, default=256, help="largest n_max of the lattice solves (default 256)")
    args = p.parse_args(argv)
    rows = sweep(args.lattice_max)
    print(f"{'solver':>10} {'gamma':>10} {'n_max':>10} {'g':>10} {'status':>16} {'residual':>10} {'tol':>7} "
          f"{'iters':>5} {'seconds':>8}")
    for r in rows:
        print(f"{r['solver']:>10} {r['gamma']:>10.3g} {r['nmax']:>10.3g} {r['g']:>10.3g} {r['status']:>16} "
              f"{r['residual']:>10.2e} {r['tol']:>7.0e} {r['iterations']:>5} {r['seconds']:>8.3f}")
    worst = max(rows, key=lambda r: r["residual"] / r["tol"])
    slow = max(rows, key=lambda r: r["seconds"])
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"# {len(rows)} solves, {len(failed)} ConvergenceError")
    for name, r in (("worst residual", worst), ("slowest solve", slow)):
        print(f"# {name}: {r['solver']} γ = {r['gamma']:.3g}, n_max = {r['nmax']:.3g}: residual {r['residual']:.2e} "
              f"(tol {r['tol']:.0e}), {r['seconds']:.3f} s, {r['status']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
