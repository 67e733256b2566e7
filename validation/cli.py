"""The command line: ``python -m validation simulate|sample|verdict|report ...`` (``--help`` on each).

simulate: eq:langevin equ nondim (see `validation.api`). Without --time/--steps the paper's
duration rule applies (sec:simulations). --out FILE.npz (or FILE.h5, with h5py) writes parameters,
seed, package version, per-mode/shell/class statistics and correlation functions; with --out a
checkpoint directory FILE.ckpt/ is kept while running (removed on success; --checkpoint DIR names
another, kept): rerunning the same command after an interruption (Ctrl-C: exit status 130) resumes
and ends with the same numbers (a damaged checkpoint is reported and recomputed; a second run on
the same --out at the same time is refused). Output paths are checked before the run starts. A run
too large for the machine's memory is refused before it starts. --json prints the summary.
A progress bar goes to stderr.

sample: exact equilibrium statics by Hybrid Monte Carlo (see `validation.sampling`).

verdict: `validation.verdict`; report: `validation.report`. Bad input: one line on stderr, exit
status 2 (a diverged integration: exit status 1).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys

from sce.cli_util import INTERRUPTED, ArgumentParser, HelpFormatter, dumps, output_directory, output_file, wrote

from . import io, report, verdict
from .api import simulate
from .engine.backend import BACKENDS, run_backend
from .engine.integrators import BlowUpError
from .engine.runner import log_line, remove_checkpoint
from .io import HDF5_SUFFIXES, require_h5py

PROG = "python -m validation"
#: the file types of simulate --out (netCDF: `validation.io`) and of sample's files
SIMULATE_SUFFIXES = (".npz",) + HDF5_SUFFIXES + tuple(getattr(io, "NETCDF_SUFFIXES", (".nc",)))
SAMPLE_SUFFIXES = (".npz",) + tuple(getattr(io, "SAMPLE_SUFFIXES", ()))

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
    p.add_argument("--realizations", type=int, default=None,
                   help="independent realizations R (batched; errors from their spread; default 8, or one per --initial state)")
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
    p.add_argument("--levels", type=int, default=None, metavar="L",
                   help="run L >= 2 time-step levels dt, dt/2, ..., dt/2^(L-1) driven by one Brownian path and print "
                        "the extrapolation 2 X(h) - X(2h) of Γ_stat, Γ_dyn and their ratio per |n|^2 class with "
                        "jackknife errors and (L >= 3) the observed order (validation.multilevel)")
    p.add_argument("--burn-in", type=float, default=None, help="burn-in time (default 2/(1+g); 0 with --initial, and for etd --linear, which starts in its exact stationary state)")
    p.add_argument("--initial", default=None, metavar="FILE",
                   help="start from equilibrium: an .npz of states (R, 2n_max+1, n_max+1) with g, nmax, dealias, seed "
                        "(python -m validation sample --save-states FILE), one state per realization")
    p.add_argument("--target-error", type=float, default=None, metavar="E",
                   help="run batches of new realizations (--realizations is the pilot) until the relative standard error "
                        "of Γ_dyn and Γ_stat of the class --target-class is <= E; the pilot's cost estimate goes to stderr. "
                        "With --initial the pilot is one realization per state of FILE and every later batch starts "
                        "from new exact equilibrium states (HMC chains seeded from FILE's seed)")
    p.add_argument("--target-class", type=int, default=1, metavar="K2",
                   help="the |n|^2 class of --target-error (default 1)")
    p.add_argument("--control", nargs="?", const="target", default=None, choices=("target", "all"),
                   help="also measure the class --target-class (--control, or --control target) or every class "
                        "(--control all) with a control variate: a companion Ornstein-Uhlenbeck process per class "
                        "driven by the same noise, whose correlation is known exactly (unbiased; the variance it "
                        "leaves is the smaller the more linear the class: docs/numerics.md, \"Measured costs and "
                        "variances\"); --target-error then uses its errors")
    p.add_argument("--control-rate", type=float, default=None, metavar="RATE",
                   help="the companion's rate (default: the screened lattice theory's Γ of the class; g K2^2 with --linear)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="write FILE.npz, or FILE.h5 with h5py (parameters, seed, version, statistics, C(t)); a "
                        "name without suffix gets .npz; checkpoints FILE.ckpt/ while running")
    p.add_argument("--checkpoint", default=None, metavar="DIR",
                   help="checkpoint directory, kept after the run (default: FILE.ckpt/ of --out, removed on "
                        "success): a rerun resumes with identical numbers")
    add_common_arguments(p)


def add_common_arguments(p: argparse.ArgumentParser):
    """--json, --no-progress and --backend of simulate and sample."""
    p.add_argument("--json", action="store_true", help="print a JSON summary (shells and |n|^2 classes)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_backend_argument(p)


def add_backend_argument(p: argparse.ArgumentParser):
    """--backend of simulate and sample (validation.engine.backend)."""
    p.add_argument("--backend", choices=BACKENDS, default="numpy",
                   help="array library of the engine: numpy (default); cupy (CUDA, pip install '.[gpu]'); torch "
                        "(CUDA if available); auto (a GPU if one is found, else numpy; the choice goes to stderr "
                        "and into the result); array_api_strict (a portability check, slow). Results are numpy on "
                        "the host; other backends draw their noise from Philox, so they agree with numpy "
                        "statistically, not bit for bit")


def target_fraction(opt: str, value):
    """A relative error given on the command line: a fraction in (0, 1) (ValueError otherwise)."""
    if value is not None and not (math.isfinite(value) and 0 < value < 1):
        raise ValueError(f"{opt} {value:g}: a fraction, e.g. 0.05 for 5 %")


def chosen_backend(a) -> str:
    """The concrete backend of --backend (auto: resolved, and said on stderr)."""
    if a.backend != "auto":
        return a.backend
    name = run_backend("auto", a.workers)
    log_line(f"{a.prog}: backend: {name} (auto)")
    return name


def run_simulate(a) -> int:
    """The simulate subcommand; a user's mistake raises ValueError."""
    # every path before the run, not after it
    if a.out:
        a.out = output_file("--out", a.out, SIMULATE_SUFFIXES, ".npz")
        if a.out.endswith(HDF5_SUFFIXES):
            require_h5py()
    ckpt = a.checkpoint or (a.out and os.path.splitext(a.out)[0] + ".ckpt") or None
    if ckpt:
        output_directory("--checkpoint", ckpt)
    target_fraction("--target-error", a.target_error)
    if a.levels is not None:
        return run_levels(a)
    backend = chosen_backend(a)
    a.resume_from = ckpt
    try:
        res = simulate(a.g, a.nmax, dt=a.dt, steps=a.steps, time=a.time,
                       realizations=a.realizations, seed=a.seed, integrator=a.integrator,
                       dealias=a.dealias, linear=a.linear, operator=a.operator,
                       workers=a.workers, checkpoint=ckpt, burn_in=a.burn_in,
                       progress=not a.no_progress, richardson=a.richardson, initial=a.initial,
                       target_error=a.target_error, target_class=a.target_class,
                       log=lambda line: log_line(f"{a.prog}: {line}"), backend=backend,
                       control_class=_control_class(a),
                       control_rate=a.control_rate)
    except BlowUpError as e:
        sys.stderr.write(f"{a.prog}: {e}\n")
        return 1
    if not res.converged:
        sys.stderr.write(f"{a.prog}: {res.message}\n")
    if a.backend == "auto":  # the result records the choice
        res = dataclasses.replace(res, extra=dict(res.extra, backend=backend))
    if a.out:
        res.save(a.out)
        wrote(a.out, a.prog)
        if not a.checkpoint:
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
        if res.control is not None:
            for c in res.control.values():  # one class, or every class of --control all
                print(f"control variate, class |n|^2 = {c.K} (companion rate {c.rate:.6g}): gamma_static {c.gamma_static:.6g} "
                      f"+- {c.gamma_static_err:.2g}, gamma_dynamic {c.gamma_dynamic:.6g} +- {c.gamma_dynamic_err:.2g} "
                      f"(without it, same series: {c.plain_gamma_static:.6g} +- {c.plain_gamma_static_err:.2g}, "
                      f"{c.plain_gamma_dynamic:.6g} +- {c.plain_gamma_dynamic_err:.2g}); variance left {c.variance_ratio:.3g}")
    return 0


def _control_class(a):
    """simulate's control_class from --control: 0 (none), --target-class, or "all"."""
    if not a.control:
        return 0
    return "all" if a.control == "all" else a.target_class


def run_levels(a) -> int:
    """simulate --levels L (`validation.multilevel.simulate_levels`); a user's mistake raises ValueError."""
    from .multilevel import simulate_levels  # noqa: PLC0415 -- only this option needs it

    if a.richardson or a.target_error is not None or a.out or a.checkpoint:
        raise ValueError("--levels runs its own dt levels: not with --richardson, --target-error, --out or --checkpoint")
    try:
        res = simulate_levels(a.g, a.nmax, levels=a.levels, dt=a.dt, steps=a.steps, time=a.time,
                              realizations=a.realizations, seed=a.seed, integrator=a.integrator,
                              dealias=a.dealias, linear=a.linear, operator=a.operator, workers=a.workers,
                              burn_in=a.burn_in, progress=not a.no_progress, initial=a.initial,
                              backend=chosen_backend(a), control_class=_control_class(a),
                              control_rate=a.control_rate)
    except BlowUpError as e:
        sys.stderr.write(f"{a.prog}: {e}\n")
        return 1
    s = res.summary()
    if a.json:
        sys.stdout.write(dumps(s) + "\n")
        return 0
    f = lambda x: float("nan") if x is None else float(x)  # noqa: E731 -- None is strict JSON's nan
    print(f"g={s['g']} nmax={s['nmax']} dt={', '.join(f'{d:.4g}' for d in s['dts'])} R={s['realizations']} "
          f"{s['integrator']}/{s['operator']} wall={s['wall_seconds']:.1f}s: extrapolated 2 X(h) - X(2h)")
    for title, block in (("", s["classes"]), ("control variate (companion per class):", s.get("control"))):
        if block is None:
            continue
        if title:
            print(title)
        print(f"{'n2':>5} {'gamma_static':>13} {'+-':>8} {'order':>6} {'gamma_dynamic':>13} {'+-':>8} {'order':>6} "
              f"{'ratio':>9} {'+-':>8} {'order':>6}")
        for r in block:
            print(f"{r['n2']:5d}" + "".join(f" {f(r[q]):{13 if q != 'ratio' else 9}.6g} {f(r[q + '_err']):8.2g} "
                                            f"{f(r[q + '_order']):6.2f}" for q in ("gamma_static", "gamma_dynamic", "ratio")))
    return 0


SAMPLE_DESCRIPTION = ("Exact equilibrium statics: Hybrid Monte Carlo of exp(-2E) (exact dealiasing), "
                      "Γ_stat per shell and |n|^2 class with errors (MCSE from the ESS of R chains; split-R̂ > 1.01 warned), the "
                      "acceptance rate, the tuned leapfrog step and the integrated autocorrelation time "
                      "of the shell variances. Bad input: one line on stderr, exit status 2.")


def add_sample_arguments(p: argparse.ArgumentParser):
    """The sample subcommand's options."""
    p.add_argument("--g", type=float, required=True, help="the coupling g of eq:langevin equ nondim (>= 0)")
    p.add_argument("--nmax", type=int, required=True, help="modes |n_x|,|n_y| <= n_max")
    p.add_argument("--chains", type=int, default=16,
                   help="independent chains R (errors: MCSE from the bulk ESS; split-R̂ compares them)")
    p.add_argument("--trajectories", type=int, default=250,
                   help="measured trajectories per chain after burn-in (with --target-error: the cap)")
    p.add_argument("--burn-in", type=int, default=200, help="burn-in trajectories per chain (eps, nleap tuned there)")
    p.add_argument("--seed", type=int, default=0, help="root seed: chain r uses SeedSequence(seed).spawn(R)[r]")
    p.add_argument("--workers", type=int, default=1, help="processes (results do not depend on it)")
    p.add_argument("--scheduler", default=None, help="a dask.distributed scheduler address (instead of --workers)")
    p.add_argument("--checkpoint", default=None, metavar="DIR",
                   help="checkpoint directory: a rerun resumes with identical numbers")
    p.add_argument("--target-error", type=float, default=None, metavar="E",
                   help="run until the relative standard error of Γ_stat at shell K is <= E (a fraction: 0.05 "
                        "for 5 %%); --trajectories is then the cap")
    p.add_argument("--target-shell", type=int, default=1, metavar="K",
                   help="the shell K of --target-error and the progress bar")
    p.add_argument("--mass", choices=["sce", "scsa"], default="scsa",
                   help="mass matrix 4Γ_n: the screened lattice theory's Γ (default) or the discrete SCE's")
    p.add_argument("--eps", type=float, default=None, help="fixed leapfrog step (default: tuned toward acceptance 0.8)")
    p.add_argument("--nleap", type=int, default=None, help="fixed leapfrog steps per trajectory (default ceil((π/2)/eps))")
    p.add_argument("--linear", action="store_true", help="switch the nonlinear term off (exact check)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="write the result to FILE.npz (a name without suffix gets .npz)")
    p.add_argument("--save-states", default=None, metavar="FILE",
                   help="write FILE.npz: states (R, 2n_max+1, n_max+1) complex128, the final state of each chain, with g, nmax, dealias, seed")
    add_common_arguments(p)


def run_sample(a) -> int:
    """The sample subcommand; a user's mistake raises ValueError."""
    from .sampling import make_executor, sample  # noqa: PLC0415 -- only this command needs it

    # every path before the run, not after it
    out = a.out and output_file("--out", a.out, SAMPLE_SUFFIXES, ".npz")
    states_out = a.save_states and output_file("--save-states", a.save_states, (".npz",), ".npz")
    if a.checkpoint:
        output_directory("--checkpoint", a.checkpoint)
    target_fraction("--target-error", a.target_error)
    backend = chosen_backend(a)
    a.resume_from = a.checkpoint
    executor, close = make_executor(1, a.scheduler) if a.scheduler else (None, lambda: None)
    try:
        res = sample(a.g, a.nmax, chains=a.chains, trajectories=a.trajectories, burn_in=a.burn_in,
                     seed=a.seed, executor=executor, workers=a.workers, checkpoint=a.checkpoint,
                     target_error=a.target_error, target_shell=a.target_shell, mass=a.mass, eps=a.eps,
                     nleap=a.nleap, linear=a.linear, progress=not a.no_progress,
                     log=lambda line: log_line(f"{a.prog}: {line}"), backend=backend)
    finally:
        close()
    if res.flagged:
        from .engine.diagnostics import flag_message  # noqa: PLC0415 -- only this command needs it
        sys.stderr.write(flag_message(res.rhat_max) + "\n")
    if out:
        res.save(out)
        wrote(out, a.prog)
    if states_out:
        res.save_states(states_out)
        wrote(states_out, a.prog)
    s = res.summary()
    if a.backend == "auto":
        s["backend"] = backend
    if a.json:
        sys.stdout.write(dumps(s) + "\n")
    else:
        print(f"g={res.g} nmax={res.nmax} R={res.chains} trajectories={res.trajectories} (+{res.burn_in} burn-in) "
              f"mass={res.mass} eps={res.eps:.4g} nleap={res.nleap} acceptance={res.acceptance:.3f} "
              f"wall={res.wall_seconds:.1f}s")
        print(f"{'shell':>5} {'gamma_static':>14} {'+-':>9} {'variance':>14} {'+-':>9} {'tau_int':>9} {'+-':>9}")
        f = lambda x: float("nan") if x is None else x  # noqa: E731
        for sh in s["shells"]:
            print(f"{sh['n']:5d} {f(sh['gamma_static']):14.6g} {f(sh['gamma_static_err']):9.2g} "
                  f"{f(sh['variance']):14.6g} {f(sh['variance_err']):9.2g} {f(sh['tau_int']):9.3g} "
                  f"{f(sh['tau_int_err']):9.2g}")
    return 0


#: what to say when a command without a checkpoint is interrupted
NO_CHECKPOINT = {
    "simulate": "interrupted; nothing was kept: give --out FILE (or --checkpoint DIR) to make a run resumable",
    "sample": "interrupted; nothing was kept: give --checkpoint DIR to make a run resumable",
    "verdict": "interrupted; the verdict keeps no checkpoint: a rerun starts over (python -m validation "
               "simulate --checkpoint DIR resumes a single run)",
}

#: name -> (help, description, add_arguments, run)
COMMANDS = {
    "simulate": ("simulate eq:langevin equ nondim", SIMULATE_DESCRIPTION, add_simulate_arguments, run_simulate),
    "sample": ("exact equilibrium statics by Hybrid Monte Carlo", SAMPLE_DESCRIPTION, add_sample_arguments,
               run_sample),
    "verdict": ("simulation vs SCE vs SCSA per shell", verdict.DESCRIPTION, verdict.add_arguments, verdict.run),
    "report": ("the validation report (Section 5 regenerated)", None, report.add_arguments,
               lambda a: report.run(a, a.command_argv)),  # report.md quotes the command line
}


def parser() -> ArgumentParser:
    """The parser of every command; the program name is fixed, so that ``python -m validation`` and
    the ``sce-validate`` script print the same usage lines."""
    p = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=ArgumentParser, metavar="COMMAND")
    for name, (hlp, desc, add, fn) in COMMANDS.items():
        sp = sub.add_parser(name, help=hlp, description=desc, prog=f"{PROG} {name}", formatter_class=HelpFormatter)
        add(sp)
        sp.set_defaults(run=fn, prog=sp.prog)
    return p


def interrupted_message(a) -> str:
    """The one line of a command stopped by Ctrl-C: where it resumes from, or how to make it resumable."""
    if a.command == "report":
        return report.interrupted_message(a)
    if getattr(a, "resume_from", None):
        return f"interrupted; rerun the same command to resume from {a.resume_from}"
    return NO_CHECKPOINT[a.command]


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    a = parser().parse_args(argv)
    a.command_argv = argv[1:]
    try:
        return a.run(a)
    except (ValueError, OSError) as e:  # OSError: a path the user gave cannot be written
        sys.stderr.write(f"{a.prog}: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{a.prog}: {interrupted_message(a)}\n")
        return INTERRUPTED
