"""Properties of `build_spec`, `simulate` and ``python -m validation simulate`` over their inputs:
the linear model's default rules against its exact solution, and fuzzed arguments (hypothesis):
either a valid result (strict JSON, finite numbers where promised) or a one-line message with
exit status 2 (ValueError in the API), never a traceback, a warning or a NaN where a number is
promised."""
import math

import numpy as np
import pytest
from pathlib import Path
from conftest import call_or_refused, run_long_fuzz_profile

from validation import build_spec, simulate


# --------------------------------------------------------------------------------------
# the linear model: its defaults follow from the exactness of the etd step


def test_linear_default_dt_and_burn_in():
    """etd --linear: dt = the largest power of 2 <= 0.1 / max(g n_max^4, 1 + g), no burn-in."""
    s = build_spec(1.0, 6, linear=True, time=40)
    assert s.dt == 2.0**-14 and s.burn_in_steps == 0 and s.steps == 40 * 2**14
    for g, nmax in ((1.0, 6), (0.3, 2), (1e-6, 3), (1e-12, 1), (50.0, 4)):
        dt = build_spec(g, nmax, linear=True).dt
        bound = 0.1 / max(g * nmax**4, 1 + g)
        assert math.log2(dt) == int(math.log2(dt)) and dt <= bound < 2 * dt
    with pytest.raises(ValueError, match="no mode would move"):  # g|n|^4 dt below float64's resolution
        build_spec(5e-324, 1, linear=True)
    # the rules of the other integrators and of the nonlinear model keep their burn-in
    assert build_spec(1.0, 6, linear=True, integrator="euler").burn_in_steps > 0
    assert build_spec(1.0, 6).burn_in_steps > 0


def test_linear_defaults_reproduce_the_exact_solution():
    """With the default dt and no burn-in the linear run is exact: <|xi_n|^2> = 1/(2 g|n|^4) and
    C_n(t) = exp(-g|n|^4 t) per |n|^2 class, within 5 standard errors."""
    g = 1.0
    r = simulate(g, 3, linear=True, time=16, realizations=8, seed=5)
    assert r.burn_in_steps == 0
    n4 = r.n2class.labels.astype(float) ** 2
    z = (r.n2class.variance - 1.0 / (2 * g * n4)) / r.n2class.variance_err
    assert np.all(np.abs(z) < 5), z
    ok = np.isfinite(r.n2class.gamma_dynamic)
    assert ok.all()  # the default dt resolves every class's decay
    zd = (r.n2class.gamma_dynamic - g * n4) / r.n2class.gamma_dynamic_err
    assert np.all(np.abs(zd) < 5), zd


# --------------------------------------------------------------------------------------
# fuzzed arguments: a valid result or a one-line message with exit status 2

import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

from hypothesis import HealthCheck, example, given, settings, strategies as st  # noqa: E402

from sce.cli_util import dumps  # noqa: E402
from validation import BlowUpError  # noqa: E402
from validation.cli import main  # noqa: E402

ROOT = str(Path(__file__).resolve().parents[2])
PROG = "python -m validation simulate"
NASTY = ["nan", "inf", "-inf", "text", "", "1e999", "0x10", "-1"]
#: option -> (valid values of tiny runs: n_max <= 4, at most ~1000 steps; hostile values); one of
#: --time, --steps is always given (the default duration is thousands of steps)
CLI_VALUES = {
    "--g": (["0", "0.5", "2", "5e-324", "1e-300", "-0.0", "0.013", "1e85"], ["1e300", "3e150", "1e88", "-2"] + NASTY),
    "--nmax": (["1", "2", "3", "4"], ["0", "1000000", "1000000000", "2.5", "inf"] + NASTY),
    "--dt": ([None, None, None, "0.001", "0.000244140625", "0.5", "1000"], ["0", "1e-300", "5e-324", "1e-93"] + NASTY),
    "--time": (["0.02", "0.1"], ["1e300", "0", "1e-300"] + NASTY),
    "--steps": (["3", "50", "300"], ["2", "0", "100000000000000000000"] + NASTY),
    "--realizations": (["1", "2", "3"], ["0", "1000000000000"] + NASTY),
    "--workers": (["1"], ["0"] + NASTY),
    "--seed": (["0", "1", "18446744073709551616"], ["-5"] + NASTY),
    "--burn-in": (["0", "0.01"], ["1e300", "1e-300"] + NASTY),
    "--integrator": ([None, "etd", "euler"], ["rk4"]),
    "--dealias": ([None, "exact", "aliased"], ["none"]),
    "--operator": ([None, None, None, None, "sce", "bare"], ["x"]),
    "--control-rate": ([None, None, None, None, None, "1.0", "0.3"], ["0", "1e-300", "-1"] + NASTY),
    "--target-class": ([None, None, None, None, "1", "2"], ["3", "0", "1.5"] + NASTY),
}
FLAGS = ["--linear", "--json", "--richardson", "--control"]


def _run_main(argv):
    """(exit status, stdout, stderr) of validation.cli.main, warnings raised as errors."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        warnings.simplefilter("error")
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def _strict_json(text):
    def bad(token):
        raise AssertionError(f"non-strict JSON token {token}")
    return json.loads(text, parse_constant=bad)


def _check_summary(s, linear, richardson=False):
    """Finite numbers where the summary promises them (Γ_stat > 0 unless extrapolated: 2X(dt/2) -
    X(dt) of a short noisy run can have either sign); the linear etd model's exact variance (euler's
    is not: at the paper's dt and large g n_max it is linearly unstable)."""
    for k in ("g", "dt"):
        assert isinstance(s[k], float) and math.isfinite(s[k]), (k, s[k])
    assert s["steps"] >= 3 and s["burn_in_steps"] >= 0 and s["realizations"] >= 1
    for row in s["shells"] + s["classes"]:
        assert isinstance(row["gamma_static"], float) and math.isfinite(row["gamma_static"]), row
        assert richardson or row["gamma_static"] > 0, row
        for k, v in row.items():
            assert v is None or isinstance(v, (int, float)) and math.isfinite(v), (k, v)
    for k, v in s.get("control", {}).items():  # the control variate's block: strict JSON numbers
        assert v is None or isinstance(v, (int, float)) and math.isfinite(v), (k, v)
    if linear and s["integrator"] == "etd" and not richardson:  # Gamma_stat = g|n|^4 per class: a loose bound (P(miss) ~ 1e-6 for 2 modes)
        for row in s["classes"]:
            ratio = row["gamma_static"] / (s["g"] * row["n2"] ** 2)
            assert 1e-3 < ratio < 1e3, (row, ratio)


def _check_outcome(rc, out, err, argv):
    if rc == 0:
        assert err == "", err
        if "--json" in argv:
            _check_summary(_strict_json(out), "--linear" in argv, "--richardson" in argv)
        else:
            lines = out.splitlines()
            assert lines[0].startswith("g=") and len(lines) >= 3
            for line in lines[2:]:
                if line.startswith("control variate, class"):  # its own line (the control variate)
                    assert math.isfinite(float(line.split("gamma_static ")[1].split()[0])), line
                    continue
                assert math.isfinite(float(line.split()[1])), line  # gamma_static
        return
    assert out == "" and err.count("\n") == 1 and err.endswith("\n"), (rc, err)
    if rc == 1:
        assert "blew up" in err, err
    else:
        assert rc == 2 and err.startswith(PROG.rsplit(" ", 1)[0]) and ": error: " in err, (rc, err)


def _one_in(n):
    """True with probability 1/n (integers(0, n - 1) == 0 would be drawn far more often)."""
    return st.sampled_from([False] * (n - 1) + [True])


@st.composite
def cli_argv(draw):
    argv = ["simulate", "--no-progress"]
    k = draw(st.sampled_from([0, 0, 1, 1, 2]))
    hostile = draw(st.sets(st.sampled_from(sorted(CLI_VALUES)), min_size=k, max_size=k))
    either = draw(st.sampled_from(["--time", "--steps"]))  # exclusive (both: now and then)
    for opt, (valid, bad) in CLI_VALUES.items():
        v = draw(st.sampled_from(bad if opt in hostile else valid))
        if opt in ("--time", "--steps") and opt != either and not draw(_one_in(10)):
            v = None
        if v is not None:
            argv += [opt, v] if not v.startswith("-") else [f"{opt}={v}"]
    argv += [f for f in FLAGS if draw(_one_in(3))]
    if draw(_one_in(20)):  # now and then a stray argument or a missing one
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(["--bogus", "5", "--g"])))
    return argv


@settings(max_examples=int(os.environ.get("SCE_FUZZ_EXAMPLES", 150)), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(cli_argv())
def test_simulate_cli_fuzzed(argv):
    """Every combination: a valid result or one line and exit 2 (1 for a blown-up integration)."""
    _check_outcome(*_run_main(argv), argv)


HOSTILE = [math.nan, math.inf, -math.inf, -1, -0.5, "text", None, [1], 10**400, True]
#: argument -> (valid values of tiny runs, hostile values)
API_VALUES = {
    "g": ([0.0, 0.5, 2, 5e-324, 1e-300, np.float32(0.25), 1e85], [1e300, 3e150, 1e88, "0.5x"] + HOSTILE),
    "nmax": ([1, 2, 3, 2.0, np.int64(3)], [0, 1e6, 1e9, 10**18, 2.5, "3"] + HOSTILE),
    "dt": ([None, None, 1e-3, 2.0**-12, 0.5], [0, 5e-324, 1e-300, 1e-93] + HOSTILE),
    "steps": ([50, 300.0, 3], [2, 0, 2**63, 2.5] + HOSTILE),
    "time": ([0.02, 0.1], [1e300, 0, 1e-300] + HOSTILE),
    "realizations": ([1, 2, 3], [0, 10**12, 2.5] + HOSTILE),  # HOSTILE has 10**400
    "workers": ([1], [0, 2.5] + HOSTILE),
    "batch": ([None, 1, 2, 5], [0, 10**12, 1.5] + HOSTILE),
    "burn_in": ([0, 0.01, None], [1e300, -1e-9] + HOSTILE),
    "seed": ([0, 7, 2**64, 16347841621347268350, np.uint64(3)], [-5, 1.5] + HOSTILE),
    "sample_every": ([1, 1, 2], [0, 1.5, 10**6] + HOSTILE),
    "max_lag": ([None, 0.01, 1.0], [0, 1e300, 1e-300] + HOSTILE),
    "fft_workers": ([1], [0] + HOSTILE),
    "p": ([16, 4], [3, 0, 1] + HOSTILE),
    "integrator": (["etd", "euler"], ["rk4", None, 1]),
    "dealias": (["exact", "aliased"], ["none", None]),
    "linear": ([False, False, True], []),
    "operator": ([None, None, None, "bare", "sce"], ["x", 1]),
    "control_class": ([0, 0, 0, 1, 2], [3, -1, 1.5, "1", 10**9] + HOSTILE),
    "control_rate": ([None, None, None, 2.0], [0, -1, 1e-300] + HOSTILE),
    "fit_window": ([(0.0, 2.0), (0.5, 1.0), [0, 3]],  # simulate's only
                   [(1, 0), (0, 0), (-1, 1), (0, math.inf), (math.nan, 1), "ab", (0, 1, 2), None, 5]),
}


@st.composite
def api_kwargs(draw):
    k = draw(st.sampled_from([0, 0, 1, 1, 2]))
    hostile = draw(st.sets(st.sampled_from([a for a, (_, bad) in API_VALUES.items() if bad]),
                           min_size=k, max_size=k))
    kw = {a: draw(st.sampled_from(bad if a in hostile else valid)) for a, (valid, bad) in API_VALUES.items()}
    either = ({"time", "steps"} & hostile) or {draw(st.sampled_from(["time", "steps"]))}
    if len(either) == 1 and not draw(_one_in(10)):  # exclusive (both: now and then)
        kw[({"time", "steps"} - either).pop()] = None
    return kw


def _check_spec(s, kw):
    assert math.isfinite(s.dt) and s.dt > 0 and s.dt * s.gamma_max >= 2.0**-52
    assert s.steps // s.sample_every >= 3 and 0 <= s.burn_in_steps and s.total_steps <= 2**62
    assert 1 <= s.batch and 1 <= s.levels and s.p % 2 == 0 and s.nmax == int(kw["nmax"])
    assert math.isfinite(s.gamma_max) and 0 <= s.gamma_nl < math.inf
    if kw["dt"] is not None:
        assert s.dt == float(kw["dt"])
    if kw["steps"] is None and kw["time"] is not None:
        assert s.steps == math.ceil(kw["time"] / s.dt - 1e-9)


@settings(max_examples=int(os.environ.get("SCE_FUZZ_EXAMPLES", 150)), deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(api_kwargs())
def test_build_spec_fuzzed(kw):
    """build_spec: a spec within its rules, or ValueError; never another exception or a warning."""
    kw = dict(kw)
    g, nmax = kw.pop("g"), kw.pop("nmax")
    del kw["fit_window"]  # simulate's only
    s = call_or_refused(build_spec, g, nmax, **kw)
    if s is None:
        return
    _check_spec(s, dict(kw, g=g, nmax=nmax))


@settings(max_examples=int(os.environ.get("SCE_FUZZ_EXAMPLES", 150)) // 3, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(api_kwargs())
@example(dict(g=0.0, nmax=1, dt=None, steps=None, time=0.02, realizations=1, workers=1, batch=None, burn_in=0,
              seed=0, sample_every=1, max_lag=None, fft_workers=10**400, p=16, integrator="etd", dealias="exact",
              linear=False, operator=None, control_class=0, control_rate=None, fit_window=(0.0, 2.0)))
# (was: a TypeError from scipy.fft, whose workers is a C int)
def test_simulate_fuzzed(kw):
    """simulate: a result whose summary is strict JSON with finite Γ_stat (the linear model's within
    a loose bound of g|n|^4), or ValueError (BlowUpError for an unstable dt)."""
    kw = dict(kw)
    g, nmax = kw.pop("g"), kw.pop("nmax")
    del kw["p"]  # build_spec's only
    fit_window = kw.pop("fit_window")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            r = simulate(g, nmax, fit_window=fit_window, **kw)
        except ValueError as e:
            assert "\n" not in str(e) and str(e)
            return
        except BlowUpError as e:
            assert "blew up" in str(e)
            return
    _check_summary(_strict_json(dumps(r.summary())), r.linear)
    assert r.fit_window == tuple(float(x) for x in fit_window)


@pytest.mark.parametrize("argv,rc", [
    (["--g", "0.5", "--nmax", "2", "--steps", "64", "--realizations", "2", "--json"], 0),
    (["--g", "1", "--nmax", "2", "--linear", "--time", "0.5", "--workers", "2", "--json"], 0),
    (["--g", "0.5", "--nmax", "3", "--steps", "64", "--burn-in", "0"], 0),  # progress bar on
    (["--g", "0.5", "--nmax", "1000000000"], 2),
    (["--g", "1e300", "--nmax", "2", "--steps", "10"], 2),
])
def test_simulate_subprocess_under_W_error(argv, rc, tmp_path):
    """Real processes with warnings as errors: a result or one line and exit 2, nothing else."""
    r = subprocess.run([sys.executable, "-W", "error", "-m", "validation", "simulate"] + argv, cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=ROOT), capture_output=True, text=True, timeout=120)
    assert r.returncode == rc, r.stderr
    if rc == 0:
        if "--json" in argv:
            _check_summary(_strict_json(r.stdout), "--linear" in argv)
        assert "Traceback" not in r.stderr and "Warning" not in r.stderr, r.stderr
    else:
        assert r.stdout == "" and r.stderr.count("\n") == 1 and ": error: " in r.stderr, r.stderr


@pytest.mark.slow
def test_fuzz_long_profile():
    """The fuzzed properties with 20x the examples (SCE_FUZZ_EXAMPLES, default 3000)."""
    run_long_fuzz_profile(__file__, "3000", "fuzzed")
