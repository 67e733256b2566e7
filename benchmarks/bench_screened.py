"""Time the lattice SCSA solver (sce.screened_lattice) at n_max = 16, 32, 64, 128 (goal: 128 <= 30 s).

Prints median wall time over repeats, the bare-SCE lattice solve (its default start, included in
the SCSA time) as the baseline measured in the same run, peak traced memory (tracemalloc, numpy
buffers included), Newton/GMRES counts and the final residual.

    python benchmarks/bench_screened.py [repeats]
"""
import os
import statistics
import sys
import time
import tracemalloc

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def main(repeats=3):
    from sce.lattice import solve_lattice
    from sce.screened_lattice import solve_screened_lattice

    g = 0.05
    print(f"g = {g}, box lattice, tol 1e-12, {repeats} repeats (median)")
    print(f"{'n_max':>5} {'SCSA s':>8} {'bare s':>8} {'ratio':>6} {'peak MB':>8} {'Newton':>6} {'JvP':>5} {'residual':>9}")
    for nmax in (16, 32, 64, 128):
        ts, tb = [], []
        for _ in range(repeats):
            t = time.perf_counter()
            solve_lattice(g, nmax)
            tb.append(time.perf_counter() - t)
            t = time.perf_counter()
            sol = solve_screened_lattice(g, nmax)
            ts.append(time.perf_counter() - t)
        tracemalloc.start()
        solve_screened_lattice(g, nmax)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        ms, mb = statistics.median(ts), statistics.median(tb)
        print(f"{nmax:>5} {ms:>8.2f} {mb:>8.2f} {ms / mb:>6.1f} {peak:>8.1f} {sol.iterations:>6} "
              f"{sol.krylov_iterations:>5} {sol.residual:>9.1e}")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("repeats", nargs="?", type=int, default=3, help="timings per size (median; default 3)")
    main(ap.parse_args().repeats)
