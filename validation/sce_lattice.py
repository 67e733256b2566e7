"""The discrete SCE rates Gamma_n on the simulated lattice (eq:disc integ eq), for the simulator.

    Gamma_n = g|n|^4 + 1/2 sum_{l != 0, n} |n x l|^4 / (Gamma_l |n - l|^4),   l over |l_i| <= nmax.

Used as the linear operator of the ETD step and for the initial variance 1/(2 Gamma_n); it is
not the project's SCE solver (sce/), only a fast fixed point here. With m = n - l the sum is
five FFT convolutions of f = 1/Gamma with kernels m_x^{4-j} m_y^j / |m|^4 (NOTES.md), zero-padded
to >= 4 nmax + 1 points a side (a linear, not circular, convolution).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.fft as sfft
from scipy.special import comb

from sce.errors import ConvergenceError


@lru_cache(maxsize=32)
def _solve(g: float, nmax: int, tol: float, maxiter: int):
    n = nmax
    P = sfft.next_fast_len(4 * n + 1, real=True)
    k = np.arange(-n, n + 1, dtype=float)
    nx, ny = np.meshgrid(k, k, indexing="ij")  # full-plane lattice, index i <-> n_x = i - n
    n2 = nx**2 + ny**2
    m = sfft.fftfreq(P, 1.0 / P)
    mx, my = np.meshgrid(m, m, indexing="ij")
    m4 = (mx**2 + my**2) ** 2
    inv = np.divide(1.0, m4, out=np.zeros_like(m4), where=m4 > 0)
    kern = [sfft.rfft2(mx ** (4 - j) * my**j * inv) for j in range(5)]
    mono = [comb(4, j) * nx**j * (-ny) ** (4 - j) for j in range(5)]
    gamma = g * n2**2 + np.sqrt(np.pi / 2) * n2**1.5
    gamma[n, n] = np.inf

    def rhs(gam):
        f = np.zeros((P, P))
        f[:2 * n + 1, :2 * n + 1] = 1.0 / gam  # f at index (i, j) <-> l = (i - n, j - n)
        fh = sfft.rfft2(f)
        s = np.zeros_like(nx)
        for j in range(5):
            c = sfft.irfft2(fh * kern[j], s=(P, P))
            # conv index (i + a) <-> n = (i - n) + m ; we need n in [-n, n] -> rows i = 0..2n
            s += mono[j] * c[:2 * n + 1, :2 * n + 1]
        out = g * n2**2 + 0.5 * s
        out[n, n] = np.inf
        return out

    res = np.inf
    for it in range(1, maxiter + 1):
        new = rhs(gamma)
        fin = np.isfinite(gamma)
        res = float(np.max(np.abs(new[fin] / gamma[fin] - 1)))
        gamma = np.sqrt(gamma * new)  # geometric damping: the plain map oscillates
        if res < tol:
            break
    else:
        raise ConvergenceError(f"lattice SCE fixed point missed tol={tol}", res, maxiter)
    return gamma, res, it


def gamma_full_plane(g: float, nmax: int, tol: float = 1e-11, maxiter: int = 2000) -> np.ndarray:
    """Gamma on the full (2n+1)^2 plane, index [n_x + n, n_y + n]; inf at n = 0."""
    return _solve(float(g), int(nmax), tol, maxiter)[0].copy()


def gamma_compact(g: float, nmax: int, **kw) -> np.ndarray:
    """Gamma_n in the compact rfft layout of validation.lattice (0 at n = 0)."""
    full = gamma_full_plane(g, nmax, **kw)
    n = nmax
    rows = np.r_[0:n + 1, -n:0] + n
    out = full[rows][:, n:].copy()
    out[0, 0] = 0.0
    return out
