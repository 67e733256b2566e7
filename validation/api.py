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

import dataclasses
import math
import numbers
import os
import time as _time
from dataclasses import dataclass, field

import numpy as np

import sce
from sce.checks import check_g, check_nmax, check_scale
from sce.cli_util import json_value

from .engine.backend import run_backend
from .engine.ensemble import run_ensemble
from .engine.integrators import C_ETD, INTEGRATORS, paper_duration, pow2_below, tau_max
from .engine.lattice import CompactLattice, gamma_sce
from .engine.control import MAX_SERIES as CONTROL_MAX_SERIES, SAMPLES_PER_DECAY as CONTROL_SAMPLES_PER_DECAY
from .engine.control import ControlStatistics, class_entries, estimate as control_estimate
from .engine.measure import Statistics, levels_for, summarize
from .engine.model import DEALIAS, grid_size
from .engine.runner import spec_hash
from .initial import InitialStates, initial_states
from .io import save
from .richardson import richardson as extrapolate

__all__ = ["simulate", "SimulationSpec", "SimulationResult", "ModeStatistics", "Statistics",
           "ControlStatistics", "build_spec", "coarse_dt", "control_rate_default", "BATCH_POINTS"]

#: default batch: realizations per chunk ~ BATCH_POINTS / M^2 (8 at nmax = 20, 2 at 40, 1 at 80),
#: where benchmarks/bench_simulator.py finds the per-realization cost lowest.
BATCH_POINTS = 8 * 81 * 81


@dataclass(frozen=True)
class RunParameters:
    """What a run is: the model (g, nmax, linear), its numerics (integrator, dealias, operator, dt)
    and its size (steps after burn_in_steps, realizations from seed). Shared by the spec of a run
    and its result."""

    g: float
    nmax: int
    dt: float
    steps: int
    burn_in_steps: int
    realizations: int
    seed: int
    integrator: str
    dealias: str
    linear: bool
    operator: str


@dataclass(frozen=True)
class SimulationSpec(RunParameters):
    """A fully resolved run: every default rule applied (made by `build_spec`).

    gamma_max = max_n Γ_n (the discrete SCE rates, or 4 g nmax^4 for the linear model);
    gamma_nl = max_n (Γ_SCE,n - g|n|^4), the largest nonlinear rate (0 for the linear model);
    levels, p: the multiple-tau correlator (validation.engine.measure); backend: the array
    backend the chunks run on (`validation.engine.backend`; part of the checkpoints' identity
    unless numpy). control_class K > 0: the control variate of class |n|² = K
    (`validation.engine.control`) with the companion's rate control_rate, series every
    control_every steps and lags up to control_lags series samples (0: none; then absent from
    the checkpoints' identity).
    """

    fft_workers: int
    batch: int
    sample_every: int
    levels: int
    p: int
    gamma_max: float
    gamma_nl: float
    backend: str = "numpy"
    control_class: int = 0
    control_rate: float = 0.0
    control_every: int = 0
    control_lags: int = 0

    @property
    def total_steps(self) -> int:
        return self.burn_in_steps + self.steps

    @property
    def gamma_explicit(self) -> float:
        """The largest rate the integrator treats explicitly (what bounds a stable dt)."""
        return INTEGRATORS[self.integrator].explicit_rate(self.gamma_max, self.gamma_nl)


@dataclass(frozen=True)
class ModeStatistics:
    """Per mode, compact layout: <|xi_n|^2> with its standard error, and C_n at the lag times."""

    variance: np.ndarray
    variance_err: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class SimulationResult(RunParameters):
    sample_every: int
    fit_window: tuple
    wall_seconds: float
    elapsed_seconds: float
    version: str
    lags: np.ndarray
    shell: Statistics
    n2class: Statistics
    mode: ModeStatistics
    converged: bool = True
    message: str = "ok"
    residual: float = float("nan")
    iterations: int = 0
    extra: dict = field(default_factory=dict)
    control: ControlStatistics | None = None

    def summary(self) -> dict:
        """The --json summary: run data, then per shell and per class the three Γ's with errors
        (strict JSON values: NaN -> None)."""
        def rows(key, st):
            return [{key: int(k), "gamma_static": a, "gamma_static_err": b, "gamma_dynamic": c,
                     "gamma_dynamic_err": d, "gamma_initial": e, "gamma_initial_err": h}
                    for k, a, b, c, d, e, h in zip(st.labels, st.gamma_static, st.gamma_static_err,
                                                   st.gamma_dynamic, st.gamma_dynamic_err,
                                                   st.gamma_initial, st.gamma_initial_err)]
        return json_value({
            "g": self.g, "nmax": self.nmax, "dt": self.dt, "steps": self.steps,
            "burn_in_steps": self.burn_in_steps, "realizations": self.realizations,
            "seed": self.seed, "integrator": self.integrator, "dealias": self.dealias,
            "linear": self.linear, "operator": self.operator, "fit_window": list(self.fit_window),
            "wall_seconds": self.wall_seconds, "version": self.version,
            **({"backend": self.extra["backend"]} if "backend" in self.extra else {}),
            "shells": rows("n", self.shell), "classes": rows("n2", self.n2class),
            **({} if self.control is None else {"control": self.control.summary()})})

    def save(self, path: str):
        """Write the result to .npz or .h5/.hdf5 (see `validation.io`)."""
        save(self, path)


def _bad(msg):
    raise ValueError(msg)


def _rates(g: float, nmax: int, linear: bool) -> tuple[float, float]:
    """(gamma_max, gamma_nl) of the lattice (see SimulationSpec)."""
    if linear:
        return 4.0 * g * nmax**4, 0.0
    gam = gamma_sce(g, nmax)
    return float(gam.max()), float(np.max(gam - g * CompactLattice(nmax).n4))


def coarse_dt(g, nmax) -> float:
    """The largest power of 2 <= C_ETD / Gamma_nl (C_ETD = 0.1): the etd default rule without its
    reduction at gamma = g nmax < 10. Used where the O(dt) bias is removed or measured otherwise:
    the Richardson levels of validation.verdict and the report's dynamics runs (whose Gamma_stat
    the report compares with exact HMC sampling)."""
    return pow2_below(C_ETD / build_spec(g, nmax).gamma_explicit, strict=False)


#: the largest step count a run accepts: the step counters are int64
MAX_STEPS = 2**62
#: the smallest dt a run accepts: the correlator's fits take moments of the lag times up to ~dt^3,
#: which must stay normal float64 numbers
MIN_DT = 1e-92
#: the largest rate Γ_n a run accepts (4 g n_max^4 at the corner of the linear model), so that
#: every default dt (>= 0.025 / Γ_max) is above MIN_DT
MAX_RATE = 1e88
#: memory-estimate coefficients, bytes per grid point: the step's scratch arrays per realization,
#: the model's fixed arrays, the lattice SCE solve per point of its (4 nmax + 1)^2 padded grid
#: (measured peaks with tracemalloc are 150-160, <= 64 and 100-120; rounded up)
_BYTES_STEP, _BYTES_MODEL, _BYTES_SCE = 256, 64, 256


def _integer(name, x, lo=1) -> int:
    """x as an int; ValueError unless it is an integer >= lo (an integer-valued finite float counts)."""
    v = None
    if isinstance(x, (bool, np.bool_)):
        pass
    elif isinstance(x, numbers.Integral):
        v = int(x)
    elif isinstance(x, numbers.Real) and math.isfinite(x) and float(x).is_integer():
        v = int(x)
    if v is None or v < lo:
        _bad(f"{name} must be an integer >= {lo}, got {x!r:.60}")
    return v


def _positive(name, x, zero_ok=False) -> float:
    """x as a float; ValueError unless it is a finite real number > 0 (>= 0 if zero_ok)."""
    try:
        v = float(x) if not isinstance(x, (bool, str)) else math.nan
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not (math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
        _bad(f"{name} must be a finite number {'>=' if zero_ok else '>'} 0, got {x!r}")
    return v


def _count(name, t, dt) -> int:
    """Steps covering time t at step dt; ValueError past MAX_STEPS."""
    n = t / dt
    if not n <= MAX_STEPS:
        _bad(f"{name} = {t:.4g} at dt = {dt:.4g} is {n:.3g} steps, more than the {MAX_STEPS:.3g} a run can count")
    return int(math.ceil(n - 1e-9))


def memory_estimate(nmax: int, dealias: str, batch: int, realizations: int, workers: int,
                    levels: int, p: int, linear: bool) -> int:
    """Bytes a run needs, from its array sizes: every chunk's state (field, variances, a block of
    noise with its temporaries, the multiple-tau correlator's 5p values per level and mode) held by
    the driver, plus in each busy process a chunk's state three times (in, its working copy, out),
    the step's scratch arrays on the M x M grid per realization of the batch and the model's fixed
    arrays, the class and shell averaging matrices, and (nonlinear) the lattice SCE solve."""
    M = grid_size(nmax, dealias)
    nm = (2 * nmax + 1) * (nmax + 1)
    state = nm * (16 + 8 + 3 * 64 * 16 + 8 * 5 * p * levels)  # xi, var_sum, noise, correlator
    procs = min(workers, -(-realizations // batch))
    averaging = 8 * nm * (2 * nmax**2 + 1 + nmax)  # classes: at most 2 nmax^2 + 1 values of |n|^2
    sce_solve = 0 if linear else _BYTES_SCE * (4 * nmax + 1) ** 2
    return int(realizations * state + procs * (3 * batch * state + _BYTES_STEP * batch * M * M
                                               + _BYTES_MODEL * M * M + averaging) + averaging + sce_solve)


def available_memory() -> int:
    """Bytes of memory available: MemAvailable of /proc/meminfo, else physical pages x page size."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _check_memory(nmax, dealias, batch, R, workers, levels, p, linear):
    need, have = memory_estimate(nmax, dealias, batch, R, workers, levels, p, linear), available_memory()
    if need > have:
        M = grid_size(nmax, dealias)
        gib = f"about {need / 2**30:.3g}" if need < 1e300 else "more than 1e290"  # an int beyond float64
        _bad(f"the run needs {gib} GiB of memory (grid {M}x{M}, batch {batch}, "
             f"{R} realizations, {levels} correlator levels) but {have / 2**30:.3g} GiB is available: "
             "lower nmax, realizations or batch")


def build_spec(g, nmax, *, dt=None, steps=None, time=None, realizations=8, seed=0,
               integrator="etd", dealias="exact", linear=False, operator=None,
               fft_workers=1, batch=None, burn_in=None, sample_every=1, max_lag=None,
               p=16, workers=1, backend="numpy", control_class=0, control_rate=None) -> SimulationSpec:
    """Validate the arguments of `simulate` and resolve the default rules (module docstring).

    A run whose `memory_estimate` exceeds `available_memory` is refused before anything is
    computed (ValueError with the estimate), as is every argument outside its rule."""
    try:
        g, nmax = check_g(g), check_nmax(nmax, lattice=True)
    except OverflowError:  # an int beyond the float64 range
        _bad(f"g and nmax must be finite numbers in the float64 range, got g = {g!r:.40}, nmax = {nmax!r:.40}")
    check_scale(g, nmax)
    if g > 0 and math.log10(4 * g) + 4 * math.log10(nmax) > math.log10(MAX_RATE):
        _bad(f"4 g n_max^4 = 4*{g:.3g}*{nmax}^4 is above {MAX_RATE:g}: its time step would be below "
             f"{MIN_DT:g}, too small for the correlator's fits in float64")
    if integrator not in INTEGRATORS:
        _bad(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if dealias not in DEALIAS:
        _bad(f"dealias must be one of {list(DEALIAS)}, got {dealias!r}")
    R = _integer("realizations", realizations)
    seed = _integer("seed", seed, 0)
    workers = _integer("workers", workers)
    fft_workers = _integer("fft_workers", fft_workers)
    sample_every = _integer("sample_every", sample_every)
    p = _integer("p", p, 2)
    if p % 2:
        _bad(f"p must be even, got {p}")
    if linear and g == 0:
        _bad("the linear model needs g > 0 (g = 0 has no stationary state)")
    if operator is None:
        operator = "sce" if (integrator == "etd" and not linear) else "bare"
    if operator not in ("sce", "bare"):
        _bad(f"operator must be 'sce' or 'bare', got {operator!r}")
    if integrator == "euler" and operator != "bare":
        _bad("operator applies to etd only")
    if steps is not None and time is not None:
        _bad("give steps or time, not both")
    if batch is None:  # ~8 x 81^2 grid points per batch: larger working sets fall out of cache
        batch = max(1, min(R, 8, BATCH_POINTS // grid_size(nmax, dealias) ** 2))
        if workers > 1:  # enough chunks to keep every worker busy (results do not change)
            batch = max(1, min(batch, -(-R // workers)))
    batch = _integer("batch", batch)
    backend = run_backend(backend, workers)
    _check_memory(nmax, dealias, batch, R, workers, 1, p, linear)  # before the lattice SCE solve
    gamma_max, gamma_nl = _rates(g, nmax, linear)
    if dt is None:
        dt = INTEGRATORS[integrator].default_dt(g, nmax, gamma_max, gamma_nl, operator)
    dt = _positive("dt", dt)
    if dt < MIN_DT:
        _bad(f"dt must be >= {MIN_DT:g} (the correlator's fits in float64), got {dt:.3g}")
    if dt * gamma_max < 2.0**-52:  # e^{-Γ dt} rounds to 1 at every mode: the run would measure nothing
        _bad(f"dt * max Γ_n = {dt:.3g} * {gamma_max:.3g} < 2^-52: no mode would move in a step in float64 "
             f"(dt{' or g' if linear else ''} too small)")
    if steps is None:
        T = paper_duration(g) if time is None else _positive("time", time)
        steps = _count("time", T, dt)
    steps = _integer("steps", steps)
    if steps > MAX_STEPS:
        _bad(f"steps must be at most {MAX_STEPS}, got {steps}")
    if burn_in is None:  # linear etd: the initial field is already the exact stationary state
        bt = 0.0 if (linear and integrator == "etd") else 2.0 * tau_max(g)
    else:
        bt = _positive("burn_in", burn_in, zero_ok=True)
    burn_steps = _count("burn_in", bt, dt)
    if burn_steps + steps > MAX_STEPS:
        _bad(f"burn-in plus measured steps must be at most {MAX_STEPS}, got {burn_steps + steps}")
    nsamples = steps // sample_every
    if nsamples < 3:  # the correlator's fits need lags 0, 1, 2 samples
        _bad(f"a run needs at least 3 samples after burn-in (steps // sample_every), got {nsamples}")
    if max_lag is None:
        ml = 4.0 * tau_max(g) / (dt * sample_every)
        ml = min(nsamples // 2, int(math.ceil(ml))) if ml <= MAX_STEPS else nsamples // 2
    else:
        ml = _positive("max_lag", max_lag) / (dt * sample_every)
        if not ml <= MAX_STEPS:
            _bad(f"max_lag must be at most {MAX_STEPS} samples, got {ml:.3g}")
        ml = int(math.ceil(ml))
    levels = levels_for(max(ml, 3), p)
    _check_memory(nmax, dealias, batch, R, workers, levels, p, linear)
    ctl = _control(g, nmax, linear, dt, steps, ml * sample_every, control_class, control_rate)
    return SimulationSpec(g=g, nmax=nmax, dt=dt, steps=steps, burn_in_steps=burn_steps, realizations=R,
                          seed=seed, integrator=integrator, dealias=dealias, linear=bool(linear),
                          operator=operator, fft_workers=fft_workers, batch=batch,
                          sample_every=sample_every, levels=int(levels), p=p,
                          gamma_max=gamma_max, gamma_nl=gamma_nl, backend=backend, **ctl)


def control_rate_default(g, nmax, K, linear=False) -> float:
    """The companion's default rate for class |n|² = K (`validation.engine.control`): g K² for the
    linear model (its exact rate), else the screened (SCSA) lattice theory's Γ of the class, the
    closest of the solved theories to the measured Γ_stat at small |n|; the SCE lattice rate
    where the SCSA solve does not converge (any rate is unbiased; the closer, the smaller the
    variance)."""
    if linear:
        return g * K * K
    lat = CompactLattice(nmax)
    j = np.flatnonzero(lat.n2.ravel() == K)[0]
    try:
        from sce.screened import solve_screened_lattice  # noqa: PLC0415 -- only for the control variate
        return float(lat.from_full_plane(solve_screened_lattice(g, nmax).values).ravel()[j])
    except sce.ConvergenceError:
        return float(gamma_sce(g, nmax).ravel()[j])


def _control(g, nmax, linear, dt, steps, max_lag_steps, K, rate) -> dict:
    """The control-variate fields of a spec (control_class 0: none)."""
    K = _integer("control_class", K, 0)
    if K == 0:
        if rate is not None:
            _bad("control_rate needs control_class")
        return {}
    try:
        class_entries(CompactLattice(nmax), K)
    except ValueError:
        _bad(f"control_class must be a |n|^2 class of the lattice (n_x^2 + n_y^2 with |n_x|, |n_y| <= {nmax}), got {K}")
    rate = control_rate_default(g, nmax, K, linear) if rate is None else _positive("control_rate", rate)
    if rate * dt < 2.0**-52:
        _bad(f"control_rate * dt = {rate * dt:.3g} < 2^-52: the companion would not move in float64")
    x = 1.0 / (CONTROL_SAMPLES_PER_DECAY * rate * dt)  # series steps per sample, ~32 samples per 1/Γ_c
    every = int(pow2_below(x, strict=False)) if x >= 1 else 1
    nser = steps // every + 1
    if nser < 3:  # its fits need lags 0, 1, 2 series samples
        _bad(f"the control variate needs at least 3 series samples (one every {every} steps, "
             f"~1/(32 control_rate dt)), got {nser}: run longer")
    if nser > CONTROL_MAX_SERIES:
        _bad(f"the control variate would record {nser} samples per realization (at most {CONTROL_MAX_SERIES}): "
             f"run shorter or with a larger control_rate")
    lags = min(nser - 1, max(2, int(math.ceil(max_lag_steps / every))))
    return dict(control_class=K, control_rate=float(rate), control_every=every, control_lags=lags)


def _run_data(spec: SimulationSpec, *, executor, workers, checkpoint, progress, segment,
              stop_after_segments, initial=None, offset=0) -> dict | None:
    """Run one spec through the engine: the per-realization arrays of its chunks (None if stopped)."""
    t0 = _time.perf_counter()
    finals = run_ensemble(spec, executor=executor, workers=int(workers), checkpoint=checkpoint,
                          progress=progress, segment=segment, stop_after_segments=stop_after_segments,
                          initial=initial, offset=offset)
    if finals is None:
        return None
    out = dict(var=np.concatenate([c["var"] for c in finals]),
               C_class=np.concatenate([c["C_class"] for c in finals]),
               C_shell=np.concatenate([c["C_shell"] for c in finals]),
               C_mode_sum=sum(c["C_mode_sum"] for c in finals), lag_samples=finals[0]["lag_samples"],
               step_seconds=float(sum(c["step_seconds"] for c in finals)),
               elapsed=_time.perf_counter() - t0)
    if "control" in finals[0]:  # per-realization pair sums of the control variate (validation.engine.control)
        out.update({f"ctl_{k}": np.concatenate([c["control"][k] for c in finals]) for k in _CONTROL_PER_REAL})
        out["ctl_npairs"] = finals[0]["control"]["npairs"]
    return out


_CONTROL_PER_REAL = ("Ph", "Py", "Ey")
_CONTROL_KEYS = tuple(f"ctl_{k}" for k in _CONTROL_PER_REAL) + ("ctl_npairs",)


def _merge(parts: list) -> dict:
    """The data of several runs of independent realizations, in realization order."""
    keys = ("var", "C_class", "C_shell") + tuple(f"ctl_{k}" for k in _CONTROL_PER_REAL if f"ctl_{k}" in parts[0])
    cat = {k: np.concatenate([d[k] for d in parts]) for k in keys}
    if "ctl_npairs" in parts[0]:
        cat["ctl_npairs"] = parts[0]["ctl_npairs"]
    return dict(cat, C_mode_sum=sum(d["C_mode_sum"] for d in parts), lag_samples=parts[0]["lag_samples"],
                step_seconds=float(sum(d["step_seconds"] for d in parts)),
                elapsed=float(sum(d["elapsed"] for d in parts)))


def _result(spec: SimulationSpec, data: dict, fit_window) -> SimulationResult:
    """Reduce the per-realization arrays to a SimulationResult."""
    lat = CompactLattice(spec.nmax)
    var = data["var"]
    dts = spec.dt * spec.sample_every
    lags = data["lag_samples"] * dts
    st = summarize(lat, var, data["C_class"], data["C_shell"], lags, dts, tuple(fit_window))
    R = var.shape[0]
    mv = var.mean(0).reshape(lat.shape)
    mve = (var.std(0, ddof=1) / np.sqrt(R)).reshape(lat.shape) if R > 1 else np.full(lat.shape, np.nan)
    mode_C = (data["C_mode_sum"] / R).reshape((len(lags),) + lat.shape)
    elapsed = data["elapsed"]
    control = None
    if "ctl_Ph" in data:
        control = control_estimate(spec.control_class, spec.control_rate, data["ctl_Ph"], data["ctl_Py"],
                                   data["ctl_Ey"], data["ctl_npairs"], spec.dt * spec.control_every, tuple(fit_window))
    return SimulationResult(
        g=spec.g, nmax=spec.nmax, dt=spec.dt, steps=spec.steps, burn_in_steps=spec.burn_in_steps,
        realizations=R, seed=spec.seed, integrator=spec.integrator, dealias=spec.dealias,
        linear=spec.linear, operator=spec.operator, sample_every=spec.sample_every,
        fit_window=tuple(float(x) for x in fit_window), wall_seconds=elapsed, elapsed_seconds=elapsed,
        extra=dict(chunk_step_seconds=data["step_seconds"],
                   **({} if spec.backend == "numpy" else {"backend": spec.backend})),
        version=sce.__version__, lags=lags, shell=st["shell"], n2class=st["class"],
        mode=ModeStatistics(mv, mve, mode_C), control=control)


def _run(spec: SimulationSpec, fit_window, **run) -> SimulationResult | None:
    """Run one spec through the engine and reduce the chunks to a SimulationResult."""
    data = _run_data(spec, **run)
    return None if data is None else _result(spec, data, fit_window)


#: the most realizations a target_error run may use (it stops there, converged = False)
MAX_REALIZATIONS = 100_000


def _batch_file(checkpoint, b):
    return os.path.join(checkpoint, f"batch{b:03d}.npz")


def _load_batch(checkpoint, b, spec, offset) -> dict | None:
    """A finished batch of a target_error run, if its checkpoint holds it (same spec and offset)."""
    path = checkpoint and _batch_file(checkpoint, b)
    if not path or not os.path.exists(path):
        return None
    with np.load(path) as z:
        if str(z["spec_hash"]) != spec_hash(spec) or int(z["offset"]) != offset:
            raise ValueError(f"checkpoint {path} was written with different parameters; remove it")
        d = {k: z[k] for k in ("var", "C_class", "C_shell", "C_mode_sum", "lag_samples") + _CONTROL_KEYS
             if k in z.files}
        return dict(d, step_seconds=float(z["step_seconds"]), elapsed=0.0)  # elapsed: this call's only


def _save_batch(checkpoint, b, spec, offset, data):
    path = _batch_file(checkpoint, b)
    tmp = path + ".tmp.npz"
    np.savez(tmp, spec_hash=spec_hash(spec), offset=offset, **data)
    os.replace(tmp, path)


#: HMC burn-in trajectories of each chain that draws the initial state of a new realization of a
#: target-error run started from equilibrium (the shell variances' autocorrelation time is 1–3
#: trajectories: validation.sample)
EQUILIBRIUM_BURN_IN = 100


def _batch_states(initial: InitialStates, g, nmax, count: int, batch: int, run) -> InitialStates:
    """The initial states of batch number `batch` >= 1 of a target-error run started from
    `initial`: the final states of `count` new HMC chains (validation.sample, SCSA masses,
    EQUILIBRIUM_BURN_IN tuned trajectories) seeded from SeedSequence((the states' seed, batch)),
    with the states' seed kept (it enters the realizations' noise seeds)."""
    from .sampling import sample  # sampling builds on this module

    seed = int(np.random.SeedSequence((initial.seed, batch)).generate_state(1, np.uint64)[0] >> np.uint64(1))
    new = sample(g, nmax, chains=count, trajectories=1, burn_in=EQUILIBRIUM_BURN_IN, seed=seed,
                 executor=run["executor"], workers=run["workers"])
    return InitialStates(new.states, initial.seed)


def _to_target(g, nmax, kw, fit_window, run, *, checkpoint, stop_after_segments, target_error,
               target_class, max_realizations, log) -> SimulationResult | None:
    """Batches of new realizations until the relative s.e. of Γ_dyn and Γ_stat of the class
    |n|^2 = target_class is <= target_error (the `simulate` docstring). With run["initial"] the
    pilot starts from those states and every later batch from new equilibrium states
    (`_batch_states`)."""
    E = float(target_error)
    if not (math.isfinite(E) and E > 0):
        raise ValueError(f"target_error must be a number > 0, got {target_error!r}")
    pilot = build_spec(g, nmax, **kw)
    if pilot.realizations < 2:
        raise ValueError("target_error needs a pilot of >= 2 realizations (errors come from their spread)")
    classes = CompactLattice(pilot.nmax).classes
    if int(target_class) != target_class or int(target_class) not in classes:
        raise ValueError(f"target_class must be an |n|^2 of the lattice ({classes[0]}, {classes[1]}, ..., "
                         f"{classes[-1]}), got {target_class!r}")
    k = int(np.searchsorted(classes, int(target_class)))
    parts, done, count, est = [], 0, pilot.realizations, None
    given = run["initial"]
    while True:
        spec = build_spec(g, nmax, **dict(kw, realizations=count, batch=pilot.batch))
        b = len(parts)
        data = _load_batch(checkpoint, b, spec, done)
        if data is None:
            if given is not None and b > 0:
                run["initial"] = _batch_states(given, g, nmax, count, b, run)
            data = _run_data(spec, checkpoint=checkpoint and os.path.join(checkpoint, f"batch{b:03d}"),
                             stop_after_segments=stop_after_segments, offset=done, **run)
            if data is None:
                return None
            if checkpoint:
                _save_batch(checkpoint, b, spec, done, data)
        parts.append(data)
        done += count
        res = _result(spec, _merge(parts), fit_window)
        c = res.n2class
        if res.control is not None and res.control.K == int(target_class):  # the control variate's estimates
            cv = res.control
            rel = max(abs(cv.gamma_dynamic_err / cv.gamma_dynamic), abs(cv.gamma_static_err / cv.gamma_static))
        else:
            rel = max(abs(c.gamma_dynamic_err[k] / c.gamma_dynamic[k]), abs(c.gamma_static_err[k] / c.gamma_static[k]))
        if not math.isfinite(rel):
            raise ValueError(f"Γ_dyn of the class |n|^2 = {int(target_class)} is not measured by this run "
                             "(nan: fewer than 3 lags in its fit window); choose another class or a longer run")
        needed = math.ceil(done * (rel / E) ** 2)
        if est is None:  # the pilot: cost per realization x realizations needed
            chunks = -(-pilot.realizations // pilot.batch)
            wall = data["elapsed"] * min(int(run["workers"]), chunks) / (pilot.realizations * int(run["workers"]))
            cpu = data["step_seconds"] / pilot.realizations
            est = dict(pilot_realizations=pilot.realizations, realizations=max(needed, done),
                       wall_seconds=max(needed - done, 0) * wall, cpu_hours=max(needed, done) * cpu / 3600.0)
            if log:
                log(f"pilot: {done} realizations in {data['elapsed']:.3g} s, class |n|^2 = {int(target_class)}: "
                    f"relative s.e. {rel:.3g} (Γ_dyn and Γ_stat); target {E:g} needs about {est['realizations']} "
                    f"realizations: estimated {est['wall_seconds']:.3g} s more wall time "
                    f"({int(run['workers'])} workers), {est['cpu_hours']:.3g} CPU-hours in all")
        if rel <= E or done >= max_realizations:
            break
        step = pilot.batch  # whole chunks; at most 3x the realizations done, so a noisy pilot cannot overshoot far
        count = min(-(-max(needed - done, step) // step) * step, 3 * done, max_realizations - done)
    reached = rel <= E
    return dataclasses.replace(
        res, converged=reached, message="ok" if reached else
        f"target error {E:g} not reached with {done} realizations (max_realizations)",
        extra=dict(res.extra, target=dict(error=E, target_class=int(target_class), relative_error=rel,
                                          batches=len(parts), estimate=est)))


def _richardson_statics(coarse: Statistics, fine: Statistics) -> Statistics:
    """fine with its variances and static Γ's replaced by the extrapolation 2 X(dt/2) - X(dt)."""
    v, ve = extrapolate(coarse.variance, coarse.variance_err, fine.variance, fine.variance_err)
    g, ge = extrapolate(coarse.gamma_static, coarse.gamma_static_err, fine.gamma_static, fine.gamma_static_err)
    return dataclasses.replace(fine, variance=v, variance_err=ve, gamma_static=g, gamma_static_err=ge)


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

    control_class=K (> 0): also measure class |n|^2 = K with the control variate of
    `validation.engine.control` (a companion Ornstein–Uhlenbeck process with rate control_rate,
    default `control_rate_default`, driven by the same noise; unbiased, and much less noisy where
    the class is nearly linear): ``result.control`` (`ControlStatistics`). A target_error run
    whose target_class is K then measures its error on these estimates.

    segment: steps per segment, the interval between checkpoints (a multiple of 64; default about
    1.5e8 grid points x steps). stop_after_segments (for tests of resume): stop, as if interrupted,
    after that many segments, leaving the checkpoints behind, and return None.
    """
    try:
        lo, hi = (float(x) for x in fit_window)
    except (TypeError, ValueError):
        lo = hi = math.nan
    if not (0 <= lo < hi < math.inf):
        _bad(f"fit_window must be (lo, hi) with 0 <= lo < hi finite, got {fit_window!r}")
    fit_window = (lo, hi)
    if segment is not None:
        segment = _integer("segment", segment)
    if stop_after_segments is not None:
        stop_after_segments = _integer("stop_after_segments", stop_after_segments)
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
        return _to_target(g, nmax, kw, fit_window, run, checkpoint=checkpoint,
                          stop_after_segments=stop_after_segments, target_error=target_error,
                          target_class=target_class, max_realizations=int(max_realizations), log=log)
    if not richardson:
        return _run(build_spec(g, nmax, **kw), fit_window, checkpoint=checkpoint,
                    stop_after_segments=stop_after_segments, **run)
    base = build_spec(g, nmax, **kw)
    # both levels measure the same time after the same burn-in time as the coarse one
    kw.update(dt=base.dt, steps=None, time=base.steps * base.dt, burn_in=base.burn_in_steps * base.dt)
    coarse = _run(build_spec(g, nmax, **kw), fit_window, checkpoint=checkpoint and checkpoint + "/coarse",
                  stop_after_segments=None, **run)
    kw.update(dt=base.dt / 2)
    fine = _run(build_spec(g, nmax, **kw), fit_window, checkpoint=checkpoint and checkpoint + "/fine",
                stop_after_segments=None, **run)
    return dataclasses.replace(
        fine, shell=_richardson_statics(coarse.shell, fine.shell),
        n2class=_richardson_statics(coarse.n2class, fine.n2class),
        wall_seconds=coarse.wall_seconds + fine.wall_seconds,
        elapsed_seconds=coarse.elapsed_seconds + fine.elapsed_seconds,
        message="statics Richardson-extrapolated in dt: 2 X(dt/2) - X(dt)",
        extra=dict(fine.extra, coarse={"shell": coarse.shell, "class": coarse.n2class, "dt": coarse.dt},
                   richardson=True))
