"""The one runner of independent tasks in segments: executors, checkpoints, progress.

A run is `ntasks` independent tasks (the Langevin ensemble's chunks of realizations, the HMC
sampler's chains), each advanced from 0 to `total` steps (time steps, trajectories) by pure
functions submitted to any ``concurrent.futures.Executor``:

    init(spec, i) -> state,   advance(spec, state, nsteps) -> state,   state["step"] = steps done.

Every task's next segment is submitted as soon as its previous one is collected, and segments
are collected in submission order, so the checkpoints written and the states returned do not
depend on the executor or on the number of workers. With a checkpoint directory each task's
state is written atomically after each of its segments (``task0000.npz``, ... with the spec's
hash); a rerun with the same spec resumes from them and ends with the numbers of an
uninterrupted run, provided advance(n1) then advance(n2) equals advance(n1 + n2) for segment
boundaries that are multiples of `segment`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
from concurrent.futures import Executor, Future, ProcessPoolExecutor, wait

import numpy as np
from tqdm import tqdm

__all__ = ["InlineExecutor", "make_executor", "run_tasks", "progress_bar"]


class InlineExecutor(Executor):
    """Runs tasks in the calling process (workers=1): same code path, no pickling."""

    def submit(self, fn, *args, **kwargs):
        f = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 -- handed to the caller via the future
            f.set_exception(e)
        return f


class _Bar(tqdm):
    # no monitor thread: a thread running while a process pool forks its workers can leave a
    # lock held in them
    monitor_interval = 0


def progress_bar(total: float, label: str, enabled: bool) -> tqdm:
    """The progress bar on stderr of a run (disabled: no output)."""
    return _Bar(total=total, desc=label, file=sys.stderr, disable=not enabled, leave=False,
                dynamic_ncols=True, mininterval=0.5)


def spec_hash(spec) -> str:
    """A short hash of a spec (a dataclass or a dict of JSON values)."""
    d = dataclasses.asdict(spec) if dataclasses.is_dataclass(spec) else spec
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _save_state(path: str, spec, state: dict):
    """Arrays (and dicts of arrays, e.g. a correlator's buffers) as npz entries, the rest as JSON."""
    arrays, meta = {}, dict(spec_hash=spec_hash(spec))
    for k, v in state.items():
        if isinstance(v, np.ndarray):
            arrays[k] = v
        elif isinstance(v, dict) and all(isinstance(x, (np.ndarray, np.generic)) for x in v.values()):
            arrays.update({f"{k}.{kk}": np.asarray(x) for kk, x in v.items()})
        else:
            meta[k] = v
    tmp = path + ".tmp.npz"
    np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)
    os.replace(tmp, path)


def _load_state(path: str, spec) -> dict:
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        if meta.pop("spec_hash") != spec_hash(spec):
            raise ValueError(f"checkpoint {path} was written with different parameters; remove it")
        state = dict(meta)
        for k in z.files:
            if k == "meta":
                continue
            if "." in k:
                outer, inner = k.split(".", 1)
                state.setdefault(outer, {})[inner] = z[k]
            else:
                state[k] = z[k]
    return state


def run_tasks(spec, init, advance, ntasks: int, total: int, segment: int, *,
              executor: Executor, checkpoint: str | None = None, on_progress=None,
              stop_after_segments: int | None = None) -> list | None:
    """Advance every task to `total` steps; returns the final states in task order.

    on_progress(states) is called after the initial states and after each collected segment
    (states: the current state of every task). stop_after_segments (testing aid): stop, as if
    interrupted, after that many segments in total, leaving the checkpoints behind; returns None.
    """
    if checkpoint:
        os.makedirs(checkpoint, exist_ok=True)
    paths = [os.path.join(checkpoint, f"task{i:04d}.npz") if checkpoint else None for i in range(ntasks)]
    states = [_load_state(p, spec) if p and os.path.exists(p) else executor.submit(init, spec, i)
              for i, p in enumerate(paths)]
    states = [s.result() if isinstance(s, Future) else s for s in states]
    if on_progress:
        on_progress(states)

    def submit(i):
        s = states[i]
        pending[executor.submit(advance, spec, s, min(segment, total - s["step"]))] = i

    pending: dict = {}
    for i, s in enumerate(states):
        if s["step"] < total:
            submit(i)
    nseg = 0
    while pending:
        fut = next(iter(pending))  # submission order: checkpoints do not depend on the executor
        i = pending.pop(fut)
        states[i] = fut.result()
        if checkpoint:
            _save_state(paths[i], spec, states[i])
        if on_progress:
            on_progress(states)
        nseg += 1
        if stop_after_segments is not None and nseg >= stop_after_segments:
            for f in pending:
                f.cancel()
            wait(pending)  # segments already running finish; their progress is simply redone
            return None
        if states[i]["step"] < total:
            submit(i)
    return states


def make_executor(workers: int, scheduler: str | None = None):
    """(executor, closer): a dask.distributed client's executor for `scheduler`, else a process
    pool for workers > 1, else in-process."""
    if scheduler:
        try:
            from dask.distributed import Client  # noqa: PLC0415 -- optional extra [distributed]
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install 'sce[distributed]'") from None
        client = Client(scheduler)
        return client.get_executor(), client.close
    if workers > 1:
        ex = ProcessPoolExecutor(workers)
        return ex, lambda: ex.shutdown(cancel_futures=True)
    return InlineExecutor(), lambda: None
