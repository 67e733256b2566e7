"""The simulator's FvK term against independent computations (eq:V, eq:langevin equ nondim)."""

import numpy as np
import pytest

from validation.engine.lattice import CompactLattice
from validation.engine.model import FvKModel
from validation.engine.noise import gaussian_field, unit_noise


def _random_field(rng, nmax, scale=1.0):
    lat = CompactLattice(nmax)
    var = scale / (1.0 + lat.n4)
    return gaussian_field(rng, lat, var)


def _direct_triple_sum(lat, xi):
    """-1/2 sum_{l1 != n, l2, l3} V xi xi xi with V of eq:V, literally, over the lattice."""
    n = lat.nmax
    full = lat.full_plane(xi)
    modes = np.array([k for k in full], dtype=np.int64)  # all (2n+1)^2 lattice modes
    val = np.array([full[tuple(k)] for k in modes])
    index = {tuple(k): i for i, k in enumerate(modes)}
    out = np.zeros(lat.shape, complex)
    for r in range(2 * n + 1):
        for c in range(n + 1):
            nv = np.array([int(lat.kx[r, 0]), c])
            l1 = modes[:, None, :]
            l2 = modes[None, :, :]
            l3 = nv[None, None, :] - l1 - l2
            inlat = (np.abs(l3) <= n).all(-1) & ~(l1 == nv).all(-1)
            i1, i2 = np.nonzero(inlat)
            l1s, l2s, l3s = modes[i1], modes[i2], l3[i1, i2]
            i3 = np.array([index[tuple(k)] for k in l3s])
            cr1 = nv[0] * l1s[:, 1] - nv[1] * l1s[:, 0]
            cr23 = l2s[:, 0] * l3s[:, 1] - l2s[:, 1] * l3s[:, 0]
            d = nv - l1s
            V = cr1**2 * cr23**2 / (d**2).sum(-1) ** 2
            out[r, c] = -0.5 * np.sum(V * val[i1] * val[i2] * val[i3])
    return out


@pytest.mark.parametrize("nmax", [2, 3])
def test_fft_term_equals_direct_triple_sum(rng, nmax):
    lat = CompactLattice(nmax)
    xi = _random_field(rng, nmax)
    xi[0, 0] = 0.7  # a nonzero zero mode must not matter
    model = FvKModel(0.3, nmax, "exact")
    got = model.nonlinear(xi)
    want = _direct_triple_sum(lat, xi)
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-12 * scale
    assert got[0, 0] == 0.0


def test_aliased_term_differs_from_lattice_sum(rng):
    """The 2n+1 grid aliases (so the exact test above is not vacuous)."""
    nmax = 3
    xi = _random_field(rng, nmax)
    ex = FvKModel(0.3, nmax, "exact").nonlinear(xi)
    al = FvKModel(0.3, nmax, "aliased").nonlinear(xi)
    assert np.abs(ex - al).max() > 1e-3 * np.abs(ex).max()


def test_batched_equals_single(rng):
    nmax = 4
    xs = np.stack([_random_field(rng, nmax) for _ in range(3)])
    m = FvKModel(0.1, nmax)
    batch = m.nonlinear(xs)
    for i in range(3):
        assert np.abs(batch[i] - m.nonlinear(xs[i])).max() <= 1e-14 * np.abs(batch).max()


@pytest.mark.parametrize("nmax", [3, 5])
def test_force_is_minus_gradient_of_energy(rng, nmax):
    """drift_n = -dE/d conj(xi_n) = -1/2 (d/dRe + i d/dIm) E for the pair n, -n (central differences)."""
    lat = CompactLattice(nmax)
    model = FvKModel(0.2, nmax, "exact")
    xi = _random_field(rng, nmax)
    force = model.drift(xi)
    h = 1e-5
    picks = [(1, 0), (0, 1), (2, 1), (lat.shape[0] - 1, 2), (nmax, nmax), (nmax + 1, 0)]
    for r, c in picks:
        grad = []
        for unit in (1.0, 1j):
            e = []
            for s in (+h, -h):
                x = xi.copy()
                x[r, c] += s * unit
                if c == 0:  # the mirror -n lives in the same column
                    x[lat.mirror_rows[r], c] += s * np.conj(unit)
                e.append(model.energy(x))
            grad.append((e[0] - e[1]) / (2 * h))
        want = -0.5 * (grad[0] + 1j * grad[1])
        assert abs(force[r, c] - want) <= 1e-7 * np.abs(force).max(), (r, c)


def test_zero_mode_decoupled(rng):
    nmax = 4
    model = FvKModel(0.1, nmax)
    xi = _random_field(rng, nmax)
    a = model.drift(xi)
    xi[0, 0] += 10.0
    b = model.drift(xi)
    assert np.array_equal(a, b)
    assert a[0, 0] == 0


def test_hermitian_output_and_noise(rng):
    lat = CompactLattice(5)
    xi = _random_field(rng, 5)
    assert lat.hermitian_defect(xi) == 0.0
    n = FvKModel(0.1, 5).nonlinear(xi)
    assert lat.hermitian_defect(n) <= 1e-13 * np.abs(n).max()
    w = unit_noise(rng, lat, 2000)
    assert lat.hermitian_defect(w) == 0.0
    assert np.all(w[:, 0, 0].imag == 0)
    # E|w|^2 = 1 per mode, also on the n_y = 0 column and at n = 0 (2000 draws: 3.2% s.e.)
    p = (np.abs(w) ** 2).mean(0)
    assert abs(p[0, 0] - 1) < 0.15 and abs(p[1, 0] - 1) < 0.15 and abs(p.mean() - 1) < 0.01
    assert abs((w[:, 1, 0] ** 2).mean()) < 0.15  # E w^2 = 0 (circular) off the axis n=0


def test_shell_weights():
    lat = CompactLattice(6)
    # full-plane counts of round(|n|) = k must match a brute-force count over Z^2
    ks = np.arange(-6, 7)
    nx, ny = np.meshgrid(ks, ks)
    r = np.rint(np.hypot(nx, ny)).astype(int)
    want = [(r == k).sum() for k in range(1, 7)]
    assert list(lat.shell_counts()) == want
    assert np.allclose(lat.shell_matrix.sum(1), 1) and np.allclose(lat.class_matrix.sum(1), 1)


@pytest.mark.parametrize("g, nmax, dealias", [(-1.0, 4, "exact"), (1.0, 0, "exact"), (1.0, 4, "bogus")])
def test_bad_input(g, nmax, dealias):
    with pytest.raises(ValueError):
        FvKModel(g, nmax, dealias=dealias)


def test_from_full_plane_is_the_rfft_layout():
    """The one full-plane -> compact map: entry (row, col) is mode (kx[row], col); n = 0 gets `zero`."""
    nmax = 4
    lat = CompactLattice(nmax)
    nx, ny = np.meshgrid(np.arange(-nmax, nmax + 1), np.arange(-nmax, nmax + 1), indexing="ij")
    full = 100.0 * nx + ny
    comp = lat.from_full_plane(full)
    for r in range(2 * nmax + 1):
        for c in range(nmax + 1):
            want = 0.0 if (r, c) == (0, 0) else 100.0 * lat.kx[r, 0] + c
            assert comp[r, c] == want, (r, c)
    assert np.isnan(lat.from_full_plane(full, np.nan)[0, 0])


@pytest.mark.parametrize("eps,nleap,chains,trajectories", [(np.pi / 20, 10, 4, 300), (1.0, 2, 8, 600)])
def test_hmc_samples_exp_minus_2E_of_the_linear_model(eps, nleap, chains, trajectories):
    """The sampler's target is exp(-2E) (docs/numerics.md, "Gradient flow and equilibrium"): for
    the linear model <|xi_n|^2> = 1/(2 g|n|^4) exactly, per |n|^2 class, within 5 s.e. A target
    exp(-E) would double every variance. With omega eps = 1 (the mass makes omega = 1) leapfrog
    alone would inflate the variances by 1/(1 - (omega eps)^2/4) = 4/3: only a correct Metropolis
    step (the full H = U + K on both ends) makes the chain exact there."""
    from validation.drivers import HMC_DRIVER, execute
    from validation.engine.sampler import summarize_chains
    g, nmax = 1.0, 3
    spec = dict(g=g, nmax=nmax, dealias="exact", seed=5, realizations=chains, eps=eps, nleap=nleap,
                burn_in=20, trajectories=trajectories, linear=True)
    out = summarize_chains(spec, execute(HMC_DRIVER, spec))
    want = 1.0 / (2 * g * out["classes"].astype(float) ** 2)
    z = (out["class_variance"] - want) / out["class_variance_err"]
    assert np.all(np.abs(z) < 5), z
    assert np.mean(z**2) < 3.0  # chi^2 per class ~ 1
    assert list(out["classes"]) == list(CompactLattice(nmax).classes)
    assert out["acceptance"] > (0.9 if eps < 0.5 else 0.3)
