"""Time one continuous SCE solve (eq:cont integ eq) across γ = g·n_max and for n_max = ∞.

Goal: <= 20 ms per solve for any γ in [0, 1e6] and n_max = ∞.  Prints medians over
repeats, the first ("cold") call of the process separately — it builds the universal trajectory
once — and the accuracy against the mpmath (dps=30) path at a few n.

    python benchmarks/bench_continuous.py
"""
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # run from a checkout


def main(repeats=21):
    t0 = time.perf_counter()
    from sce.continuous import solve_continuous, solve_continuous_mp
    from sce.trajectory import float_arrays, float_branch

    float_branch.cache_clear()
    float_arrays.cache_clear()
    t1 = time.perf_counter()
    solve_continuous(0.1, 20)
    cold = time.perf_counter() - t1
    print(f"import {1e3 * (t1 - t0):.1f} ms; first solve in this process (builds the trajectory) {1e3 * cold:.2f} ms")
    print(f"{'g':>10} {'n_max':>7} {'γ':>10} {'median ms':>10} {'max ms':>8} {'residual':>9} {'max rel err vs mpmath':>22}")
    cases = [(0.0, 20), (1e-6, 20), (0.01, 20), (0.047, 20), (0.1, 20), (1.0, 20), (5.0, 20), (100.0, 100),
             (1e4, 100), (1e6, 1), (1e3, 1000), (0.1, math.inf), (5.0, math.inf), (0.0, math.inf)]
    for g, nmax in cases:
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            sol = solve_continuous(g, nmax)
            times.append(time.perf_counter() - t)
        top = nmax if math.isfinite(nmax) else 1e4
        n = np.array([1e-3, 0.5, 0.75, 1.0, 7.5, top])
        n = n[n <= top]
        ref = solve_continuous_mp(g, nmax, dps=30)
        err = np.max(np.abs(sol.gamma(n) / np.array([float(v) for v in ref.gamma(list(n))]) - 1))
        gam = g * nmax if math.isfinite(nmax) else math.inf
        print(f"{g:>10g} {nmax:>7g} {gam:>10g} {1e3 * statistics.median(times):>10.3f} {1e3 * max(times):>8.3f} "
              f"{sol.residual:>9.1e} {err:>22.1e}")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=21, help="timings per case (median; default 21)")
    main(ap.parse_args().repeats)
