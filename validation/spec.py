"""The frozen spec of each driver (`validation.drivers`) and the functions that build them from a
user's arguments, applying every default rule and every input rule (`validation.checks`).

* `SimulationSpec` (`build_spec`): a Langevin run of eq:langevin equ nondim. Default rules:

  - dt: the integrator's rule (euler: the paper's, largest power of 2 below tau_min of eq: tau min;
    etd: largest power of 2 <= C(gamma) / Gamma_nl, Gamma_nl = max_n (Gamma_SCE,n - g|n|^4), C = 0.1
    for gamma = g nmax >= 10, smaller below, see validation.engine.integrators and
    docs/numerics.md, "Time-step bias"; etd linear, exact for any dt: largest power of 2
    <= 0.1 / max(g nmax^4, 1 + g), which resolves every shell's decay for the correlator).
  - steps or time: the measured duration after burn-in (not both). Default: the paper's rule,
    T = 4 x the smallest power of 2 above tau_max = 1/(1+g).
  - burn-in: burn_in = 2 tau_max (time) discarded before measuring, starting from a Gaussian field
    with variance 1/(2 Gamma_SCE,n) (nonlinear) or 1/(2 g|n|^4) (linear, the exact stationary state:
    burn_in = 0 with etd, whose linear step keeps it exactly).
  - operator ('etd' only): 'sce' (default, nonlinear) or 'bare'; the linear operator of the
    exponential step.
  - batch: realizations stepped as one array (a chunk); default ~8 x 81^2 / M^2 (M the padded grid),
    and with workers > 1 no more than ceil(R / workers), so that every worker has a chunk.

* `SampleSpec` (`build_sample_spec`): an HMC run of exp(-2E) (`validation.engine.sampler`); a
  read-only mapping too, since the engine's chain functions index their spec by key.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import sce
from sce import theories as _registry
from sce.checks import check_g, check_nmax, check_scale

from .checks import (MAX_RATE, MAX_STEPS, MIN_DT, bad, check_run_memory, integer, positive, sample_memory,
                     simulation_memory, step_count)
from .engine import sampler
from .engine.backend import run_backend
from .engine.control import MAX_SERIES as CONTROL_MAX_SERIES, SAMPLES_PER_DECAY as CONTROL_SAMPLES_PER_DECAY
from .engine.control import MAX_SERIES_VALUES as CONTROL_MAX_SERIES_VALUES, classes_entries, series_memory
from .engine.integrators import C_ETD, INTEGRATORS, paper_duration, pow2_below, tau_max
from .engine.lattice import CompactLattice, gamma_sce
from .engine.measure import levels_for
from .engine.model import DEALIAS, grid_size

__all__ = ["RunParameters", "SimulationSpec", "build_spec", "coarse_dt", "control_rate_default", "control_rates_default",
           "SampleSpec", "build_sample_spec", "BATCH_POINTS", "MAX_NLEAP", "MAX_LINEAR_VARIANCE"]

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
    the checkpoints' identity). Several classes: control_class is the tuple of their |n|²
    (ascending; build_spec's "all": every class of the lattice) and the other three are tuples
    with one value per class.
    """

    fft_workers: int
    batch: int
    sample_every: int
    levels: int
    p: int
    gamma_max: float
    gamma_nl: float
    backend: str = "numpy"
    control_class: int | tuple = 0
    control_rate: float | tuple = 0.0
    control_every: int | tuple = 0
    control_lags: int | tuple = 0

    @property
    def total_steps(self) -> int:
        return self.burn_in_steps + self.steps

    @property
    def gamma_explicit(self) -> float:
        """The largest rate the integrator treats explicitly (what bounds a stable dt)."""
        return INTEGRATORS[self.integrator].explicit_rate(self.gamma_max, self.gamma_nl)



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



def _check_memory(nmax, dealias, batch, R, workers, levels, p, linear, extra=0, detail=""):
    check_run_memory(simulation_memory(nmax, dealias, batch, R, workers, levels, p, linear) + extra,
                     f"grid {grid_size(nmax, dealias)}x{grid_size(nmax, dealias)}, batch {batch}, "
                     f"{R} realizations, {levels} correlator levels{detail}", "nmax, realizations or batch")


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
        bad(f"g and nmax must be finite numbers in the float64 range, got g = {g!r:.40}, nmax = {nmax!r:.40}")
    check_scale(g, nmax)
    if g > 0 and math.log10(4 * g) + 4 * math.log10(nmax) > math.log10(MAX_RATE):
        bad(f"4 g n_max^4 = 4*{g:.3g}*{nmax}^4 is above {MAX_RATE:g}: its time step would be below "
             f"{MIN_DT:g}, too small for the correlator's fits in float64")
    if integrator not in INTEGRATORS:
        bad(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if dealias not in DEALIAS:
        bad(f"dealias must be one of {list(DEALIAS)}, got {dealias!r}")
    R = integer("realizations", realizations)
    seed = integer("seed", seed, 0)
    workers = integer("workers", workers)
    fft_workers = integer("fft_workers", fft_workers)
    if fft_workers > MAX_FFT_WORKERS:  # scipy.fft takes a C int of threads
        bad(f"fft_workers must be at most {MAX_FFT_WORKERS} threads, got {fft_workers!r:.40}")
    sample_every = integer("sample_every", sample_every)
    p = integer("p", p, 2)
    if p % 2:
        bad(f"p must be even, got {p}")
    if linear and g == 0:
        bad("the linear model needs g > 0 (g = 0 has no stationary state)")
    if operator is None:
        operator = "sce" if (integrator == "etd" and not linear) else "bare"
    if operator not in ("sce", "bare"):
        bad(f"operator must be 'sce' or 'bare', got {operator!r}")
    if integrator == "euler" and operator != "bare":
        bad("operator applies to etd only")
    if steps is not None and time is not None:
        bad("give steps or time, not both")
    if batch is None:  # ~8 x 81^2 grid points per batch: larger working sets fall out of cache
        batch = max(1, min(R, 8, BATCH_POINTS // grid_size(nmax, dealias) ** 2))
        if workers > 1:  # enough chunks to keep every worker busy (results do not change)
            batch = max(1, min(batch, -(-R // workers)))
    batch = integer("batch", batch)
    backend = run_backend(backend, workers)
    _check_memory(nmax, dealias, batch, R, workers, 1, p, linear)  # before the lattice SCE solve
    gamma_max, gamma_nl = _rates(g, nmax, linear)
    if dt is None:
        dt = INTEGRATORS[integrator].default_dt(g, nmax, gamma_max, gamma_nl, operator)
    dt = positive("dt", dt)
    if dt < MIN_DT:
        bad(f"dt must be >= {MIN_DT:g} (the correlator's fits in float64), got {dt:.3g}")
    if dt * gamma_max < 2.0**-52:  # e^{-Γ dt} rounds to 1 at every mode: the run would measure nothing
        bad(f"dt * max Γ_n = {dt:.3g} * {gamma_max:.3g} < 2^-52: no mode would move in a step in float64 "
             f"(dt{' or g' if linear else ''} too small)")
    if steps is None:
        T = paper_duration(g) if time is None else positive("time", time)
        steps = step_count("time", T, dt)
    steps = integer("steps", steps)
    if steps > MAX_STEPS:
        bad(f"steps must be at most {MAX_STEPS}, got {steps}")
    if burn_in is None:  # linear etd: the initial field is already the exact stationary state
        bt = 0.0 if (linear and integrator == "etd") else 2.0 * tau_max(g)
    else:
        bt = positive("burn_in", burn_in, zero_ok=True)
    burn_steps = step_count("burn_in", bt, dt)
    if burn_steps + steps > MAX_STEPS:
        bad(f"burn-in plus measured steps must be at most {MAX_STEPS}, got {burn_steps + steps}")
    nsamples = steps // sample_every
    if nsamples < 3:  # the correlator's fits need lags 0, 1, 2 samples
        bad(f"a run needs at least 3 samples after burn-in (steps // sample_every), got {nsamples}")
    if max_lag is None:
        ml = 4.0 * tau_max(g) / (dt * sample_every)
        ml = min(nsamples // 2, int(math.ceil(ml))) if ml <= MAX_STEPS else nsamples // 2
    else:
        ml = positive("max_lag", max_lag) / (dt * sample_every)
        if not ml <= MAX_STEPS:
            bad(f"max_lag must be at most {MAX_STEPS} samples, got {ml:.3g}")
        ml = int(math.ceil(ml))
    levels = levels_for(max(ml, 3), p)
    _check_memory(nmax, dealias, batch, R, workers, levels, p, linear)
    ctl = _control(g, nmax, linear, dt, steps, ml * sample_every, control_class, control_rate,
                   lambda need, detail: _check_memory(nmax, dealias, batch, R, workers, levels, p, linear,
                                                      need(batch, R, workers), detail))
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
    return float(control_rates_default(g, nmax, (K,), linear)[0])


def control_rates_default(g, nmax, classes, linear=False) -> np.ndarray:
    """`control_rate_default` of every class |n|² in `classes` at once (one lattice solve): the
    rate of each class's first stored mode."""
    ks = np.asarray(classes, np.int64).ravel()
    if linear:
        return g * ks * ks
    lat = CompactLattice(nmax)
    j = _first_modes(lat, ks)
    try:
        from sce.screened import solve_screened_lattice  # noqa: PLC0415 -- only for the control variate
        return lat.from_full_plane(solve_screened_lattice(g, nmax).values).ravel()[j].astype(float)
    except sce.ConvergenceError:
        return gamma_sce(g, nmax).ravel()[j].astype(float)


def _first_modes(lat, ks) -> np.ndarray:
    """The first flat index of the compact layout with |n|² = k, for every k of ks."""
    n2 = lat.n2.ravel()
    order = np.argsort(n2, kind="stable")
    return order[np.searchsorted(n2[order], ks, "left")]


def _control_classes(nmax, K):
    """0 (none), an int K (one class) or the tuple of several classes (ascending) of control_class."""
    lat = CompactLattice(nmax)
    if isinstance(K, str) and K == "all":
        return tuple(int(k) for k in lat.classes)
    several = isinstance(K, (list, tuple, np.ndarray))
    ks = [integer("control_class", k, 1) for k in K] if several else [integer("control_class", K, 0)]
    if not ks:
        bad("control_class must name at least one |n|^2 class, got an empty sequence")
    if ks == [0]:
        return 0
    try:
        if max(ks) > 2 * nmax * nmax:  # beyond every class (and beyond int64: numpy would overflow)
            raise ValueError
        classes_entries(lat, ks)
    except ValueError:
        bad(f"control_class must be a |n|^2 class of the lattice (n_x^2 + n_y^2 with |n_x|, |n_y| <= {nmax}), "
            f"a sequence of them or 'all', got {K!r:.60}")
    return tuple(sorted(set(ks))) if several else ks[0]


def _control_rates(g, nmax, linear, classes, rate) -> np.ndarray:
    """The companions' rates: the defaults, one rate for every class, or one per class."""
    if rate is None:
        return np.asarray(control_rates_default(g, nmax, classes, linear), float)
    if isinstance(rate, (list, tuple, np.ndarray)):
        if len(rate) != len(classes):
            bad(f"control_rate needs one rate per class ({len(classes)}), got {len(rate)}")
        return np.array([positive("control_rate", r) for r in rate])
    return np.full(len(classes), positive("control_rate", rate))


def _control(g, nmax, linear, dt, steps, max_lag_steps, K, rate, check_memory) -> dict:
    """The control-variate fields of a spec (control_class 0: none): per class its rate, its series
    spacing (a power of 2 near 1/(CONTROL_SAMPLES_PER_DECAY Γ_c dt) steps) and its lags; refused when
    a class would record too few or too many samples, all classes together too many values
    (samples x entries), or the series do not fit in memory (`validation.engine.control.series_memory`)."""
    K = _control_classes(nmax, K)
    if K == 0:
        if rate is not None:
            bad("control_rate needs control_class")
        return {}
    classes = (K,) if isinstance(K, int) else K
    rates = _control_rates(g, nmax, linear, classes, rate)
    small = rates * dt < 2.0**-52
    if small.any():
        bad(f"control_rate * dt = {rates[small][0] * dt:.3g} < 2^-52: the companion would not move in float64")
    x = 1.0 / (CONTROL_SAMPLES_PER_DECAY * rates * dt)  # series steps per sample, ~32 samples per 1/Γ_c
    every = np.array([int(pow2_below(v, strict=False)) if v >= 1 else 1 for v in x])
    nser = steps // every + 1
    of = "" if len(classes) == 1 else f" of class |n|^2 = {classes[int(np.argmin(nser))]}"
    if nser.min() < 3:  # its fits need lags 0, 1, 2 series samples
        bad(f"the control variate{of} needs at least 3 series samples (one every {every[np.argmin(nser)]} steps, "
             f"~1/(32 control_rate dt)), got {nser.min()}: run longer")
    if nser.max() > CONTROL_MAX_SERIES:
        of = "" if len(classes) == 1 else f" of class |n|^2 = {classes[int(np.argmax(nser))]}"
        bad(f"the control variate{of} would record {nser.max()} samples per realization (at most {CONTROL_MAX_SERIES}): "
             f"run shorter or with a larger control_rate")
    _, _, off = classes_entries(CompactLattice(nmax), classes)
    entries = np.diff(off)
    values = int(np.dot(nser, entries))
    if values > CONTROL_MAX_SERIES_VALUES:
        bad(f"the control variate would record {values} values (samples x entries, {len(classes)} classes) per "
            f"realization (at most {CONTROL_MAX_SERIES_VALUES}): run shorter or measure fewer classes")
    check_memory(lambda batch, R, workers: series_memory(nser, entries, batch, R, workers),
                 f", the control variate's series of {len(classes)} class{'es' if len(classes) > 1 else ''} "
                 f"({values} values per realization)")
    lags = np.minimum(nser - 1, np.maximum(2, np.ceil(max_lag_steps / every).astype(np.int64)))
    if isinstance(K, int):
        return dict(control_class=K, control_rate=float(rates[0]), control_every=int(every[0]),
                    control_lags=int(lags[0]))
    return dict(control_class=K, control_rate=tuple(float(r) for r in rates),
                control_every=tuple(int(e) for e in every), control_lags=tuple(int(v) for v in lags))



#: the most FFT threads a run accepts (scipy.fft's ``workers`` is a C int; no machine has more)
MAX_FFT_WORKERS = 4096
#: the most leapfrog steps per trajectory a run accepts (given, or from a given ε)
MAX_NLEAP = 10**6
#: the largest mode variance the linear model may have: its square (the errors' second moments)
#: must stay a finite float64
MAX_LINEAR_VARIANCE = 1e150


@dataclass(frozen=True)
class SampleSpec(Mapping):
    """A resolved HMC run (made by `build_sample_spec`): the model (g, nmax, dealias, linear), the
    mass matrix ("sce" or "scsa"), `realizations` chains seeded from ``seed``, the leapfrog (eps,
    nleap: None = tuned in the burn-in), ``burn_in`` trajectories, ``tune`` and the backend.

    Its fields are exactly the keys of the dict specs the engine's chain functions took before
    there was a SampleSpec, so checkpoints written then keep their hash (`runner.spec_hash`)."""

    g: float
    nmax: int
    dealias: str
    linear: bool
    mass: str
    seed: int
    realizations: int
    eps: float | None
    nleap: int | None
    burn_in: int
    tune: bool = True
    backend: str = "numpy"

    # the engine reads its spec by key (spec["g"], spec.get("mass", "sce"))
    def __getitem__(self, key):
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def __iter__(self):
        return iter(self.__dataclass_fields__)

    def __len__(self):
        return len(self.__dataclass_fields__)


def _masses() -> tuple:
    """The HMC mass choices: the theories registered in `sce.theories` (read now) whose rates the
    sampler builds (``validation.engine.sampler.MASSES``), in registry order."""
    return tuple(n for n in _registry.names() if n in sampler.MASSES)


def _sample_int(name, x, lo):
    return integer(name, x, lo, floats=False)


def build_sample_spec(g, nmax, *, chains=16, trajectories=250, burn_in=200, seed=0, workers=1, mass="scsa",
                      eps=None, nleap=None, dealias="exact", linear=False, target_error=None, target_shell=1,
                      backend="numpy") -> SampleSpec:
    """Validate the arguments of `validation.sample` and return its spec; a run whose
    `sample_memory` exceeds the available memory is refused before anything is computed."""
    if not isinstance(g, (int, float, np.floating, np.integer)) or isinstance(g, bool) \
            or not math.isfinite(g) or g < 0:
        bad(f"g must be a finite number >= 0, got {g!r}")
    _sample_int("nmax", nmax, 1)
    for name, x, lo in (("chains", chains, 1), ("trajectories", trajectories, 1), ("burn_in", burn_in, 0),
                        ("seed", seed, 0), ("workers", workers, 1)):
        _sample_int(name, x, lo)
    check_scale(g, nmax)
    if dealias != "exact":
        bad(f"the sampler needs dealias='exact' (the aliased force is not a gradient), got {dealias!r}")
    masses = _masses()
    if mass not in masses:
        bad(f"mass must be one of {list(masses)}, got {mass!r}")
    if eps is not None and not (isinstance(eps, (int, float, np.floating)) and math.isfinite(eps) and eps > 0):
        bad(f"eps must be a finite number > 0, got {eps!r}")
    if nleap is not None:
        if _sample_int("nleap", nleap, 1) > MAX_NLEAP:
            bad(f"nleap must be at most {MAX_NLEAP} leapfrog steps per trajectory, got {nleap}")
    elif eps is not None and sampler.TRAJECTORY_LENGTH / eps > MAX_NLEAP:
        bad(f"eps = {eps:g} means ceil((π/2)/eps) > {MAX_NLEAP} leapfrog steps per trajectory: "
            "give a larger eps, or nleap")
    if linear and g == 0:
        bad("the linear model needs g > 0 (g = 0 has no stationary state)")
    if linear and 0.5 / MAX_LINEAR_VARIANCE > g:
        bad(f"the linear model's variance 1/(2 g |n|^4) at |n| = 1 must stay below {MAX_LINEAR_VARIANCE:g} "
            f"(its square enters the errors, in float64), so g >= {0.5 / MAX_LINEAR_VARIANCE:g}; got {g!r}")
    if eps is None and burn_in < 2:
        bad("tuning eps needs burn_in >= 2 trajectories (or give eps)")
    if target_error is not None:
        if not (isinstance(target_error, (int, float, np.floating)) and math.isfinite(target_error)
                and 0 < target_error < 1):
            bad(f"target_error must be a fraction in (0, 1), e.g. 0.05 for 5 %, got {target_error!r}")
        if chains < 2:
            bad("target_error needs chains >= 2 (split-R̂ and the ESS compare the chains)")
    _sample_int("target_shell", target_shell, 1)
    if target_shell > nmax:
        bad(f"target_shell must be <= nmax = {nmax}, got {target_shell}")
    check_run_memory(sample_memory(int(nmax), int(chains), int(trajectories), int(burn_in), int(workers), mass,
                                   bool(linear)),
                     f"grid {grid_size(int(nmax), 'exact')}^2, {chains} chains of {trajectories} + {burn_in} "
                     "trajectories", "nmax, chains or trajectories")
    backend = run_backend(backend, workers)
    return SampleSpec(g=float(g), nmax=int(nmax), dealias=dealias, linear=bool(linear), mass=mass, seed=int(seed),
                      realizations=int(chains), eps=None if eps is None else float(eps),
                      nleap=None if nleap is None else int(nleap), burn_in=int(burn_in), tune=True, backend=backend)
