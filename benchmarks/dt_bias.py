"""dt-halving study of the etd default dt rule (docs/numerics.md, "Time-step bias").

For each g, runs the simulator at dt0 (the default rule) and dt0/2 with the same seed and
compares Gamma_stat per shell: bias estimate b = Gamma(dt0) - Gamma(dt0/2) (the O(dt) error
of the run at dt0 is ~ b), against the statistical error sqrt(e0^2 + e1^2).

usage: python benchmarks/dt_bias.py [--nmax 20] [--g 0.01 0.1 0.5 1 5] [--realizations 8]
                                    [--time T] [--operator sce|bare] [--dt DT] [--workers 2] [--burn-in B]
Prints, per g, the worst shell by |b|/err, the largest |b|/Gamma, chi2/K = mean of (b/err)^2
over the K shells (~1 without bias; errors from few realizations have heavier tails) and the
signed mean of b/err (a systematic O(dt) bias shows as a common sign; without bias it is
~N(0, 1/sqrt(K)), +-0.22 for K = 20).

A residual O(dt) bias shows as chi2/K well above 1 or a signed mean many of its sigma from 0;
runs much longer than these resolve more and should extrapolate (simulate(..., richardson=True)
or python -m validation verdict).
"""
import argparse
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation import build_spec, simulate  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--nmax", type=int, default=20)
    ap.add_argument("--g", type=float, nargs="+", default=[0.01, 0.1, 0.5, 1.0, 5.0])
    ap.add_argument("--realizations", type=int, default=8)
    ap.add_argument("--time", type=float, default=None)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--operator", default="sce")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--burn-in", type=float, default=None,
                    help="burn-in time (default: the simulator's 2/(1+g)); both runs start from the same "
                         "field, so a residual transient largely cancels in the difference")
    a = ap.parse_args(argv)
    print(f"# nmax={a.nmax} R={a.realizations} operator={a.operator}")
    print(f"{'g':>6} {'dt0':>10} {'T':>6} {'shell':>5} {'G(dt0)':>11} {'G(dt0/2)':>11} "
          f"{'bias/err':>8} {'max|b|/G':>9} {'max b/err':>9} {'chi2/K':>7} {'mean z':>7} {'wall s':>7}")
    for g in a.g:
        dt0 = a.dt or build_spec(g, a.nmax, operator=a.operator).dt
        out = []
        t0 = time.time()
        for dt in (dt0, dt0 / 2):
            r = simulate(g, a.nmax, dt=dt, time=a.time, realizations=a.realizations, seed=a.seed,
                         operator=a.operator, workers=a.workers, burn_in=a.burn_in)
            out.append(r)
        r0, r1 = out
        b = r0.shell.gamma_static - r1.shell.gamma_static
        e = np.hypot(r0.shell.gamma_static_err, r1.shell.gamma_static_err)
        z = b / e
        k = int(np.argmax(np.abs(z)))
        print(f"{g:6.3g} {dt0:10.3e} {r0.steps * dt0:6.3g} {k + 1:5d} {r0.shell.gamma_static[k]:11.5g} "
              f"{r1.shell.gamma_static[k]:11.5g} {z[k]:8.2f} {np.max(np.abs(b) / r1.shell.gamma_static):9.2e} "
              f"{np.max(np.abs(z)):9.2f} {np.mean(z**2):7.2f} {np.mean(z):7.2f} {time.time() - t0:7.1f}", flush=True)
        for kk in range(len(b)):
            print(f"#   shell {kk + 1:2d}: {r0.shell.gamma_static[kk]:.6g} +- {r0.shell.gamma_static_err[kk]:.2g}"
                  f"  {r1.shell.gamma_static[kk]:.6g} +- {r1.shell.gamma_static_err[kk]:.2g}  b/err={z[kk]:+.2f}")


if __name__ == "__main__":
    main()
