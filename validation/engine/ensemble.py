"""Ensembles: R realizations batched in chunks, advanced in segments by `validation.engine.runner`.

Determinism: realization r draws all its randomness (initial field, then noise in blocks
of `NOISE_BLOCK` steps) from its own Generator seeded by SeedSequence(seed).spawn(R)[r] (when
it starts from given states, `validation.initial`: SeedSequence((seed, the states' seed)), so that
its noise is independent of the sampler's streams, which were seeded by the states' seed);
realizations are grouped in chunks of fixed size `batch` (a function of R only, never of
the number of workers), each chunk is stepped as one batched array, and the results are
concatenated in realization order. So the numbers are bit-identical for any number of
workers or any Executor (ProcessPoolExecutor by default; dask.distributed's
``Client.get_executor()`` works too).

Segments (a chunk advanced by `segment` steps) are multiples of NOISE_BLOCK, so a run resumed
from the runner's checkpoints draws its noise identically and ends with exactly the numbers of
an uninterrupted run.

Backends (`validation.engine.backend`, ``spec.backend``, default numpy): within a segment the
chunk's field, its correlator (`MultiTau`) and the blow-up check live on the backend's device;
the noise of realization r comes from its stream (numpy: PCG64 on the host; every other backend:
the counter-based Philox4x32-10 on the device, `validation.engine.noise`, keyed by the same
SeedSequence child), one block of NOISE_BLOCK steps at a time. A segment's result (field,
generator states, correlator) is numpy on the host, so checkpoints and results are numpy
whatever the backend. The initial Gaussian field is drawn on the host with PCG64 on every
backend.

What a run measures is a list of trackers (`validation.engine.trackers`: the correlator, the
control variate), each owning its part of the chunk's state. A segment is the loop of named
phases: draw a block of noise (`draw_noise`; each tracker takes what it needs of it), then per
step the step itself and `track` (every tracker's update), then `check_blowup`.

`spec` is a `validation.SimulationSpec` (any object with its attributes, hashable).
"""
from __future__ import annotations

import functools
import os
import threading
import time

import numpy as np

from .backend import resolve
from .integrators import INTEGRATORS, BlowUpError
from .lattice import CompactLattice, gamma_sce
from . import trackers as TR
from .model import FvKModel, grid_size
from .noise import gaussian_field, generator_from_state, generator_state, noise_stream, substep_weights, unit_noise_levels

NOISE_BLOCK = 64
BLOWUP_FACTOR = 1e4  # |xi_n|^2 > 1e4 x the expected variance cannot happen by chance
#: grid points x steps per segment (a few seconds of work)
SEGMENT_WORK = 1.5e8


# --------------------------------------------------------------------------------------
# the per-process model cache and one segment of one chunk
_CACHE: dict = {}
_LOCK = threading.Lock()


def _setup(spec):
    """Lattice, model, stepper and initial variance for spec, cached per (thread, spec):
    the model holds scratch buffers, so threads never share one."""
    key = (threading.get_ident(), spec)
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    with _LOCK:
        while len(_CACHE) >= 8:
            _CACHE.pop(next(iter(_CACHE)))
    # built outside the lock
    lat = CompactLattice(spec.nmax)
    model = FvKModel(spec.g, lat, spec.dealias, spec.fft_workers, spec.linear)
    stepper = INTEGRATORS[spec.integrator](model, spec.dt, linear_operator(spec))
    v0 = np.asarray(spec_initial_variance(spec, lat))
    hit = (lat, model, stepper, v0)
    with _LOCK:
        _CACHE[key] = hit
    return hit


def spec_backend(spec):
    """The `Backend` of spec (numpy unless spec.backend names another)."""
    return resolve(getattr(spec, "backend", "numpy"))


def linear_operator(spec):
    """The rates the step integrates exactly: the SCE Γ_n (operator 'sce') or None (g|n|^4)."""
    if spec.operator == "sce" and not spec.linear:
        return gamma_sce(spec.g, spec.nmax)
    return None


def spec_initial_variance(spec, lat):
    """Initial variance: 1/(2 g|n|^4) (linear: the exact stationary state) or 1/(2 Gamma_SCE)."""
    if spec.linear:
        r = spec.g * lat.n4
    else:
        r = gamma_sce(spec.g, spec.nmax)
    with np.errstate(divide="ignore"):
        v = np.where(r > 0, 1.0 / (2.0 * np.where(r > 0, r, 1.0)), 0.0)
    return v


def init_chunk(spec, first: int, count: int, initial=None, state_first: int | None = None) -> dict:
    """Initial state of realizations first..first+count-1: a Gaussian field (variance
    `spec_initial_variance`) or, with `initial` (`validation.initial.InitialStates`), its states
    states[state_first:state_first+count] (state_first defaults to first)."""
    lat, model, stepper, v0 = _setup(spec)
    # realization r's seed is SeedSequence(entropy).spawn(R)[r], whatever R is; with initial states
    # the noise is independent of the sampler's streams, which used SeedSequence(initial.seed)
    entropy = spec.seed if initial is None else (spec.seed, initial.seed)
    xi, rng_states = [], []
    for r in range(first, first + count):
        sq = np.random.SeedSequence(entropy, spawn_key=(r,))
        init_seq, noise_seq = sq.spawn(2)
        if initial is None:
            xi.append(gaussian_field(np.random.default_rng(init_seq), lat, v0))
        rng_states.append(generator_state(noise_stream(noise_seq, getattr(spec, "backend", "numpy"))))
    s0 = first if state_first is None else state_first
    xi = np.stack(xi) if initial is None else initial.states[s0:s0 + count].copy()
    out = dict(first=first, count=count, step=0, xi=xi, rng_states=rng_states, step_seconds=0.0)
    chunk = TR.Chunk(lat, stepper, count)
    for t in TR.active(spec):
        out.update(t.init(spec, chunk, xi))
    return out


def run_segment(spec, state: dict, nsteps: int) -> dict:
    """Advance one chunk by nsteps (a multiple of NOISE_BLOCK unless it is the last segment)."""
    lat, model, stepper, v0 = _setup(spec)
    backend = spec_backend(spec)
    rngs = [generator_from_state(s) for s in state["rng_states"]]
    xi = backend.asarray(state["xi"].copy())
    B = xi.shape[0]
    chunk = TR.Chunk(lat, stepper, B, backend)
    live = [(t, t.resume(spec, chunk, state, xi)) for t in TR.active(spec)]
    step = int(state["step"])
    bound = BLOWUP_FACTOR * np.where(v0 > 0, v0, np.inf)
    bound[0, 0] = np.inf
    t0 = time.perf_counter()
    end = step + nsteps
    weights = noise_weights(spec, stepper, backend)
    with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, not warned
        _loop(spec, lat, stepper, rngs, xi, live, step, end, backend.asarray(bound), backend, weights)
    backend.synchronize()
    secs = state["step_seconds"] + (time.perf_counter() - t0)
    out = dict(first=state["first"], count=B, step=end, xi=backend.to_host(xi),
               rng_states=[generator_state(r) for r in rngs], step_seconds=secs)
    for t, lv in live:
        out.update(t.suspend(lv, state))
    return out


def noise_weights(spec, stepper, backend):
    """The `substep_weights` of a run on a coupled time-step level (spec.noise_substeps = k > 1:
    each step's unit noise combined from k increments of the finer level's stream, `validation.multilevel`)
    as an array of the backend; None for an ordinary run."""
    k = int(getattr(spec, "noise_substeps", 1))
    if k == 1:
        return None
    return backend.asarray(substep_weights(stepper.noise_rate, spec.dt, k).astype(complex))


def _loop(spec, lat, stepper, rngs, xi, live, step, end, bound, backend, weights=None):
    """The segment's steps as phases: draw noise -> (step -> track) per step -> check, per block."""
    while step < end:
        nb = min(NOISE_BLOCK, end - step)
        w, hooks = draw_noise(rngs, lat, weights, backend, live)
        for k in range(nb):
            stepper.step(xi, w[k, ...])
            step += 1
            track(hooks, xi, step, k)
        check_blowup(spec, stepper, xi, bound, step, backend)


def draw_noise(rngs, lat, weights, backend, live):
    """One full block of unit noise (full blocks whatever is left of the segment: a resumed run
    draws the same numbers) and the trackers' updates, each with what it took of the block
    (`validation.engine.trackers`: ``draw``, before the steps scale the block in place)."""
    w = unit_noise_levels(rngs, lat, NOISE_BLOCK, weights, None if backend.name == "numpy" else backend)
    return w, [(functools.partial(t.update, lv), t.draw(lv, w)) for t, lv in live]


def track(hooks, xi, step, k):
    """Every tracker's update after step `step` (the k-th of its noise block)."""
    for update, inc in hooks:
        update(xi, step, None if inc is None else inc[k, ...])


def check_blowup(spec, stepper, xi, bound, step, backend):
    """BlowUpError if xi is not finite or any |xi_n|^2 exceeds its bound (BLOWUP_FACTOR x its
    expected variance), with the step, the time and a safe dt."""
    xp = backend.xp
    bad = (not bool(xp.all(xp.isfinite(xi)))) or bool(xp.any(xp.abs(xi) ** 2 > bound))
    if bad:
        raise BlowUpError(
            f"integration blew up at step {step} (t = {step * spec.dt:.4g}) with "
            f"{spec.integrator} dt = {spec.dt:.4g}; a safe dt is {stepper.safe_dt(spec.gamma_explicit):.4g}")


def finalize_chunk(spec, state: dict) -> dict:
    """Every active tracker's per-realization arrays of a finished chunk (`validation.engine.trackers`),
    with its step count and stepping time."""
    lat, _, stepper, _ = _setup(spec)
    chunk = TR.Chunk(lat, stepper, state["count"])
    out = {}
    for t in TR.active(spec):
        out.update(t.finalize(spec, chunk, state))
    return dict(out, step=state["step"], step_seconds=state["step_seconds"])


def init_task(spec, i: int, initial=None, offset: int = 0) -> dict:
    """Initial state of chunk i (realizations offset + i batch .. offset + i batch + batch - 1;
    with `initial`, the run's own states from i batch on, whatever the offset)."""
    first = i * spec.batch
    return init_chunk(spec, offset + first, min(spec.batch, spec.realizations - first), initial, first)


def check_initial_marker(checkpoint: str, initial):
    """A checkpoint directory records what its runs started from (a states digest, or 'gaussian');
    resuming from different initial states is an error."""
    os.makedirs(checkpoint, exist_ok=True)
    path = os.path.join(checkpoint, "initial.txt")
    want = "gaussian" if initial is None else initial.digest
    if os.path.exists(path):
        with open(path) as f:
            have = f.read().strip()
    else:  # a directory with task checkpoints but no marker started from the Gaussian field
        have = "gaussian" if any(n.startswith("task") for n in os.listdir(checkpoint)) else want
    if have != want:
        raise ValueError(f"checkpoint {checkpoint} was started from different initial states; remove it")
    with open(path, "w") as f:
        f.write(want + "\n")


def default_segment(spec) -> int:
    """Steps per segment: about SEGMENT_WORK grid points x steps, a multiple of NOISE_BLOCK."""
    M = grid_size(spec.nmax, spec.dealias)
    return max(1, int(SEGMENT_WORK / (spec.batch * M * M) // NOISE_BLOCK)) * NOISE_BLOCK
