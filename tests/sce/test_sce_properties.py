"""Property-based tests (hypothesis) of the sce CLI and API over the whole input space.

Property: every call either returns a result that passes an independent check — the residual it
reports is below its tolerance AND the equation re-evaluated by a different method (scipy quad for
eq:cont integ eq, a direct lattice sum for eq:disc integ eq and the SCSA) or a known limit holds —
or it stops with a ValueError (API) / a one-line message and exit status 2 (CLI).  Never a
traceback, never a warning (warnings are errors here), never a non-finite number where one is
promised, and JSON is always strict.

The default profile runs a bounded number of examples; the ``slow`` tests rerun the same
properties with many more.
"""
import contextlib
import io
import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from sce import fit_cubic_quartic, regime, solve_continuous, solve_lattice
from sce.continuous import GAMMA_C
from sce.physical import K_B, make_sheet
from sce.screened import solve_screened_continuous, solve_screened_lattice
from sce.solve import main, run

Y_STAR = math.sqrt(math.pi / 2)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
LONG = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# --- inputs ----------------------------------------------------------------------------------
G_SPECIAL = [0.0, 5e-324, 1e-300, 1e-12, 1e-3, 0.1, GAMMA_C / 20, 1.0, 1e3, 1e12, 1e300, -1.0, -0.0, -5e-324,
             math.inf, -math.inf, math.nan, "0.1", "abc", "", None, True, [0.1]]
G_ANY = st.one_of(st.sampled_from(G_SPECIAL), st.floats(-300, 300).map(lambda e: 10.0**e))
NMAX_SPECIAL = [1, 2, 3, 10, 20, 10**6, 10**9, math.inf, 2.5, 0, -1, math.nan, 1e400, "abc", "20", True, 20.0]
NMAX_ANY = st.one_of(st.sampled_from(NMAX_SPECIAL), st.integers(1, 10**12))
N_ITEM = st.one_of(st.sampled_from([1.0, 2.0, 2.0, 0.5, 1e-100, 1e-300, 5e-324, 1e300, 0.0, -1.0, math.nan, math.inf,
                                    7.25, 1e6]), st.floats(-3, 9).map(lambda e: 10.0**e))


@contextlib.contextmanager
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):  # numpy's own default
            yield


def one_line(msg):
    assert msg and "\n" not in str(msg).strip() and "Traceback" not in str(msg), msg


def solved_or_refused(fn, *args, **kwargs):
    """fn(*args, **kwargs) with warnings as errors, or None when it refuses the input with a one-line
    ValueError."""
    try:
        with no_warnings():
            return fn(*args, **kwargs)
    except ValueError as e:
        one_line(e)
        return None


# --- independent rechecks ----------------------------------------------------------------------
def _quad_log(f, a, b):
    """∫_a^b f(u) du by scipy quad on the pieces [0, ½, 1, 2, 4, …] of u (integrands decay in u)."""
    e = [a] + [x for x in (0.5 * 2.0**j for j in range(10)) if a < x < b] + [b]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # quad's round-off notes; the comparison judges the result
        return sum(quad(f, lo, hi, epsabs=0, epsrel=1e-13, limit=200)[0] for lo, hi in zip(e[:-1], e[1:]))


def integral_rhs(gamma, g, nmax, n):
    """The right-hand side of eq:cont integ eq over n³, by scipy quad in u = |ln(k/n)|:

        g n + (3π/8) [ ∫₀^∞ e^{-3u} / y(n e^{-u}) du + ∫₀^{ln(n_max/n)} e^{-u} / y(n e^{u}) du ],

    y(k) = Γ(k)/k³ (which keeps every factor a normal number).  Below k0 = max(n e^{-80}, 1e-102) (k0³
    still a normal float64) y is √(π/2); for n_max = ∞ the tail beyond K = 1e10 n is the local power law
    Γ ∝ k^p, p from Γ(K/2) and Γ(K).  Compare with y(n)."""
    y = lambda k: gamma(k) / k**3
    u_lo = max(0.0, min(80.0, math.log(n / 1e-102)))
    lo = _quad_log(lambda u: math.exp(-3 * u) / y(n * math.exp(-u)), 0, u_lo) + math.exp(-3 * u_lo) / (3 * Y_STAR)
    top = nmax
    tail = 0.0
    if math.isinf(nmax):
        top = 1e10 * n
        if g > 0:
            top = min(top, 0.5 * (1e300 / g) ** 0.25)
        p = math.log2(gamma(top) / gamma(top / 2))
        tail = (n / top) / ((p - 2) * y(top))  # n⁴ ∫_K^∞ k dk/(Γ(K)(k/K)^p) over n³
    up = _quad_log(lambda u: math.exp(-u) / y(n * math.exp(u)), 0, math.log(top / n)) if top > n else 0.0
    return g * n + 3 * math.pi / 8 * (lo + up + tail)


def check_continuous(sol, g, nmax):
    assert sol.residual <= 1e-11
    ref = nmax if math.isfinite(nmax) else (1 / g if g > 0 else 1.0)
    scale = min(ref, 1 / g) if g > 0 else ref
    pts = {min(1.0, ref), 0.3 * scale, min(scale, ref)} | ({float(nmax)} if math.isfinite(nmax) else set())
    for n in sorted(p for p in pts if p >= 1e-90):  # Γ(n) ≈ √(π/2) n³ a normal float64
        gam = sol.gamma(n)
        assert math.isfinite(gam) and gam > 0
        assert integral_rhs(sol.gamma, g, nmax, n) / (gam / n**3) == pytest.approx(1, abs=2e-9), n
    # the nonlinear limit Γ/n³ -> √(π/2) for n << min(n_max, 1/g)
    if scale >= 1e-84:
        assert sol.gamma(1e-6 * scale) / (1e-6 * scale) ** 3 == pytest.approx(Y_STAR, rel=1e-6)
    if math.isfinite(nmax):
        gn, top = g * nmax, float(nmax)
        # the boundary condition y'(0) + 3y(0) = 4 g n_max: d ln Γ/d ln n = 4 g n_max⁴/Γ(n_max) at the cut-off
        assert sol.local_exponent(top) == pytest.approx(4 * g * top**4 / sol.gamma(top), rel=1e-9, abs=1e-12)
        if gn >= 1e6:  # the linear limit at the cut-off: Γ = g n⁴ (1 + O(γ⁻²))
            assert abs(sol.gamma(top) / (g * top**4) - 1) <= max(1 / gn / gn, 1e-12)


def lattice_rhs_direct(gam, g, nmax, mask, modes, screened=False):
    """The right-hand side of eq:disc integ eq (or of the SCSA) at ``modes`` by direct summation
    over the lattice (no FFT); the SCSA bubble P(m) also by direct summation over a."""
    r = np.arange(-nmax, nmax + 1)
    nx, ny = np.meshgrid(r, r, indexing="ij")
    lx, ly, gl = nx[mask], ny[mask], gam[mask]

    def bubble(mx, my):
        ax, ay = mx - lx, my - ly  # m − a must be on the lattice, a ≠ 0, m
        on = (np.abs(ax) <= nmax) & (np.abs(ay) <= nmax)
        on &= mask[np.clip(ax + nmax, 0, 2 * nmax), np.clip(ay + nmax, 0, 2 * nmax)]
        on &= ~((ax == 0) & (ay == 0))
        c4 = (lx * my - ly * mx).astype(float) ** 4
        return 0.25 * np.sum(c4[on] / gl[on] / gam[ax[on] + nmax, ay[on] + nmax])  # Γ_a Γ_{m−a} may overflow

    out = []
    for x, y in modes:
        mx, my = x - lx, y - ly
        keep = ~((mx == 0) & (my == 0))
        m4 = (mx * mx + my * my).astype(float) ** 2
        w = m4.copy()
        if screened:
            w = w + np.array([bubble(a, b) for a, b in zip(mx, my)])
        c4 = (x * ly - y * lx).astype(float) ** 4
        out.append(g * float(x * x + y * y) ** 2 + 0.5 * np.sum(c4[keep] / gl[keep] / w[keep]))
    return np.array(out)


def check_lattice(sol, g, nmax, screened=False):
    assert sol.residual <= 1e-12 if not screened else sol.residual <= 1e-10
    v = sol.values
    mask = np.isfinite(v)
    assert np.all(v[mask] > 0)
    modes = [(1, 0), (nmax, 0), (1, 1) if mask[nmax + 1, nmax + 1] else (0, 1)]
    rhs = lattice_rhs_direct(np.where(mask, v, 1.0), g, nmax, mask, modes, screened)
    got = np.array([sol.gamma(x, y) for x, y in modes])
    np.testing.assert_allclose(rhs, got, rtol=1e-11 if not screened else 1e-9)


# --- API ------------------------------------------------------------------------------------------
def prop_solve_continuous(g, nmax):
    sol = solved_or_refused(solve_continuous, g, nmax)
    if sol is not None:
        check_continuous(sol, float(g), float(nmax))


@pytest.mark.slow
@settings(FAST, max_examples=25)
@given(G_ANY, NMAX_ANY)
@example(1e-300, math.inf)  # Γ at the scale 1/g = 1e300 overflows float64: refused
@example(0.0, 10**101)  # Γ(n_max) ~ n_max³ overflows: refused
@example(1e51, 1)  # the scale 1/g 51 decades below n_max
def test_solve_continuous_property(g, nmax):
    prop_solve_continuous(g, nmax)


@pytest.mark.parametrize("nmax", [1, 2, 20, 10**9, math.inf])
def test_continuous_at_gamma_c_is_the_fixed_point(nmax):
    """γ = g n_max = γ_c: Γ = √(π/2) n³ exactly (the fixed point of the ODE form)."""
    g = GAMMA_C / nmax if math.isfinite(nmax) else 0.0
    sol = solve_continuous(g, nmax)
    n = np.geomspace(1e-3, nmax if math.isfinite(nmax) else 1e6, 9)
    np.testing.assert_allclose(sol.gamma(n) / n**3, Y_STAR, rtol=1e-12)


@FAST
@given(G_ANY, st.one_of(st.integers(1, 7), st.sampled_from([0, 2.5, math.inf, "abc", 4096, 40000])),
       st.sampled_from(["box", "disk", "hex", None]))
@example(0.1, 1, "box")  # no Newton step length lowers the max norm from the start: the rescue iteration
def test_solve_lattice_property(g, nmax, kind):
    sol = solved_or_refused(solve_lattice, g, nmax, kind)
    if sol is not None:
        check_lattice(sol, float(g), int(nmax))


@settings(max_examples=8, deadline=None, derandomize=True)
@given(st.sampled_from([0.0, 5e-324, 1e-3, 0.5, 1e6, 1e290, -1.0, math.nan]), st.sampled_from([1, 2, 3]),
       st.sampled_from(["box", "disk"]))
def test_solve_screened_lattice_property(g, nmax, kind):
    sol = solved_or_refused(solve_screened_lattice, g, nmax, kind)
    if sol is not None:
        check_lattice(sol, float(g), nmax, screened=True)


@FAST
@given(st.one_of(st.sampled_from([-1.0, math.nan, math.inf, "x", None]), st.just(0.0)),
       st.sampled_from([math.inf, 0, 2.5, -3, "abc"]))
def test_solve_screened_continuous_bad_input(g, nmax):
    """Bad g or n_max (and g = 0 without a cut-off, which has no solution) is a one-line ValueError,
    before any solving."""
    with pytest.raises(ValueError) as e:
        solve_screened_continuous(g, nmax)
    one_line(e.value)


@settings(max_examples=4, deadline=None, derandomize=True)
@given(st.sampled_from([0.05, 2.0, 1e3]), st.sampled_from([2, 3, math.inf]), st.booleans())
def test_solve_screened_continuous_property(g, nmax, screened):
    """A solve (coarse grid: h = 0.2, 32 angles) meets its tolerance; without screening it reproduces
    eq:cont integ eq as solved by the independent ODE form of ``solve_continuous`` (to the coarse
    grid's accuracy), with screening it lies below it (the screening lowers Γ)."""
    n = np.array([1.0, 2.0])
    with no_warnings():
        s = solve_screened_continuous(g, nmax, n_range=(1.0, 2.0), screened=screened, h=0.2, n_ang=32)
    assert s.residual <= 1e-10
    sce = solve_continuous(g, nmax).gamma(n)
    if screened:
        assert np.all(s.gamma(n) < sce)
    else:
        np.testing.assert_allclose(s.gamma(n), sce, rtol=5e-7)


def test_solve_screened_continuous_at_huge_g():
    """g = 1e290: the bubble P ~ 1/Γ² underflows to 0 near 2 n_max; no warning, and Γ = g n⁴ (1 + O(g⁻²))
    to the coarse grid's accuracy."""
    n = np.array([1.0, 2.0])
    with no_warnings():
        s = solve_screened_continuous(1e290, 2, n_range=(1.0, 2.0), h=0.2, n_ang=32)
    assert s.residual <= 1e-10
    np.testing.assert_allclose(s.gamma(n), 1e290 * n**4, rtol=1e-8)


@pytest.mark.slow
def test_solve_screened_continuous_default_grid_rechecks():
    """The default grid: without screening eq:cont integ eq to 1e-8."""
    with no_warnings():
        s = solve_screened_continuous(2.0, 3, n_range=(1.0, 3.0), screened=False)
    assert s.residual <= 1e-10
    n = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(s.gamma(n), solve_continuous(2.0, 3).gamma(n), rtol=1e-8)


def prop_run(g, nmax, n, lattice):
    res = solved_or_refused(run, g, nmax, n=n, lattice=lattice, discrete=False)
    if res is None:
        return
    data = json.loads(res.json(), parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
    assert data["continuous"]["residual"] <= 1e-11
    ns = [m["n"] for m in data["modes"]]
    assert ns == [float(v) for v in n]
    for m in data["modes"]:
        for k in ("gamma_continuous", "structure_factor"):
            assert isinstance(m[k], float) and math.isfinite(m[k]) and m[k] > 0, (k, m)
        # d ln Γ/d ln n: 0 <= · <= 4 (below 3 on the lower branch, 0 at the cut-off for g = 0)
        assert isinstance(m["local_exponent"], float) and -1e-12 <= m["local_exponent"] <= 4 + 1e-9
    k = max(ns)
    assert integral_rhs(res.continuous.gamma, float(g), float(nmax), k) / (res.continuous.gamma(k) / k**3) == \
        pytest.approx(1, abs=2e-9)
    for line in res.table().splitlines():
        if not line.startswith("#"):
            assert "nan" not in line and "inf" not in line, line


@FAST
@given(st.one_of(st.sampled_from(G_SPECIAL), st.floats(-300, 12).map(lambda e: 10.0**e)),
       st.sampled_from([1, 2, 8, 10**6, 10**9, math.inf, 2.5]),
       st.lists(N_ITEM, min_size=1, max_size=6), st.sampled_from(["box", "disk"]))
@example(0.1, 20, [5e-324], "box")  # Γ(n) underflows to 0 below n = 1e-100: refused
@example(1e-300, math.inf, [1.0], "box")
@example(0.0, 1, [1e-100], "box")  # the smallest n allowed
def test_run_property(g, nmax, n, lattice):
    prop_run(g, nmax, n, lattice)


@FAST
@given(st.lists(st.sampled_from([0.0, -1.0, math.nan, math.inf, 1e-300, 5e-324]), min_size=1, max_size=3))
def test_run_rejects_bad_n(bad):
    with pytest.raises(ValueError) as e:
        run(0.1, 20, n=[1.0] + bad + [2.0])
    one_line(e.value)


SI_VALID = dict(E=1e9, h=1e-6, kappa=3e-12, T=300.0, L=1e-3, a=1e-5, alpha=2.0)
SI_ODD = st.sampled_from([0.0, -1.0, 1e300, 1e-300, math.nan, math.inf, 5e-324, "abc"])


@FAST
@given(st.dictionaries(st.sampled_from(sorted(SI_VALID)), SI_ODD, max_size=3), st.sampled_from([None, "graphene"]))
@example({"E": 1e300}, "graphene")  # l_xi underflows to 0: refused
@example({"E": 1e-300}, "graphene")  # g overflows: refused
def test_make_sheet_property(odd, material):
    vals = dict(SI_VALID if material is None else {}, **odd)
    s = solved_or_refused(make_sheet, material, **vals)
    if s is None:
        return
    assert isinstance(s.nmax, int) and s.nmax >= 1 and math.isfinite(s.g) and s.g >= 0
    # eq:g definition, from the sheet's own SI values
    g = (2 * math.pi) ** 2 * s.kappa / math.sqrt(2 * K_B * s.T * s.E * s.h * s.L**2)
    assert s.g == pytest.approx(g, rel=1e-12)
    assert s.nmax == math.floor(s.L / (2 * s.a) * (1 + 1e-12)) or s.nmax == math.floor(s.L / (2 * s.a))
    for v in (s.xi_length, s.time_bar):
        assert v is None or (math.isfinite(v) and v > 0)


@FAST
@given(st.floats(1e-6, 1e6), st.floats(1e-6, 1e6),
       st.lists(st.floats(0.01, 1e4), min_size=2, max_size=30, unique=True))
def test_fit_recovers_an_exact_cubic_quartic(C, A, n):
    n = np.array(n)
    if np.ptp(np.log(n)) < 0.5:  # nearly coincident points: n³ and n⁴ are not distinguishable in float64
        return
    f = fit_cubic_quartic(n, C * n**3 + A * n**4)
    resid = (f.C * n**3 + f.A * n**4) / (C * n**3 + A * n**4) - 1
    assert np.max(np.abs(resid)) < 1e-9


@pytest.mark.parametrize("n, gam", [([1.0], [1.0]), ([1, 2], [1, math.nan]), ([0, 1], [1, 2]), ([1, 2], [1, -1]),
                                    ([1, 2, 3], [1, 2]), ([-1, 2], [1, 2]), ([1, math.inf], [1, 2])])
def test_fit_bad_input(n, gam):
    with pytest.raises(ValueError) as e:
        fit_cubic_quartic(n, gam)
    one_line(e.value)


@FAST
@given(G_ANY, NMAX_ANY)
def test_regime_is_the_papers_rule(g, nmax):
    r = solved_or_refused(regime, g, nmax)
    if r is None:
        return
    g, nmax = float(g), float(nmax)
    assert r == ("linear" if g >= 1 else "nonlinear" if g <= 2 / nmax else "intermediate")


# --- CLI (in process) ------------------------------------------------------------------------------
def cli(argv):
    """``main(argv)`` with warnings as errors: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with no_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
    return code, out.getvalue(), err.getvalue()


def check_cli(argv):
    code, out, err = cli(argv)
    if code == 2:
        assert out == "" and err.startswith("sce-solve: error: ") and err.count("\n") == 1, (argv, err)
        return
    assert code == 0 and err == "", (argv, code, err)
    if "--json" in argv:
        data = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
        assert data["continuous"]["residual"] <= 1e-11
        g = data["g"]
        nmax = math.inf if data["nmax"] == "inf" else data["nmax"]
        sol = solve_continuous(g, nmax)
        for m in data["modes"]:
            assert m["gamma_continuous"] == sol.gamma(m["n"]) and math.isfinite(m["structure_factor"])
            for k in ("gamma_discrete_shell", "gamma_discrete_axis", "gamma_scsa_continuous"):
                assert m.get(k) is None or (math.isfinite(m[k]) and m[k] > 0)
        if data.get("discrete"):
            assert data["discrete"]["residual"] <= 1e-12
        k = max(m["n"] for m in data["modes"])
        assert integral_rhs(sol.gamma, g, nmax, k) / (sol.gamma(k) / k**3) == pytest.approx(1, abs=2e-9)
    else:
        for line in out.splitlines():
            if not line.startswith("#"):
                assert "nan" not in line and "inf" not in line, line


G_TEXT = st.one_of(st.sampled_from(["0", "5e-324", "1e-300", "0.1", "1", "1e12", "1e300", "-1", "-0", "inf", "nan",
                                    "abc", "", "1e400", "0x10", " 0.5 "]),
                   st.floats(-300, 300).map(lambda e: f"{10.0**e:.17g}"))
NMAX_TEXT = st.sampled_from(["1", "2", "3", "8", "1000000", "1000000000", "inf", "Infinity", "2.5", "0", "-4", "nan",
                             "abc", "1e3", "20.0", "1e400"])
N_TEXT = st.lists(st.sampled_from(["1", "2", "2", "0.5", "1e-100", "1e-300", "5e-324", "1e300", "0", "-1", "nan",
                                   "inf", "x", "", "3", "1e6"]), min_size=1, max_size=4).map(",".join)


@st.composite
def argv_sce(draw):
    argv = []
    if draw(st.booleans()):
        argv += ["--g", draw(G_TEXT)]
    if draw(st.booleans()):
        argv += ["--nmax", draw(NMAX_TEXT)]
    if draw(st.booleans()):
        argv += ["--n", draw(N_TEXT)]
    argv += draw(st.sampled_from([[], ["--lattice", "disk"], ["--lattice", "hex"], ["--no-discrete"]]))
    argv += draw(st.sampled_from([[], ["--json"]]))
    return argv


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(argv_sce())
@example(["--g", "1e119", "--nmax", "1000000000"])  # Γ² of the fit's normal equations exceeds float64 unless scaled
@example(["--g", "0.1", "--nmax", "1"])  # the box lattice at n_max = 1 needs the rescue iteration
def test_cli_property(argv):
    check_cli(argv)


SI_TEXT = st.sampled_from(["0", "-1", "1e300", "1e-300", "nan", "inf", "abc", "5e-324"])


@st.composite
def argv_physical(draw):
    vals = {"E": "1e9", "h": "1e-6", "kappa": "3e-12", "T": "300", "L": "1e-3", "a": "1e-5", "alpha": "2"}
    material = draw(st.sampled_from([None, "graphene", "aluminium", "lipid-bilayer", "unobtainium"]))
    argv = [] if material is None else ["--material", material]
    base = {} if material else vals
    for k in draw(st.lists(st.sampled_from(sorted(vals)), max_size=2, unique=True)):
        base[k] = draw(SI_TEXT)
    for k, v in base.items():
        argv += [f"--{k}", v]
    return argv + ["--no-discrete", "--n", "1,2"] + draw(st.sampled_from([[], ["--json"]]))


@FAST
@given(argv_physical())
def test_cli_physical_property(argv):
    check_cli(argv)


@pytest.mark.slow
@settings(max_examples=6, deadline=None)
@given(st.sampled_from(["scsa", "both"]), st.sampled_from(["0.5", "1e6", "0", "1e-300"]),
       st.sampled_from(["1", "2", "3", "inf"]))
@example("scsa", "1e290", "2")  # the bubble underflows to 0: its edge extrapolation is −∞, not NaN
def test_cli_theory_property(theory, g, nmax):
    check_cli(["--g", g, "--nmax", nmax, "--theory", theory, "--json"])


@pytest.mark.parametrize("argv", [["--g", "5e-324", "--nmax", "inf", "--json"], ["--g", "1e300", "--nmax", "1"],
                                  ["--g", "0", "--nmax", "1000000000", "--n", "1,1e9,2,2"], ["--g", "nan"],
                                  ["--g", "0.1", "--n", "5e-324"]])
def test_cli_subprocess(argv):
    """Real processes, warnings as errors: exit 0 with strict output, or 2 with one line."""
    r = subprocess.run([sys.executable, "-W", "error", "-m", "sce.solve", *argv], capture_output=True, text=True)
    if r.returncode == 2:
        assert r.stdout == "" and r.stderr.count("\n") == 1 and r.stderr.startswith("sce-solve: error: ")
    else:
        assert r.returncode == 0 and r.stderr == "", r.stderr
        if "--json" in argv:
            json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
        assert all("nan" not in l and "inf" not in l for l in r.stdout.splitlines() if not l.startswith("#"))


# --- the long profile ------------------------------------------------------------------------------
@pytest.mark.slow
@LONG
@given(G_ANY, NMAX_ANY)
def test_solve_continuous_property_long(g, nmax):
    prop_solve_continuous(g, nmax)


@pytest.mark.slow
@LONG
@given(argv_sce())
def test_cli_property_long(argv):
    check_cli(argv)


@pytest.mark.slow
@LONG
@given(st.one_of(st.sampled_from(G_SPECIAL), st.floats(-300, 12).map(lambda e: 10.0**e)),
       st.sampled_from([1, 2, 8, 10**6, 10**9, math.inf, 2.5]),
       st.lists(N_ITEM, min_size=1, max_size=6), st.sampled_from(["box", "disk"]))
def test_run_property_long(g, nmax, n, lattice):
    prop_run(g, nmax, n, lattice)
