"""The public API of the equilibrium sampler: `sample` -> `SampleResult`.

Samples the equilibrium density ∝ exp(-2E) of eq:langevin equ nondim with exact dealiasing
(docs/numerics.md, "Gradient flow and equilibrium") by Metropolis-corrected Hybrid Monte Carlo
(`validation.engine.sampler`: mass 4Γ_n of the screened theory by default, leapfrog, ε and L
tuned in the burn-in, then frozen) and
measures Γ_stat = 1/(2⟨|ξ_n|²⟩) (eq:Gamma static) per shell (round|n| = k) and per exact |n|² class
-- the static fields of `validation.simulate`, without time-step bias -- with standard errors =
the Monte Carlo standard error from the bulk effective sample size of the R chains' series and
the rank-normalised split-R̂ (`validation.engine.diagnostics`; ``rhat_max`` > 1.01 sets
``flagged``).

Defaults: R = 16 chains of 250 measured trajectories (after 200 of burn-in): the 4000 measured
trajectories of the former 4 × 1000, split 16 ways so that R̂ and the between-chain part of the
ESS rest on 16 chains, not 4; the price is the burn-in of every chain (3200 trajectories instead
of 800, so 7200 in all instead of 4800).

>>> from validation import sample
>>> res = sample(g=0.5, nmax=8, chains=16, trajectories=500, seed=1)      # doctest: +SKIP
>>> res.shell.gamma_static[0], res.shell.gamma_static_err[0], res.tau_int[0]   # doctest: +SKIP

Chains run through any ``concurrent.futures.Executor`` (``executor``; else ``workers`` > 1 starts a
process pool) via `validation.engine.runner`; chain r is seeded by SeedSequence(seed).spawn(R)[r],
so results do not depend on the executor or the number of workers, and a run resumed from its
``checkpoint`` directory ends with the numbers of an uninterrupted one.

``target_error=E``: after the burn-in the chains run in checkpointed segments of `TARGET_SEGMENT`
trajectories until the relative standard error (MCSE) of Γ_stat at shell ``target_shell`` is <= E (or
``trajectories`` per chain are done, the cap); after the first segment (the pilot) the estimated
cost -- seconds per trajectory × trajectories still needed, assuming the error falls as 1/√T --
goes to ``log``.

States file (``SampleResult.save_states``, ``--save-states``): an .npz with ``states``, complex128
of shape (R, 2n_max+1, n_max+1), the final state of each chain in the compact rfft layout of
`validation.engine.lattice` (docs/numerics.md, "rfft layout weights"; the R chains are independent
equilibrium samples), and the scalars ``g``, ``nmax``, ``dealias``, ``seed``.

``backend`` (`validation.engine.backend`: "numpy", the default, "cupy", "torch",
"array_api_strict" or "auto"): the chains' state, leapfrog, kinetic energy and accept step on
that library's device; the momenta and accept uniforms come from each chain's generator (numpy:
PCG64; any other backend: Philox from the same SeedSequence child), so a backend is reproducible
on its own and agrees with numpy statistically, not bit for bit. Results and states are numpy
on the host; the backend is part of the checkpoints' identity unless numpy, and of the result
(``backend``, in the JSON summary when not numpy).
"""
from __future__ import annotations

import math
import tempfile
import time
from concurrent.futures import Executor

from .checks import integer
from .checks import sample_memory as memory_estimate
from .drivers import HMC_DRIVER, execute
from .engine.runner import make_executor, progress_bar
from .results import SampleResult, StaticStatistics, load_states
from .spec import MAX_LINEAR_VARIANCE, MAX_NLEAP, SampleSpec, build_sample_spec
from .strategies import sample_to_target

__all__ = ["sample", "SampleResult", "SampleSpec", "StaticStatistics", "load_states", "memory_estimate",
           "TARGET_SEGMENT", "SEGMENT", "MAX_NLEAP", "MAX_LINEAR_VARIANCE", "make_executor"]

#: trajectories per chain per segment of `sample` (checkpoints, target-error checks); not the
#: engine's own segment, ``validation.engine.sampler.SEGMENT`` (docs/names.md)
TARGET_SEGMENT = 100
#: the former name of TARGET_SEGMENT
SEGMENT = TARGET_SEGMENT


#: the default chains and measured trajectories per chain (module docstring, "Defaults")
CHAINS, TRAJECTORIES = 16, 250


def sample(g, nmax, *, chains=CHAINS, trajectories=TRAJECTORIES, burn_in=200, seed=0, executor: Executor | None = None,
           workers=1, checkpoint=None, target_error=None, target_shell=1, mass="scsa", eps=None, nleap=None,
           dealias="exact", linear=False, progress=False, log=None, segment=TARGET_SEGMENT,
           stop_after_segments=None, backend="numpy") -> SampleResult | None:
    """Sample exp(-2E) with R = `chains` HMC chains and measure the statics (module docstring).

    trajectories: measured trajectories per chain after `burn_in` (with target_error: the cap).
    eps, nleap: fixed leapfrog step and steps (default: tuned in the burn-in; nleap given alone is
    kept while ε is tuned). mass: 4Γ_n with "scsa" (the screened lattice theory's rates, the
    default: fewer force evaluations per independent sample than "sce" at g = 0.01, n_max = 20,
    benchmarks/bench_sampler.py --masses) or "sce" (eq:disc integ eq). progress: a tqdm bar on stderr with the current relative
    standard error of shell `target_shell` and an ETA. log: a callable receiving text lines (the
    target-error cost estimate). segment: trajectories per checkpointed segment; stop_after_segments
    (for tests of resume): stop as if interrupted (see
    `validation.engine.runner.run_tasks`; a stopped run returns None). backend: the array backend
    of the chains (module docstring; a missing library is a ValueError).
    """
    spec = build_sample_spec(g, nmax, chains=chains, trajectories=trajectories, burn_in=burn_in, seed=seed,
                             workers=workers, mass=mass, eps=eps, nleap=nleap, dealias=dealias, linear=linear,
                             target_error=target_error, target_shell=target_shell, backend=backend)
    integer("segment", segment, 1, floats=False)
    R, burn, seg = spec.realizations, spec.burn_in, int(segment)
    own = executor is None
    ex, close = make_executor(int(workers), tasks=R) if own else (executor, lambda: None)
    tmp = None
    if checkpoint is None and target_error is not None:  # the segments need somewhere to live
        tmp = tempfile.TemporaryDirectory(prefix="sample-")
        checkpoint = tmp.name
    # a target-error run has two phases, each with its own bar: the pilot, then the estimate's remainder
    bar = (progress_bar(R * (burn + trajectories), "sample", bool(progress)) if target_error is None else
           progress_bar(R * (burn + min(seg, trajectories)), "sample pilot", bool(progress)))
    t0 = time.perf_counter()
    def on_states(states):
        bar.update(HMC_DRIVER.work(states) - bar.n)
        err = HMC_DRIVER.precision(states, target_shell)
        if math.isfinite(err):
            bar.set_postfix_str(f"rel. err. Γ_{target_shell} {err:.2%}", refresh=False)

    def run_to(total, stop=None):
        return execute(HMC_DRIVER, spec, executor=ex, checkpoint=checkpoint, progress=lambda done: None,
                       on_states=on_states, segment=seg, total=total, stop_after_segments=stop)

    try:
        if target_error is None:
            states = run_to(burn + trajectories, stop_after_segments)
        else:
            states = sample_to_target(spec, run_to, trajectories=trajectories, segment=seg,
                                      target_error=target_error, target_shell=target_shell, workers=workers,
                                      log=log, bar=bar)
    finally:
        bar.close()
        if own:
            close()
    if states is None:
        return None
    res = HMC_DRIVER.reduce(spec, states, time.perf_counter() - t0)
    if tmp is not None:
        tmp.cleanup()
    return res
