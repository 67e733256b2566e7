"""Tests of sce.kernel: the FFT lattice sums against direct O(N²) sums (eq:disc integ eq,
eq:sum integ approx), the general-weight and bubble convolutions used by the screened theory."""
import math

import numpy as np
import pytest
from scipy import integrate

from sce import kernel
from sce.kernel import (
    bare_kernel_fft,
    cross4_convolve,
    cross4_convolve_direct,
    difference_grid,
    first_order_sum,
    first_order_sum_integral,
    get_lattice,
    kernel_fft,
    lattice_sum,
    lattice_sum_direct,
    shell_index,
    symmetrize,
)

LATTICE_CASES = [(k, n) for k in ("box", "disk") for n in (1, 2, 3, 8)]


def _maxrel(a, b, mask):
    return float(np.max(np.abs(a[mask] - b[mask]) / np.abs(b[mask])))


def test_geometry():
    box = get_lattice(3, "box")
    disk = get_lattice(3, "disk")
    assert box.shape == (7, 7) and box.n_modes == 48
    # disk |n| <= 3: count integer points by brute force
    cnt = sum(1 for x in range(-3, 4) for y in range(-3, 4) if 0 < x * x + y * y <= 9)
    assert disk.n_modes == cnt
    assert box.M >= 13 and disk.M >= 13
    assert box.nx[0, 5] == -3 and box.ny[0, 5] == 2  # indexing="ij"
    assert get_lattice(3, "box") is box  # cached
    mx, my = difference_grid(3)
    assert mx.shape == (13, 13) and mx[0, 0] == -6 and my[0, 12] == 6


@pytest.mark.parametrize("bad", [0, -1, 2.5, "8", True])
def test_bad_nmax(bad):
    with pytest.raises(ValueError):
        get_lattice(bad, "box")


def test_bad_lattice():
    with pytest.raises(ValueError, match="lattice"):
        get_lattice(4, "hexagon")


@pytest.mark.parametrize("kind,nmax", LATTICE_CASES)
def test_fft_sum_equals_direct_double_sum(kind, nmax, rng):
    lat = get_lattice(nmax, kind)
    f = rng.random(lat.shape) + 0.1
    ref = lattice_sum_direct(f, lat)
    m = lat.mask
    assert _maxrel(lattice_sum(f, lat), ref, m) < 1e-12
    assert _maxrel(lattice_sum(f, lat, accurate=True), ref, m) < 1e-12
    fs = symmetrize(f)
    refs = lattice_sum_direct(fs, lat)
    assert _maxrel(lattice_sum(fs, lat, symmetric=True), refs, m) < 1e-12
    assert _maxrel(lattice_sum(fs, lat, symmetric=True, accurate=True), refs, m) < 1e-12


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_values_off_lattice_and_at_zero_are_ignored(kind, rng):
    lat = get_lattice(5, kind)
    f = rng.random(lat.shape)
    g = f.copy()
    g[~lat.mask] = 1e6  # ℓ = 0 and ℓ off the lattice must not enter the sum
    assert np.array_equal(lattice_sum(f, lat)[lat.mask], lattice_sum(g, lat)[lat.mask])


def test_first_order_sum_by_hand():
    # n = (1,0) on the 3×3 box: ℓ = (0,±1) give 1/4 each, (1,±1) 1/4 each, (−1,±1) 1/100 each
    S = first_order_sum(1, "box")
    assert S[2, 1] == pytest.approx(1.02, rel=1e-14)
    assert S[1, 2] == pytest.approx(1.02, rel=1e-14)
    # n = (1,1): |n×ℓ|⁴ = (ℓ_y − ℓ_x)⁴; by hand: (1,0),(0,1): 1/1 each; (−1,0),(0,−1): 1/(1·25) each;
    # (1,−1),(−1,1): 16/(4·16) each; (−1,−1): 0
    assert S[2, 2] == pytest.approx(2 + 2 / 25 + 0.5, rel=1e-14)


@pytest.mark.parametrize("kind,nmax", [("box", 8), ("disk", 8), ("box", 24)])
def test_first_order_sum_equals_direct(kind, nmax):
    lat = get_lattice(nmax, kind)
    n2 = np.where(lat.mask, lat.n2, 1).astype(float)
    ref = lattice_sum_direct(1.0 / n2**2, lat)
    assert _maxrel(first_order_sum(nmax, kind), ref, lat.mask) < 1e-12


def test_integral_approximation_formula_by_quadrature():
    # eq:explicit integral over the disk |ℓ| <= n_max equals (3π/4) n² [1 − ½ (n/n_max)²]
    nmax = 5.0

    def angular(ell, n):
        return integrate.quad(
            lambda th: math.sin(th) ** 4 / (n * n + ell * ell - 2 * n * ell * math.cos(th)) ** 2,
            0, 2 * math.pi, epsabs=0, epsrel=1e-13)[0]

    for n in (1.0, 2.5, 5.0):
        val = n**4 * integrate.quad(lambda ell: ell * angular(ell, n), 0, nmax, points=[n],
                                    epsabs=0, epsrel=1e-11, limit=200)[0]
        assert val == pytest.approx(float(first_order_sum_integral(n, nmax)), rel=1e-9)
    assert first_order_sum_integral(2.0) == pytest.approx(3 * math.pi)  # n_max = ∞


def test_integral_approximation_error_is_order_one():
    # The lattice sum and the integral (disk, eq:sum integ approx) differ by O(1) for 1 << n < n_max
    # (the bounded integrand jumps at ℓ = 0 and ℓ = n), i.e. relatively by O(n⁻²); at n = 1 by O(1).
    nmax = 64
    S = first_order_sum(nmax, "disk")
    n = np.arange(1, nmax + 1)
    s_axis = S[nmax + n, nmax]
    approx = first_order_sum_integral(n, nmax)
    diff = s_axis - approx
    assert abs(s_axis[0] / approx[0] - 1) > 0.2  # poor at n ~ 1
    mid = (n >= 8) & (n <= 32)
    assert np.all(np.abs(diff[mid]) < 3.0)
    rel = np.abs(diff / approx)
    assert rel[31] < rel[7] / 4  # relative error falls with n


@pytest.mark.parametrize("kind", ["box", "disk"])
def test_general_weight_even(kind, rng):
    nmax = 6
    lat = get_lattice(nmax, kind)
    mx, my = difference_grid(nmax)
    m2 = (mx * mx + my * my).astype(float)
    P = rng.random(m2.shape)
    P = symmetrize(P) * (1 + 1e-15 * rng.standard_normal(P.shape))  # D4 to round-off, like a bubble
    with np.errstate(divide="ignore"):
        w = 1.0 / (m2 * m2 + P)
    kf = kernel_fft(lat, w)
    assert kf.hat.dtype == float and kf.swap_symmetric and kf.d4
    # only inversion-symmetric: real transforms, but no symmetric path
    Pi = rng.random(m2.shape)
    Pi = Pi + Pi[::-1, ::-1]
    with np.errstate(divide="ignore"):
        kfi = kernel_fft(lat, 1.0 / (m2 * m2 + Pi))
    assert kfi.hat.dtype == float and not kfi.d4
    f = rng.random(lat.shape) + 0.1
    ref = lattice_sum_direct(f, lat, w=w)
    assert _maxrel(lattice_sum(f, lat, kernel=kf), ref, lat.mask) < 1e-12
    fs = symmetrize(f)
    assert _maxrel(lattice_sum(fs, lat, kernel=kf, symmetric=True), lattice_sum_direct(fs, lat, w=w), lat.mask) < 1e-12


def test_general_weight_not_even(rng):
    nmax = 4
    lat = get_lattice(nmax, "box")
    w = rng.random((4 * nmax + 1, 4 * nmax + 1)) + 0.5  # no symmetry at all
    kf = kernel_fft(lat, w)
    assert np.iscomplexobj(kf.hat) and not kf.swap_symmetric
    f = rng.random(lat.shape) + 0.1
    assert _maxrel(lattice_sum(f, lat, kernel=kf), lattice_sum_direct(f, lat, w=w), lat.mask) < 1e-12
    with pytest.raises(ValueError, match="symmetric"):
        lattice_sum(f, lat, kernel=kf, symmetric=True)


def test_weight_shape_checked():
    lat = get_lattice(3, "box")
    with pytest.raises(ValueError, match="shape"):
        kernel_fft(lat, np.ones((7, 7)))
    with pytest.raises(ValueError, match="shape"):
        lattice_sum(np.ones((5, 5)), lat)


@pytest.mark.parametrize("kind,nmax", [("box", 3), ("disk", 4), ("box", 7)])
def test_cross4_convolve_equals_direct(kind, nmax, rng):
    lat = get_lattice(nmax, kind)
    f = rng.random(lat.shape) + 0.1
    h = rng.random(lat.shape) + 0.1
    for args in ((f,), (f, h)):
        P = cross4_convolve(args[0], lat, *args[1:])
        Q = cross4_convolve_direct(args[0], lat, *args[1:])
        assert P.shape == (4 * nmax + 1,) * 2
        assert np.max(np.abs(P - Q)) <= 1e-13 * np.max(np.abs(Q))
        nz = Q > 1e-3 * Q.max()  # the error is absolute, ~ε max|C|
        assert np.max(np.abs(P[nz] - Q[nz]) / Q[nz]) < 1e-11


def test_cross4_convolve_by_hand():
    # f = δ at a=(1,0) and at b=(0,1): C(m=(1,1)) = |a×b|⁴ f_a h_b + |b×a|⁴ f_b h_a = 2 when h = f
    lat = get_lattice(2, "box")
    f = np.zeros(lat.shape)
    f[3, 2] = 1.0  # (1,0)
    f[2, 3] = 1.0  # (0,1)
    C = cross4_convolve(f, lat)
    assert C[4 + 1, 4 + 1] == pytest.approx(2.0, abs=1e-14)
    assert abs(C[4 + 2, 4]) < 1e-14  # (1,0)+(1,0): cross product 0


def test_bare_kernel_cached_and_shared():
    a = bare_kernel_fft(get_lattice(5, "box"))
    b = bare_kernel_fft(get_lattice(5, "disk"))
    assert a is b
    assert a.hat.dtype == float and a.hat.shape == (5, a.M, a.M // 2 + 1)


def test_shell_index():
    lat = get_lattice(4, "box")
    k = shell_index(lat)
    assert k[4 + 1, 4 + 1] == 1  # √2 -> 1
    assert k[4 + 2, 4 + 1] == 2  # √5 = 2.24 -> 2
    assert k[4 + 4, 4 + 4] == 6  # √32 = 5.66 -> 6 (box corner, beyond n_max)
    assert kernel.LATTICES == ("box", "disk")


def test_convolve_equals_convolve2d(rng):
    from scipy.signal import convolve2d

    lat = get_lattice(5, "box")
    a = rng.random(lat.shape)
    b = rng.random(lat.shape)
    ref = convolve2d(a, b)  # full linear convolution, (4n_max+1)² = index m + 2n_max
    assert np.max(np.abs(kernel.convolve(a, b, lat) - ref)) < 1e-13 * np.max(ref)
