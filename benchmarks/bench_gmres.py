"""GMRES inside the lattice Newton–Krylov solve: ``sce.newton.gmres`` (restarted, classical
Gram–Schmidt twice, numpy reductions) against ``scipy.sparse.linalg.gmres``, with BLAS threads
pinned to one.

Prints, for n_max = 20, 64, 128 (box lattice, g = 0.1), the median wall time of
``sce.lattice.solve_lattice`` over REPEATS interleaved runs with each GMRES (after a warm-up), their ratio, the Jacobian products,
and the max relative difference of the two Γ arrays (both solves meet tol = 1e-12).

    python benchmarks/bench_gmres.py [--repeats 5] [--nmax 20,64,128]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from scipy.sparse.linalg import LinearOperator, gmres

import sce.lattice
from sce.lattice import solve_lattice
from sce.newton import gmres as hand_gmres


def scipy_gmres(matvec, b, rtol, restart, max_matvec):
    """``scipy.sparse.linalg.gmres`` with the interface of ``sce.newton.gmres`` (x0 = 0, restart
    min(restart, size), at most max_matvec // restart cycles); returns (x, inner iterations)."""
    count = [0]

    def callback(_):
        count[0] += 1

    restart = min(restart, b.size)
    A = LinearOperator((b.size, b.size), matvec=matvec, dtype=float)
    x, _info = gmres(A, b, rtol=rtol, atol=0.0, restart=restart, maxiter=max(1, max_matvec // restart),
                     callback=callback, callback_type="pr_norm")
    return x, count[0]


def timed(nmax, repeats):
    """Median wall times of the two GMRES, interleaved (after one untimed warm-up solve that builds
    the cached kernels), and the last solution of each."""
    solve_lattice(0.1, nmax, "box")
    times = {"scipy": [], "hand": []}
    sols = {}
    for _ in range(repeats):
        for name, solver in (("scipy", scipy_gmres), ("hand", hand_gmres)):
            sce.lattice.gmres = solver
            t0 = time.perf_counter()
            sols[name] = solve_lattice(0.1, nmax, "box")
            times[name].append(time.perf_counter() - t0)
    sce.lattice.gmres = hand_gmres
    return {k: (float(np.median(v)), sols[k]) for k, v in times.items()}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--nmax", default="20,64,128")
    a = p.parse_args(argv)
    print(f"{'n_max':>6} {'scipy [s]':>10} {'hand [s]':>10} {'hand/scipy':>10} {'Jv scipy':>9} {'Jv hand':>8}"
          f" {'max rel dΓ':>11}")
    with threadpool_limits(1):
        for nmax in (int(v) for v in a.nmax.split(",")):
            runs = timed(nmax, a.repeats)
            (ts, s), (th, h) = runs["scipy"], runs["hand"]
            d = float(np.nanmax(np.abs(h.values / s.values - 1)))
            print(f"{nmax:>6} {ts:>10.4f} {th:>10.4f} {th / ts:>10.3f} {s.krylov_iterations:>9} "
                  f"{h.krylov_iterations:>8} {d:>11.2e}", flush=True)


if __name__ == "__main__":
    main()
