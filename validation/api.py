"""The public API of the simulator: `build_spec` -> `SimulationSpec`, `simulate` -> `SimulationResult`.

Simulates eq:langevin equ nondim (sec:simulations)

    d xi_n/dt = -g|n|^4 xi_n - 1/2 sum V xi xi xi + eta_n,   <eta_n(t) eta_n'(t')> = delta(t-t') delta_{n,-n'}

on the modes |n_x|, |n_y| <= nmax of a periodic sheet (a real field), and measures the static
Gamma_stat = 1/(2<|xi|^2>) (eq:Gamma static) and the dynamic decay rates (eq:nonlin dyn two pt
function) per shell (round|n| = k) and per exact |n|^2 class, with error bars.

>>> from validation import simulate
>>> res = simulate(g=0.5, nmax=8, steps=20000, realizations=4, seed=1)   # doctest: +SKIP
>>> res.shell.gamma_static, res.shell.gamma_static_err, res.n2class.C    # doctest: +SKIP

Default rules (`build_spec`):

* dt: the integrator's rule (euler: the paper's, largest power of 2 below tau_min of eq: tau min;
  etd: largest power of 2 <= C(gamma) / Gamma_nl, Gamma_nl = max_n (Gamma_SCE,n - g|n|^4), C = 0.1
  for gamma = g nmax >= 10, smaller below, see validation.engine.integrators and
  docs/numerics.md, "Time-step bias"; etd linear, exact for any dt: largest power of 2
  <= 0.1 / max(g nmax^4, 1 + g), which resolves every shell's decay for the correlator).
* steps or time: the measured duration after burn-in (not both). Default: the paper's rule,
  T = 4 x the smallest power of 2 above tau_max = 1/(1+g).
* burn-in: burn_in = 2 tau_max (time) discarded before measuring, starting from a Gaussian field
  with variance 1/(2 Gamma_SCE,n) (nonlinear) or 1/(2 g|n|^4) (linear, the exact stationary state:
  burn_in = 0 with etd, whose linear step keeps it exactly).
* operator ('etd' only): 'sce' (default, nonlinear) or 'bare'; the linear operator of the
  exponential step.
* batch: realizations stepped as one array (a chunk); default ~8 x 81^2 / M^2 (M the padded grid),
  and with workers > 1 no more than ceil(R / workers), so that every worker has a chunk.

`simulate` also takes: executor (any concurrent.futures.Executor, e.g. dask's
``client.get_executor()``; else ``workers`` > 1 starts a ProcessPoolExecutor, workers = 1 runs
in-process; results do not depend on it; seeds: SeedSequence(seed).spawn(realizations)),
checkpoint (a directory; a rerun with the same arguments resumes and gives identical numbers),
fit_window, progress (True: a bar on stderr; or a callable receiving realization-steps done) and
richardson (run dt and dt/2 and extrapolate the statics with `validation.richardson`; ``dt`` in
the result is then dt/2), initial (start from equilibrium states, e.g. the sampler's:
`validation.initial`; burn-in 0) and target_error / target_class (add batches of realizations
until the relative standard error of Γ_dyn and Γ_stat of one |n|^2 class is <= target_error, with
a cost estimate from the pilot batch), and backend (`validation.engine.backend`: "numpy", the
default, "cupy", "torch", "array_api_strict" or "auto"; the state, the step and the online
measurements on that library's device, results numpy on the host; a backend other than numpy
draws its noise from Philox instead of PCG64, so its numbers agree with numpy's statistically,
not bit for bit, and it is part of the run's checkpoint identity and of the result's
``extra['backend']`` and JSON summary).

The result: run data (dt, steps, burn_in_steps, wall_seconds = elapsed wall-clock time of the
stepping phase of this call (a resumed run counts only its own part); extra['chunk_step_seconds']
= stepping time summed over chunks/processes), ``shell`` and ``n2class`` (`Statistics` per shell
k = 1..nmax and per class |n|^2), ``mode`` (per-mode variance and C in the compact layout of
validation.engine.lattice) at lag times ``lags``. Errors are standard errors from the
independent realizations (jackknife for fitted rates); with realizations = 1 they are nan.
"""
from __future__ import annotations

import math

import numpy as np

from .checks import bad, integer
from .checks import simulation_memory as memory_estimate, available_memory
from .drivers import LANGEVIN
from .initial import InitialStates, initial_states
from .results import ModeStatistics, SimulationResult, Statistics, ControlStatistics
from .sampling import sample
from .spec import BATCH_POINTS, SimulationSpec, build_spec, coarse_dt, control_rate_default
from .strategies import (EQUILIBRIUM_BURN_IN, MAX_REALIZATIONS, richardson as _richardson, run_langevin,
                         simulate_to_target)

__all__ = ["simulate", "SimulationSpec", "SimulationResult", "ModeStatistics", "Statistics",
           "ControlStatistics", "build_spec", "coarse_dt", "control_rate_default", "BATCH_POINTS",
           "EQUILIBRIUM_BURN_IN", "MAX_REALIZATIONS", "memory_estimate", "available_memory"]


def _batch_states(initial: InitialStates, g, nmax, count: int, batch: int, run) -> InitialStates:
    """The initial states of batch number `batch` >= 1 of a target-error run started from
    `initial`: the final states of `count` new HMC chains (`sample`, SCSA masses,
    EQUILIBRIUM_BURN_IN tuned trajectories) seeded from SeedSequence((the states' seed, batch)),
    with the states' seed kept (it enters the realizations' noise seeds)."""
    seed = int(np.random.SeedSequence((initial.seed, batch)).generate_state(1, np.uint64)[0] >> np.uint64(1))
    new = sample(g, nmax, chains=count, trajectories=1, burn_in=EQUILIBRIUM_BURN_IN, seed=seed,
                 executor=run["executor"], workers=run["workers"])
    return InitialStates(new.states, initial.seed)


def simulate(g, nmax, *, dt=None, steps=None, time=None, realizations=None, seed=0,
             integrator="etd", dealias="exact", linear=False, operator=None, executor=None,
             workers=1, fft_workers=1, checkpoint=None, batch=None, burn_in=None,
             sample_every=1, fit_window=(0.0, 2.0), max_lag=None, progress=False,
             richardson=False, initial=None, target_error=None, target_class=1,
             max_realizations=MAX_REALIZATIONS, log=None, segment=None,
             stop_after_segments=None, backend="numpy", control_class=0,
             control_rate=None) -> SimulationResult | None:
    """Run an ensemble of eq:langevin equ nondim and measure statics and dynamics (module doc).

    realizations: default 8, or the number of `initial` states.

    initial: start realization r from states[r] of a states file (a path; `validation.initial`) or
    a mapping with its fields (states, g, nmax, dealias, seed), e.g. the sampler's equilibrium
    states; g, nmax and dealias must be the run's and there must be one state per realization
    (else ValueError). The burn-in then defaults to 0 (the states are already in equilibrium),
    and the noise of realization r comes from SeedSequence((seed, the states' seed)).spawn(R)[r].

    target_error=E: run `realizations` (the pilot), then batches of new independent realizations
    (realization r seeded as always, so the result is that of one run of all of them) until the
    relative standard error of Γ_dyn and of Γ_stat of the class |n|^2 = target_class is <= E, or
    max_realizations are done (then converged = False). After the pilot, log (a callable taking a
    line, e.g. for stderr) receives the estimate: realizations needed = R_pilot (rel. s.e. / E)^2,
    their wall time and CPU-hours at the pilot's cost per realization (also in
    extra['target']['estimate']). With a checkpoint directory every batch is checkpointed and a
    rerun resumes. With `initial`, the pilot is one realization per given state and every later
    batch starts from new exact equilibrium states (one HMC chain each, EQUILIBRIUM_BURN_IN
    trajectories, seeded from the states' seed and the batch number). Not with richardson.

    richardson=True: run at dt and dt/2 (same seed, same burn-in and measured time) and return
    the dt/2 result with its static Γ's and variances replaced by the Richardson extrapolation
    2 X(dt/2) - X(dt), which removes the O(dt) bias of the ETD1 / Euler statics; errors are
    sqrt(4 e(dt/2)^2 + e(dt)^2) (conservative: the two runs share the seed, so their errors are
    positively correlated). Dynamics are those of the dt/2 run. The coarse run's statics are in
    ``extra['coarse']`` ({"shell": Statistics, "class": Statistics, "dt": dt}). Costs 1.5 x the
    dt/2 run.

    backend: the array backend of the run (module docstring); a library that is missing, or a
    GPU backend with workers > 1, is a ValueError.

    control_class=K (> 0), a tuple of classes or "all": also measure those |n|^2 classes with the
    control variate of `validation.engine.control` (per class a companion Ornstein–Uhlenbeck process
    with rate control_rate — one number, one per class, or the default `control_rates_default`,
    the screened lattice theory's rates from one solve — driven by the same noise; unbiased, and
    much less noisy where the class is nearly linear): ``result.control`` is the class's
    `ControlStatistics` for one class (also a one-entry mapping K -> itself), a `ControlSet`
    (a mapping K -> ControlStatistics) for several. A target_error run whose target_class is
    controlled measures its error on these estimates.

    segment: steps per segment, the interval between checkpoints (a multiple of 64; default about
    1.5e8 grid points x steps). stop_after_segments (for tests of resume): stop, as if interrupted,
    after that many segments, leaving the checkpoints behind, and return None.
    """
    try:
        lo, hi = (float(x) for x in fit_window)
    except (TypeError, ValueError):
        lo = hi = math.nan
    if not (0 <= lo < hi < math.inf):
        bad(f"fit_window must be (lo, hi) with 0 <= lo < hi finite, got {fit_window!r}")
    fit_window = (lo, hi)
    if segment is not None:
        segment = integer("segment", segment)
    if stop_after_segments is not None:
        stop_after_segments = integer("stop_after_segments", stop_after_segments)
    kw = dict(dt=dt, steps=steps, time=time, realizations=realizations, seed=seed,
              integrator=integrator, dealias=dealias, linear=linear, operator=operator,
              fft_workers=fft_workers, batch=batch, burn_in=burn_in, sample_every=sample_every,
              max_lag=max_lag, workers=workers, backend=backend, control_class=control_class,
              control_rate=control_rate)
    if initial is not None:  # the arguments first (build_spec's messages), then the states against them
        base = build_spec(g, nmax, **dict(kw, realizations=realizations or 1))
        initial = initial_states(initial, base.g, base.nmax, base.dealias, realizations)
        kw.update(realizations=initial.states.shape[0], burn_in=0.0 if burn_in is None else burn_in)
    elif realizations is None:
        kw.update(realizations=8)
    run = dict(executor=executor, workers=workers, progress=progress, segment=segment, initial=initial)
    if target_error is not None:
        if richardson:
            raise ValueError("target_error runs new realizations: not with richardson")
        return simulate_to_target(g, nmax, kw, fit_window, run, checkpoint=checkpoint,
                                  stop_after_segments=stop_after_segments, target_error=target_error,
                                  target_class=target_class, max_realizations=int(max_realizations), log=log,
                                  new_states=lambda initial, count, b, run: _batch_states(initial, g, nmax, count, b, run))
    if richardson:
        return _richardson(g, nmax, kw, fit_window, run, checkpoint)
    spec = build_spec(g, nmax, **kw)
    data = run_langevin(spec, checkpoint=checkpoint, stop_after_segments=stop_after_segments, **run)
    return None if data is None else LANGEVIN.reduce(spec, data, fit_window)
