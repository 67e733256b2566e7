"""Faults a run survives: SIGKILL at random moments, truncated or corrupted checkpoints, two
processes on one checkpoint directory, and a run too large for the machine's memory."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pathlib import Path

import validation.api as api
import validation.checks as checks
from validation import build_spec, simulate
from validation.engine import runner
from validation.engine.runner import CorruptFileError, directory_lock, read_checked, write_checked
from validation.io import flat_record

ROOT = str(Path(__file__).resolve().parents[2])
ARGS = dict(g=0.3, nmax=4, steps=64 * 24, realizations=4, seed=7, batch=2, burn_in=0.0)
#: what may differ between two runs with identical numbers
TIMING = ("wall_seconds", "elapsed_seconds", "summary_json")
RUN = ("import json, sys; from validation import simulate; "
       "r = simulate(**json.loads(sys.argv[1]), checkpoint=sys.argv[2], segment=64); r.save(sys.argv[3])")


def _env():
    return dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _numbers(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k not in TIMING}


def _assert_identical(a: dict, b: dict):
    a, b = _numbers(a), _numbers(b)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind in "fc"), k


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted run, without checkpoints."""
    return flat_record(simulate(**ARGS))


def _checkpoints(ck):
    return sorted(f for f in os.listdir(ck) if f.endswith(".ckpt")) if os.path.isdir(ck) else []


def _steps_done(ck):
    """The step of every checkpoint in ck (each must pass its check: a kill leaves no partial file)."""
    return [json.loads(str(runner.load_arrays(os.path.join(ck, f))["meta"]))["step"] for f in _checkpoints(ck)]


def kill_at_checkpoints(cmd, ck, targets, rng, delay=0.05):
    """Start cmd once per target and kill it with SIGKILL: target None, a seeded random moment of its
    start-up; else a seeded random delay (< `delay` s) after every task in the checkpoint directory ck
    has checkpointed at least `target` steps (so during steps or writes). After each kill every
    checkpoint left must pass its check."""
    for target in targets:
        proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if target is None:
            time.sleep(rng.uniform(0.1, 0.6))
        else:
            while min(_steps_done(ck) or [0]) < target:
                assert proc.poll() is None, "the run ended before it was killed"
                time.sleep(0.002)
            time.sleep(rng.uniform(0.0, delay))
        assert proc.poll() is None, "the run ended before it was killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        _steps_done(ck)


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(tmp_path, reference):
    """Killed with SIGKILL 4 times at seeded random moments (once during start-up, then a random
    delay after random steps were checkpointed: during steps or writes), every checkpoint left
    passes its check, and the rerun ends with the uninterrupted numbers."""
    ck, out = str(tmp_path / "ck"), str(tmp_path / "out.npz")
    cmd = [sys.executable, "-c", RUN, json.dumps(ARGS), ck, out]
    rng = np.random.default_rng(20261216)
    kill_at_checkpoints(cmd, ck, [None] + sorted(rng.choice(np.arange(1, ARGS["steps"] // 64 - 4), 3, replace=False) * 64), rng)
    assert not os.path.exists(out) and 0 < min(_steps_done(ck)) < ARGS["steps"]
    subprocess.run(cmd, env=_env(), check=True, capture_output=True, timeout=120)
    with np.load(out) as z:
        _assert_identical(reference, {k: z[k] for k in z.files})


def test_truncated_or_corrupted_checkpoint_is_recomputed(tmp_path, capsys, reference):
    """A truncated and a corrupted checkpoint: each reported in one line on stderr, its task
    recomputed, the result identical to the uninterrupted run."""
    ck = str(tmp_path / "ck")
    assert simulate(**ARGS, checkpoint=ck, segment=128, stop_after_segments=5) is None
    a, b = (os.path.join(ck, f) for f in _checkpoints(ck))
    with open(a, "rb") as f:
        data = f.read()
    with open(a, "wb") as f:
        f.write(data[: len(data) // 2])
    with open(b, "r+b") as f:
        f.seek(os.path.getsize(b) - 100)
        byte = f.read(1)
        f.seek(-1, os.SEEK_CUR)
        f.write(bytes([byte[0] ^ 0xFF]))
    capsys.readouterr()
    res = simulate(**ARGS, checkpoint=ck, segment=128)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2, lines
    assert "truncated" in lines[0] and a in lines[0] and "recomputing" in lines[0]
    assert "corrupted" in lines[1] and b in lines[1] and "recomputing" in lines[1]
    _assert_identical(reference, flat_record(res))


def test_checked_file_rejects_every_damage(tmp_path):
    path = str(tmp_path / "x")
    payload = os.urandom(1000)
    write_checked(path, payload)
    assert read_checked(path) == payload
    good = open(path, "rb").read()
    for damaged, why in ((good[:-1], "truncated"), (good + b"x", "truncated"),
                         (good[:-1] + bytes([good[-1] ^ 1]), "corrupted"), (b"garbage", "bad header"),
                         (b"", "bad header"), (payload, "bad header")):
        with open(path, "wb") as f:
            f.write(damaged)
        with pytest.raises(CorruptFileError, match=why):
            read_checked(path)


WRITER = ("import sys; from validation.engine.runner import write_checked\n"
          "for i in range(150): write_checked(sys.argv[1], (sys.argv[2] * (1000 + 997 * (i % 50))).encode())")


def test_two_processes_writing_one_file_never_leave_a_partial_one(tmp_path):
    """Two processes rewrite the same checked file 150 times each while it is read: every read
    is one complete file of either writer; no temporary file is left."""
    path = str(tmp_path / "task0000.ckpt")
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, path, c], env=_env()) for c in "ab"]
    reads = 0
    while any(p.poll() is None for p in procs):
        if os.path.exists(path):
            payload = read_checked(path)
            assert len(set(payload)) == 1 and (len(payload) - 1000) % 997 == 0
            reads += 1
    assert all(p.returncode == 0 for p in procs)
    assert reads > 0 and os.listdir(tmp_path) == ["task0000.ckpt"]


def test_second_run_on_a_locked_checkpoint_directory_is_refused(tmp_path):
    ck = str(tmp_path / "out.ckpt")
    with directory_lock(ck):
        r = subprocess.run([sys.executable, "-m", "validation", "simulate", "--g", "0.3", "--nmax", "3",
                            "--steps", "64", "--no-progress", "--out", str(tmp_path / "out.npz")],
                           env=_env(), capture_output=True, text=True, timeout=120)
        with pytest.raises(ValueError, match="in use by another run"):
            simulate(**ARGS, checkpoint=ck)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "in use by another run" in r.stderr, r.stderr
    assert not os.path.exists(tmp_path / "out.npz")


CLI_ARGS = dict(g=0.3, nmax=4, steps=64 * 32, realizations=4, seed=7, burn_in=0.0)


def test_two_racing_command_line_runs(tmp_path):
    """Two identical command-line runs started together on one --out (one checkpoint directory):
    each ends with exit 0 or is refused in one line with exit 2; the file written holds the
    numbers of the run in-process and no checkpoint or temporary file is left behind."""
    out = str(tmp_path / "out.npz")
    cmd = [sys.executable, "-m", "validation", "simulate", "--no-progress", "--out", out] + [
        a for k, v in CLI_ARGS.items() for a in ("--" + k.replace("_", "-"), str(v))]
    procs = [subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results)[0] == 0, results
    for rc, err in results:
        assert rc == 0 and err == f"python -m validation simulate: wrote {out}\n" or (rc == 2 and err.count("\n") == 1 and "in use by another run" in err), err
    with np.load(out) as z:
        _assert_identical(flat_record(simulate(**CLI_ARGS)), {k: z[k] for k in z.files})
    assert os.listdir(tmp_path) == ["out.npz"]


# --------------------------------------------------------------------------------------
# memory


def test_run_larger_than_memory_stops_before_starting(monkeypatch):
    with pytest.raises(ValueError, match=r"needs about .* GiB of memory .* GiB is available"):
        build_spec(0.5, 10**6)
    with pytest.raises(ValueError, match=r"GiB of memory \(grid 36x36, batch 100000000"):
        build_spec(0.5, 8, realizations=10**8, batch=10**8)
    monkeypatch.setattr(checks, "available_memory", lambda: 2**20)
    with pytest.raises(ValueError, match="GiB of memory"):
        build_spec(0.5, 8)


@pytest.mark.parametrize("argv", [["--nmax", "1000000"], ["--nmax", "1000000000"],
                                  ["--nmax", "8", "--realizations", "100000000000"]])
def test_cli_run_larger_than_memory_exits_2(argv, capsys):
    from validation.cli import main
    t = time.perf_counter()
    assert main(["simulate", "--g", "0.5", "--no-progress"] + argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB of memory" in err
    assert time.perf_counter() - t < 5  # refused before anything is computed


@pytest.mark.slow
def test_memory_estimate_bounds_the_measured_peak():
    """tracemalloc's peak of a small run (driver and steps in one process) <= the estimate."""
    import tracemalloc
    kw = dict(g=0.5, nmax=4, steps=512, realizations=8, batch=2)
    s = build_spec(**kw)
    est = api.memory_estimate(s.nmax, s.dealias, s.batch, s.realizations, 1, s.levels, s.p, s.linear)
    tracemalloc.start()
    simulate(**kw)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= est < 20 * peak, (peak, est)


def test_checkpoint_of_an_older_task_format_is_recomputed(tmp_path, capsys, reference):
    """A checkpoint lacking a field the task's state now has (written by an older version) cannot
    resume: reported in one line, its task recomputed, the result identical to the uninterrupted run."""
    ck = str(tmp_path / "ck")
    assert simulate(**ARGS, checkpoint=ck, segment=128, stop_after_segments=5) is None
    a = os.path.join(ck, _checkpoints(ck)[0])
    state = runner.load_arrays(a)
    meta = json.loads(str(state["meta"]))
    del meta["step_seconds"]  # as if the format had no such field
    runner.save_arrays(a, dict(state, meta=np.array(json.dumps(meta))))
    capsys.readouterr()
    res = simulate(**ARGS, checkpoint=ck, segment=128)
    lines = capsys.readouterr().err.splitlines()
    assert a in lines[0] and "older version (no step_seconds)" in lines[0], lines
    assert all(x.startswith(("resuming from", "wrote")) for x in lines[1:]), lines
    _assert_identical(reference, flat_record(res))
