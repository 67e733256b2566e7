"""No result is ever lost, inputs in the user's terms, coherent progress: output paths checked before
any work, Ctrl-C with a resume hint and exit status 130, damaged batch files recomputed, the theory
cache keyed on every solver file, relative errors as fractions, defaults in --help, one progress
bar per phase, numeric runs.csv columns."""
import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pathlib import Path

import validation.cli as C
from validation import sample, simulate
from validation.engine import runner
from validation.io import flat_record

from conftest import process_umask

ROOT = str(Path(__file__).resolve().parents[2])
SIM = ["simulate", "--g", "0.4", "--nmax", "3", "--steps", "256", "--realizations", "2", "--seed", "4",
       "--no-progress"]
SAMPLE = ["sample", "--g", "0.5", "--nmax", "3", "--chains", "2", "--trajectories", "20", "--burn-in", "4",
          "--no-progress"]


def _env():
    return dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.fixture
def no_work(monkeypatch):
    """The run functions of simulate and sample, replaced by ones that fail: a check that comes
    after the work would show up as this error instead of a one-line exit 2."""
    def fail(*a, **k):
        raise AssertionError("the run started before its output paths were checked")
    monkeypatch.setattr(C, "simulate", fail)
    monkeypatch.setattr("validation.sampling.sample", fail)


def _bad_paths(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    return [("--out", str(tmp_path / "x.csv")), ("--out", str(tmp_path)), ("--out", str(tmp_path / "no" / "x.npz")),
            ("--out", "/proc/s.npz"), ("--checkpoint", str(f)), ("--checkpoint", "/proc/ck")]


@pytest.mark.parametrize("i", range(6))
@pytest.mark.parametrize("cmd", [SIM, SAMPLE])
def test_bad_output_paths_refused_before_any_work(cmd, i, tmp_path, capsys, no_work):
    opt, path = _bad_paths(tmp_path)[i]
    assert C.main(cmd + [opt, path]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and opt in err and "Traceback" not in err, err
    assert not (tmp_path / "no").exists()  # no parent directory created behind the user's back


def test_bad_save_states_and_report_out_refused(tmp_path, capsys, no_work):
    assert C.main(SAMPLE + ["--save-states", str(tmp_path / "s.txt")]) == 2
    assert C.main(SAMPLE + ["--save-states", str(tmp_path / "no" / "s.npz")]) == 2
    f = tmp_path / "afile"
    f.write_text("x")
    assert C.main(["report", "--tiny", "--out", str(f)]) == 2
    assert C.main(["report", "--tiny", "--out", "/proc/rep"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 4 and all("error:" in line for line in err), err


def test_files_written_are_reported_with_ordinary_modes(tmp_path, capsys):
    out, states = tmp_path / "r.npz", tmp_path / "states"  # no suffix: .npz, and said so
    assert C.main(SIM + ["--out", str(out)]) == 0
    assert C.main(SAMPLE + ["--out", str(tmp_path / "s.npz"), "--save-states", str(states)]) == 0
    err = capsys.readouterr().err
    for p in (out, tmp_path / "s.npz", tmp_path / "states.npz"):
        assert f"wrote {p}\n" in err and p.exists()
    assert os.stat(out).st_mode & 0o777 == 0o666 & ~process_umask()  # as open() gives, not mkstemp's 0600


def test_write_atomic_modes(tmp_path):
    p = str(tmp_path / "f")
    runner.write_atomic(p, b"a")
    assert os.stat(p).st_mode & 0o777 == 0o666 & ~process_umask()
    os.chmod(p, 0o640)
    runner.write_atomic(p, b"b")  # an existing file keeps its mode, as with open(p, "w")
    assert os.stat(p).st_mode & 0o777 == 0o640 and open(p, "rb").read() == b"b"


# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cmd", [SIM, SAMPLE])
def test_target_error_is_a_fraction(cmd, capsys, no_work):
    assert C.main(cmd + ["--target-error", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--target-error 5: a fraction, e.g. 0.05 for 5 %" in err, err


def test_api_target_error_is_a_fraction():
    with pytest.raises(ValueError, match="fraction"):
        sample(0.5, 3, chains=2, trajectories=20, burn_in=4, target_error=5)
    with pytest.raises(ValueError, match="fraction"):
        simulate(0.4, 3, steps=256, realizations=2, target_error=1.0)


# ------------------------------------------------------------------------------------------------
def _options(cmd):
    sub = next(a for a in C.parser()._actions if a.dest == "command").choices[cmd]
    return sub, [a for a in sub._actions if a.option_strings and a.dest != "help" and a.help != "==SUPPRESS=="]


@pytest.mark.parametrize("cmd", ["simulate", "sample", "verdict", "report"])
def test_help_shows_every_default(cmd):
    sub, actions = _options(cmd)
    fmt = sub._get_formatter()
    for a in actions:
        assert a.help, f"{cmd} {a.option_strings[0]} has no help"
        h = fmt._expand_help(a)
        if a.default not in (None, False):
            d = a.default
            shown = ",".join(f"{x:g}" for x in d) if isinstance(d, list) else f"{d:g}" if isinstance(d, float) else str(d)
            assert "default" in h and shown in h, (cmd, a.dest, h)


def test_one_progress_flag_and_one_program_name():
    for cmd in ("simulate", "sample", "verdict", "report"):
        assert "--no-progress" in _options(cmd)[0]._option_string_actions
    a = C.parser().parse_args(["verdict", "--progress"])  # the former spelling still parses
    assert not a.no_progress
    usage = [subprocess.run([sys.executable, "-c", f"import sys; sys.argv[0] = {name!r}; "
                             "from validation.cli import main; main(['simulate', '--help'])"],
                            capture_output=True, text=True, env=_env(), timeout=60).stdout.splitlines()[0]
             for name in ("sce-validate", "/x/validation/__main__.py")]
    assert usage[0] == usage[1] and usage[0].startswith("usage: python -m validation simulate")


@pytest.mark.parametrize("cmd", [SIM, SAMPLE])
def test_backend_auto_is_reported_and_recorded(cmd, capsys):
    from validation.engine.backend import run_backend
    name = run_backend("auto")
    assert C.main(cmd + ["--backend", "auto", "--json"]) == 0
    cap = capsys.readouterr()
    assert f"backend: {name} (auto)" in cap.err
    assert json.loads(cap.out)["backend"] == name


# ------------------------------------------------------------------------------------------------
def _start_then_interrupt(argv, ready, tmp_path):
    """Run argv (python -m validation ...) and send SIGINT once ready() is true; (rc, stderr)."""
    err = open(tmp_path / "stderr", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "validation"] + argv, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=err, cwd=tmp_path)
    t0 = time.monotonic()
    while not ready():
        assert proc.poll() is None, "the run ended before it was interrupted"
        assert time.monotonic() - t0 < 120
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    rc = proc.wait(timeout=120)
    err.seek(0)
    return rc, err.read()


LONG_SAMPLE = ["sample", "--g", "0.5", "--nmax", "4", "--chains", "2", "--trajectories", "100000", "--burn-in", "4",
               "--no-progress", "--seed", "3"]


def test_ctrl_c_in_sample_resumes(tmp_path):
    ck = tmp_path / "ck"
    argv = LONG_SAMPLE + ["--checkpoint", str(ck)]
    rc, err = _start_then_interrupt(argv, lambda: (ck / "task0001.ckpt").exists(), tmp_path)
    assert rc == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].endswith(f"interrupted; rerun the same command to resume from {ck}")
    # the same command again resumes (and says so), from the segments the first one finished
    text = lambda: open(tmp_path / "stderr").read()  # noqa: E731
    rc, err = _start_then_interrupt(argv, lambda: "resuming from" in text(), tmp_path)
    m = re.search(rf"resuming from {re.escape(str(ck))}: (\d+) of (\d+) segments done", err)
    assert rc == 130 and m and 2 <= int(m.group(1)) < int(m.group(2)) == 2 * 1001, err


def test_ctrl_c_without_checkpoint_says_how_to_make_one(tmp_path):
    rc, err = _start_then_interrupt(LONG_SAMPLE[:-2] + ["--seed", "3"], lambda: time.sleep(4) or True, tmp_path)
    assert rc == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].endswith("give --checkpoint DIR to make a run resumable")


SIM_SEGMENTED = ("import functools, sys; import validation.cli as C; "
                 "C.simulate = functools.partial(C.simulate, segment=64); sys.exit(C.main(sys.argv[1:]))")


@pytest.mark.slow
def test_ctrl_c_in_simulate_then_resume_gives_the_same_numbers(tmp_path):
    out = tmp_path / "r.npz"
    argv = ["simulate", "--g", "0.3", "--nmax", "4", "--steps", str(64 * 400), "--realizations", "2", "--seed", "5",
            "--burn-in", "0", "--out", str(out)]
    ck = tmp_path / "r.ckpt"
    err_f = open(tmp_path / "stderr", "w+")
    proc = subprocess.Popen([sys.executable, "-c", SIM_SEGMENTED] + argv, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=err_f)
    while not (ck / "task0000.ckpt").exists():
        assert proc.poll() is None, "the run ended before it was interrupted"
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    err_f.seek(0)
    err = err_f.read()
    assert "Traceback" not in err and err.strip().splitlines()[-1].endswith(
        f"interrupted; rerun the same command to resume from {ck}"), err
    p = subprocess.run([sys.executable, "-c", SIM_SEGMENTED] + argv + ["--no-progress"], capture_output=True,
                       text=True, env=_env(), timeout=300)
    assert p.returncode == 0, p.stderr
    m = re.search(rf"resuming from {re.escape(str(ck))}: (\d+) of (\d+) segments done", p.stderr)
    assert m and 0 < int(m.group(1)) < int(m.group(2)) == 400, p.stderr
    ref = flat_record(simulate(0.3, 4, steps=64 * 400, realizations=2, seed=5, burn_in=0.0))
    z = np.load(out)
    for k in ("shell_gamma_static", "class_gamma_dynamic", "mode_C"):
        assert np.array_equal(z[k], ref[k], equal_nan=True), k


@pytest.mark.slow
def test_ctrl_c_in_verdict_and_report(tmp_path):
    # (a few seconds in: past the start of its process pool, the window in which an interrupt is lost)
    rc, err = _start_then_interrupt(["verdict", "--quick", "--time", "50"], lambda: os.path.getsize(
        tmp_path / "stderr") > 0 and (time.sleep(3) or True), tmp_path)
    assert rc == 130 and "Traceback" not in err and "keeps no checkpoint" in err.strip().splitlines()[-1], err
    rep = tmp_path / "rep"
    rc, err = _start_then_interrupt(["report", "--tiny", "--g", "0.5", "--nmax", "2", "--workers", "1", "--out", str(rep)],
                                    lambda: any(n.endswith(".ckpt") for n in os.listdir(rep / "cache"))
                                    if (rep / "cache").exists() else False, tmp_path)
    assert rc == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].endswith(f"interrupted; rerun the same command to resume from {rep / 'cache'}")


# ------------------------------------------------------------------------------------------------
def test_damaged_batch_file_is_reported_and_recomputed(tmp_path, capfd):
    """A truncated batch file of a --target-error run: one line on stderr, the numbers of an undamaged run."""
    kw = dict(steps=256, realizations=2, seed=4, target_error=0.01, target_class=1, batch=1, max_realizations=6)
    ck = str(tmp_path / "ck")
    first = flat_record(simulate(0.4, 3, checkpoint=ck, **kw))
    path = os.path.join(ck, "batch000.npz")
    data = open(path, "rb").read()
    with open(path, "wb") as fh:
        fh.write(data[: len(data) // 2])
    capfd.readouterr()
    again = flat_record(simulate(0.4, 3, checkpoint=ck, **kw))
    err = capfd.readouterr().err
    assert [line for line in err.splitlines() if "batch000.npz" in line] == [
        line for line in err.splitlines() if "recomput" in line] and err.count("batch000.npz") == 1, err
    def untimed(extra_json):  # the target's cost estimate is a timing (the pilot's wall and CPU time)
        d = json.loads(str(extra_json))
        for k in ("wall_seconds", "cpu_hours"):
            d["target"]["estimate"].pop(k)
        return d

    assert untimed(first["extra_json"]) == untimed(again["extra_json"])
    for k in first:
        if k not in ("wall_seconds", "elapsed_seconds", "summary_json", "extra_json"):
            assert np.array_equal(first[k], again[k], equal_nan=first[k].dtype.kind in "fc"), k


# ------------------------------------------------------------------------------------------------
def test_theory_cache_key_covers_every_sce_source(tmp_path, monkeypatch):
    import sce
    from validation import bridge
    copy = tmp_path / "sce"
    shutil.copytree(os.path.dirname(sce.__file__), copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(sce, "__file__", str(copy / "__init__.py"))
    key = bridge._source_hash()
    for name in ("screened_continuum_finite.py", "screened_continuum_inf.py", "newton.py", "errors.py"):
        with open(copy / name, "a") as fh:
            fh.write("\n# edited\n")
        new = bridge._source_hash()
        assert new != key, name
        key = new
    # the same contents give the same key (content-hashed, independent of file dates)
    os.utime(copy / "newton.py", (0, 0))
    assert bridge._source_hash() == key


# ------------------------------------------------------------------------------------------------
def test_bar_starts_at_work_done_and_grows_instead_of_overrunning(capsys):
    bar = runner.progress_bar(10, "x", True)
    bar.update(4)  # the first update: work done before (a resume)
    assert bar.n == bar.initial == 4
    bar.update(10)
    assert bar.n == 14 and bar.total == 14
    bar.reset(total=20)
    bar.update(5)
    assert bar.initial == 5 and bar.total == 20
    bar.close()
    fresh = runner.progress_bar(10, "y", True)
    fresh.update(0)
    fresh.update(3)
    assert fresh.initial == 0 and fresh.n == 3
    fresh.close()


def _bar_counts(err):
    """Every 'n/total' a tqdm bar printed, per description."""
    return re.findall(r"(sample(?: pilot)?):\s+\d+%\|[^|]*\|\s*(\d+)/(\d+)", err)


def test_sample_target_error_bars_one_per_phase(capsys):
    log = []
    res = sample(0.5, 3, chains=3, trajectories=600, burn_in=4, seed=2, target_error=0.004, segment=50,
                 progress=True, log=lambda line: (runner.log_line(line), log.append(line)))
    err = capsys.readouterr().err
    counts = _bar_counts(err)
    pilot = [(int(n), int(t)) for d, n, t in counts if d == "sample pilot"]
    main = [(int(n), int(t)) for d, n, t in counts if d == "sample"]
    assert pilot and main and res is not None, err
    assert {t for _, t in pilot} == {3 * (4 + 50)}  # the pilot's bar ends at the pilot
    assert all(n <= t for n, t in pilot + main)  # never overrun
    assert all(a[1] <= b[1] for a, b in zip(main, main[1:]))  # the estimate's total only grows
    # the pilot's message on its own line, not glued to a bar
    assert any(line.startswith("sample: pilot of 50") for line in re.split(r"[\r\n]", err)), err


def test_cached_report_rerun_has_no_bar_and_says_where(tmp_path, capsys, monkeypatch):
    from validation import report
    from validation.report import cache as RR
    monkeypatch.setattr(report, "build_report", lambda out, *a, **k: None)
    assert C.main(["report", "--tiny", "--out", str(tmp_path / "rep")]) == 0
    assert capsys.readouterr().err == f"report written to {tmp_path / 'rep' / 'report.md'}\n"
    runs = [RR.sample_run(0.5, 2, trajectories=4, burn_in=2, chains=2, seed=1)]
    cache = str(tmp_path / "cache")
    RR.execute(runs, cache, runner.InlineExecutor(), parallel=False, progress=True)
    capsys.readouterr()
    RR.execute(runs, cache, runner.InlineExecutor(), parallel=False, progress=True)
    assert capsys.readouterr().err == ""  # everything cached: no bar at all


# ------------------------------------------------------------------------------------------------
def test_runs_csv_columns_are_numeric(tmp_path):
    from validation.report import cache as RR
    from validation.report import tables as TB
    runs = [RR.sample_run(0.1, 8, trajectories=50, burn_in=10, chains=3, seed=1),
            RR.hmc_run(0.1, 8, trajectories=50, burn_in=10, realizations=2, seed=1),
            RR.langevin_run(0.5, 4, time=1.0, burn_in=0.0, realizations=2, seed=1,
                            equilibrium=dict(burn_in=5, seed=2, mass="scsa"), control=dict(K=1, rate=1.0))]
    got = {RR.run_key(r): (None, dict(resolved=RR.resolved(r), wall_seconds=1.5, version="v")) for r in runs}
    rows = TB.runs_rows(runs, got)
    TB.write_csv(tmp_path / "runs.csv", TB.RUNS_HEADER, [[r[h] for h in TB.RUNS_HEADER] for r in rows])
    with open(tmp_path / "runs.csv", newline="") as fh:
        back = list(csv.DictReader(fh))
    for r in back:
        for col in ("g", "nmax", "dt", "eps", "control_class", "steps", "burn_in", "nleap", "realizations", "seed",
                    "wall_seconds"):
            assert r[col] == "" or np.isfinite(float(r[col])), (col, r[col])
    s, h, lg = back
    assert (int(s["steps"]), int(s["burn_in"]), s["eps"], s["eps_tuned"], int(s["realizations"])) == (50, 10, "", "True", 3)
    assert (float(h["eps"]), int(h["nleap"]), int(h["steps"])) == (0.2, 8, 50)
    spec = RR.resolved(runs[2])
    assert (float(lg["dt"]), int(lg["steps"]), int(lg["burn_in"])) == (spec["dt"], spec["steps"], 0)
    assert lg["role"] == "dynamics" and lg["from_equilibrium"] == "True" and int(lg["control_class"]) == 1
    # the report's runs table still says it in words
    words = [TB.runs_display(r) for r in rows]
    assert words[0][4:8] == ["HMC scsa mass, tuned", "exact", "ε tuned", "50 (+10 traj.)"]
    assert words[1][4:8] == ["HMC L=8", "exact", "ε=0.2", "50×8 (+10 traj.)"]
    assert words[2][1] == "dynamics, from equilibrium, control variate |n|² = 1"
    assert words[2][7] == f"{spec['steps']} (+0)"

