"""Ensembles: R realizations batched in chunks, run through any concurrent.futures Executor.

Determinism: realization r draws all its randomness (initial field, then noise in blocks
of `NOISE_BLOCK` steps) from its own Generator seeded by SeedSequence(seed).spawn(R)[r];
realizations are grouped in chunks of fixed size `batch` (a function of R only, never of
the number of workers), each chunk is stepped as one batched array, and the results are
concatenated in realization order. So the numbers are bit-identical for any number of
workers or any Executor (ProcessPoolExecutor by default; dask.distributed's
``Client.get_executor()`` works too).

Work is submitted in segments (a chunk advanced by `segment` steps); the main process
updates the progress bar on stderr after each, and with a checkpoint directory writes
each chunk's full state (fields, generator states, correlator buffers, accumulators)
atomically. Restarting with the same arguments resumes from the last checkpoint and ends
with exactly the numbers of an uninterrupted run (segment boundaries are multiples of
NOISE_BLOCK, so noise is drawn identically).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor

import numpy as np

from .integrators import INTEGRATORS, BlowUpError
from .lattice import Lattice
from .measure import MultiTau
from .model import FvKModel, grid_size
from .noise import gaussian_field, unit_noise_batch
from . import sce_lattice

NOISE_BLOCK = 64
BLOWUP_FACTOR = 1e4  # |xi_n|^2 > 1e4 x the expected variance cannot happen by chance


class InlineExecutor(Executor):
    """Runs tasks in the calling process (workers=1): same code path, no pickling."""

    def submit(self, fn, *args, **kwargs):
        f = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 -- handed to the caller via the future
            f.set_exception(e)
        return f


class Progress:
    """A tiny progress bar on stderr (no tqdm)."""

    def __init__(self, total: int, enabled: bool, label: str = "simulate"):
        self.total, self.enabled, self.label = max(int(total), 1), enabled, label
        self.t0 = time.monotonic()
        self.done = 0

    def update(self, done: int):
        self.done = done
        if not self.enabled:
            return
        f = min(done / self.total, 1.0)
        el = time.monotonic() - self.t0
        eta = el * (1 - f) / f if f > 0 else float("nan")
        bar = "#" * int(30 * f) + "-" * (30 - int(30 * f))
        sys.stderr.write(f"\r{self.label} [{bar}] {100 * f:5.1f}% {el:7.1f}s eta {eta:7.1f}s")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


# --------------------------------------------------------------------------------------
# the per-process model cache and one segment of one chunk
_CACHE: dict = {}
_LOCK = threading.Lock()


def _setup(spec: dict):
    """Lattice, model, stepper and initial variance for spec, cached per (thread, spec):
    the model holds scratch buffers, so threads never share one."""
    key = (threading.get_ident(), json.dumps(spec, sort_keys=True))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    with _LOCK:
        while len(_CACHE) >= 8:
            _CACHE.pop(next(iter(_CACHE)))
    if True:  # build outside the lock
        lat = Lattice(spec["nmax"])
        model = FvKModel(spec["g"], lat, spec["dealias"], spec["fft_workers"], spec["linear"])
        cls = INTEGRATORS[spec["integrator"]]
        if spec["integrator"] == "etd":
            op = None
            if spec["operator"] == "sce" and not spec["linear"]:
                op = sce_lattice.gamma_compact(spec["g"], spec["nmax"])
            stepper = cls(model, spec["dt"], op)
        else:
            stepper = cls(model, spec["dt"])
        v0 = np.asarray(spec_initial_variance(spec, lat))
        hit = (lat, model, stepper, v0)
        with _LOCK:
            _CACHE[key] = hit
    return hit


def spec_initial_variance(spec, lat):
    """Initial variance: 1/(2 g|n|^4) (linear: the exact stationary state) or 1/(2 Gamma_SCE)."""
    if spec["linear"]:
        r = spec["g"] * lat.n4
    else:
        r = sce_lattice.gamma_compact(spec["g"], spec["nmax"])
    with np.errstate(divide="ignore"):
        v = np.where(r > 0, 1.0 / (2.0 * np.where(r > 0, r, 1.0)), 0.0)
    return v


def init_chunk(spec: dict, first: int, count: int) -> dict:
    """Initial state of realizations first..first+count-1."""
    lat, model, stepper, v0 = _setup(spec)
    seqs = np.random.SeedSequence(spec["seed"]).spawn(spec["realizations"])[first:first + count]
    xi, rng_states = [], []
    for sq in seqs:
        init_seq, noise_seq = sq.spawn(2)
        xi.append(gaussian_field(np.random.default_rng(init_seq), lat, v0))
        rng_states.append(np.random.default_rng(noise_seq).bit_generator.state)
    xi = np.stack(xi)
    nm = xi.shape[1] * xi.shape[2]
    mt = MultiTau(spec["levels"], spec["p"], (count, nm))
    return dict(first=first, count=count, step=0, xi=xi, rng_states=rng_states,
                var_sum=np.zeros((count, nm)), nsamp=0, corr=mt.state(), step_seconds=0.0)


def run_segment(spec: dict, state: dict, nsteps: int) -> dict:
    """Advance one chunk by nsteps (a multiple of NOISE_BLOCK unless it is the last segment)."""
    lat, model, stepper, v0 = _setup(spec)
    rngs = []
    for s in state["rng_states"]:
        r = np.random.default_rng()
        r.bit_generator.state = s
        rngs.append(r)
    xi = state["xi"].copy()
    B = xi.shape[0]
    nm = xi.shape[1] * xi.shape[2]
    mt = MultiTau(spec["levels"], spec["p"], (B, nm), {k: v.copy() for k, v in state["corr"].items()})
    var_sum = state["var_sum"].copy()
    nsamp = int(state["nsamp"])
    step = int(state["step"])
    bound = BLOWUP_FACTOR * np.where(v0 > 0, v0, np.inf)
    bound[0, 0] = np.inf
    t0 = time.perf_counter()
    end = step + nsteps
    with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is reported below, not warned
        acc = [var_sum, nsamp]
        _loop(spec, lat, stepper, rngs, xi, mt, acc, step, end, bound)
    var_sum, nsamp = acc
    step = end
    secs = state["step_seconds"] + (time.perf_counter() - t0)
    return dict(first=state["first"], count=B, step=step, xi=xi,
                rng_states=[r.bit_generator.state for r in rngs], var_sum=var_sum, nsamp=nsamp,
                corr=mt.state(), step_seconds=secs)


def _loop(spec, lat, stepper, rngs, xi, mt, acc, step, end, bound):
    B = xi.shape[0]
    nm = xi.shape[1] * xi.shape[2]
    burn, every = spec["burn_in_steps"], spec["sample_every"]
    var_sum = acc[0]
    while step < end:
        nb = min(NOISE_BLOCK, end - step)
        w = unit_noise_batch(rngs, lat, NOISE_BLOCK)  # always a full block: resumable
        for k in range(nb):
            stepper.step(xi, w[k])
            step += 1
            if step > burn and (step - burn) % every == 0:
                flat = xi.reshape(B, nm)
                a2 = flat.real**2 + flat.imag**2
                a2[:, 0] = 0.0
                var_sum += a2
                acc[1] += 1
                mt.add(flat)
        bad = (not np.isfinite(xi).all()) or bool(np.any(np.abs(xi) ** 2 > bound))
        if bad:
            gmax = spec["gamma_max"]
            raise BlowUpError(
                f"integration blew up at step {step} (t = {step * spec['dt']:.4g}) with "
                f"{spec['integrator']} dt = {spec['dt']:.4g}; a safe dt is {stepper.safe_dt(gmax):.4g}")


def finalize_chunk(spec: dict, state: dict) -> dict:
    """Per-realization time averages and normalised class/shell correlations of a chunk."""
    lat, *_ = _setup(spec)
    B = state["count"]
    mt = MultiTau(spec["levels"], spec["p"], (B, state["var_sum"].shape[1]), state["corr"])
    cnt = mt.flat(mt.cnt)  # (nlags,)
    ok = cnt > 0
    acc = mt.flat(mt.acc)[ok] / cnt[ok][:, None, None]  # (nlags, B, nm)
    c0 = acc[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        cn = np.where(c0 > 0, acc / np.where(c0 > 0, c0, 1.0), 0.0)  # each mode by its own variance
    cn = np.moveaxis(cn, 1, 0)  # (B, nlags, nm)
    var = state["var_sum"] / max(state["nsamp"], 1)
    return dict(var=var, C_class=cn @ lat.class_matrix.T, C_shell=cn @ lat.shell_matrix.T,
                C_mode_sum=cn.sum(0), lag_samples=mt.lags()[ok], step=state["step"],
                step_seconds=state["step_seconds"])


# --------------------------------------------------------------------------------------
def _spec_hash(spec: dict) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def _save_chunk(path: str, spec: dict, state: dict):
    arrays = dict(xi=state["xi"], var_sum=state["var_sum"])
    arrays.update({f"corr_{k}": v for k, v in state["corr"].items()})
    meta = dict(spec_hash=_spec_hash(spec), first=state["first"], count=state["count"],
                step=state["step"], nsamp=state["nsamp"], step_seconds=state["step_seconds"],
                rng_states=state["rng_states"])
    tmp = path + ".tmp.npz"
    np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)


def _load_chunk(path: str, spec: dict) -> dict | None:
    if not os.path.exists(path):
        return None
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        if meta["spec_hash"] != _spec_hash(spec):
            raise ValueError(f"checkpoint {path} was written with different parameters; remove it")
        corr = {k[5:]: z[k] for k in z.files if k.startswith("corr_")}
        return dict(first=meta["first"], count=meta["count"], step=meta["step"], xi=z["xi"],
                    rng_states=meta["rng_states"], var_sum=z["var_sum"], nsamp=meta["nsamp"],
                    corr=corr, step_seconds=meta["step_seconds"])


def run_ensemble(spec: dict, executor: Executor | None = None, workers: int = 1,
                 checkpoint: str | None = None, progress: bool = False,
                 segment: int | None = None, stop_after_segments: int | None = None) -> list:
    """Run all chunks to spec['total_steps']; returns the finalized chunks in order.

    stop_after_segments (testing aid): stop (as if interrupted) after that many segments
    completed in total, leaving the checkpoint behind; returns None.
    """
    R, batch, total = spec["realizations"], spec["batch"], spec["total_steps"]
    if segment is None:
        # about 1.5e8 grid points x steps per segment (a few seconds), a multiple of the block
        M = grid_size(spec["nmax"], spec["dealias"])
        segment = max(1, int(1.5e8 / (batch * M * M) // NOISE_BLOCK)) * NOISE_BLOCK
    elif segment % NOISE_BLOCK:
        raise ValueError(f"segment must be a multiple of {NOISE_BLOCK}")
    firsts = list(range(0, R, batch))
    own = executor is None and workers > 1
    ex = executor or (ProcessPoolExecutor(workers) if workers > 1 else InlineExecutor())
    if checkpoint:
        os.makedirs(checkpoint, exist_ok=True)
    paths = [os.path.join(checkpoint, f"chunk{i:04d}.npz") if checkpoint else None
             for i in range(len(firsts))]
    try:
        states = []
        for i, f in enumerate(firsts):
            st = _load_chunk(paths[i], spec) if checkpoint else None
            states.append(st if st is not None else ex.submit(init_chunk, spec, f, min(batch, R - f)))
        states = [s.result() if isinstance(s, Future) else s for s in states]
        bar = Progress(total * R, progress)
        done_steps = [s["step"] * s["count"] for s in states]
        bar.update(sum(done_steps))
        pending = {}
        nseg = 0
        for i, s in enumerate(states):
            if s["step"] < total:
                pending[ex.submit(run_segment, spec, s, min(segment, total - s["step"]))] = i
        while pending:
            # collect in submission order for determinism of checkpoints (results are per chunk)
            fut = next(iter(pending))
            i = pending.pop(fut)
            s = fut.result()
            states[i] = s
            if checkpoint:
                _save_chunk(paths[i], spec, s)
            done_steps[i] = s["step"] * s["count"]
            bar.update(sum(done_steps))
            nseg += 1
            if stop_after_segments is not None and nseg >= stop_after_segments:
                for f in pending:
                    f.cancel()
                bar.close()
                return None
            if s["step"] < total:
                pending[ex.submit(run_segment, spec, s, min(segment, total - s["step"]))] = i
        bar.close()
        finals = list(ex.map(finalize_chunk, [spec] * len(states), states))
    finally:
        if own:
            ex.shutdown(cancel_futures=True)
    return finals
