"""validation -- a spectral simulator of the dimensionless FvK Langevin equation.

Simulates eq:langevin equ nondim (sec:simulations)

    d xi_n/dt = -g|n|^4 xi_n - 1/2 sum V xi xi xi + eta_n,   <eta_n(t) eta_n'(t')> = delta(t-t') delta_{n,-n'}

on the modes |n_x|, |n_y| <= nmax of a periodic sheet (a real field), and measures the static
Gamma_stat = 1/(2<|xi|^2>) (eq:Gamma static) and the dynamic decay rates (eq:nonlin dyn two pt
function) per shell (round|n| = k) and per exact |n|^2 class, with error bars.

Modules: `lattice` (layout, shells, classes), `noise` (THE noise convention), `model` (FvK term
by FFTs, exact/aliased dealiasing, energy), `integrators` (euler, etd), `measure` (online
statistics, multiple-tau correlator, fits), `ensemble` (batched realizations, executors,
checkpoints), `simulate` (the CLI: ``python -m validation.simulate --help``).

Python API
----------
>>> from validation import simulate
>>> res = simulate(g=0.5, nmax=8, steps=20000, realizations=4, seed=1)   # doctest: +SKIP
>>> res.shell_gamma_static, res.shell_gamma_static_err                   # doctest: +SKIP

simulate(g, nmax, *, dt=None, steps=None, time=None, realizations=8, seed=0,
         integrator='etd', dealias='exact', linear=False, operator=None,
         executor=None, workers=1, fft_workers=1, checkpoint=None, batch=None,
         burn_in=None, sample_every=1, fit_window=(0.0, 2.0), max_lag=None, progress=False)

* dt: default by the integrator's rule (euler: the paper's, largest power of 2 below tau_min of
  eq: tau min; etd: largest power of 2 <= C(gamma) / Gamma_nl, Gamma_nl = max_n (Gamma_SCE,n - g|n|^4),
  C = 0.1 for gamma = g nmax >= 10, smaller below, see validation.integrators).
* steps or time: the measured duration after burn-in (not both). Default: the paper's rule,
  T = 4 x the smallest power of 2 above tau_max = 1/(1+g).
* burn-in (stated rule): burn_in = 2 tau_max (time) discarded before measuring, starting from
  a Gaussian field with variance 1/(2 Gamma_SCE,n) (nonlinear) or 1/(2 g|n|^4) (linear, the
  exact stationary state).
* operator ('etd' only): 'sce' (default, nonlinear) or 'bare'; the linear operator of the
  exponential step (validation.integrators).
* executor: any concurrent.futures.Executor (e.g. dask's ``client.get_executor()``); else
  ``workers`` > 1 starts a ProcessPoolExecutor, workers = 1 runs in-process. Results do not
  depend on it. Seeds: SeedSequence(seed).spawn(realizations).
* batch: realizations stepped as one array (a chunk); default ~8 x 81^2 / M^2 (M the padded grid),
  and with workers > 1 no more than ceil(R / workers), so that every worker has a chunk.
* checkpoint: a directory; a rerun with the same arguments resumes and gives identical numbers.
* richardson: run dt and dt/2 and extrapolate the statics, 2 X(dt/2) - X(dt) (removes the O(dt)
  bias, for runs long enough to resolve what the default dt leaves). ``dt`` in the result is then dt/2.

Time-step bias, what we chose: the ETD step integrates exactly a linear operator equal to the
discrete-SCE Gamma_n of the same lattice (operator='sce'), so only the fluctuating part of the
FvK force is explicit; at g = 0.5, nmax = 8 this removes the NOTES.md ETD1 bias (-0.8% at
dt = 2e-4) to below +-0.15% for dt = 1e-4..4e-4. What is explicit grows relative to the linear
rates as gamma = g nmax falls, so the default etd dt is smaller there (validation.integrators:
the largest power of 2 <= C(gamma)/Gamma_nl, C = 0.1 for gamma >= 10 down to 0.025); halving it
moves Gamma_stat by less than the statistical error at g = 0.01..5, nmax = 20 (benchmarks/dt_bias.py).
Richardson extrapolation is available on top.

Returns a frozen `SimulationResult` with, per shell k = 1..nmax (``shells``) and per class
|n|^2 (``classes``): ``*_gamma_static``, ``*_gamma_static_err``, ``*_gamma_dynamic``,
``*_gamma_dynamic_err`` (fit window stated in ``fit_window``, units of 1/gamma_static),
``*_gamma_initial`` (-dC/dt(0+)), ``*_gamma_initial_err``, ``*_variance``, ``*_C`` (nlags, K)
with ``*_C_err`` at lag times ``lags``; per mode (compact layout of validation.lattice)
``mode_variance``, ``mode_variance_err``, ``mode_C``; and run data (dt, steps, burn_in_steps,
wall_seconds = elapsed wall-clock time of the stepping phase of this call (a resumed run counts
only its own part); extra['chunk_step_seconds'] = stepping time summed over chunks/processes).
Errors are standard errors from the independent realizations (jackknife for fitted rates);
with realizations = 1 they are nan.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, field, asdict

import numpy as np

__all__ = ["simulate", "SimulationResult", "build_spec", "coarse_dt"]


@dataclass(frozen=True)
class SimulationResult:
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
    sample_every: int
    fit_window: tuple
    wall_seconds: float
    elapsed_seconds: float
    version: str
    shells: np.ndarray
    classes: np.ndarray
    lags: np.ndarray
    shell_variance: np.ndarray
    shell_variance_err: np.ndarray
    shell_gamma_static: np.ndarray
    shell_gamma_static_err: np.ndarray
    shell_gamma_dynamic: np.ndarray
    shell_gamma_dynamic_err: np.ndarray
    shell_gamma_initial: np.ndarray
    shell_gamma_initial_err: np.ndarray
    shell_C: np.ndarray
    shell_C_err: np.ndarray
    class_variance: np.ndarray
    class_variance_err: np.ndarray
    class_gamma_static: np.ndarray
    class_gamma_static_err: np.ndarray
    class_gamma_dynamic: np.ndarray
    class_gamma_dynamic_err: np.ndarray
    class_gamma_initial: np.ndarray
    class_gamma_initial_err: np.ndarray
    class_C: np.ndarray
    class_C_err: np.ndarray
    mode_variance: np.ndarray
    mode_variance_err: np.ndarray
    mode_C: np.ndarray
    converged: bool = True
    message: str = "ok"
    residual: float = float("nan")
    iterations: int = 0
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """The --json summary (keys of issue 5)."""
        def f(x):
            x = float(x)
            return x if math.isfinite(x) else None
        return {
            "g": self.g, "nmax": self.nmax, "dt": self.dt, "steps": self.steps,
            "burn_in_steps": self.burn_in_steps, "realizations": self.realizations,
            "seed": self.seed, "integrator": self.integrator, "dealias": self.dealias,
            "linear": self.linear, "operator": self.operator, "fit_window": list(self.fit_window),
            "wall_seconds": self.wall_seconds, "version": self.version,
            "shells": [{"n": int(k), "gamma_static": f(a), "gamma_static_err": f(b),
                        "gamma_dynamic": f(c), "gamma_dynamic_err": f(d),
                        "gamma_initial": f(e), "gamma_initial_err": f(h)}
                       for k, a, b, c, d, e, h in zip(self.shells, self.shell_gamma_static,
                                                      self.shell_gamma_static_err, self.shell_gamma_dynamic,
                                                      self.shell_gamma_dynamic_err, self.shell_gamma_initial,
                                                      self.shell_gamma_initial_err)],
            "classes": [{"n2": int(k), "gamma_static": f(a), "gamma_static_err": f(b),
                         "gamma_dynamic": f(c), "gamma_dynamic_err": f(d), "gamma_initial": f(e),
                         "gamma_initial_err": f(h)}
                        for k, a, b, c, d, e, h in zip(self.classes, self.class_gamma_static,
                                                       self.class_gamma_static_err, self.class_gamma_dynamic,
                                                       self.class_gamma_dynamic_err, self.class_gamma_initial,
                                                       self.class_gamma_initial_err)],
        }

    def save(self, path: str):
        """One file with parameters, seed, package version, per-mode/shell/class stats and C(t):
        .npz (numpy), or .h5/.hdf5 (one dataset per field, the JSON summary as the root attribute
        'summary_json'; needs h5py: pip install ".[hdf5]")."""
        d = asdict(self)
        d.pop("extra")
        d["fit_window"] = np.asarray(self.fit_window)
        d["summary_json"] = json.dumps(self.summary())
        arrays = {k: np.asarray(v) for k, v in d.items()}
        if str(path).endswith(HDF5_SUFFIXES):
            h5py = _h5py()
            with h5py.File(path, "w") as f:
                f.attrs["summary_json"] = arrays.pop("summary_json").item()
                for k, v in arrays.items():
                    f.create_dataset(k, data=v.item() if v.dtype.kind == "U" else v)
        else:
            np.savez(path, **arrays)


HDF5_SUFFIXES = (".h5", ".hdf5")


def _h5py():
    try:
        import h5py
    except ImportError:
        raise ValueError('HDF5 output needs h5py: pip install ".[hdf5]" (or write .npz)') from None
    return h5py


#: default batch: realizations per chunk ~ BATCH_POINTS / M^2 (8 at nmax = 20, 2 at 40, 1 at 80),
#: where benchmarks/bench_simulator.py finds the per-realization cost lowest.
BATCH_POINTS = 8 * 81 * 81


def coarse_dt(g, nmax) -> float:
    """The largest power of 2 <= C_ETD / Gamma_nl (C_ETD = 0.1): the etd default rule of
    validation.integrators without its reduction at gamma = g nmax < 10. Used where the O(dt)
    bias is removed or measured otherwise: the Richardson levels of validation.verdict and the
    report's dynamics runs (whose Gamma_stat the report compares with exact HMC sampling)."""
    from .integrators import C_ETD, pow2_below

    return pow2_below(C_ETD / build_spec(g, nmax)["gamma_max"], strict=False)


def build_spec(g, nmax, *, dt=None, steps=None, time=None, realizations=8, seed=0,
               integrator="etd", dealias="exact", linear=False, operator=None,
               fft_workers=1, batch=None, burn_in=None, sample_every=1, max_lag=None,
               p=16) -> dict:
    """Validate the arguments of `simulate` and resolve the default rules into a spec dict."""
    from .integrators import INTEGRATORS, paper_duration, tau_max
    from .model import DEALIAS
    from . import sce_lattice

    def bad(msg):
        raise ValueError(msg)

    if not isinstance(g, (int, float, np.floating, np.integer)) or not math.isfinite(g) or g < 0:
        bad(f"g must be a finite number >= 0, got {g!r}")
    if int(nmax) != nmax or nmax < 1:
        bad(f"nmax must be an integer >= 1, got {nmax!r}")
    nmax = int(nmax)
    if integrator not in INTEGRATORS:
        bad(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
    if dealias not in DEALIAS:
        bad(f"dealias must be one of {list(DEALIAS)}, got {dealias!r}")
    if int(realizations) != realizations or realizations < 1:
        bad(f"realizations must be an integer >= 1, got {realizations!r}")
    if int(seed) != seed or seed < 0:
        bad(f"seed must be an integer >= 0, got {seed!r}")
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
    if int(sample_every) != sample_every or sample_every < 1:
        bad(f"sample_every must be an integer >= 1, got {sample_every!r}")
    g = float(g)
    if linear:
        gamma_nl = 0.0
        gamma_max = 4.0 * g * nmax**4
    else:
        gam = sce_lattice.gamma_compact(g, nmax)
        gamma_max = float(gam.max())
        from .lattice import Lattice
        gamma_nl = float(np.max(gam - g * Lattice(nmax).n4))
    cls = INTEGRATORS[integrator]
    if dt is None:
        if integrator == "etd":
            dt = cls.default_dt(g, nmax, max(gamma_nl, 1e-300) if not linear else 4.0 * g * nmax**4,
                                operator)
        else:
            dt = cls.default_dt(g, nmax)
    if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
        bad(f"dt must be a finite number > 0, got {dt!r}")
    dt = float(dt)
    if steps is None:
        T = paper_duration(g) if time is None else float(time)
        if not (math.isfinite(T) and T > 0):
            bad(f"time must be > 0, got {time!r}")
        steps = int(math.ceil(T / dt - 1e-9))
    if int(steps) != steps or steps < 1:
        bad(f"steps must be an integer >= 1, got {steps!r}")
    steps = int(steps)
    bt = 2.0 * tau_max(g) if burn_in is None else float(burn_in)
    if not (math.isfinite(bt) and bt >= 0):
        bad(f"burn_in must be >= 0, got {burn_in!r}")
    burn_steps = int(math.ceil(bt / dt - 1e-9))
    R = int(realizations)
    if batch is None:  # ~8 x 81^2 grid points per batch: larger working sets fall out of cache
        from .model import grid_size
        batch = max(1, min(R, 8, BATCH_POINTS // grid_size(nmax, dealias) ** 2))
    if int(batch) != batch or batch < 1:
        bad(f"batch must be an integer >= 1, got {batch!r}")
    nsamples = steps // sample_every
    ml = min(nsamples // 2, int(math.ceil(4.0 * tau_max(g) / (dt * sample_every)))) if max_lag is None \
        else int(math.ceil(max_lag / (dt * sample_every)))
    from .measure import levels_for
    levels = levels_for(max(ml, 3), p)
    return dict(g=g, nmax=nmax, dt=dt, steps=steps, burn_in_steps=burn_steps,
                total_steps=burn_steps + steps, realizations=R, seed=int(seed),
                integrator=integrator, dealias=dealias, linear=bool(linear), operator=operator,
                fft_workers=int(fft_workers), batch=int(batch), sample_every=int(sample_every),
                levels=int(levels), p=int(p), gamma_max=gamma_max if integrator == "euler" else max(gamma_nl, 1e-300))


def simulate(g, nmax, *, dt=None, steps=None, time=None, realizations=8, seed=0,
             integrator="etd", dealias="exact", linear=False, operator=None, executor=None,
             workers=1, fft_workers=1, checkpoint=None, batch=None, burn_in=None,
             sample_every=1, fit_window=(0.0, 2.0), max_lag=None, progress=False,
             richardson=False, _segment=None, _stop_after_segments=None) -> SimulationResult | None:
    """Run an ensemble of eq:langevin equ nondim and measure statics and dynamics (see module doc).

    richardson=True: run at dt and dt/2 (same seed, same burn-in and measured time) and return
    the dt/2 result with its static Gamma's and variances replaced by the Richardson
    extrapolation 2 X(dt/2) - X(dt), which removes the O(dt) bias of the ETD1 / Euler statics;
    errors are sqrt(4 e(dt/2)^2 + e(dt)^2) (conservative: the two runs share the seed, so their
    errors are positively correlated). Dynamics are those of the dt/2 run. The coarse run's
    values are in ``extra['coarse']``. Costs 1.5 x the dt/2 run.
    """
    if richardson:
        from dataclasses import replace
        kw = dict(dt=dt, steps=steps, time=time, realizations=realizations, seed=seed,
                  integrator=integrator, dealias=dealias, linear=linear, operator=operator,
                  executor=executor, workers=workers, fft_workers=fft_workers, batch=batch,
                  burn_in=burn_in, sample_every=sample_every, fit_window=fit_window,
                  max_lag=max_lag, progress=progress, _segment=_segment)
        spec = build_spec(g, nmax, dt=dt, steps=steps, time=time, realizations=realizations,
                          seed=seed, integrator=integrator, dealias=dealias, linear=linear,
                          operator=operator, burn_in=burn_in, sample_every=sample_every)
        T = spec["steps"] * spec["dt"]
        bt = spec["burn_in_steps"] * spec["dt"]
        kw.update(dt=spec["dt"], steps=None, time=T, burn_in=bt)
        coarse = simulate(g, nmax, **dict(kw, checkpoint=checkpoint and checkpoint + "/coarse"))
        kw.update(dt=spec["dt"] / 2)
        fine = simulate(g, nmax, **dict(kw, checkpoint=checkpoint and checkpoint + "/fine"))
        new, keep = {}, {}
        for lvl in ("shell", "class"):
            for q in ("gamma_static", "variance"):
                a, b = getattr(coarse, f"{lvl}_{q}"), getattr(fine, f"{lvl}_{q}")
                ea, eb = getattr(coarse, f"{lvl}_{q}_err"), getattr(fine, f"{lvl}_{q}_err")
                new[f"{lvl}_{q}"] = 2 * b - a
                new[f"{lvl}_{q}_err"] = np.sqrt(4 * eb**2 + ea**2)
                keep[f"{lvl}_{q}"], keep[f"{lvl}_{q}_err"] = a, ea
        keep["dt"] = coarse.dt
        return replace(fine, **new, wall_seconds=coarse.wall_seconds + fine.wall_seconds,
                       elapsed_seconds=coarse.elapsed_seconds + fine.elapsed_seconds,
                       message="statics Richardson-extrapolated in dt: 2 X(dt/2) - X(dt)",
                       extra=dict(fine.extra, coarse=keep, richardson=True))
    import sce
    from .ensemble import run_ensemble
    from .lattice import Lattice
    from .measure import summarize

    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if len(fit_window) != 2 or not (0 <= fit_window[0] < fit_window[1]):
        raise ValueError(f"fit_window must be (lo, hi) with 0 <= lo < hi, got {fit_window!r}")
    spec = build_spec(g, nmax, dt=dt, steps=steps, time=time, realizations=realizations,
                      seed=seed, integrator=integrator, dealias=dealias, linear=linear,
                      operator=operator, fft_workers=fft_workers, batch=batch, burn_in=burn_in,
                      sample_every=sample_every, max_lag=max_lag)
    if batch is None and workers > 1:  # enough chunks to keep every worker busy (results do not change)
        spec["batch"] = max(1, min(spec["batch"], -(-spec["realizations"] // int(workers))))
    t0 = _time.perf_counter()
    finals = run_ensemble(spec, executor=executor, workers=int(workers), checkpoint=checkpoint,
                          progress=progress, segment=_segment,
                          stop_after_segments=_stop_after_segments)
    if finals is None:
        return None
    elapsed = _time.perf_counter() - t0
    lat = Lattice(spec["nmax"])
    var = np.concatenate([c["var"] for c in finals])
    Ccl = np.concatenate([c["C_class"] for c in finals])
    Csh = np.concatenate([c["C_shell"] for c in finals])
    lag_samples = finals[0]["lag_samples"]
    dts = spec["dt"] * spec["sample_every"]
    lags = lag_samples * dts
    st = summarize(lat, var, Ccl, Csh, lags, dts, tuple(fit_window))
    R = var.shape[0]
    mv = var.mean(0).reshape(lat.shape)
    mve = (var.std(0, ddof=1) / np.sqrt(R)).reshape(lat.shape) if R > 1 else np.full(lat.shape, np.nan)
    mode_C = (sum(c["C_mode_sum"] for c in finals) / R).reshape((len(lags),) + lat.shape)
    return SimulationResult(
        g=spec["g"], nmax=spec["nmax"], dt=spec["dt"], steps=spec["steps"],
        burn_in_steps=spec["burn_in_steps"], realizations=R, seed=spec["seed"],
        integrator=spec["integrator"], dealias=spec["dealias"], linear=spec["linear"],
        operator=spec["operator"], sample_every=spec["sample_every"],
        fit_window=tuple(float(x) for x in fit_window),
        wall_seconds=elapsed, elapsed_seconds=elapsed,
        extra=dict(chunk_step_seconds=float(sum(c["step_seconds"] for c in finals))),
        version=sce.__version__, shells=lat.shells, classes=lat.classes, lags=lags,
        mode_variance=mv, mode_variance_err=mve, mode_C=mode_C, **st)
