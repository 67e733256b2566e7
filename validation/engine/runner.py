"""The one runner of independent tasks in segments: executors, checkpoints, progress; and the
file primitives every cache of the package uses (atomic writes, checksummed files, a directory lock).

A run is `ntasks` independent tasks (the Langevin ensemble's chunks of realizations, the HMC
sampler's chains), each advanced from 0 to `total` steps (time steps, trajectories) by pure
functions submitted to any ``concurrent.futures.Executor``:

    init(spec, i) -> state,   advance(spec, state, nsteps) -> state,   state["step"] = steps done.

Every task's next segment is submitted as soon as its previous one is collected, and segments
are collected in submission order, so the checkpoints written and the states returned do not
depend on the executor or on the number of workers. With a checkpoint directory each task's
state is written after each of its segments (``task0000.ckpt``, ... with the spec's hash); a rerun
with the same spec resumes from them and ends with the numbers of an uninterrupted run, provided
advance(n1) then advance(n2) equals advance(n1 + n2) for segment boundaries that are multiples of
`segment`.

Checkpoints survive being killed at any moment: each is written by `write_checked` (a header with
the payload's size and sha256, written atomically by `write_atomic`: a temporary file, fsync,
``os.replace``), so a reader sees a previous complete file or the new one. A file that fails its
check anyway (truncated or corrupted on disk) is reported in one line on stderr and its task is
recomputed from the start, never used. A run holds `directory_lock` on its checkpoint directory:
a second run on the same directory at the same time is refused (ValueError), so two processes
never write the same files.
"""
from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import io
import json
import os
import shutil
import signal
import sys
import tempfile
from concurrent.futures import Executor, Future, ProcessPoolExecutor, wait

import numpy as np
from tqdm import tqdm

__all__ = ["InlineExecutor", "make_executor", "process_pool", "run_tasks", "progress_bar", "log_line", "note_written", "resumed",
           "CorruptFileError", "write_atomic", "write_checked",
           "read_checked", "save_arrays", "load_arrays", "directory_lock", "remove_checkpoint"]

_MAGIC = b"sce-checked-1"
_LOCK_NAME = "lock"
_TMP_SUFFIX = ".tmp"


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
    """tqdm whose first update after creation or `reset` is the work already done (a resumed run,
    cached results: the bar starts there, and its rate and ETA count only new work), and whose
    total grows instead of being overrun."""

    # no monitor thread: a thread running while a process pool forks its workers can leave a
    # lock held in them
    monitor_interval = 0
    _begun = False

    def update(self, n=1):
        if self.disable:
            return super().update(n)
        if not self._begun:
            self._begun = True
            if self.n == 0 and n > 0:
                self.n = self.last_print_n = self.initial = n
                self._grow()
                self.refresh()
                return None
        if self.total is not None and self.n + n > self.total:
            self.n += n
            self._grow()
            self.n -= n
        return super().update(n)

    def _grow(self):
        if self.total is not None and self.n > self.total:
            self.total = self.n

    def reset(self, total=None):
        super().reset(total)
        self.initial, self._begun = 0, False


def progress_bar(total: float, label: str, enabled: bool) -> tqdm:
    """The progress bar on stderr of a run (disabled: no output). Its first update is taken as
    work done before (it starts there); its total grows if the work overruns it."""
    return _Bar(total=total, desc=label, file=sys.stderr, disable=not enabled, leave=False,
                dynamic_ncols=True, mininterval=0.5)


def log_line(line: str):
    """One line on stderr, on its own line even while a progress bar is drawn (``tqdm.write``)."""
    tqdm.write(line, file=sys.stderr)


def spec_hash(spec) -> str:
    """A short hash of a spec (a dataclass or a dict of JSON values). Its ``backend`` enters only
    when it is not numpy (other backends give other numbers), so a numpy spec hashes as it did
    before specs had a backend: its checkpoints stay valid; so do the control-variate fields
    (only when the run has one)."""
    d = dataclasses.asdict(spec) if dataclasses.is_dataclass(spec) else dict(spec)
    if d.get("backend") == "numpy":
        del d["backend"]
    if not d.get("control_class", 1):  # a run without the control variate hashes as before it existed
        for k in ("control_class", "control_rate", "control_every", "control_lags"):
            d.pop(k, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


class CorruptFileError(ValueError):
    """A checked file (`write_checked`) whose header, size or sha256 does not match its payload."""


def _umask() -> int:
    # read without changing it where Linux tells it (os.umask sets it: not safe beside threads)
    with contextlib.suppress(OSError, ValueError, StopIteration), open("/proc/self/status") as f:
        return int(next(line for line in f if line.startswith("Umask:")).split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path: str, data: bytes):
    """Write data to path so that a reader, or a rerun after a kill at any moment, sees either
    the previous file or the complete new one: a unique temporary file in the same directory,
    fsync, ``os.replace``, fsync of the directory. The file gets the mode ``open()`` would give
    it: an existing file's, else 0o666 less the umask."""
    d = os.path.dirname(os.path.abspath(path))
    try:
        mode = os.stat(path).st_mode & 0o7777
    except OSError:
        mode = 0o666 & ~_umask()
    fd, tmp = tempfile.mkstemp(dir=d, prefix=os.path.basename(path) + ".", suffix=_TMP_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), mode)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    dfd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def write_checked(path: str, payload: bytes):
    """`write_atomic` of one header line (magic, payload size, sha256 of the payload) + payload."""
    head = b"%s %d %s\n" % (_MAGIC, len(payload), hashlib.sha256(payload).hexdigest().encode())
    write_atomic(path, head + payload)


def read_checked(path: str) -> bytes:
    """The payload of a `write_checked` file; CorruptFileError if its header, size or sha256 is wrong."""
    with open(path, "rb") as f:
        data = f.read()
    head, sep, payload = data.partition(b"\n")
    parts = head.split(b" ")
    if not sep or len(parts) != 3 or parts[0] != _MAGIC or not parts[1].isdigit():
        raise CorruptFileError(f"{path}: not a checked file (bad header)")
    if len(payload) != int(parts[1]):
        raise CorruptFileError(f"{path}: {len(payload)} bytes where its header says {int(parts[1])} (truncated)")
    if hashlib.sha256(payload).hexdigest().encode() != parts[2]:
        raise CorruptFileError(f"{path}: sha256 of the contents does not match its header (corrupted)")
    return payload


def save_arrays(path: str, arrays: dict):
    """{name: array} as an npz payload in a `write_checked` file."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    write_checked(path, buf.getvalue())


def load_arrays(path: str) -> dict:
    """The {name: array} of a `save_arrays` file; CorruptFileError if it fails its check."""
    with np.load(io.BytesIO(read_checked(path)), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@contextlib.contextmanager
def directory_lock(directory: str):
    """Create directory and hold an exclusive lock (``fcntl.flock`` of ``DIR/lock``) for the block;
    ValueError if another process holds it. Leftover temporary files of a killed writer are removed
    once the lock is held (nobody else writes there then)."""
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, _LOCK_NAME)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ValueError(f"checkpoint directory {directory} is in use by another run") from None
        try:
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # the directory was removed meanwhile (`remove_checkpoint`): lock it anew
        os.makedirs(directory, exist_ok=True)
    try:
        for name in os.listdir(directory):
            if name.endswith(_TMP_SUFFIX):
                os.unlink(os.path.join(directory, name))
        yield
    finally:
        os.close(fd)


def remove_checkpoint(directory: str):
    """Remove a finished run's checkpoint directory, unless another run holds its lock."""
    if not os.path.isdir(directory):
        return
    with contextlib.suppress(ValueError), directory_lock(directory):
        shutil.rmtree(directory)
    _WRITTEN.discard(os.path.abspath(directory))


#: checkpoint directories this process has written (loading from them again is no resume)
_WRITTEN: set = set()


def note_written(directory: str):
    """Record that this process wrote checkpoints in directory (see `resumed`)."""
    _WRITTEN.add(os.path.abspath(directory))


def resumed(directory: str) -> bool:
    """Whether files found in a checkpoint directory come from another (interrupted) process,
    not from this process's own earlier segments: only then is loading them a resume to report."""
    return os.path.abspath(directory) not in _WRITTEN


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
    save_arrays(path, dict(arrays, meta=np.array(json.dumps(meta))))
    note_written(os.path.dirname(path))


def _load_state(path: str, spec) -> dict | None:
    """The state of a checkpoint, or None (reported in one line on stderr) if it fails its check."""
    try:
        z = load_arrays(path)
    except CorruptFileError as e:
        log_line(f"{e}: recomputing its task from the start")
        return None
    meta = json.loads(str(z.pop("meta")))
    if meta.pop("spec_hash") != spec_hash(spec):
        raise ValueError(f"checkpoint {path} was written with different parameters; remove it")
    state = dict(meta)
    for k, v in z.items():
        if "." in k:
            outer, inner = k.split(".", 1)
            state.setdefault(outer, {})[inner] = v
        else:
            state[k] = v
    return state


def run_tasks(spec, init, advance, ntasks: int, total: int, segment: int, *,
              executor: Executor, checkpoint: str | None = None, on_progress=None,
              stop_after_segments: int | None = None) -> list | None:
    """Advance every task to `total` steps; returns the final states in task order.

    on_progress(states) is called after the initial states and after each collected segment
    (states: the current state of every task). stop_after_segments (for tests of resume): stop,
    as if interrupted, after that many segments in total, leaving the checkpoints behind; returns
    None. checkpoint: a directory, held with `directory_lock` for the run.
    """
    with directory_lock(checkpoint) if checkpoint else contextlib.nullcontext():
        states = None
        try:
            states = _run_tasks(spec, init, advance, ntasks, total, segment, executor, checkpoint, on_progress,
                                stop_after_segments)
        finally:
            if states is None and checkpoint:  # interrupted: a later run on it is a resume
                _WRITTEN.discard(os.path.abspath(checkpoint))
        return states


def _run_tasks(spec, init, advance, ntasks, total, segment, executor, checkpoint, on_progress,
               stop_after_segments):
    paths = [os.path.join(checkpoint, f"task{i:04d}.ckpt") if checkpoint else None for i in range(ntasks)]
    states = [_load_state(p, spec) if p and os.path.exists(p) else None for p in paths]
    loaded = [i for i, s in enumerate(states) if s is not None]
    fresh = {}
    if loaded:
        # a checkpoint written by an older version of a task lacks fields its state now has: it
        # cannot resume, so its task is recomputed from the start (one line, as for a damaged
        # file). Every task's state has the same fields: one initial state tells them.
        fresh[loaded[0]] = executor.submit(init, spec, loaded[0]).result()
        for i in loaded:
            missing = sorted(set(fresh[loaded[0]]) - set(states[i]))
            if missing:
                log_line(f"{paths[i]}: written by an older version (no {', '.join(missing)}): "
                         "recomputing its task from the start")
                states[i] = None
    done = sum(-(-s["step"] // segment) for s in states if s is not None)
    if done and resumed(checkpoint):
        log_line(f"resuming from {checkpoint}: {done} of {ntasks * -(-total // segment)} segments done")
    states = [s if s is not None else fresh[i] if i in fresh else executor.submit(init, spec, i)
              for i, s in enumerate(states)]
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


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers ignore Ctrl-C (SIGINT goes to the whole process group): the
    driver alone handles it (one line, exit 130), and no worker prints a traceback of its own."""
    return ProcessPoolExecutor(workers, initializer=_ignore_sigint)


def make_executor(workers: int, scheduler: str | None = None, tasks: int | None = None):
    """(executor, closer): a dask.distributed client's executor for `scheduler`, else a process
    pool for workers > 1, else in-process. tasks: the most tasks that will run at once, if known
    (no more processes are started: a fork-started pool starts all of its workers at once)."""
    if scheduler:
        try:
            from dask.distributed import Client  # noqa: PLC0415 -- optional extra [distributed]
        except ImportError:
            raise ValueError("--scheduler needs dask.distributed: pip install 'sce[distributed]'") from None
        client = Client(scheduler)
        return client.get_executor(), client.close
    if tasks is not None:
        workers = min(workers, max(int(tasks), 1))
    if workers > 1:
        ex = process_pool(workers)
        return ex, lambda: ex.shutdown(cancel_futures=True)
    return InlineExecutor(), lambda: None
