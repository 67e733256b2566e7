"""Faults the sampler and the report survive: ``python -m validation sample --checkpoint DIR`` and
``python -m validation report --tiny --out DIR`` killed with SIGKILL at seeded random moments, several
times, then rerun to completion, end with the numbers of an uninterrupted run; a dask worker killed
with SIGKILL while the report's runs are in flight: the report completes with the numbers of an
in-process run."""
import csv
import glob
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from test_validation_faults import ROOT, _env, _steps_done, kill_at_checkpoints
from validation import sample
from validation.cli import main
from validation.engine.runner import InlineExecutor
from validation.report import build_report, cache as RR, plan

#: what may differ between two runs with identical numbers
TIMING = ("wall_seconds", "elapsed_seconds", "summary_json")


def _npz(path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files if k not in TIMING}


def _assert_same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind in "fc"), k


def _kill(proc):
    """SIGKILL; True if the process was still running."""
    alive = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return alive


# --------------------------------------------------------------------------------------
# the sampler

SAMPLE = ["sample", "--g", "0.5", "--nmax", "3", "--chains", "4", "--trajectories", "400", "--burn-in", "20",
          "--seed", "3", "--no-progress"]


@pytest.mark.slow
def test_sample_sigkill_at_random_moments_then_rerun(tmp_path):
    """Killed 3 times (once during start-up, then a seeded random delay after a seeded random number
    of trajectories per chain was checkpointed), every checkpoint left passes its check; the rerun's
    result file holds the numbers of an uninterrupted run."""
    ref, out, ck = str(tmp_path / "ref.npz"), str(tmp_path / "out.npz"), str(tmp_path / "ck")
    assert main(SAMPLE + ["--out", ref]) == 0
    cmd = [sys.executable, "-m", "validation"] + SAMPLE + ["--checkpoint", ck, "--out", out]
    rng = np.random.default_rng(20261217)
    kill_at_checkpoints(cmd, ck, [None] + sorted(rng.choice([100, 200, 300], 2, replace=False)), rng, delay=0.02)
    assert not os.path.exists(out) and 0 < min(_steps_done(ck)) < 420
    subprocess.run(cmd, env=_env(), check=True, capture_output=True, timeout=300)
    _assert_same(_npz(ref), _npz(out))


# --------------------------------------------------------------------------------------
# the report

REPORT = ["report", "--tiny", "--g", "0.5", "--nmax", "3", "--workers", "1", "--no-progress"]
TINY = dict(gs=(0.5,), nmax=3, tiny=True)


def _report_cmd(out):
    return [sys.executable, "-m", "validation"] + REPORT + ["--out", out]


def _checkpoints(cache):
    return glob.glob(os.path.join(cache, "*.ckpt", "task*.ckpt"))


def _cached_runs(cache) -> dict:
    """{key: numbers} of every finished run in a report's cache."""
    return {k: {f: np.asarray(v) for f, v in vars(res).items() if f not in TIMING}
            for k, (res, _) in RR.execute(plan(TINY["gs"], TINY["nmax"], tiny=True), cache, InlineExecutor(),
                                          parallel=False, progress=False).items()}


def _assert_same_runs(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        _assert_same(a[k], b[k])


@pytest.mark.slow
def test_report_runs_sigkill_at_random_moments_then_resume(tmp_path):
    """The fast variant: the report killed twice while its runs are in flight (a seeded random
    delay after the first checkpoint appeared), then its runs resumed to the end: every cached run
    holds the numbers of an uninterrupted run."""
    ref = _cached_runs(str(tmp_path / "ref" / "cache"))
    out = str(tmp_path / "out")
    cache = os.path.join(out, "cache")
    rng = np.random.default_rng(20261218)
    interrupted = 0
    for _ in range(2):
        proc = subprocess.Popen(_report_cmd(out), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not _checkpoints(cache) and proc.poll() is None:
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.5))
        interrupted += _kill(proc)
    assert interrupted >= 1
    _assert_same_runs(ref, _cached_runs(cache))


def _tables(out) -> dict:
    names = ("table_statics.csv", "table_dynamics.csv")
    return {nm: list(csv.reader(open(os.path.join(out, nm)))) for nm in names}


@pytest.fixture(scope="module")
def tiny_reference(tmp_path_factory):
    """An uninterrupted in-process tiny report (g = 0.5, n_max = 3): its directory."""
    out = str(tmp_path_factory.mktemp("reference"))
    build_report(out, TINY["gs"], TINY["nmax"], tiny=True, executor=InlineExecutor(), progress=False)
    return out


@pytest.mark.slow
def test_report_sigkill_at_random_moments_then_rerun(tmp_path, tiny_reference):
    """``python -m validation report --tiny`` killed 4 times at seeded random moments over its whole
    course (runs, theory solves, figures, text), then rerun to completion: its tables are those of an
    uninterrupted run, byte for byte, and so is every cached run."""
    out = str(tmp_path / "out")
    rng = np.random.default_rng(20261219)
    t_full = None
    interrupted = 0
    for i in range(4):
        t0 = time.perf_counter()
        proc = subprocess.Popen(_report_cmd(out), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if t_full is None:  # the first run is killed after its runs began: their duration sets the scale
            while not _checkpoints(os.path.join(out, "cache")) and proc.poll() is None:
                time.sleep(0.002)
            t_full = 4.0 * (time.perf_counter() - t0)
        time.sleep(rng.uniform(0.0, t_full))
        interrupted += _kill(proc)
    assert interrupted >= 2
    r = subprocess.run(_report_cmd(out), env=_env(), capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and r.stdout == "", r.stderr
    assert _tables(out) == _tables(tiny_reference)
    _assert_same_runs(_cached_runs(os.path.join(tiny_reference, "cache")), _cached_runs(os.path.join(out, "cache")))


@pytest.mark.slow
def test_dask_worker_killed_during_the_report(tmp_path, tiny_reference, monkeypatch):
    """A distributed.LocalCluster of 2 worker processes; one worker killed with SIGKILL while the
    report's runs are in flight (its nanny restarts it, the scheduler reruns its tasks): the report
    completes with the tables and cached runs of the in-process run."""
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.setenv("PYTHONPATH", ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = str(tmp_path / "dask")
    cache = os.path.join(out, "cache")
    os.makedirs(cache)
    for f in glob.glob(os.path.join(tiny_reference, "cache", "theory_*")):  # the theory is not under test
        shutil.copy(f, cache)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl, distributed.Client(cl) as client:
        pids = client.run(os.getpid)
        done, errors = threading.Event(), []

        def report():
            try:
                build_report(out, TINY["gs"], TINY["nmax"], tiny=True, executor=client.get_executor(),
                             progress=False)
            except BaseException as e:  # noqa: BLE001 -- re-raised in the test's thread
                errors.append(e)
            done.set()

        th = threading.Thread(target=report)
        th.start()
        while not _checkpoints(cache) and not done.is_set():
            time.sleep(0.002)
        assert not done.is_set(), "the runs ended before a worker was killed"
        victim = sorted(pids.values())[np.random.default_rng(20261220).integers(2)]
        os.kill(victim, signal.SIGKILL)
        th.join(timeout=600)
        assert not errors, errors
        assert done.is_set() and victim not in client.run(os.getpid).values()
    assert _tables(out) == _tables(tiny_reference)
    _assert_same_runs(_cached_runs(os.path.join(tiny_reference, "cache")), _cached_runs(cache))


# --------------------------------------------------------------------------------------
# memory


def test_sample_memory_estimate_bounds_the_measured_peak():
    """tracemalloc's peak of a small sampler run (chains and mass solve in one process) <= the
    estimate, which is not wildly above it."""
    import tracemalloc

    from validation.sampling import memory_estimate
    kw = dict(chains=2, trajectories=10, burn_in=2)
    for mass in ("scsa", "sce"):
        sample(0.5, 2, mass=mass, chains=2, trajectories=5, burn_in=2)  # one-time allocations (imports, caches)
        est = memory_estimate(16, kw["chains"], kw["trajectories"], kw["burn_in"], 1, mass, False)
        tracemalloc.start()
        sample(0.5, 16, mass=mass, **kw)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= est < 20 * peak, (mass, peak, est)


@pytest.mark.parametrize("argv", [["--nmax", "1000000"], ["--nmax", "1000000000"],
                                  ["--nmax", "8", "--chains", "100000000000"],
                                  ["--nmax", "8", "--trajectories", "100000000000000"]])
def test_sample_larger_than_memory_exits_2(argv, capsys):
    t = time.perf_counter()
    assert main(["sample", "--g", "0.5", "--no-progress"] + argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GiB of memory" in err, err
    assert time.perf_counter() - t < 5  # refused before anything is computed
