"""Benchmark of the discrete lattice solver (sce.lattice.solve_lattice, eq:disc integ eq).

Each n_max runs in a fresh subprocess so its peak memory is its own:
  cold    = first call (builds and caches the kernel FFTs, solves the continuous start);
  warm    = median of the following calls (kernels cached);
  peak_tm = tracemalloc peak of one cold call (caches cleared; numpy/scipy allocations), untimed;
  maxrss  = the subprocess's peak resident set (interpreter + libraries included).
The last column, warm / (N log N) relative to the first row, shows the O(N log N) growth
(N = number of modes).  Goals: n_max = 20 <= 0.1 s, 128 <= 10 s, 512 <= 5 min within 4 GiB.

    python benchmarks/bench_lattice.py                      # 16 20 32 64 128 256 512, g = 0.1, box
    python benchmarks/bench_lattice.py --nmax 16 32 64 --g 0 --lattice disk
"""
import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def one(nmax, g, lattice, repeat):
    sys.path.insert(0, ROOT)
    from sce.kernel import get_lattice
    from sce.lattice import solve_lattice

    from sce import kernel

    t0 = time.perf_counter()
    sol = solve_lattice(g, nmax, lattice)
    cold = time.perf_counter() - t0
    # peak memory of a cold call, traced separately (tracemalloc slows the interpreter)
    for c in (kernel._bare_kernel_fft, kernel._monomials, kernel._first_order_sum):
        c.cache_clear()
    tracemalloc.start()
    solve_lattice(g, nmax, lattice)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    warm = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        solve_lattice(g, nmax, lattice)
        warm.append(time.perf_counter() - t0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return dict(
        nmax=nmax, N=get_lattice(nmax, lattice).n_modes, M=get_lattice(nmax, lattice).M,
        cold=cold, warm=statistics.median(warm) if warm else cold, repeat=len(warm),
        peak_tm=peak, maxrss=rss, residual=sol.residual, newton=sol.iterations, jv=sol.krylov_iterations,
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nmax", type=int, nargs="+", default=[16, 20, 32, 64, 128, 256, 512])
    p.add_argument("--g", type=float, default=0.1)
    p.add_argument("--lattice", default="box", choices=["box", "disk"])
    p.add_argument("--repeat", type=int, default=None, help="warm repeats (default: 5 up to 128, 2 at 256, 0 at 512)")
    p.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one is not None:
        print(json.dumps(one(a.one, a.g, a.lattice, a.repeat)))
        return
    print(f"solve_lattice(g={a.g:g}, lattice={a.lattice!r}, tol=1e-12), {os.cpu_count()} cpus (shared)")
    hdr = f"{'nmax':>5} {'modes':>8} {'M':>5} {'cold s':>8} {'warm s':>8} {'peak_tm MiB':>11} {'maxrss MiB':>10} " \
          f"{'residual':>9} {'newton':>6} {'J·v':>4} {'warm/NlogN':>10}"
    print(hdr)
    base = None
    for n in a.nmax:
        rep = a.repeat if a.repeat is not None else (5 if n <= 128 else 2 if n <= 256 else 0)
        out = subprocess.run(
            [sys.executable, os.path.abspath(__file__), "--one", str(n), "--g", str(a.g), "--lattice", a.lattice,
             "--repeat", str(rep)], capture_output=True, text=True, check=True,
        )
        r = json.loads(out.stdout.strip().splitlines()[-1])
        nlogn = r["N"] * math.log(r["N"])
        if base is None:
            base = r["warm"] / nlogn
        print(f"{r['nmax']:>5} {r['N']:>8} {r['M']:>5} {r['cold']:>8.3f} {r['warm']:>8.3f} "
              f"{r['peak_tm'] / 2**20:>11.1f} {r['maxrss'] / 2**20:>10.1f} {r['residual']:>9.2e} "
              f"{r['newton']:>6} {r['jv']:>4} {r['warm'] / nlogn / base:>10.2f}", flush=True)
    print("(warm at n_max = 512 is the cold time: no repeat by default)")


if __name__ == "__main__":
    main()
