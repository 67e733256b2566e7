"""Fuzzed arguments (hypothesis) of ``python -m validation sample``, ``python -m validation report`` (in
process, `validation.cli.main`) and `validation.sample`: either a valid result (strict JSON, finite
numbers where promised, the linear model's Γ_stat within a loose bound of its exact g|n|⁴) or a
one-line message with exit status 2 (ValueError in the API), never a traceback or a warning.

Examples per test: SCE_FUZZ_EXAMPLES (default 150) / 3 for each CLI and / 5 for the API; the slow
profile (`test_fuzz_long_profile_sample_report`) runs 10x as many."""
import math
import os

import numpy as np
import pytest
from conftest import call_or_refused, run_long_fuzz_profile
from hypothesis import HealthCheck, example, given, settings, strategies as st

from sce.cli_util import dumps
from test_validation_properties import HOSTILE, NASTY, _one_in, _run_main, _strict_json
from validation import sample

EXAMPLES = int(os.environ.get("SCE_FUZZ_EXAMPLES", 150))
FUZZ = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _draw_argv(draw, values, flags, start):
    """argv: every option of `values` (name -> (valid, hostile); None = not given) with 0-2 of them
    hostile, each flag with probability 1/3, now and then a stray or missing argument."""
    argv = list(start)
    k = draw(st.sampled_from([0, 0, 1, 1, 2]))
    hostile = draw(st.sets(st.sampled_from(sorted(values)), min_size=k, max_size=k))
    for opt, (valid, bad) in values.items():
        v = draw(st.sampled_from(bad if opt in hostile else valid))
        if v is not None:
            argv += [opt, v] if not v.startswith("-") else [f"{opt}={v}"]
    argv += [f for f in flags if draw(_one_in(3))]
    if draw(_one_in(20)):
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(["--bogus", "5", "--g"])))
    return argv


def _check_error(rc, out, err, prog):
    assert out == "" and err.count("\n") == 1 and err.endswith("\n"), (rc, err)
    assert rc == 2 and err.startswith(prog) and ": error: " in err, (rc, err)


def _finite(x, positive=False):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and (x > 0 or not positive)


# --------------------------------------------------------------------------------------
# sample

#: option -> (valid values of tiny runs: n_max <= 3, at most ~100 trajectories of a few steps; hostile values)
SAMPLE_VALUES = {
    "--g": (["0", "0.5", "2", "5e-324", "1e-300", "0.013", "1e20", "-0.0"], ["1e300", "3e150", "-2"] + NASTY),
    "--nmax": (["1", "2", "3"], ["0", "1000000", "1000000000", "2.5", "inf"] + NASTY),
    "--chains": (["1", "2", "3"], ["0", "1000000000000"] + NASTY),
    "--trajectories": (["1", "5", "30"], ["0", "1000000000000000"] + NASTY),
    "--burn-in": (["2", "5", "20"], ["1", "0"] + NASTY),
    "--seed": ([None, "0", "18446744073709551616"], ["-5"] + NASTY),
    "--workers": ([None, "1"], ["0"] + NASTY),
    "--target-error": ([None, None, None, "0.5", "1e-300"], ["0", "1e999"] + NASTY),
    "--target-shell": ([None, None, "1"], ["0", "5", "2.5"] + NASTY),
    "--mass": ([None, "sce", "scsa"], ["x"]),
    "--eps": ([None, None, "0.3", "1e300", "5e-324", "0.05"], ["0"] + NASTY),
    "--nleap": ([None, None, "1", "4"], ["0", "2.5", "1000000000000"] + NASTY),
}
SAMPLE_PROG = "python -m validation"  # the subcommand's, or the top-level parser's (a stray argument)


@st.composite
def sample_argv(draw):
    return _draw_argv(draw, SAMPLE_VALUES, ["--linear", "--json"], ["sample", "--no-progress"])


def _check_sample_summary(s):
    """Finite numbers where the summary promises them; the linear model's Γ_stat within 1e±3 of g|n|⁴
    per |n|² class (an exact equilibrium; a miss has probability < 1e-6 even for one sample of 2 modes)."""
    assert _finite(s["g"]) and 0 <= s["acceptance"] <= 1 and _finite(s["eps"], True) and s["nleap"] >= 1
    assert s["chains"] >= 1 and s["trajectories"] >= 1 and s["burn_in"] >= 0
    for row in s["shells"] + s["classes"]:
        assert _finite(row["gamma_static"], True) and _finite(row["variance"], True), row
        for k, v in row.items():
            assert v is None or _finite(v), (k, v)
    if s["linear"]:
        for row in s["classes"]:
            ratio = row["gamma_static"] / (s["g"] * row["n2"] ** 2)
            assert 1e-3 < ratio < 1e3, (row, ratio)


def _check_sample_outcome(rc, out, err, argv):
    if rc != 0:
        return _check_error(rc, out, err, SAMPLE_PROG)
    # stderr: at most the target-error pilot's estimate and the one-line R̂ warning (too few
    # trajectories to assess the errors, or R̂ above its threshold), nothing else
    lines = [x for x in err.splitlines() if not x.startswith("warning: split-R̂")]
    assert err.count("warning: split-R̂") <= 1, err
    assert lines == [] or "--target-error" in argv and len(lines) == 1 and "pilot" in lines[0], err
    if "--json" in argv:
        _check_sample_summary(_strict_json(out))
    else:
        lines = out.splitlines()
        assert lines[0].startswith("g=") and len(lines) >= 3
        for line in lines[2:]:
            assert _finite(float(line.split()[1]), True), line  # gamma_static


_TINY_SAMPLE = ["sample", "--no-progress", "--g", "0.5", "--nmax", "2", "--trajectories", "5", "--burn-in", "2"]


@settings(max_examples=EXAMPLES // 3, **FUZZ)
@given(sample_argv())
@example(_TINY_SAMPLE + ["--eps", "1e300", "--json"])  # every trajectory diverges (was: an overflow warning)
@example(_TINY_SAMPLE + ["--chains", "2", "--target-error", "1e-300"])  # (was: OverflowError)
@example(_TINY_SAMPLE + ["--eps", "5e-324"])  # ceil((π/2)/eps) leapfrog steps (was: a run without end)
@example(_TINY_SAMPLE + ["--nleap", "1000000000000"])  # (was: a run without end)
@example(_TINY_SAMPLE + ["--g", "5e-324", "--linear"])  # variance 1/(2g) beyond float64 (was: a warning)
@example(_TINY_SAMPLE + ["--nmax", "1000000000"])  # memory (was: MemoryError, or the machine's OOM killer)
@example(_TINY_SAMPLE + ["--g", "1e300"])  # g n_max^4 beyond float64 (was: refused after the run began)
@example(_TINY_SAMPLE + ["--out", "/nonexistent/x.npz"])  # (was: FileNotFoundError after the run)
@example(_TINY_SAMPLE + ["--checkpoint", "/dev/null/x"])  # (was: NotADirectoryError)
def test_sample_cli_fuzzed(argv):
    """Every combination: a valid result or one line and exit 2."""
    _check_sample_outcome(*_run_main(argv), argv)


#: argument -> (valid values of tiny runs, hostile values)
SAMPLE_API = {
    "g": ([0.0, 0.5, 2, 5e-324, np.float32(0.25), 1e20], [1e300, "0.5"] + HOSTILE),
    "nmax": ([1, 2, 3, np.int64(2)], [0, 10**6, 10**9, 2.0, 2.5, "3"] + HOSTILE),
    "chains": ([1, 2, 3], [0, 10**12, 2.0] + HOSTILE),
    "trajectories": ([1, 5, 30], [0, 10**15, 5.0] + HOSTILE),
    "burn_in": ([2, 5, 20], [1, 0, 2.5] + HOSTILE),
    "seed": ([0, 2**64, np.uint64(3)], [-5, 1.5] + HOSTILE),
    "workers": ([1], [0, 1.5] + HOSTILE),
    "target_error": ([None, None, 0.5, 1e-300], [0, 1e999] + HOSTILE),
    "target_shell": ([1], [0, 5, 1.5] + HOSTILE),
    "mass": (["sce", "scsa"], ["x", None, 1]),
    "eps": ([None, None, 0.3, 1e300, 5e-324], [0, "0.3"] + HOSTILE),
    "nleap": ([None, None, 1, 4], [0, 2.5, 10**12] + HOSTILE),
    "dealias": (["exact"], ["aliased", None]),
    "linear": ([False, False, True], []),
    "segment": ([100, 7, 1], [0, 2.5, None, -1]),
}


@st.composite
def sample_kwargs(draw):
    k = draw(st.sampled_from([0, 0, 1, 1, 2]))
    hostile = draw(st.sets(st.sampled_from([a for a, (_, bad) in SAMPLE_API.items() if bad]), min_size=k, max_size=k))
    return {a: draw(st.sampled_from(bad if a in hostile else valid)) for a, (valid, bad) in SAMPLE_API.items()}


_TINY_API = dict(g=0.5, nmax=2, chains=2, trajectories=5, burn_in=2, seed=0, workers=1, target_error=None,
                 target_shell=1, mass="scsa", eps=None, nleap=None, dealias="exact", linear=False, segment=100)


@settings(max_examples=EXAMPLES // 5, **FUZZ)
@given(sample_kwargs())
@example(dict(_TINY_API, eps=1e300))
@example(dict(_TINY_API, target_error=1e-300))
@example(dict(_TINY_API, eps=5e-324))
@example(dict(_TINY_API, segment=0))  # (was: a run without end)
@example(dict(_TINY_API, workers=10**9))  # no more processes than chains (was: a fork of 10^9 processes)
def test_sample_api_fuzzed(kw):
    """validation.sample: a result whose summary is strict JSON with finite Γ_stat (the linear
    model's within a loose bound of g|n|⁴), or ValueError; never another exception or a warning."""
    kw = dict(kw)
    g, nmax = kw.pop("g"), kw.pop("nmax")
    r = call_or_refused(sample, g, nmax, **kw)
    if r is None:
        return
    _check_sample_summary(_strict_json(dumps(r.summary())))
    assert r.chains == kw["chains"] and r.states.shape == (kw["chains"], 2 * nmax + 1, nmax + 1)
    assert r.trajectories <= kw["trajectories"] and (kw["target_error"] is not None or r.trajectories == kw["trajectories"])


# --------------------------------------------------------------------------------------
# report: --dry-run (the plan, every run's resolved parameters and the projected cost) in the
# default profile; the slow profile also runs tiny reports

REPORT_PROG = "python -m validation"
REPORT_VALUES = {
    "--g": ([None, "0.5", "0.05,5", "1e-300", "5e-324", "0.5 0.5", "1e20"],
            ["0", "0,1", "1e300", "0.5,,-1", "0x10"] + NASTY),
    "--nmax": ([None, "2", "3", "8", "20"], ["1", "1000000", "1000000000", "2.5", "inf"] + NASTY),
    "--workers": ([None, "1", "2", "1000000000"], ["0"] + NASTY),
    "--seed": ([None, "0", "18446744073709551616"], ["-5"] + NASTY),
    "--statics": ([None, "hmc", "langevin"], ["x"]),
}


#: real (not --dry-run) runs: tiny reports at n_max <= 3 only
REPORT_RUN_VALUES = dict(REPORT_VALUES, **{"--nmax": (["2", "3"], REPORT_VALUES["--nmax"][1]),
                                           "--g": (["0.5", "5", "1e-300"], REPORT_VALUES["--g"][1])})


@st.composite
def report_argv(draw, dry_run=True):
    """dry_run: always --dry-run; else a tiny report, with --dry-run one time in 5."""
    if dry_run:
        argv = _draw_argv(draw, REPORT_VALUES, ["--quick", "--tiny"], ["report", "--no-progress", "--dry-run"])
    else:
        argv = _draw_argv(draw, REPORT_RUN_VALUES, [], ["report", "--no-progress", "--tiny"])
        argv += ["--dry-run"] if draw(_one_in(5)) else []
    if draw(_one_in(20)):
        return argv  # no --out
    return argv + ["--out", draw(st.sampled_from(["OUT"] * 9 + ["/dev/null/x"]))]


def _check_report_outcome(rc, out, err, argv, outdir):
    if rc != 0:
        assert out == "" and err.count("\n") == 1 and err.endswith("\n"), (rc, err)
        assert rc == 2 and err.startswith((REPORT_PROG, "validation.report")) and ": error: " in err, (rc, err)
        return
    # stderr of a report that ran: its closing line only (nothing for a dry run)
    assert err == ("" if "--dry-run" in argv else f"report written to {os.path.join(outdir, 'report.md')}\n"), err
    if "--dry-run" in argv:
        lines = out.splitlines()
        assert len(lines) >= 2 and lines[-1].startswith("projected: ")
        for line in lines[:-1]:
            kind, *fields = line.split()
            assert kind in ("langevin", "hmc"), line
            for f in fields:
                v = f.split("=", 1)[1]
                if v[0].isdigit():  # a count or a step; only the burn-in may be 0 (equilibrium starts)
                    assert _finite(float(v), not f.startswith("burn=")), line
        words = lines[-1].split()
        assert _finite(float(words[1])) and _finite(float(words[words.index("min") - 1])), lines[-1]
        return
    import csv  # noqa: PLC0415
    with open(os.path.join(outdir, "table_statics.csv")) as f:
        rows = list(csv.DictReader(f))
    assert rows and all(_finite(float(r["gamma_stat"]), True) for r in rows)


def _run_report(argv, outdir):
    argv = [outdir if a == "OUT" else a for a in argv]
    return argv, _run_main(argv)


@settings(max_examples=EXAMPLES // 3, **FUZZ)
@given(report_argv())
def test_report_cli_fuzzed(tmp_path_factory, argv):
    """Every combination with --dry-run: the plan with finite numbers, or one line and exit 2."""
    outdir = str(tmp_path_factory.mktemp("fuzz"))
    argv, res = _run_report(argv, outdir)
    _check_report_outcome(*res, argv, outdir)


@pytest.mark.slow
@settings(max_examples=max(EXAMPLES // 30, 3), **FUZZ)
@given(report_argv(dry_run=False))
@example(["report", "--no-progress", "--tiny", "--g", "0.5", "--nmax", "2", "--out", "OUT"])  # (was: IndexError)
def test_report_cli_runs_fuzzed(tmp_path_factory, argv):
    """Tiny reports (n_max <= 3) as well: the tables with finite Γ_stat, or one line and exit 2.
    All examples share one output directory (its cache), so a repeated run only redraws."""
    outdir = str(tmp_path_factory.getbasetemp() / "fuzz-runs")
    argv, res = _run_report(argv, outdir)
    _check_report_outcome(*res, argv, outdir)


@pytest.mark.slow
def test_fuzz_long_profile_sample_report():
    """The fuzzed properties with 10x the examples (SCE_FUZZ_EXAMPLES, default 1500)."""
    run_long_fuzz_profile(__file__, "1500", "fuzzed and not runs_fuzzed")
