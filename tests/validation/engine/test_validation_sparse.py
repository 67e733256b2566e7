"""Shell and class averages stored by index (validation.engine.lattice.Averaging): the same numbers
as the dense weight matrices they replace, memory proportional to the modes, and the memory
estimates of validation.checks against measured peaks."""
import tracemalloc

import numpy as np
import pytest

from validation.bridge import harmonic_means, theory_dynamic
from validation.checks import BYTES_AVERAGING, class_count_bound, sample_memory
from validation.engine.lattice import CompactLattice


def _dense(lat, labels_of_mode, values):
    """The dense averaging built independently: row j = full-plane weights of the modes whose
    label is values[j], normalised (the definition of docs/numerics.md, "Shells and classes")."""
    w = lat.weight.ravel()
    a = (labels_of_mode[None, :] == np.asarray(values)[:, None]) * w[None, :]
    return a / a.sum(axis=1, keepdims=True)


def _dense_pair(nmax):
    lat = CompactLattice(nmax)
    r = np.sqrt(lat.n2.ravel())
    shell = np.rint(r).astype(int)
    shell[0] = -1
    n2 = lat.n2.astype(int).ravel()
    n2[0] = -1
    return lat, _dense(lat, shell, lat.shells), _dense(lat, n2, lat.classes)


@pytest.mark.parametrize("nmax", [1, 2, 5, 12])
def test_averages_match_the_dense_products(nmax, rng):
    """A @ x, X @ A.T (2-D and 3-D X), rows, sums: equal to the dense matrix's to rtol 1e-13."""
    lat, shell, cls = _dense_pair(nmax)
    for A, D in ((lat.shell_matrix, shell), (lat.class_matrix, cls)):
        assert A.shape == D.shape
        np.testing.assert_array_equal(A.toarray(), D)
        x = rng.random(D.shape[1])
        X2 = rng.random((7, D.shape[1]))
        X3 = rng.standard_normal((3, 4, D.shape[1])) + 2.0
        np.testing.assert_allclose(A @ x, D @ x, rtol=1e-13)
        np.testing.assert_allclose(A @ X2.T, D @ X2.T, rtol=1e-13)
        np.testing.assert_allclose(X2 @ A.T, X2 @ D.T, rtol=1e-13)
        np.testing.assert_allclose(X3 @ A.T, X3 @ D.T, rtol=1e-13)
        np.testing.assert_array_equal(A[0], D[0])
        np.testing.assert_array_equal(A[0:1], D[0:1])
        np.testing.assert_allclose(A.sum(1), 1.0, rtol=1e-14)
        np.testing.assert_array_equal(np.asarray(A), D)


def test_bridge_uses_match_the_dense_products(rng):
    """harmonic_means and theory_dynamic through the averagings equal their dense forms."""
    nmax = 6
    lat, shell, cls = _dense_pair(nmax)
    gm = np.where(lat.nonzero, lat.n4 * (1.0 + 0.1 * rng.random(lat.shape)), 0.0)
    inv = np.where(lat.nonzero, 1.0 / np.where(lat.nonzero, gm, 1.0), 0.0).ravel()
    sh, cl = harmonic_means(gm, nmax)
    np.testing.assert_allclose(sh, 1.0 / (shell @ inv), rtol=1e-13)
    np.testing.assert_allclose(cl, 1.0 / (cls @ inv), rtol=1e-13)
    lags = np.linspace(0.0, 0.05, 40)
    ref = 1.0 / (shell @ inv)
    gmn = np.where(lat.nonzero, gm, np.nan)
    np.testing.assert_allclose(theory_dynamic(gmn, lat.shell_matrix, lags, ref, (0.0, 2.0)),
                               theory_dynamic(gmn, shell, lags, ref, (0.0, 2.0)), rtol=1e-12)


def test_class_count_bound_holds():
    """The class-count bound of the memory estimate is >= the true count, and not far above it."""
    for n in (1, 2, 3, 7, 16, 33, 64, 100):
        k = CompactLattice(n).classes.size
        assert k <= class_count_bound(n) <= max(32, 3 * k), (n, k, class_count_bound(n))


def test_averaging_memory_is_proportional_to_modes():
    """tracemalloc peak of building both averagings <= BYTES_AVERAGING per mode (the estimate's
    coefficient), on a small and a medium lattice, and their storage is O(modes): the dense
    matrices would hold (nshells + nclasses) x modes values."""
    for n in (24, 96):
        nm = (2 * n + 1) * (n + 1)
        tracemalloc.start()
        lat = CompactLattice(n)
        a, b = lat.shell_matrix, lat.class_matrix
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= BYTES_AVERAGING * nm < 4 * peak, (n, peak / nm)
        assert a.nbytes + b.nbytes <= 40 * nm  # 8-byte values, 4-byte indices, row pointers


@pytest.mark.slow
def test_sample_memory_estimate_bounds_a_medium_peak():
    """tracemalloc's peak of a sampler run at n_max = 48 (the mass solve, chains and reduce in one
    process) <= the estimate, which is within 20x of it."""
    from validation import sample
    kw = dict(chains=2, trajectories=6, burn_in=2)
    sample(0.5, 2, **kw)  # one-time allocations (imports, caches)
    est = sample_memory(48, kw["chains"], kw["trajectories"], kw["burn_in"], 1, "scsa", False)
    tracemalloc.start()
    sample(0.5, 48, **kw)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak <= est < 20 * peak, (peak, est)


def test_memory_estimates_grow_like_the_modes():
    """From n_max = 256 to 512 the linear model's sample estimate grows by about 4 (modes), not 16
    (the dense matrices' n_max^4)."""
    a, b = (sample_memory(n, 1, 2, 2, 1, "scsa", True) for n in (256, 512))
    assert 3.5 < b / a < 4.5


@pytest.mark.slow
@pytest.mark.parametrize("g", [0.0, 0.001])
def test_screened_solve_meets_its_tolerance_at_nmax_128(g):
    """The SCSA mass's lattice solve at n_max = 128 (where 1e-12 is below the round-off of its
    sums) converges to its stated tolerance, max(1e-12, c eps sqrt(modes)), and an independent
    evaluation of the residual at the solution agrees with the reported one."""
    from sce.screened_lattice import reachable_tol, residual_screened_lattice, solve_screened_lattice
    sol = solve_screened_lattice(g, 128)
    tol = reachable_tol(1e-12, (2 * 128 + 1) ** 2 - 1)
    assert 1e-12 < tol < 3e-12
    assert sol.residual <= tol
    r = residual_screened_lattice(np.asarray(sol.values), g, 128)
    assert np.nanmax(np.abs(r)) <= 2 * tol
