"""Tests of the lattice SCSA (sce.screened_lattice) against direct double/triple sums and the bare solver."""
import numpy as np
import pytest

from sce.errors import ConvergenceError
from sce.screened_lattice import bubble_lattice, residual_screened_lattice, solve_screened_lattice


def _modes(nmax, kind):
    r = np.arange(-nmax, nmax + 1)
    nx, ny = (a.ravel() for a in np.meshgrid(r, r, indexing="ij"))
    on = (nx != 0) | (ny != 0)
    if kind == "disk":
        on &= nx * nx + ny * ny <= nmax * nmax
    return nx[on], ny[on]


def _on_lattice(x, y, nmax, kind):
    ok = (np.abs(x) <= nmax) & (np.abs(y) <= nmax) & ((x != 0) | (y != 0))
    if kind == "disk":
        ok &= x * x + y * y <= nmax * nmax
    return ok


def direct_rhs(gamma_of, g, nmax, kind, screened=True):
    """g|n|⁴ + ½ Σ_ℓ |n×ℓ|⁴/(Γ_ℓ[|n−ℓ|⁴ + P(n−ℓ)]) with P(m) = ¼ Σ_a |a×m|⁴/(Γ_a Γ_{m−a}),
    by explicit sums over the mode list (no FFT, no monomial expansion).  ``gamma_of(nx, ny)``."""
    nx, ny = _modes(nmax, kind)
    G = gamma_of(nx, ny)

    def P(mx, my):
        if not screened:
            return 0.0
        bx, by = mx - nx, my - ny
        ok = _on_lattice(bx, by, nmax, kind)
        cr = (nx * my - ny * mx).astype(float) ** 4
        Gb = np.where(ok, gamma_of(np.where(ok, bx, 1), np.where(ok, by, 0)), 1.0)
        return 0.25 * np.sum(np.where(ok, cr / (G * Gb), 0.0))

    Pcache = {}
    out = np.empty(nx.size)
    for i in range(nx.size):
        mx, my = nx[i] - nx, ny[i] - ny
        keep = (mx != 0) | (my != 0)
        pv = np.array([Pcache.setdefault((a, b), P(a, b)) for a, b in zip(mx[keep], my[keep])])
        m4 = (mx[keep] ** 2 + my[keep] ** 2).astype(float) ** 2
        cr = (nx[i] * ny[keep] - ny[i] * nx[keep]).astype(float) ** 4
        out[i] = g * float(nx[i] ** 2 + ny[i] ** 2) ** 2 + 0.5 * np.sum(cr / (G[keep] * (m4 + pv)))
    return nx, ny, out


def _random_gamma(nmax, rng):
    """A positive, deliberately non-symmetric Γ array (tests the general five-FFT path)."""
    r = np.arange(-nmax, nmax + 1)
    nx, ny = np.meshgrid(r, r, indexing="ij")
    n = np.sqrt(nx**2 + ny**2)
    return (1.0 + n**3) * rng.uniform(0.5, 2.0, size=n.shape)


@pytest.mark.parametrize("kind", ["box", "disk"])
@pytest.mark.parametrize("nmax", [3, 6])
def test_fft_residual_equals_direct_sums(kind, nmax, rng):
    gam = _random_gamma(nmax, rng)
    g = 0.3
    nx, ny, rhs = direct_rhs(lambda a, b: gam[a + nmax, b + nmax], g, nmax, kind)
    r = residual_screened_lattice(gam, g, nmax, kind)
    G = gam[nx + nmax, ny + nmax]
    rhs_fft = G * (1 - r[nx + nmax, ny + nmax])
    assert np.max(np.abs(rhs_fft / rhs - 1)) < 1e-12


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_bubble_equals_triple_sum(kind, rng):
    nmax = 5
    gam = _random_gamma(nmax, rng)
    P = bubble_lattice(gam, nmax, kind)
    nx, ny = _modes(nmax, kind)
    G = gam[nx + nmax, ny + nmax]
    for mx, my in [(1, 0), (0, 3), (2, -1), (4, 4), (7, 2), (-9, 1), (10, 10)]:
        bx, by = mx - nx, my - ny
        ok = _on_lattice(bx, by, nmax, kind)
        Gb = np.where(ok, gam[np.clip(bx, -nmax, nmax) + nmax, np.clip(by, -nmax, nmax) + nmax], 1.0)
        ref = 0.25 * np.sum(np.where(ok, (nx * my - ny * mx).astype(float) ** 4 / (G * Gb), 0.0))
        got = P[mx + 2 * nmax, my + 2 * nmax]
        m4 = float(mx * mx + my * my) ** 2
        if ref == 0:
            # a single parallel pair: the exact zero comes out of cancelling terms of size ~|m|⁴|a|⁴ff;
            # P enters only through |m|⁴ + P, so |m|⁴ is the scale of its absolute error
            assert abs(got) < 1e-14 * m4
        else:
            assert got == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("kind", ["box", "disk"])
@pytest.mark.parametrize("g", [0.05, 0.5])
def test_solution_satisfies_direct_equation(kind, g):
    nmax = 6
    sol = solve_screened_lattice(g, nmax, kind)
    assert sol.residual <= 1e-12
    nx, ny, rhs = direct_rhs(lambda a, b: sol.values[a + nmax, b + nmax], g, nmax, kind)
    G = sol.values[nx + nmax, ny + nmax]
    assert np.max(np.abs(rhs / G - 1)) < 2e-12
    # the returned P is the bubble of the returned Γ
    np.testing.assert_allclose(sol.P, bubble_lattice(sol.values, nmax, kind), rtol=1e-12, atol=1e-12 * sol.P.max())


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_symmetry_without_assuming_it(kind):
    sol = solve_screened_lattice(0.1, 7, kind, symmetric=False)
    G = sol.values
    np.testing.assert_allclose(G, G.T, rtol=1e-11, equal_nan=True)  # Γ(nx,ny) = Γ(ny,nx)
    np.testing.assert_allclose(G, G[::-1, :], rtol=1e-11, equal_nan=True)  # Γ(−nx,ny)
    sym = solve_screened_lattice(0.1, 7, kind)
    np.testing.assert_allclose(G, sym.values, rtol=1e-11, equal_nan=True)


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_zero_bubble_is_the_bare_sce(kind):
    from sce.lattice import solve_lattice

    for g in (0.0, 0.05, 2.0):
        s0 = solve_screened_lattice(g, 8, kind, screened=False)
        b = solve_lattice(g, 8, kind)
        np.testing.assert_allclose(s0.values, b.values, rtol=1e-11, equal_nan=True)
        assert np.all(s0.P == 0)


def test_screening_lowers_gamma_and_result_fields():
    from sce.lattice import solve_lattice

    sol = solve_screened_lattice(0.05, 8)
    bare = solve_lattice(0.05, 8)
    assert np.all(sol.shell < bare.shell)  # screening weakens the interaction
    assert np.all(sol.P_axis > 0)
    # shell = harmonic mean of Γ over round(|n|) = k, recomputed here
    n = np.sqrt(sol.nx**2 + sol.ny**2)
    for k in (1, 5, 8):
        sel = (np.rint(n) == k) & np.isfinite(sol.values)
        assert sol.shell[k - 1] == pytest.approx(1 / np.mean(1 / sol.values[sel]), rel=1e-14)
        assert sol.shell_count[k - 1] == sel.sum()
    np.testing.assert_array_equal(sol.axis, sol.values[9:, 8])
    assert sol.gamma(3, -2) == sol.values[11, 6]
    with pytest.raises(ValueError):
        sol.gamma(9, 0)


def test_bad_input_and_convergence_error():
    with pytest.raises(ValueError):
        solve_screened_lattice(-1, 8)
    with pytest.raises(ValueError):
        solve_screened_lattice(0.1, 0)
    with pytest.raises(ValueError):
        solve_screened_lattice(0.1, 8, lattice="hex")
    with pytest.raises(ConvergenceError):
        solve_screened_lattice(0.1, 8, maxiter=1, tol=1e-15)
