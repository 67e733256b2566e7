"""The command line: ``python -m validation simulate|verdict|report ...`` (``--help`` on each).

simulate: eq:langevin equ nondim (see `validation.api`). Without --time/--steps the paper's
duration rule applies (sec:simulations). --out FILE.npz (or FILE.h5, with h5py) writes parameters,
seed, package version, per-mode/shell/class statistics and correlation functions; with --out a
checkpoint directory FILE.ckpt/ is kept while running (removed on success): rerunning the same
command after an interruption resumes and ends with the same numbers (a damaged checkpoint is
reported and recomputed; a second run on the same --out at the same time is refused). A run too
large for the machine's memory is refused before it starts. --json prints the summary.
A progress bar goes to stderr.

verdict: `validation.verdict`; report: `validation.report`. Bad input: one line on stderr, exit
status 2 (a diverged integration: exit status 1).
"""
from __future__ import annotations

import argparse
import sys

from sce.cli_util import ArgumentParser, dumps

from . import report, verdict
from .api import simulate
from .engine.integrators import BlowUpError
from .engine.runner import remove_checkpoint
from .io import HDF5_SUFFIXES, require_h5py

SIMULATE_DESCRIPTION = __doc__.split("\n\n")[1].split(": ", 1)[1] + " Bad input: one line on stderr, exit status 2."


def add_simulate_arguments(p: argparse.ArgumentParser):
    """The simulate subcommand's options."""
    p.add_argument("--g", type=float, required=True, help="the coupling g of eq:langevin equ nondim (>= 0)")
    p.add_argument("--nmax", type=int, required=True,
                   help="modes |n_x|,|n_y| <= n_max (a (2n_max+1)^2 lattice; the paper uses 20)")
    d = p.add_mutually_exclusive_group()
    d.add_argument("--time", type=float, default=None, help="measured duration after burn-in (bar time units; default: the paper's rule, 4x the smallest power of 2 above 1/(1+g))")
    d.add_argument("--steps", type=int, default=None, help="measured steps after burn-in")
    p.add_argument("--dt", type=float, default=None,
                   help="time step (default: etd, the largest power of 2 <= C/max(Γ_SCE - g|n|^4), C = 0.1 clip((g n_max/10)^(1/3), 1/4, 1), "
                        "0.01 with --operator bare; etd --linear, exact for any dt: the largest power of 2 <= 0.1/max(g n_max^4, 1+g); "
                        "euler, the paper's: the largest power of 2 below 4/(n_max^3 (1 + 4 g n_max)))")
    p.add_argument("--realizations", type=int, default=8, help="independent realizations R (batched; errors from their spread)")
    p.add_argument("--workers", type=int, default=1, help="processes (results do not depend on it)")
    p.add_argument("--seed", type=int, default=0, help="root seed: realization i uses SeedSequence(seed).spawn(R)[i]")
    p.add_argument("--integrator", choices=["etd", "euler"], default="etd",
                   help="etd: exact linear part + exact OU noise (default); euler: the paper's forward Euler-Maruyama")
    p.add_argument("--dealias", choices=["exact", "aliased"], default="exact",
                   help="exact: products on a >= (4n_max+1)^2 grid, equal to the lattice sum (default); aliased: on the (2n_max+1)^2 grid as a plain pseudo-spectral code")
    p.add_argument("--operator", choices=["sce", "bare"], default=None,
                   help="etd linear operator (default sce; bare for --linear)")
    p.add_argument("--linear", action="store_true", help="switch the nonlinear term off (exact OU check)")
    p.add_argument("--richardson", action="store_true",
                   help="also run dt/2 and extrapolate the statics: 2 X(dt/2) - X(dt)")
    p.add_argument("--burn-in", type=float, default=None, help="burn-in time (default 2/(1+g); 0 for etd --linear, which starts in its exact stationary state)")
    p.add_argument("--out", default=None, help="write FILE.npz, or FILE.h5 with h5py (parameters, seed, version, statistics, C(t)); "
                        "checkpoints FILE.ckpt/ while running")
    p.add_argument("--json", action="store_true", help="print a JSON summary (shells and |n|^2 classes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run_simulate(a) -> int:
    """The simulate subcommand; a user's mistake raises ValueError."""
    ckpt = None
    if a.out:
        if a.out.endswith(HDF5_SUFFIXES):
            require_h5py()  # before the run, not after it
        elif not a.out.endswith(".npz"):
            a.out += ".npz"
        ckpt = a.out.rsplit(".", 1)[0] + ".ckpt"
    try:
        res = simulate(a.g, a.nmax, dt=a.dt, steps=a.steps, time=a.time,
                       realizations=a.realizations, seed=a.seed, integrator=a.integrator,
                       dealias=a.dealias, linear=a.linear, operator=a.operator,
                       workers=a.workers, checkpoint=ckpt, burn_in=a.burn_in,
                       progress=not a.no_progress, richardson=a.richardson)
    except BlowUpError as e:
        sys.stderr.write(f"{a.prog}: {e}\n")
        return 1
    if a.out:
        res.save(a.out)
        remove_checkpoint(ckpt)
    s = res.summary()
    if a.json:
        sys.stdout.write(dumps(s) + "\n")
    else:
        print(f"g={res.g} nmax={res.nmax} dt={res.dt:.4g} steps={res.steps} (+{res.burn_in_steps} burn-in) "
              f"R={res.realizations} {res.integrator}/{res.operator}/{res.dealias} wall={res.wall_seconds:.1f}s")
        print(f"{'shell':>5} {'gamma_static':>14} {'+-':>9} {'gamma_dynamic':>14} {'+-':>9} {'gamma_initial':>14} {'+-':>9}")
        for sh in s["shells"]:
            f = lambda x: float("nan") if x is None else float(x)  # noqa: E731 -- "inf" in strict JSON
            print(f"{sh['n']:5d} {f(sh['gamma_static']):14.6g} {f(sh['gamma_static_err']):9.2g} "
                  f"{f(sh['gamma_dynamic']):14.6g} {f(sh['gamma_dynamic_err']):9.2g} {f(sh['gamma_initial']):14.6g} {f(sh.get('gamma_initial_err')):9.2g}")
    return 0


#: name -> (help, description, add_arguments, run)
COMMANDS = {
    "simulate": ("simulate eq:langevin equ nondim", SIMULATE_DESCRIPTION, add_simulate_arguments, run_simulate),
    "verdict": ("simulation vs SCE vs SCSA per shell", verdict.DESCRIPTION, verdict.add_arguments, verdict.run),
    "report": ("the validation report (Section 5 regenerated)", None, report.add_arguments, report.run),
}


def parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m validation", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=ArgumentParser, metavar="COMMAND")
    for name, (hlp, desc, add, fn) in COMMANDS.items():
        sp = sub.add_parser(name, help=hlp, description=desc)
        add(sp)
        sp.set_defaults(run=fn, prog=sp.prog)
    return p


def main(argv=None) -> int:
    a = parser().parse_args(argv)
    try:
        return a.run(a)
    except ValueError as e:
        sys.stderr.write(f"{a.prog}: error: {e}\n")
        return 2
