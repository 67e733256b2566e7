"""Tests of sce.lattice: the discrete SCE (eq:disc integ eq) on the box and disk lattices."""
import math

import numpy as np
import pytest

from sce.continuous import solve_continuous
from sce.errors import ConvergenceError
from sce.kernel import first_order_sum, get_lattice, lattice_sum
from sce.lattice import LatticeSolution, continuous_guess, residual_lattice, solve_lattice


def _dense_newton(g, nmax, kind):
    """Independent solve: direct O(N²) matrix W_nℓ = |n×ℓ|⁴/|n−ℓ|⁴ and Newton with the dense Jacobian."""
    lat = get_lattice(nmax, kind)
    sel = np.flatnonzero(lat.mask)
    x = lat.nx.ravel()[sel].astype(float)
    y = lat.ny.ravel()[sel].astype(float)
    mx = x[:, None] - x[None, :]
    my = y[:, None] - y[None, :]
    m2 = mx * mx + my * my
    W = np.where(m2 > 0, (x[:, None] * y[None, :] - y[:, None] * x[None, :]) ** 4 / np.where(m2 > 0, m2, 1) ** 2, 0)
    n4 = (x * x + y * y) ** 2
    gam = g * n4 + math.sqrt(math.pi / 2) * n4**0.75
    for _ in range(60):
        F = gam - g * n4 - 0.5 * W @ (1 / gam)
        if np.max(np.abs(F / gam)) < 1e-14:
            break
        J = np.eye(sel.size) + 0.5 * W / gam[None, :] ** 2
        gam = gam - np.linalg.solve(J, F)
    out = np.full(lat.shape, np.nan)
    out.ravel()[sel] = gam
    return out, float(np.max(np.abs(F / gam)))


@pytest.mark.parametrize("kind,nmax,g", [("box", 4, 0.0), ("box", 5, 0.3), ("disk", 6, 0.0), ("disk", 5, 2.0)])
def test_equals_dense_newton(kind, nmax, g):
    ref, res_ref = _dense_newton(g, nmax, kind)
    assert res_ref < 1e-13
    for symmetric in (True, False):
        sol = solve_lattice(g, nmax, kind, symmetric=symmetric)
        assert sol.residual <= 1e-12
        m = get_lattice(nmax, kind).mask
        assert np.max(np.abs(sol.values[m] / ref[m] - 1)) < 5e-12


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_symmetries_without_assuming_them(kind):
    # symmetric=False: nothing in the solve imposes D4; the result must have it to round-off
    sol = solve_lattice(0.1, 10, kind, symmetric=False)
    G = np.where(np.isnan(sol.values), 0.0, sol.values)
    scale = np.nanmax(sol.values)
    for img in (G.T, G[::-1, :], G[:, ::-1]):
        assert np.max(np.abs(img - G)) <= 1e-13 * scale
        m = G > 0
        assert np.max(np.abs(img[m] / G[m] - 1)) < 1e-12
    sym = solve_lattice(0.1, 10, kind)
    assert np.nanmax(np.abs(sym.values / sol.values - 1)) < 1e-12


@pytest.mark.parametrize("kind,nmax", [("box", 8), ("disk", 8), ("box", 3)])
def test_fft_residual_equals_direct(kind, nmax, rng):
    # the residual of eq:disc integ eq by FFT against the direct double sum, at a random positive Γ
    lat = get_lattice(nmax, kind)
    m = lat.mask
    n = np.sqrt(lat.n2.astype(float))
    gam = np.where(m, (0.5 + rng.random(lat.shape)) * (n**3 + 0.2 * n**4), np.nan)
    from sce.kernel import lattice_sum_direct

    from sce.kernel import symmetrize

    gsym = np.where(m, symmetrize(np.where(m, gam, 1.0)), np.nan)
    for g_, modes in ((gam, (False,)), (gsym, (False, True))):
        direct = (g_ - 0.2 * n**4 - 0.5 * lattice_sum_direct(1 / np.where(m, g_, 1), lat)) / g_
        for symmetric in modes:
            fft = residual_lattice(g_, 0.2, lat, symmetric=symmetric)
            # compare the right-hand sides ((1 − residual)·Γ), the residual itself being O(1) here
            assert np.max(np.abs((fft - direct)[m] / (1 - direct[m]))) < 1e-12
            assert np.all(np.isnan(fft[~m]))


def test_residual_is_independently_small():
    sol = solve_lattice(0.05, 12, "box")
    lat = get_lattice(12, "box")
    r = residual_lattice(sol.values, 0.05, lat)
    assert np.nanmax(np.abs(r)) <= 1e-12
    assert np.nanmax(np.abs(r)) == pytest.approx(sol.residual, rel=0.5, abs=1e-13)


def test_start_independent():
    # a different start (not the continuous solution) reaches the same solution
    lat = get_lattice(8, "disk")
    n = np.sqrt(lat.n2.astype(float))
    sol1 = solve_lattice(0.2, 8, "disk")
    sol2 = solve_lattice(0.2, 8, "disk", gamma0=np.where(lat.mask, 3 * n**3 + 1, 1.0))
    assert np.nanmax(np.abs(sol1.values / sol2.values - 1)) < 1e-12


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_large_g_first_order(kind):
    # Γ = g n⁴ + S/(2g) − T[S/ℓ⁸]/(4g³) + O(g⁻⁵), with S the lattice sum (eq:sum integ approx)
    nmax = 6
    lat = get_lattice(nmax, kind)
    m = lat.mask
    n2 = np.where(m, lat.n2, 1).astype(float)
    S = first_order_sum(nmax, kind)
    T2 = lattice_sum(np.where(m, S, 0) / n2**4, lat)
    first, second = [], []
    gs = [4.0, 8.0, 16.0, 32.0]
    for g in gs:
        sol = solve_lattice(g, nmax, kind)
        d1 = sol.values - g * n2**2 - S / (2 * g)
        first.append(np.nanmax(np.abs(d1[m]) / S[m]))
        second.append(np.nanmax(np.abs(d1[m] * g**3 + 0.25 * T2[m]) / T2[m]))
    first, second = np.array(first), np.array(second)
    # error of the first-order result is O(g⁻³): it falls 8× per doubling of g
    assert np.all(np.abs(first[:-1] / first[1:] / 8 - 1) < 0.1)
    # and its coefficient is −T[S/ℓ⁸]/4, with an O(g⁻²) remainder (4× per doubling)
    assert np.all(np.abs(second[:-1] / second[1:] / 4 - 1) < 0.15)
    assert second[-1] < 2e-3


@pytest.mark.parametrize("g", [0.0, 0.7])
def test_exact_smallest_disk(g):
    # disk n_max = 1: four modes; for n = (1,0) only ℓ = (0,±1) contribute, |n×ℓ|⁴ = 1, |n−ℓ|⁴ = 4,
    # so Γ = g + 1/(4Γ), Γ = (g + √(g² + 1))/2
    sol = solve_lattice(g, 1, "disk")
    exact = (g + math.sqrt(g * g + 1)) / 2
    assert np.allclose(sol.values[np.isfinite(sol.values)], exact, rtol=1e-13, atol=0)
    assert sol.shell_count[0] == 4


def test_nonconvergence_raises():
    with pytest.raises(ConvergenceError) as e:
        solve_lattice(0.1, 8, maxiter=1)
    assert e.value.residual > 1e-12 and e.value.iterations == 1


@pytest.mark.parametrize("g", [0.0, 0.3])
def test_solution_fields_and_shells(g):
    """The solution's fields, and its shells recomputed by a plain loop over the modes (with g > 0
    the box corners beyond n_max test the continuous guess's extension g(|n|⁴ − n_max⁴))."""
    nmax = 6
    sol = solve_lattice(g, nmax, "box")
    assert isinstance(sol, LatticeSolution) and sol.iterations >= 1
    lat = get_lattice(nmax, "box")
    assert np.isnan(sol.values[nmax, nmax]) and np.all(np.isfinite(sol.values[lat.mask]))
    assert sol.nx.shape == sol.values.shape and sol.nx[nmax + 2, nmax] == 2
    # axis values and gamma
    assert np.array_equal(sol.axis, [sol.gamma(n, 0) for n in range(1, nmax + 1)])
    assert sol.gamma(3, -2) == sol.values[nmax + 3, nmax - 2]
    assert np.allclose(sol.gamma(np.array([1, 2]), np.array([1, 0])), [sol(1, 1), sol(2, 0)])
    assert sol.structure_factor(1, 0) == pytest.approx(0.5 / sol.axis[0])
    for bad in ((0, 0), (7, 0), (1.5, 0)):
        with pytest.raises(ValueError):
            sol.gamma(*bad)
    # shells recomputed by a plain loop over modes
    cont = solve_continuous(g, nmax)
    kmax = int(round(math.sqrt(2) * nmax))
    acc = {k: [] for k in range(1, kmax + 1)}
    for x in range(-nmax, nmax + 1):
        for y in range(-nmax, nmax + 1):
            if (x, y) != (0, 0):
                r = math.hypot(x, y)
                gc = cont.gamma(min(r, nmax)) + g * (r**4 - min(r, nmax) ** 4)
                acc[round(r)].append((sol.gamma(x, y), gc))
    for k in range(1, nmax + 1):
        gs = np.array(acc[k])
        assert sol.shell_count[k - 1] == len(gs)
        assert sol.shell[k - 1] == pytest.approx(1 / np.mean(1 / gs[:, 0]), rel=1e-13)
        assert sol.anisotropy[k - 1] == pytest.approx(gs[:, 0].max() / gs[:, 0].min(), rel=1e-13)
        hm = 1 / np.mean(1 / gs[:, 1])
        assert sol.gamma_continuous_shell[k - 1] == pytest.approx(hm, rel=1e-12)
        assert sol.ratio_continuous[k - 1] == pytest.approx(sol.shell[k - 1] / hm, rel=1e-12)
    full = sol.shell_stats(kmax)
    assert len(full["k"]) == kmax and full["count"][-1] == len(acc[kmax])
    assert np.array_equal(full["shell"][:nmax], sol.shell)
    with pytest.raises(ValueError):
        sol.shell_stats(kmax + 1)
    # S on the axis
    assert sol.first_order_sum() is first_order_sum(nmax, "box")


def test_continuous_guess_beyond_nmax():
    # for |n| > n_max the continuous equation gives Γ(n) = Γ(n_max) + g (n⁴ − n_max⁴)
    lat = get_lattice(4, "box")
    gc, sol = continuous_guess(0.3, lat)
    assert gc[8, 8] == pytest.approx(sol.gamma(4.0) + 0.3 * (32.0**2 - 4.0**4), rel=1e-14)
    assert gc[7, 4] == pytest.approx(sol.gamma(3.0), rel=1e-14)


def test_discrete_near_continuous_at_large_n():
    # the continuum limit: at shells well inside the lattice, discrete/continuous -> 1
    sol = solve_lattice(0.1, 32, "disk")
    assert np.all(np.abs(sol.ratio_continuous[8:28] - 1) < 0.02)
    assert abs(sol.ratio_continuous[0] - 1) > 0.05  # the continuum is poor at n ~ 1


@pytest.mark.parametrize(
    "kw",
    [dict(g=-1, nmax=4), dict(g=float("nan"), nmax=4), dict(g=0.1, nmax=0), dict(g=0.1, nmax=4, lattice="hex"),
     dict(g=0.1, nmax=4, tol=0), dict(g=0.1, nmax=4, maxiter=0), dict(g="x", nmax=4), dict(g=0.1, nmax=math.inf)],
)
def test_bad_input(kw):
    with pytest.raises(ValueError):
        solve_lattice(**kw)


def test_memory_guard_stops_before_allocating(monkeypatch):
    """A lattice solve whose estimate (float64 arrays of the padded FFT grid) exceeds the machine's
    memory is refused with the estimate quoted, before any lattice is built."""
    import tracemalloc

    from sce import checks
    from sce.kernel import fft_side, solve_memory
    from sce.lattice import SOLVE_ARRAYS
    from sce.screened import solve_screened_lattice
    from sce.screened_lattice import SCREENED_ARRAYS

    assert solve_memory(4096, SOLVE_ARRAYS) == 8 * SOLVE_ARRAYS * fft_side(4096) ** 2 > 30 * 2**30
    assert fft_side(4096) >= 4 * 4096 + 2 and fft_side(8) == get_lattice(8, "box").M
    tracemalloc.start()
    for solve in (solve_lattice, solve_screened_lattice):
        with pytest.raises(ValueError, match=r"n_max = 40000 needs about \d+(\.\d+)? GiB .*padded FFT grid"):
            solve(0.1, 40000)  # ~ 0.8 TB: more than any machine
    assert tracemalloc.get_traced_memory()[1] < 2**20  # refused before a lattice array existed
    tracemalloc.stop()
    # on a machine of 1 GiB n_max = 4096 does not fit (tens of GiB), a small lattice still does
    monkeypatch.setattr(checks, "machine_memory", lambda: 2**30)
    for solve, arrays in ((solve_lattice, SOLVE_ARRAYS), (solve_screened_lattice, SCREENED_ARRAYS)):
        est = solve_memory(4096, arrays) / 2**30
        with pytest.raises(ValueError, match=f"about {est:.1f} GiB.*than this machine's 1.0 GiB"):
            solve(0.1, 4096, "disk")
    assert solve_lattice(0.1, 8).residual <= 1e-12


def test_memory_estimate_bounds_the_peak():
    """The estimate is an upper bound of the traced peak of a solve, and not a loose one (within 2x)."""
    import tracemalloc

    from sce.kernel import solve_memory
    from sce.lattice import SOLVE_ARRAYS

    nmax = 47  # an n_max no other test uses: its kernel transforms are not cached yet
    cont = solve_continuous(0.1, nmax)
    tracemalloc.start()
    solve_lattice(0.1, nmax, "box", continuous=cont)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    est = solve_memory(nmax, SOLVE_ARRAYS)
    assert est / 2 < peak < est


@pytest.mark.parametrize("g", [0.05, 0.1, 0.3])
def test_box_nmax_1_against_its_two_equations(g):
    """Box n_max = 1: two unknowns, Γ_a at (1,0) and Γ_c at (1,1), with (summing eq:disc integ eq by hand)
    Γ_a = g + 1/(4Γ_a) + 1.04/Γ_c and Γ_c = 4g + 1.04/Γ_a + 1/Γ_c.  At g = 0.1 no Newton step from the
    continuous start lowers the max norm: the solve needs its rescue iteration."""
    from scipy.optimize import brentq

    # Γ_c from the second equation given Γ_a (a quadratic), then Γ_a by bracketing the first
    gc = lambda a: 0.5 * ((4 * g + 1.04 / a) + math.sqrt((4 * g + 1.04 / a) ** 2 + 4))
    a = brentq(lambda a: a - g - 1 / (4 * a) - 1.04 / gc(a), 1e-3, 10, xtol=1e-15, rtol=1e-15)
    sol = solve_lattice(g, 1, "box")
    assert sol.gamma(1, 0) == pytest.approx(a, rel=1e-12) and sol.gamma(1, 1) == pytest.approx(gc(a), rel=1e-12)
