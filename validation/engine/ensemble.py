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

`spec` is a `validation.SimulationSpec` (any object with its attributes, hashable).
"""
from __future__ import annotations

import functools
import os
import threading
import time
from concurrent.futures import Executor, ProcessPoolExecutor

import numpy as np

from .backend import resolve
from .integrators import INTEGRATORS, BlowUpError
from .lattice import CompactLattice, gamma_sce
from . import control as CV
from .measure import MultiTau
from .model import FvKModel, grid_size
from .noise import gaussian_field, generator_from_state, generator_state, noise_stream, unit_noise_batch
from .runner import InlineExecutor, progress_bar, run_tasks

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


def control_setup(spec):
    """(entries, weights, a, s, v) of the control variate of spec's class spec.control_class
    (`validation.engine.control`): flat compact-layout indices and class weights of its entries,
    the companion's factor a = e^{-Γ_c dt}, the integrator's noise amplitude s and the companion's
    stationary variance v on those entries; None when the run has none."""
    if not getattr(spec, "control_class", 0):
        return None
    lat, _, stepper, _ = _setup(spec)
    idx, wts = CV.class_entries(lat, spec.control_class)
    amp = np.asarray(stepper.noise_amplitude, float).ravel()[idx]
    a, v = CV.companion_constants(spec.control_rate, amp, spec.dt)
    return idx, wts, a, amp, v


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
    mt = MultiTau(spec.levels, spec.p, (count, xi.shape[1] * xi.shape[2]))
    out = dict(first=first, count=count, step=0, xi=xi, rng_states=rng_states, corr=mt.state(),
               step_seconds=0.0)
    ctl = control_setup(spec)
    if ctl is not None:  # the companion starts at the field's values; the series at step burn-in
        y0 = xi.reshape(count, -1)[:, ctl[0]].copy()
        first_sample = y0[:, None, :] if spec.burn_in_steps == 0 else np.empty((count, 0, y0.shape[1]), complex)
        out.update(ctl_y=y0.copy(), ctl_y0=y0, ctl_h=first_sample.copy(), ctl_ys=first_sample.copy())
    return out


def run_segment(spec, state: dict, nsteps: int) -> dict:
    """Advance one chunk by nsteps (a multiple of NOISE_BLOCK unless it is the last segment)."""
    lat, model, stepper, v0 = _setup(spec)
    backend = spec_backend(spec)
    rngs = [generator_from_state(s) for s in state["rng_states"]]
    xi = backend.asarray(state["xi"].copy())
    B = xi.shape[0]
    mt = MultiTau(spec.levels, spec.p, (B, xi.shape[1] * xi.shape[2]),
                  {k: v.copy() for k, v in state["corr"].items()}, backend=backend)
    step = int(state["step"])
    bound = BLOWUP_FACTOR * np.where(v0 > 0, v0, np.inf)
    bound[0, 0] = np.inf
    t0 = time.perf_counter()
    end = step + nsteps
    ctl = _Companion(spec, state, backend) if "ctl_y" in state else None
    with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, not warned
        _loop(spec, lat, stepper, rngs, xi, mt, step, end, backend.asarray(bound), backend, ctl)
    backend.synchronize()
    secs = state["step_seconds"] + (time.perf_counter() - t0)
    out = dict(first=state["first"], count=B, step=end, xi=backend.to_host(xi),
               rng_states=[generator_state(r) for r in rngs], corr=mt.state(), step_seconds=secs)
    if ctl is not None:
        out.update(ctl.state(state))
    return out


class _Companion:
    """The control variate's companion y within one segment (`validation.engine.control`): advanced
    with the noise increments of its class's entries, both series recorded every control_every steps
    after the burn-in."""

    def __init__(self, spec, state, backend):
        idx, _, self.a, amp, _ = control_setup(spec)
        self.xp, self.backend, self.every, self.burn = backend.xp, backend, spec.control_every, spec.burn_in_steps
        self.idx, self.amp = backend.asarray(idx), backend.asarray(amp.astype(complex))
        self.y = backend.asarray(state["ctl_y"].copy())
        self.hs, self.ys = [], []

    def noise(self, w):
        """The increments s w of the class's entries for a block of unit noise w (block, B, ...):
        (block, B, M); taken once per block, before the steps scale w in place."""
        return self.xp.take(self.xp.reshape(w, (w.shape[0], w.shape[1], -1)), self.idx, axis=2) * self.amp

    def advance(self, inc, xi, step):
        self.y = self.a * self.y + inc
        if step >= self.burn and (step - self.burn) % self.every == 0:
            self.hs.append(self.xp.take(self.xp.reshape(xi, (xi.shape[0], -1)), self.idx, axis=1))
            self.ys.append(self.y)

    def state(self, old) -> dict:
        h, ys = old["ctl_h"], old["ctl_ys"]
        if self.hs:
            to = self.backend.to_host
            h = np.concatenate([h, np.stack([to(x) for x in self.hs], axis=1)], axis=1)
            ys = np.concatenate([ys, np.stack([to(x) for x in self.ys], axis=1)], axis=1)
        return dict(ctl_y=self.backend.to_host(self.y), ctl_y0=old["ctl_y0"], ctl_h=h, ctl_ys=ys)


def _loop(spec, lat, stepper, rngs, xi, mt, step, end, bound, backend, ctl=None):
    B, xp = xi.shape[0], backend.xp
    flat = xp.reshape(xi, (B, -1))  # the sample the correlator sees (numpy: a view of xi)
    on_host = backend.name == "numpy"
    burn, every = spec.burn_in_steps, spec.sample_every
    while step < end:
        nb = min(NOISE_BLOCK, end - step)
        w = unit_noise_batch(rngs, lat, NOISE_BLOCK, None if on_host else backend)  # a full block: resumable
        inc = None if ctl is None else ctl.noise(w)
        for k in range(nb):
            stepper.step(xi, w[k, ...])
            step += 1
            if ctl is not None:
                ctl.advance(inc[k, ...], xi, step)
            if step > burn and (step - burn) % every == 0:
                mt.add(flat if on_host else xp.reshape(xi, (B, -1)))
        bad = (not bool(xp.all(xp.isfinite(xi)))) or bool(xp.any(xp.abs(xi) ** 2 > bound))
        if bad:
            raise BlowUpError(
                f"integration blew up at step {step} (t = {step * spec.dt:.4g}) with "
                f"{spec.integrator} dt = {spec.dt:.4g}; a safe dt is {stepper.safe_dt(spec.gamma_explicit):.4g}")


def finalize_chunk(spec, state: dict) -> dict:
    """Per-realization time averages and normalised class/shell correlations of a chunk.

    The variance <|xi_n|^2> is the correlator's lag-0 mean (the zero mode excluded: 0)."""
    lat, *_ = _setup(spec)
    B = state["count"]
    nm = state["xi"].shape[1] * state["xi"].shape[2]
    mt = MultiTau(spec.levels, spec.p, (B, nm), state["corr"])
    acc, cnt = mt.sums()
    ok = cnt > 0
    acc = acc[ok] / cnt[ok][:, None, None]  # (nlags, B, nm)
    c0 = acc[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        cn = np.where(c0 > 0, acc / np.where(c0 > 0, c0, 1.0), 0.0)  # each mode by its own variance
    cn = np.moveaxis(cn, 1, 0)  # (B, nlags, nm)
    var = c0.copy()
    var[:, 0] = 0.0
    out = dict(var=var, C_class=cn @ lat.class_matrix.T, C_shell=cn @ lat.shell_matrix.T,
               C_mode_sum=cn.sum(0), lag_samples=mt.lags()[ok], step=state["step"],
               step_seconds=state["step_seconds"])
    ctl = control_setup(spec)
    if ctl is not None:
        _, wts, _, _, v = ctl
        out["control"] = CV.finalize(state, wts, spec.control_rate * spec.dt, v, spec.control_every,
                                     spec.burn_in_steps, spec.control_lags)
    return out


def init_task(spec, i: int, initial=None, offset: int = 0) -> dict:
    """Initial state of chunk i (realizations offset + i batch .. offset + i batch + batch - 1;
    with `initial`, the run's own states from i batch on, whatever the offset)."""
    first = i * spec.batch
    return init_chunk(spec, offset + first, min(spec.batch, spec.realizations - first), initial, first)


def _check_initial_marker(checkpoint: str, initial):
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


def run_ensemble(spec, executor: Executor | None = None, workers: int = 1,
                 checkpoint: str | None = None, progress=False,
                 segment: int | None = None, stop_after_segments: int | None = None,
                 initial=None, offset: int = 0) -> list | None:
    """Run all chunks to spec.total_steps; returns the finalized chunks in order.

    initial: `validation.initial.InitialStates` (one state per realization) or None (Gaussian).
    offset: run realizations offset .. offset + spec.realizations - 1 (more independent
    realizations of the same run; with initial states, realization offset + j starts from
    states[j]).

    progress: True for a bar on stderr, or a callable receiving the realization-steps done.
    stop_after_segments (testing aid): see `run_tasks`; returns None.
    """
    R, total = spec.realizations, spec.total_steps
    if segment is None:
        segment = default_segment(spec)
    elif segment % NOISE_BLOCK:
        raise ValueError(f"segment must be a multiple of {NOISE_BLOCK}")
    nchunks = -(-R // spec.batch)
    own = executor is None and workers > 1
    # no more processes than chunks: a fork-started pool starts all of its workers at once
    ex = executor or (ProcessPoolExecutor(min(workers, nchunks)) if workers > 1 else InlineExecutor())
    bar = None if callable(progress) else progress_bar(total * R, "simulate", bool(progress))
    report = progress if callable(progress) else (lambda done: bar.update(done - bar.n))
    if checkpoint:
        _check_initial_marker(checkpoint, initial)
    init = init_task if initial is None and not offset else functools.partial(init_task, initial=initial,
                                                                              offset=int(offset))
    try:
        states = run_tasks(spec, init, run_segment, nchunks, total, segment,
                           executor=ex, checkpoint=checkpoint,
                           on_progress=lambda sts: report(sum(s["step"] * s["count"] for s in sts)),
                           stop_after_segments=stop_after_segments)
        if states is None:
            return None
        finals = list(ex.map(finalize_chunk, [spec] * len(states), states))
    finally:
        if bar is not None:
            bar.close()
        if own:
            ex.shutdown(cancel_futures=True)
    return finals
