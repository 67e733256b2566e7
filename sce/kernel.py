r"""The lattice sums of the discrete SCE as a handful of FFT convolutions.

The discrete equation (eq:disc integ eq) needs, for every lattice mode n,

    T[f](n) = Σ_{ℓ≠0,n} |n×ℓ|⁴ f_ℓ w(n−ℓ),        w(m) = 1/|m|⁴   (the bare vertex),

with ℓ on the lattice and m = n − ℓ unrestricted.  Because |n×ℓ| = |n×m|,

    (n_x m_y − n_y m_x)⁴ = Σ_{j=0}^{4} C(4,j) n_x^j (−n_y)^{4−j} · m_x^{4−j} m_y^j ,

so T[f](n) = Σ_j C(4,j) n_x^j (−n_y)^{4−j} (K_j ∗ f)(n) with the five kernels
K_j(m) = m_x^{4−j} m_y^j w(m) (K_j(0) = 0, which removes ℓ = n; f_0 = 0 removes ℓ = 0).
One residual costs one forward and five inverse real FFTs of side M >= 4 n_max + 1
(linear, not circular, convolution: ℓ + m spans [−3n_max, 3n_max], the targets
[−n_max, n_max], so no alias lands on a target when M > 4 n_max).  The kernel FFTs are
computed once per (n_max, lattice) and cached.  With the lattice symmetry (D4, ``symmetric=True``)
f is even in each coordinate, K_j even-even (j even) or odd-odd (j odd), so the convolutions run
on one quadrant with 2-D DCT-I / DST-I (real DFTs of even / odd sequences), and K_{4−j} ∗ f is
the transpose of K_j ∗ f: one forward and three inverse quarter-size transforms per sum.
Rounding: the n-monomials amplify the FFT's absolute error at large |n|; ``accurate=True``
switches there to the mixed form (monomials of ℓ inside the convolution), keeping the sum of
eq:disc integ eq accurate relative to the sum itself at every mode (see ``lattice_sum``).
The FFT evaluation of these sums and its accuracy: docs/numerics.md, "Lattice sums".

Layout: a lattice array has shape (2n_max+1, 2n_max+1), index [n_x + n_max, n_y + n_max]
(``indexing="ij"``).  A difference-grid array (weights w(m), bubbles P(m)) has shape
(4n_max+1, 4n_max+1), index [m_x + 2n_max, m_y + 2n_max].

The same machinery serves the screened theory (SCSA, ``sce.screened``): ``kernel_fft`` accepts any
weight w(m) on the difference grid (e.g. 1/(|m|⁴ + P(m))), and ``cross4_convolve`` gives the
bubble sums Σ_a |a×m|⁴ f_a h_{m−a}.  ``first_order_sum`` is the lattice sum of
eq:sum integ approx, beside its integral approximation with cut-off
(eq:lin stat 2 pt w cutoff), ``first_order_sum_integral``.
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft

from .checks import LATTICES, check_lattice_kind, check_nmax

__all__ = [
    "Lattice",
    "KernelFFT",
    "get_lattice",
    "fft_side",
    "solve_memory",
    "difference_grid",
    "bare_weight",
    "kernel_fft",
    "bare_kernel_fft",
    "lattice_sum",
    "lattice_sum_direct",
    "cross4_convolve",
    "cross4_convolve_direct",
    "convolve",
    "symmetrize",
    "first_order_sum",
    "first_order_sum_integral",
    "shell_index",
    "shell_stats",
    "Cross4",
    "LATTICES",
]

_BINOM4 = (1, 4, 6, 4, 1)


def _workers(workers, M=None):
    """FFT threads: the caller's choice, else 2 (1 for small grids, where threads cost more than they save)."""
    if workers is None:
        if M is not None and M < 400:
            return 1
        return min(2, os.cpu_count() or 1)
    return int(workers)


@dataclass(frozen=True, eq=False)
class Lattice:
    """The mode lattice of eq:disc integ eq.

    ``kind="box"``: |n_x|, |n_y| <= n_max (the (2n_max+1)² lattice the paper simulates);
    ``kind="disk"``: |n| <= n_max.  ``nx``, ``ny`` are the (2n_max+1)² integer mode coordinates
    (``indexing="ij"``); ``mask`` marks the modes of the lattice other than n = 0; ``M`` is the
    FFT side (>= 4 n_max + 1, a fast real-FFT length).
    """

    nmax: int
    kind: str
    nx: np.ndarray = field(repr=False)
    ny: np.ndarray = field(repr=False)
    mask: np.ndarray = field(repr=False)
    M: int

    @property
    def side(self):
        return 2 * self.nmax + 1

    @property
    def shape(self):
        return (self.side, self.side)

    @property
    def n_modes(self):
        """Number of modes n ≠ 0 on the lattice."""
        return int(self.mask.sum())

    @property
    def n2(self):
        """|n|² as an integer array."""
        return self.nx * self.nx + self.ny * self.ny


def fft_side(nmax):
    """The FFT side M of the lattice sums for n_max: the smallest fast even real-FFT length >= 4 n_max + 2
    (even, for the D4 cosine/sine transforms, whose length-M/2+1 DCT-I runs as a length-M FFT)."""
    return 2 * sfft.next_fast_len((4 * nmax + 2) // 2, real=True)


def solve_memory(nmax, arrays):
    """Bytes a lattice solve at n_max holds at its peak, as ``arrays`` float64 arrays of the padded
    M×M FFT grid (M = ``fft_side(n_max)``): the lattice, the (4n_max+1)² difference grid, the kernel
    transforms and the GMRES basis all scale as M²."""
    return 8 * arrays * fft_side(nmax) ** 2


@functools.lru_cache(maxsize=16)
def _lattice(nmax, kind):
    r = np.arange(-nmax, nmax + 1)
    nx, ny = np.meshgrid(r, r, indexing="ij")
    if kind == "box":
        mask = np.ones(nx.shape, bool)
    else:
        mask = nx * nx + ny * ny <= nmax * nmax
    mask[nmax, nmax] = False
    for a in (nx, ny, mask):
        a.setflags(write=False)
    return Lattice(nmax, kind, nx, ny, mask, fft_side(nmax))


def get_lattice(nmax, lattice="box"):
    """The (cached) ``Lattice`` for n_max and ``lattice`` in {"box", "disk"}."""
    if isinstance(lattice, Lattice):
        return lattice
    return _lattice(check_nmax(nmax, lattice=True), check_lattice_kind(lattice))


def difference_grid(nmax):
    """(m_x, m_y) integer arrays on the (4n_max+1)² grid of differences m = n − ℓ."""
    nmax = check_nmax(nmax, lattice=True)
    r = np.arange(-2 * nmax, 2 * nmax + 1)
    return np.meshgrid(r, r, indexing="ij")


def bare_weight(nmax):
    """The bare vertex w(m) = 1/|m|⁴ on the difference grid (0 at m = 0)."""
    mx, my = difference_grid(nmax)
    m2 = (mx * mx + my * my).astype(float)
    with np.errstate(divide="ignore"):
        w = 1.0 / (m2 * m2)
    w[2 * nmax, 2 * nmax] = 0.0
    return w


@dataclass(frozen=True, eq=False)
class KernelFFT:
    """rfft2 of the five kernels K_j(m) = m_x^{4−j} m_y^j w(m), j = 0..4, on the M×M torus.

    ``hat`` has shape (5, M, M//2+1); it is real when w(−m) = w(m) (then the kernels are even
    and their transforms real, which halves memory and work).  ``swap_symmetric`` records
    w(m_x, m_y) = w(m_y, m_x).  When w has the full D4 symmetry (``d4``), ``cos_hat[j]`` holds the
    2-D DCT-I of K_j on the quadrant [0, M/2]² for j = 0, 2, 4 (even-even kernels) and
    ``sin_hat[j]`` the 2-D DST-I on [1, M/2−1]² for j = 1, 3 (odd-odd kernels); the symmetric
    path of ``lattice_sum`` uses only these.
    """

    nmax: int
    M: int
    weight: np.ndarray = field(repr=False)
    swap_symmetric: bool
    even: bool
    d4: bool = False
    cos_hat: np.ndarray = field(repr=False, default=None)
    sin_hat: np.ndarray = field(repr=False, default=None)
    workers: int = None

    @functools.cached_property
    def hat(self):
        """The rfft2 of the five kernels (computed on first use: the D4 path does not need it)."""
        nmax, M = self.nmax, self.M
        mx, my = difference_grid(nmax)
        mx = mx.astype(float)
        my = my.astype(float)
        idx = np.arange(-2 * nmax, 2 * nmax + 1) % M  # periodic placement m -> m mod M
        hat = np.empty((5, M, M // 2 + 1), dtype=float if self.even else complex)
        buf = np.zeros((M, M))
        for j in range(5):
            buf[np.ix_(idx, idx)] = mx ** (4 - j) * my**j * self.weight
            h = sfft.rfft2(buf, workers=_workers(self.workers, M))
            hat[j] = h.real if self.even else h
        hat.setflags(write=False)
        return hat


def kernel_fft(lat, w, workers=None):
    r"""Transforms of the kernels m_x^{4−j} m_y^j w(m) for a general weight w on the difference grid.

    ``w`` has shape (4n_max+1, 4n_max+1), index [m_x+2n_max, m_y+2n_max]; w at m = 0 is ignored
    (the term ℓ = n is excluded).  If w(−m) = w(m) to 1e-13 it is symmetrised exactly and the
    transforms are stored real; w(m_x,m_y) = w(m_y,m_x) to 1e-13 enables ``symmetric=True``.  For the screened vertex pass
    w = 1/(|m|⁴ + P(m)).  Cost: five quarter-size real transforms (D4 weights; the five full
    rfft2 of the general path are made on first use); reuse the result for every ``lattice_sum`` at
    fixed w (e.g. all the Jacobian–vector products of one Newton step).
    """
    nmax = lat.nmax
    K = 4 * nmax + 1
    w = np.asarray(w, dtype=float)
    if w.shape != (K, K):
        raise ValueError(f"weight must have shape {(K, K)} (the difference grid), got {w.shape}")
    w = w.copy()
    w[2 * nmax, 2 * nmax] = 0.0
    # symmetries up to round-off (a bubble from cross4_convolve is even only to ~1e-16):
    # an even w is made exactly even so its kernels' transforms are real
    scale = np.max(np.abs(w)) if w.size else 0.0
    even = bool(np.allclose(w, w[::-1, ::-1], rtol=1e-13, atol=1e-15 * scale))
    if even:
        w = 0.5 * (w + w[::-1, ::-1])
    swap = bool(np.allclose(w, w.T, rtol=1e-13, atol=1e-15 * scale))
    M = lat.M
    w.setflags(write=False)
    d4 = swap and even and bool(np.allclose(w, w[::-1, :], rtol=1e-13, atol=1e-15 * scale))
    cos_hat = sin_hat = None
    if d4:
        w = 0.25 * (w + w[::-1, :] + w[:, ::-1] + w[::-1, ::-1])
        w.setflags(write=False)
        h = M // 2
        q = np.zeros((h + 1, h + 1))
        cq = 2 * nmax + 1  # m = 0..2n_max inside the quadrant, zero beyond (periodic support)
        wq = w[2 * nmax :, 2 * nmax :]
        mq = np.arange(cq, dtype=float)
        cos_hat = np.zeros((5, h + 1, h + 1))
        sin_hat = np.zeros((5, h - 1, h - 1))
        for j in range(5):
            q[:] = 0.0
            q[:cq, :cq] = mq[:, None] ** (4 - j) * mq[None, :] ** j * wq
            if j % 2 == 0:
                cos_hat[j] = sfft.dctn(q, type=1, workers=_workers(workers, M))
            else:
                sin_hat[j] = sfft.dstn(q[1:h, 1:h], type=1, workers=_workers(workers, M))
        cos_hat.setflags(write=False)
        sin_hat.setflags(write=False)
    return KernelFFT(nmax, M, w, swap, even, d4, cos_hat, sin_hat, workers)


@functools.lru_cache(maxsize=8)
def _bare_kernel_fft(nmax, M):
    lat = _lattice(nmax, "box")  # the kernel depends on n_max and M only
    assert lat.M == M
    return kernel_fft(lat, bare_weight(nmax))


def bare_kernel_fft(lat):
    """The cached ``KernelFFT`` of the bare vertex 1/|m|⁴ for this n_max (both lattices share it)."""
    return _bare_kernel_fft(lat.nmax, lat.M)


def symmetrize(a):
    """Average of a lattice array over the 8 symmetries of the square (D4)."""
    a = np.asarray(a)
    s = a + a[::-1, :] + a[:, ::-1] + a[::-1, ::-1]
    return (s + s.T) / 8.0


def _masked(f, lat):
    f = np.asarray(f, dtype=float)
    if f.shape != lat.shape:
        raise ValueError(f"lattice array must have shape {lat.shape}, got {f.shape}")
    return np.where(lat.mask, f, 0.0)


@functools.lru_cache(maxsize=16)
def _monomials(nmax, kind):
    lat = _lattice(nmax, kind)
    x = lat.nx.astype(float)
    my = -lat.ny.astype(float)
    n2 = lat.n2.astype(float)
    out = np.stack([_BINOM4[j] * x**j * my ** (4 - j) for j in range(5)] + [n2 * n2])
    out.setflags(write=False)
    return out


def lattice_sum(f, lat, kernel=None, symmetric=False, accurate=False, workers=None):
    r"""T[f](n) = Σ_{ℓ≠0,n} |n×ℓ|⁴ f_ℓ w(n−ℓ) at every point of the (2n_max+1)² grid (FFT, O(N log N)).

    The sum of eq:disc integ eq (with f = 1/Γ, w = 1/|m|⁴) and of its Jacobian (f = −δΓ/Γ²).
    ``f`` is a lattice array; its values off the lattice and at 0 are ignored (ℓ runs over
    the lattice only).  ``kernel``: a ``KernelFFT`` (default: the cached bare vertex).
    ``symmetric=True`` assumes f and w have the symmetry of the square (D4: n_x <-> n_y,
    n_x -> −n_x; true for the D4-symmetric Γ of either lattice) and works on one quadrant with
    real cosine/sine transforms (one forward, three inverse, each a quarter of the torus).  The output is defined at every grid point
    (off-lattice values are the same sum, evaluated there).

    Accuracy: the n-monomials n_x^j n_y^{4−j} multiply FFT outputs whose rounding error is
    absolute (~ε Σ|f|), while the sum itself can be much smaller than |n|⁴ Σ|f| at large |n|
    (for f = 1/Γ with Γ ~ n³ it is ~|n|³): the relative error grows ~ε|n|.  ``accurate=True`` also evaluates the mixed form
    |n×ℓ|⁴ = |ℓ×m|⁴ = Σ_j C(4,j) ℓ_x^j (−ℓ_y)^{4−j} m_x^{4−j} m_y^j (monomials of ℓ inside the
    convolution: absolute error ~ε Σ|ℓ|⁴|f|, independent of n) and uses it where it is the more
    accurate, |n| >= n_c = (Σ|ℓ|⁴|f| / Σ|f|)^{1/4}.  Cost: five more forward FFTs and one inverse.
    """
    if not isinstance(lat, Lattice):
        raise ValueError("lat must be a Lattice (see get_lattice)")
    kern = bare_kernel_fft(lat) if kernel is None else kernel
    if kern.nmax != lat.nmax or kern.M != lat.M:
        raise ValueError("kernel was built for a different n_max")
    if symmetric and not kern.d4:
        raise ValueError("symmetric=True needs a weight with the symmetry of the square (D4)")
    f = _masked(f, lat)
    if symmetric:
        return _lattice_sum_d4(f, lat, kern, accurate, _workers(workers, lat.M))
    L, M = lat.side, lat.M
    wk = _workers(workers, lat.M)
    fh = sfft.rfft2(f, s=(M, M), workers=wk)
    mono = _monomials(lat.nmax, lat.kind)  # C(4,j) n_x^j (−n_y)^{4−j}, j = 0..4 (cached)
    out = mono[0] * sfft.irfft2(fh * kern.hat[0], s=(M, M), workers=wk)[:L, :L]
    for j in range(1, 5):
        out += mono[j] * sfft.irfft2(fh * kern.hat[j], s=(M, M), workers=wk)[:L, :L]
    if accurate:
        n4 = mono[5]
        af = np.abs(f)
        sf = af.sum()
        if sf > 0:
            nc4 = (n4 * af).sum() / sf
            far = n4 >= nc4
            if np.any(far):
                acc = None
                for j in range(5):
                    # the same monomials, now of ℓ: C(4,j) ℓ_x^j (−ℓ_y)^{4−j} f_ℓ
                    gj = sfft.rfft2(mono[j] * f, s=(M, M), workers=wk)
                    term = gj * kern.hat[j]
                    acc = term if acc is None else acc + term
                mixed = sfft.irfft2(acc, s=(M, M), workers=wk)[:L, :L]
                out = np.where(far, mixed, out)
    return out


def _lattice_sum_d4(f, lat, kern, accurate, wk):
    """Symmetric path of ``lattice_sum``: f and w D4-symmetric.

    An even-even (odd-odd) M-periodic array has a real DFT equal to the 2-D DCT-I (minus the
    DST-I) of its quadrant, so every convolution runs on a quarter of the torus with real
    transforms: one DCT-I of f, then inverse DCT-I for K_0, K_2 and inverse DST-I for K_1
    (K_3, K_4 by transposition, n_x <-> n_y).  Output: the full lattice array, by reflection.
    """
    nmax = lat.nmax
    h = lat.M // 2
    c = nmax + 1
    fq = np.zeros((h + 1, h + 1))
    fq[:c, :c] = f[nmax:, nmax:]
    fc = sfft.dctn(fq, type=1, workers=wk)
    mono = _monomials(nmax, lat.kind)[:, nmax:, nmax:]  # C(4,j) n_x^j (−n_y)^{4−j} on n >= 0
    A = {}
    for j in (0, 2):
        A[j] = sfft.idctn(fc * kern.cos_hat[j], type=1, workers=wk)[:c, :c]
    a1 = np.zeros((c, c))
    a1[1:, 1:] = sfft.idstn(fc[1:h, 1:h] * kern.sin_hat[1], type=1, workers=wk)[: c - 1, : c - 1]
    A[1] = a1
    A[3] = a1.T
    A[4] = A[0].T
    out = mono[0] * A[0]
    for j in range(1, 5):
        out += mono[j] * A[j]
    if accurate:
        n4 = mono[5]
        af = np.abs(fq[:c, :c])
        w4 = np.where((np.arange(c) > 0)[:, None] & (np.arange(c) > 0)[None, :], 4.0, 2.0)
        w4[0, 0] = 1.0  # multiplicity of a quadrant point in the full lattice
        sf = (w4 * af).sum()
        if sf > 0:
            nc4 = (w4 * n4 * af).sum() / sf
            far = n4 >= nc4
            if np.any(far):
                # mixed form: G_j = C(4,j) ℓ_x^j (−ℓ_y)^{4−j} f (even-even for even j, odd-odd for odd j);
                # DFT products: even ĝ·k̂ = DCT·DCT; odd (−DST)(−DST) = DST·DST, an even spectrum
                spec = np.zeros((h + 1, h + 1))
                gq = np.zeros((h + 1, h + 1))
                for j in (0, 2, 4):
                    gq[:c, :c] = mono[j] * fq[:c, :c]
                    spec += sfft.dctn(gq, type=1, workers=wk) * kern.cos_hat[j]
                for j in (1, 3):
                    gq[:] = 0.0
                    gq[:c, :c] = mono[j] * fq[:c, :c]
                    spec[1:h, 1:h] += sfft.dstn(gq[1:h, 1:h], type=1, workers=wk) * kern.sin_hat[j]
                mixed = sfft.idctn(spec, type=1, workers=wk)[:c, :c]
                out = np.where(far, mixed, out)
    # reflect the quadrant n >= 0 to the full grid
    full = np.empty(lat.shape)
    full[nmax:, nmax:] = out
    full[:nmax, nmax:] = out[:0:-1, :]
    full[:, :nmax] = full[:, :nmax:-1]
    return full


def lattice_sum_direct(f, lat, w=None):
    """The same sum as ``lattice_sum`` by the direct O(N²) double sum (a reference for tests).

    Returns values at the lattice modes (others NaN).  ``w``: weight on the difference grid
    (default 1/|m|⁴).  Vectorised over ℓ, one pass per target mode block; use for n_max <= ~12.
    """
    f = _masked(f, lat)
    nmax = lat.nmax
    w = bare_weight(nmax) if w is None else np.asarray(w, float).copy()
    w[2 * nmax, 2 * nmax] = 0.0
    sel = np.flatnonzero(lat.mask)
    nx = lat.nx.ravel()[sel].astype(float)
    ny = lat.ny.ravel()[sel].astype(float)
    fv = f.ravel()[sel]
    cross = nx[:, None] * ny[None, :] - ny[:, None] * nx[None, :]  # n × ℓ
    ix = (lat.nx.ravel()[sel][:, None] - lat.nx.ravel()[sel][None, :]) + 2 * nmax
    iy = (lat.ny.ravel()[sel][:, None] - lat.ny.ravel()[sel][None, :]) + 2 * nmax
    terms = cross**4 * w[ix, iy] * fv[None, :]
    out = np.full(lat.shape, np.nan)
    out.ravel()[sel] = terms.sum(axis=1)
    return out


def convolve(a, b, lat, workers=None):
    """Linear convolution (a ∗ b)(m) = Σ_ℓ a_ℓ b_{m−ℓ} of two lattice arrays (full grids, unmasked),
    returned on the (4n_max+1)² difference grid."""
    M, K = lat.M, 4 * lat.nmax + 1
    wk = _workers(workers, lat.M)
    ah = sfft.rfft2(np.asarray(a, float), s=(M, M), workers=wk)
    bh = sfft.rfft2(np.asarray(b, float), s=(M, M), workers=wk)
    return sfft.irfft2(ah * bh, s=(M, M), workers=wk)[:K, :K]


class Cross4:
    """C(f, h)(m) = Σ_a |a×m|⁴ f_a h_{m−a} on the difference grid, with the transforms of f cached.

    |a×m|⁴ is expanded in monomials of a and of m (not of a and b = m − a):  (a_x m_y − a_y m_x)⁴ = Σ_j C(4,j) (−1)^j a_x^j a_y^{4−j} m_x^{4−j} m_y^j,
    so C = Σ_j C(4,j)(−1)^j m_x^{4−j} m_y^j [(a_x^j a_y^{4−j} f) ∗ h].  For small m the (a, b) expansion
    cancels terms ~(n_max²)⁴ f f down to |a×m|⁴ f f and loses digits growing with n_max (it
    dominated the residual of the lowest modes); here the terms are ~|m|⁴|a|⁴ f f, a factor of a
    few from the result.  Cost per call: one forward FFT of h and five inverse FFTs.
    """

    def __init__(self, f, lat, workers=None):
        self.lat = lat
        self.wk = _workers(workers, lat.M)
        M = lat.M
        x = lat.nx.astype(float)
        y = lat.ny.astype(float)
        f = np.where(lat.mask, f, 0.0)
        self.Mf = [sfft.rfft2(x**j * y ** (4 - j) * f, s=(M, M), workers=self.wk) for j in range(5)]
        self.fh = sfft.rfft2(f, s=(M, M), workers=self.wk)
        mx, my = difference_grid(lat.nmax)
        self.mono = [_BINOM4[j] * (-1) ** j * mx.astype(float) ** (4 - j) * my.astype(float) ** j for j in range(5)]

    def __call__(self, h=None):
        lat, M, K = self.lat, self.lat.M, 4 * self.lat.nmax + 1
        if h is None:
            hh = self.fh
        else:
            hh = sfft.rfft2(np.where(lat.mask, h, 0.0), s=(M, M), workers=self.wk)
        out = np.zeros((K, K))
        for j in range(5):
            out += self.mono[j] * sfft.irfft2(self.Mf[j] * hh, s=(M, M), workers=self.wk)[:K, :K]
        return out


def cross4_convolve(f, lat, h=None, workers=None):
    r"""C(m) = Σ_a |a×m|⁴ f_a h_{m−a} on the difference grid, a and m − a on the lattice (≠ 0).

    The bubble of the screened theory (``sce.screened_lattice``) is P(m) = ¼ cross4_convolve(1/Γ, lat).
    Output index [m_x+2n_max, m_y+2n_max].  See :class:`Cross4` (which caches the transforms of f).
    """
    return Cross4(_masked(f, lat), lat, workers)(None if h is None else _masked(h, lat))


def cross4_convolve_direct(f, lat, h=None):
    """Direct O(N²) reference for ``cross4_convolve`` (tests, n_max <= ~8)."""
    f = _masked(f, lat)
    h = f if h is None else _masked(h, lat)
    nmax = lat.nmax
    K = 4 * nmax + 1
    sel = np.flatnonzero(lat.mask)
    ax = lat.nx.ravel()[sel]
    ay = lat.ny.ravel()[sel]
    out = np.zeros((K, K))
    # pairs (a, b) both on the lattice; m = a + b
    cr = (ax[:, None] * ay[None, :] - ay[:, None] * ax[None, :]).astype(float) ** 4
    val = cr * f.ravel()[sel][:, None] * h.ravel()[sel][None, :]
    np.add.at(out, (ax[:, None] + ax[None, :] + 2 * nmax, ay[:, None] + ay[None, :] + 2 * nmax), val)
    return out


@functools.lru_cache(maxsize=8)
def _first_order_sum(nmax, kind):
    lat = _lattice(nmax, kind)
    n2 = lat.n2.astype(float)
    with np.errstate(divide="ignore"):
        f = np.where(lat.mask, 1.0 / (n2 * n2), 0.0)
    S = lattice_sum(f, lat, symmetric=True, accurate=True)
    S = np.where(lat.mask, S, np.nan)
    S.setflags(write=False)
    return S


def first_order_sum(nmax, lattice="box"):
    r"""S(n) = Σ_{ℓ≠0,n} |n×ℓ|⁴ / (|ℓ|⁴ |n−ℓ|⁴) over the lattice (eq:sum integ approx, left side).

    Returns a read-only lattice array (NaN off the lattice and at 0; cached).  Accurate to
    ~1e-13 relative (``lattice_sum(..., accurate=True)``).  It is the first-order (large-g)
    correction: Γ_n = g|n|⁴ + S(n)/(2g) + O(g⁻³) (eq:lin stat 2 pt w cutoff); compare with
    ``first_order_sum_integral``.
    """
    lat = get_lattice(nmax, lattice)
    return _first_order_sum(lat.nmax, lat.kind)


def first_order_sum_integral(n, nmax=math.inf):
    r"""The paper's integral approximation of S(n): (3π/4) n² [1 − ½ (n/n_max)²]
    (eq:evaluated integral with the cut-off of eq:lin stat 2 pt w cutoff; n_max = ∞ allowed)."""
    n = np.asarray(n, dtype=float)
    nmax = float(nmax)
    corr = 0.0 if math.isinf(nmax) else 0.5 * (n / nmax) ** 2
    return 0.75 * math.pi * n**2 * (1.0 - corr)


def shell_index(lat):
    """Shell number k = round(|n|) of every grid point (ties |n| = k + ½ cannot occur for integer n;
    docs/numerics.md, "Shells and classes")."""
    return np.rint(np.sqrt(lat.n2.astype(float))).astype(int)


def shell_stats(gamma, lat, kmax=None, gamma_cont=None):
    """Per-shell statistics of a lattice array Γ for shells k = 1..kmax (default n_max).

    Shell k is the modes with round(|n|) = k.  Returns a dict of arrays: k, count, shell (the
    harmonic mean 1/(2·mean of 1/(2Γ)), what a simulation's shell-averaged structure factor
    measures), anisotropy (max/min), and, when ``gamma_cont`` is given, continuous (its harmonic
    mean over the same modes) and ratio = shell/continuous.  Shells with no mode give NaN.
    """
    nmax = lat.nmax
    k = shell_index(lat)
    m = lat.mask
    kk = k[m]
    top = int(kk.max())
    kmax = nmax if kmax is None else int(kmax)
    if kmax < 1 or kmax > top:
        raise ValueError(f"kmax must be in 1..{top} for this lattice")
    nb = top + 1
    cnt = np.bincount(kk, minlength=nb).astype(float)
    inv = np.bincount(kk, weights=1.0 / gamma[m], minlength=nb)
    gmax = np.full(nb, -np.inf)
    gmin = np.full(nb, np.inf)
    np.maximum.at(gmax, kk, gamma[m])
    np.minimum.at(gmin, kk, gamma[m])
    with np.errstate(invalid="ignore", divide="ignore"):
        shell = cnt / inv
        aniso = gmax / gmin
        if gamma_cont is not None:
            cinv = np.bincount(kk, weights=1.0 / gamma_cont[m], minlength=nb)
            cont = cnt / cinv
        else:
            cont = np.full(nb, np.nan)
    sl = slice(1, kmax + 1)
    empty = cnt[sl] == 0
    res = {
        "k": np.arange(1, kmax + 1),
        "count": cnt[sl].astype(int),
        "shell": np.where(empty, np.nan, shell[sl]),
        "anisotropy": np.where(empty, np.nan, aniso[sl]),
        "continuous": np.where(empty, np.nan, cont[sl]),
    }
    res["ratio"] = res["shell"] / res["continuous"]
    return res
