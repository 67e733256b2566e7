"""Run plan, cache, executors and the single progress bar of the validation report.

Every simulation of the report is a `Run`: ``kind = "langevin"`` (``validation.simulate``: the
dynamics, and statics with the integrator's O(dt) bias), ``kind = "hmc"``
(``validation.engine.sampler``: exact equilibrium statics) or ``kind = "sample"`` (the chains of
``validation.sample``: mass and ε tuned as there, fixed trajectories; the result adds each
chain's shell variances, for jackknife errors across chains). A run is identified by a key, the hash of
its fully resolved parameters (g, n_max, dt, steps, burn-in, realizations, seed, integrator,
dealiasing, fit window, ... and the package version); its result is cached in
``DIR/cache/<key>.npz`` with ``<key>.json`` beside it. A rerun loads cached results (only the
figures and text are redrawn); an interrupted run resumes from its checkpoint directory
``DIR/cache/<key>.ckpt/`` (the checkpoints of `validation.engine.runner`, which runs both kinds)
and ends with the numbers of an uninterrupted run.

Runs go through one ``concurrent.futures.Executor``: a ``ProcessPoolExecutor`` by default, or a
dask.distributed cluster (``Client(address).get_executor()``). Each run is driven by a thread of
the main process that submits its chunks/chains to the shared executor, so all runs share the
workers. Results never depend on the executor or the number of workers (per-realization seeds
from ``SeedSequence(seed).spawn``; fixed chunking). One progress bar on stderr sums the progress
that every run reports.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import threading
import time
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass
from types import SimpleNamespace


import sce

from .. import sampling
from ..drivers import HMC_DRIVER, execute as run_driver
from ..api import build_spec, simulate
from ..engine import sampler
from ..engine.lattice import CompactLattice
from ..engine.runner import (CorruptFileError, load_arrays, progress_bar, read_checked, remove_checkpoint,
                             save_arrays, write_checked)
from ..io import flat_record
from ..spec import SampleSpec

#: bump when the report's cached result format or a run's meaning changes
CACHE_VERSION = 1


@dataclass(frozen=True)
class Run:
    kind: str          # "langevin" | "hmc"
    g: float
    nmax: int
    params: tuple      # sorted (name, value) pairs passed to the runner
    role: str = ""     # what the report uses it for (text)

    @property
    def p(self) -> dict:
        return dict(self.params)


def langevin_run(g, nmax, *, time, burn_in, realizations, seed, max_lag=None, dt=None,
                 fit_window=(0.0, 2.0), role="dynamics", integrator="etd", dealias="exact",
                 equilibrium=None, control=None, batch=1) -> Run:
    """A `validation.simulate` run. equilibrium: None (start from the SCE Gaussian state, then
    burn in), or the sampler that draws one exact equilibrium state per realization
    (``validation.sample``: a dict of its chains' burn_in, seed and mass; one chain per
    realization, its final state; burn_in of the Langevin run must then be 0). control: None, or
    the control variate of one class (a dict of its class K and the companion's rate;
    `validation.engine.control`)."""
    p = dict(time=float(time), burn_in=float(burn_in), realizations=int(realizations),
             seed=int(seed), integrator=integrator, dealias=dealias, batch=int(batch),
             fit_window=tuple(float(x) for x in fit_window),
             max_lag=None if max_lag is None else float(max_lag), dt=dt)
    if equilibrium is not None:
        if float(burn_in) != 0.0:
            raise ValueError("a run started from equilibrium states has no burn-in")
        p["equilibrium"] = tuple(sorted(dict(burn_in=int(equilibrium["burn_in"]), seed=int(equilibrium["seed"]),
                                             mass=str(equilibrium["mass"])).items()))
    if control is not None:  # the rate rounded, so that a solver's round-off does not change the run
        p["control"] = tuple(sorted(dict(K=int(control["K"]), rate=float(f"{float(control['rate']):.10g}")).items()))
    return Run("langevin", float(g), int(nmax), tuple(sorted(p.items())), role)


def hmc_run(g, nmax, *, trajectories, burn_in, realizations, seed, eps=0.2, nleap=8,
            role="statics") -> Run:
    p = dict(trajectories=int(trajectories), burn_in=int(burn_in), realizations=int(realizations),
             seed=int(seed), eps=float(eps), nleap=int(nleap), dealias="exact")
    return Run("hmc", float(g), int(nmax), tuple(sorted(p.items())), role)


def sample_run(g, nmax, *, trajectories, burn_in, chains, seed, mass="scsa", role="statics") -> Run:
    p = dict(trajectories=int(trajectories), burn_in=int(burn_in), chains=int(chains), seed=int(seed),
             mass=str(mass), dealias="exact")
    return Run("sample", float(g), int(nmax), tuple(sorted(p.items())), role)


def _langevin_identity(s) -> dict:
    """The parameters of a SimulationSpec that define a Langevin run's numbers, under the names
    the cache keys were made with (fixed: renaming one would orphan every cached run)."""
    return dict(g=s.g, nmax=s.nmax, dt=s.dt, steps=s.steps, burn_in_steps=s.burn_in_steps,
                total_steps=s.total_steps, realizations=s.realizations, seed=s.seed,
                integrator=s.integrator, dealias=s.dealias, linear=s.linear, operator=s.operator,
                batch=s.batch, sample_every=s.sample_every, levels=s.levels, p=s.p,
                gamma_max=s.gamma_explicit)


def resolved(run: Run) -> dict:
    """The fully resolved parameters that define the run's numbers (hashed into its key)."""
    p = run.p
    if run.kind == "langevin":
        spec = _langevin_identity(build_spec(
            run.g, run.nmax, dt=p["dt"], time=p["time"], realizations=p["realizations"], seed=p["seed"],
            integrator=p["integrator"], dealias=p["dealias"], batch=p["batch"], burn_in=p["burn_in"],
            max_lag=p["max_lag"]))
        spec["fit_window"] = list(p["fit_window"])
        if p.get("equilibrium") is not None:  # absent from the keys of runs that burn in
            spec["equilibrium"] = dict(p["equilibrium"])
        if p.get("control") is not None:  # absent from the keys of runs without one
            spec["control"] = dict(p["control"])
    elif run.kind in ("hmc", "sample"):
        spec = dict(g=run.g, nmax=run.nmax, **p)
    else:
        raise ValueError(f"unknown run kind {run.kind!r}")
    # derived floats (e.g. the SCE rate bound behind the default dt) enter the key rounded, so that
    # a round-off change in a solver does not orphan the cache
    spec = {k: (float(f"{v:.10g}") if isinstance(v, float) else v) for k, v in spec.items()}
    spec["kind"] = run.kind
    spec["version"] = sce.__version__
    spec["cache_version"] = CACHE_VERSION
    return spec


def run_key(run: Run) -> str:
    return hashlib.sha256(json.dumps(resolved(run), sort_keys=True, default=str).encode()).hexdigest()[:16]


def work_units(run: Run) -> float:
    """Cost in realization-steps (HMC: force evaluations), for the one progress bar."""
    s = resolved(run)
    if run.kind == "langevin":
        return float(s["total_steps"] * s["realizations"])
    if run.kind == "sample":  # trajectories (L is tuned, not known before the run)
        return float((s["trajectories"] + s["burn_in"]) * s["chains"])
    # a trajectory costs nleap force evaluations (its last one also returns the energy: validation.engine.sampler)
    return float((s["trajectories"] + s["burn_in"]) * s["nleap"] * s["realizations"])


# ------------------------------------------------------------------------------------------
class ProgressBoard:
    """One progress bar on stderr for all runs, in work units (`work_units`), fed by each run's
    progress callback (`set`) from its driver thread."""

    def __init__(self, runs, keys, enabled=True):
        self.total = {k: work_units(r) for r, k in zip(runs, keys)}
        self.done = {k: 0.0 for k in keys}
        self.lock = threading.Lock()
        # whole work units; the first update (the cached runs) is where the bar starts
        self.bar = progress_bar(round(sum(self.total.values())), "report", enabled)

    def set(self, key, units):
        with self.lock:
            self.done[key] = min(float(units), self.total[key])
            self.bar.update(round(sum(self.done.values())) - self.bar.n)

    def start(self, cached):
        """Count the cached runs as done at once: the bar starts there (its rate is new work's)."""
        with self.lock:
            self.done.update({k: self.total[k] for k in cached})
            self.bar.update(round(sum(self.done.values())))

    def finish(self, key):
        self.set(key, self.total[key])

    def close(self):
        self.bar.close()


# ------------------------------------------------------------------------------------------
def load_result(path: str) -> SimpleNamespace:
    """A cached result (a checked file, ``validation.engine.runner.save_arrays``) as a namespace of
    arrays (0-d arrays become Python scalars); CorruptFileError if it fails its check."""
    return SimpleNamespace(**{k: (v.item() if v.ndim == 0 else v) for k, v in load_arrays(path).items()})


def cached_entry(cache_dir: str, key: str) -> bool:
    """Whether run `key` is in the cache, intact: a truncated or corrupted entry is reported in one
    line on stderr, removed and recomputed, never used."""
    paths = [os.path.join(cache_dir, key + ext) for ext in (".npz", ".json")]
    if not all(os.path.exists(p) for p in paths):
        return False
    try:
        load_arrays(paths[0])
        json.loads(read_checked(paths[1]))
        return True
    except (CorruptFileError, ValueError) as e:
        sys.stderr.write(f"validation.report: cache entry {key} is damaged ({e}); recomputing it\n")
        for p in paths:
            os.remove(p)
        return False


def equilibrium_states(run, executor, checkpoint) -> dict:
    """The initial states of a run started from equilibrium (`langevin_run`): realization r starts
    from the final state of HMC chain r (``validation.sample``, its burn-in tuned, one measured
    trajectory), checkpointed in `checkpoint`."""
    q = dict(run.p["equilibrium"])
    res = sampling.sample(run.g, run.nmax, chains=run.p["realizations"], trajectories=1, burn_in=q["burn_in"],
                 seed=q["seed"], mass=q["mass"], executor=executor, checkpoint=checkpoint)
    return dict(states=res.states, g=res.g, nmax=res.nmax, dealias=res.dealias, seed=res.seed)


def _drive_langevin(run, key, cache_dir, executor, board):
    p = run.p
    ck = os.path.join(cache_dir, key + ".ckpt")
    initial = None
    if p.get("equilibrium") is not None:
        initial = equilibrium_states(run, executor, os.path.join(cache_dir, key + ".states.ckpt"))
    ctl = dict(p.get("control") or ())
    res = simulate(run.g, run.nmax, dt=p["dt"], time=p["time"], realizations=p["realizations"],
                   seed=p["seed"], integrator=p["integrator"], dealias=p["dealias"],
                   batch=p["batch"], burn_in=p["burn_in"], max_lag=p["max_lag"],
                   fit_window=p["fit_window"], executor=executor, checkpoint=ck, initial=initial,
                   progress=lambda units: board.set(key, units), control_class=ctl.get("K", 0),
                   control_rate=ctl.get("rate"))
    save_arrays(os.path.join(cache_dir, key + ".npz"), flat_record(res))
    remove_checkpoint(ck)
    if initial is not None:
        remove_checkpoint(os.path.join(cache_dir, key + ".states.ckpt"))
    board.finish(key)
    return dict(wall_seconds=res.wall_seconds, elapsed_seconds=res.elapsed_seconds,
                dt=res.dt, steps=res.steps, burn_in_steps=res.burn_in_steps)


def _drive_hmc(run, key, cache_dir, executor, board, segment=sampler.SEGMENT, stop_after=None):
    """Drive the R chains of an HMC run to the end (checkpointing each segment) and save the
    result; ``stop_after`` (testing aid) stops, as if interrupted, after that many segments."""
    spec = resolved(run)
    per_traj = spec["nleap"]
    t0 = time.perf_counter()
    states = run_driver(HMC_DRIVER, spec, executor=executor, checkpoint=os.path.join(cache_dir, key + ".ckpt"),
                     progress=lambda done: board.set(key, done * per_traj), segment=segment,
                     stop_after_segments=stop_after)
    out = None if states is None else sampler.summarize_chains(spec, states)
    if out is None:
        return None
    out["elapsed_seconds"] = time.perf_counter() - t0
    save_arrays(os.path.join(cache_dir, key + ".npz"), out)
    remove_checkpoint(os.path.join(cache_dir, key + ".ckpt"))
    board.finish(key)
    return dict(wall_seconds=out["wall_seconds"], elapsed_seconds=out["elapsed_seconds"])


def _drive_sample(run, key, cache_dir, executor, board):
    """The chains of ``validation.sample(g, nmax, chains=..., trajectories=..., burn_in=..., seed=...,
    mass=...)`` (same spec, same numbers), checkpointed per segment; the saved result holds its
    shell statics, τ_int, acceptance and ε, and ``chain_shell_variance`` (R, n_max)."""
    p = run.p
    R, total = p["chains"], p["burn_in"] + p["trajectories"]
    spec = SampleSpec(g=run.g, nmax=run.nmax, dealias=p["dealias"], linear=False, mass=p["mass"], seed=p["seed"],
                      realizations=R, eps=None, nleap=None, burn_in=p["burn_in"], tune=True, backend="numpy")
    ck = os.path.join(cache_dir, key + ".ckpt")
    t0 = time.perf_counter()
    states = run_driver(HMC_DRIVER, spec, executor=executor, checkpoint=ck, total=total, segment=sampling.SEGMENT,
                     progress=lambda done: board.set(key, done))
    res = HMC_DRIVER.reduce(spec, states, time.perf_counter() - t0)
    out = dict(shell_labels=res.shell.labels, shell_gamma_static=res.shell.gamma_static,
               shell_gamma_static_err=res.shell.gamma_static_err, tau_int=res.tau_int,
               tau_int_err=res.tau_int_err, acceptance=res.acceptance, eps=res.eps, nleap=res.nleap,
               chain_shell_variance=sampler.chain_variances(states) @ CompactLattice(run.nmax).shell_matrix.T,
               wall_seconds=sum(s["seconds"] for s in states), elapsed_seconds=res.wall_seconds)
    save_arrays(os.path.join(cache_dir, key + ".npz"), out)
    remove_checkpoint(ck)
    board.finish(key)
    return dict(wall_seconds=out["wall_seconds"], elapsed_seconds=out["elapsed_seconds"])


def execute(runs, cache_dir, executor: Executor, *, parallel=True, progress=True):
    """Run (or load) every run; returns {key: (result namespace, meta dict)} in plan order.

    parallel: drive all runs concurrently (threads submitting to the shared executor); False
    drives them one after the other (the right thing for an in-process executor).
    """
    os.makedirs(cache_dir, exist_ok=True)
    # start the executor's workers now, from this thread alone: a process pool forks them, and a
    # fork while the driver threads run can copy a lock one of them holds into a worker
    executor.submit(int).result()
    keys = [run_key(r) for r in runs]
    cached = [k for k in keys if cached_entry(cache_dir, k)]
    todo = []
    for r, k in zip(runs, keys):
        if k not in cached and k not in [t[1] for t in todo]:
            todo.append((r, k))
    board = ProgressBoard(runs, keys, enabled=progress and bool(todo))  # no bar when nothing runs
    board.start(cached)

    def drive(rk):
        r, k = rk
        fn = {"langevin": _drive_langevin, "hmc": _drive_hmc, "sample": _drive_sample}[r.kind]
        meta = fn(r, k, cache_dir, executor, board)
        meta.update(kind=r.kind, g=r.g, nmax=r.nmax, role=r.role, key=k, params=r.p,
                    resolved=resolved(r), version=sce.__version__,
                    finished_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        write_checked(os.path.join(cache_dir, k + ".json"), json.dumps(meta, indent=1, default=str).encode())
        return k

    try:
        if parallel and len(todo) > 1:
            with ThreadPoolExecutor(len(todo)) as tp:
                for f in [tp.submit(drive, t) for t in todo]:
                    f.result()
        else:
            for t in todo:
                drive(t)
    finally:
        board.close()
    out = {}
    for k in keys:
        meta = json.loads(read_checked(os.path.join(cache_dir, k + ".json")))
        out[k] = (load_result(os.path.join(cache_dir, k + ".npz")), meta)
    return out
