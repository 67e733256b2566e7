"""The FvK nonlinear term of eq:langevin equ nondim, computed in real space with FFTs.

    d xi_n/dt = -g|n|^4 xi_n + N_n(xi) + eta_n,
    N_n = -1/2 sum_{l1 != n, l2, l3} V_{n,l1,l2,l3} xi_l1 xi_l2 xi_l3            (eq:V)
        = -1/2 FT[ L(xi, phi) ]_n,   phi = nabla^{-4} L(xi, xi),

the Airy structure of eq:fvk xi and eq:fvk airy, with L(f,h) = f_xx h_yy + f_yy h_xx - 2 f_xy h_xy,
FT[L(f,h)]_m = sum_{a+b=m} |a x b|^2 f_a h_b and nabla^{-4} -> 1/|m|^4 (m != 0; the l1 != n
restriction of eq:langevin equ nondim is m = n - l1 != 0).

Dealiasing (docs/numerics.md, "Exact dealiasing")
--------------------------------------------------
``exact`` (default): the products are formed on an M x M grid with M >= 4 nmax + 1 (the next
FFT-friendly size). L(xi,xi) reaches 2 nmax and fits without aliasing; L(xi,phi) reaches
3 nmax and aliases only onto |n_i| > nmax, which is discarded: N_n equals the Fourier lattice
sum exactly (the truncation of the discrete SCE equation, eq:disc integ eq).
``aliased``: the (2 nmax+1)^2 grid of a plain pseudo-spectral code (the paper's 41 x 41). Both
products fold there; the result is not a discretisation of the same gradient flow (below).

Transforms are pruned to the band-limited rows/columns: an inverse transform does the
complex pass along n_x only on the nonzero n_y columns and lets ``irfft`` zero-pad n_y; a
forward transform keeps only the n_y columns needed before its n_x pass.

The zero mode decouples (eq: zeroth mode equ): every factor of L carries two derivatives,
so xi_0 never enters N, and N_0 = 0 (a x (-a) = 0).

Energy (docs/numerics.md, "Gradient flow and equilibrium"): with ``exact`` dealiasing the flow is a
gradient flow, force_n = -dE/d conj(xi_n) with
    E = 1/2 sum_n g|n|^4 |xi_n|^2 + 1/8 sum_{m != 0} |S_m|^2 / |m|^4,   S = FT[L(xi,xi)],
sums over the full plane, so the stationary density is proportional to exp(-2E). With ``aliased``
it is not: `energy` is then E with S_m replaced by its folded grid coefficients, and `drift` is not
minus its gradient (nor that of any energy defined here), so the aliased dynamics has no exp(-2E)
stationary state and the HMC sampler (which needs U = 2E and its gradient) is exact-only.

Backends (`validation.engine.backend`): every method takes its array namespace and device from
its input xi (numpy, CuPy, PyTorch, or any array-API library); the model's constants are numpy
arrays, copied once to each namespace and device. FFTs: ``scipy.fft`` with `workers` threads for
numpy, the namespace's ``fft`` extension otherwise. float64 / complex128 throughout.
"""
from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from .backend import HostConstants, device_of, forward_fft, namespace
from .lattice import CompactLattice

DEALIAS = ("exact", "aliased")


def grid_size(nmax: int, dealias: str) -> int:
    """Real-space grid points a side: >= 4 nmax + 1 (exact) or 2 nmax + 1 (aliased)."""
    if dealias == "exact":
        return sfft.next_fast_len(4 * nmax + 1, real=True)
    if dealias == "aliased":
        return 2 * nmax + 1
    raise ValueError(f"dealias must be one of {DEALIAS}, got {dealias!r}")


class FvKModel:
    """Linear rates, the nonlinear force N(xi) and the energy E on the lattice |n_i| <= nmax.

    Parameters
    ----------
    g : float >= 0      dimensionless bending rigidity (eq:g definition).
    nmax : int >= 1     lattice half-width.
    dealias : 'exact' | 'aliased'
    workers : int       threads for scipy.fft (numpy inputs).
    linear : bool       if True, N = 0 (the --linear switch).

    The methods accept xi of shape (..., 2n+1, n+1), complex128, from any array-API namespace,
    and return arrays of that namespace on xi's device.
    """

    def __init__(self, g: float, nmax: int, dealias: str = "exact", workers: int = 1,
                 linear: bool = False):
        if not np.isfinite(g) or g < 0:
            raise ValueError(f"g must be finite and >= 0, got {g!r}")
        self.g = float(g)
        self.lattice = lat = CompactLattice(int(nmax)) if not isinstance(nmax, CompactLattice) else nmax
        self.nmax = n = lat.nmax
        self.dealias = dealias
        self.M = M = grid_size(n, dealias)
        self.workers = int(workers)
        self.linear = bool(linear)
        self.rate = self.g * lat.n4  # g|n|^4, the linear decay rates (host)
        kx, ky = lat.kx, lat.ky
        # derivative symbols: d_xx -> -kx^2, d_yy -> -ky^2, d_xy -> -kx ky
        dxi = np.stack(np.broadcast_arrays(-kx**2, -ky**2, -kx * ky))[:, None]
        # the phi grid: all M rows (|m_x| <= 2n fit when exact), cS columns
        self.cS = cS = min(2 * n + 1, M // 2 + 1)
        mx = sfft.fftfreq(M, 1.0 / M)[:, None]
        my = np.arange(cS, dtype=np.float64)[None, :]
        m4 = (mx**2 + my**2) ** 2
        inv_m4 = np.divide(1.0, m4, out=np.zeros_like(m4), where=m4 > 0)
        dphi = np.stack(np.broadcast_arrays(-mx**2 * inv_m4, -my**2 * inv_m4, -mx * my * inv_m4))[:, None]
        # nonlinear() works with s = FT[xi_xx xi_yy - xi_xy^2] = S/2 and folds the constants of
        # N = -1/2 FT[xi_xx phi_yy + xi_yy phi_xx - 2 xi_xy phi_xy] into the phi symbols
        # (factor 2 (S = 2 s) times -1/2, and -2 on the xy term): no scaling passes on the grid.
        dphi_n = dphi * np.array([-1.0, -1.0, 2.0])[:, None, None, None]
        # energy weights: full-plane weight of each (M, cS) coefficient over |m|^4
        mweight_inv_m4 = np.where(my > 0, 2.0, 1.0) * np.ones((M, cS)) * inv_m4
        self._consts = HostConstants(rate=self.rate, dxi=dxi, dphi_n=dphi_n, weight_n4=lat.weight * lat.n4,
                                     mweight_inv_m4=mweight_inv_m4)
        self._bufs = {}

    # ------------------------------------------------------------------------------------
    def _pad_buffer(self, xp, device, key, shape):
        """A persistent zeroed complex buffer (..., M, M//2+1): only its low columns are written,
        so the n_y padding stays zero and irfft needs no reshaping copy (much faster)."""
        k = (xp.__name__, str(device), key, shape)
        b = self._bufs.get(k)
        if b is None:
            b = self._bufs[k] = xp.zeros(shape + (self.M, self.M // 2 + 1), dtype=xp.complex128,
                                         device=device)
        return b

    def _inverse(self, xp, device, coef, ncols: int, key: str):
        """Real grid values of band-limited coefficients (..., M, ncols) (n_x already padded).

        Transforms run on 2-D/3-D views (pocketfft is markedly slower on 4-D arrays)."""
        M, Mh, lead, fft = self.M, self.M // 2 + 1, coef.shape[:-2], forward_fft(xp)
        a = fft.ifft(xp.reshape(coef, (-1, M, ncols)), axis=-2, workers=self.workers, overwrite_x=True)
        if ncols == Mh:
            pad = a
        else:
            pad = self._pad_buffer(xp, device, key, a.shape[:1])
            pad[..., :ncols] = a
        r = fft.irfft(xp.reshape(pad, (-1, Mh)), n=M, axis=-1, workers=self.workers)
        return xp.reshape(r, lead + (M, M))

    def _forward(self, xp, f, ncols: int):
        """Coefficients (..., M, ncols) of real grid values f (..., M, M)."""
        M, lead, fft = self.M, f.shape[:-2], forward_fft(xp)
        a = fft.rfft(xp.reshape(f, (-1, M)), axis=-1, workers=self.workers)
        a = xp.reshape(a, (-1, M, M // 2 + 1))[..., :ncols]
        a = fft.fft(a, axis=-2, workers=self.workers)
        return xp.reshape(a, lead + (M, ncols))

    def _xi_derivatives(self, xp, device, c, xi):
        """xi_xx, xi_yy, xi_xy on the grid: shape (3, ..., M, M)."""
        n1 = self.nmax + 1
        buf = xp.zeros((3,) + xi.shape[:-2] + (self.M, n1), dtype=xp.complex128, device=device)
        d = xp.reshape(c["dxi"], (3,) + (1,) * (xi.ndim - 2) + c["dxi"].shape[-2:])
        buf[..., :n1, :] = d[..., :n1, :] * xi[..., :n1, :]
        buf[..., self.M - self.nmax:, :] = d[..., n1:, :] * xi[..., n1:, :]
        return self._inverse(xp, device, buf, n1, 'xi')

    def _source_half(self, xp, device, c, xi):
        """(s = FT[xi_xx xi_yy - xi_xy^2] = S/2 on the (M, cS) grid, the fields (3, ..., M, M))."""
        f = self._xi_derivatives(xp, device, c, xi)
        q = f[0, ...] * f[1, ...]
        q -= f[2, ...] * f[2, ...]
        return self._forward(xp, q, self.cS), f

    @staticmethod
    def _context(xi):
        return namespace(xi), device_of(xi)

    def airy_source(self, xi):
        """(S_m on the (M, cS) grid, the derivative fields (3, ..., M, M)); S = FT[L(xi,xi)]."""
        xp, device = self._context(xi)
        s, f = self._source_half(xp, device, self._consts(xp, device), xi)
        return 2.0 * s, f  # L(xi,xi) = 2(xi_xx xi_yy - xi_xy^2)

    def nonlinear(self, xi):
        """N_n = -1/2 FT[L(xi, phi)]_n on the lattice, same shape as xi (..., 2n+1, n+1)."""
        xp, device = self._context(xi)
        if self.linear:
            return xp.zeros_like(xi)
        c = self._consts(xp, device)
        s, f = self._source_half(xp, device, c, xi)
        return self._nonlinear_from(xp, device, c, xi.ndim, s, f)

    def _nonlinear_from(self, xp, device, c, ndim, s, f):
        """N from the half source s and the derivative fields f of `_source_half` (f is overwritten)."""
        d = xp.reshape(c["dphi_n"], (3,) + (1,) * (ndim - 2) + c["dphi_n"].shape[-2:])
        p = self._inverse(xp, device, d * s, self.cS, 'phi')  # -phi_xx, -phi_yy, 2 phi_xy (constants folded)
        # = -1/2 L(xi, phi); the fields f are not needed afterwards, so they take the products
        lxp = f[0, ...] * p[1, ...]
        f1, f2 = f[1, ...], f[2, ...]
        f1 *= p[0, ...]
        lxp += f1
        f2 *= p[2, ...]
        lxp += f2
        a = self._forward(xp, lxp, self.nmax + 1)
        out = xp.concat([a[..., :self.nmax + 1, :], a[..., self.M - self.nmax:, :]], axis=-2)
        out[..., 0, 0] = 0.0  # eq: zeroth mode equ
        return out

    def drift(self, xi):
        """The deterministic force -g|n|^4 xi + N(xi) (the zero mode has none)."""
        xp, device = self._context(xi)
        return self.nonlinear(xi) - self._consts(xp, device)["rate"] * xi

    def energy(self, xi):
        """The energy E above (full-plane sums), per realization (shape xi.shape[:-2]); with
        ``aliased``, S is the folded grid's, and the force is not minus the gradient of this E."""
        xp, device = self._context(xi)
        c = self._consts(xp, device)
        s = None if self.linear else self._source_half(xp, device, c, xi)[0]
        return self._energy_from(xp, c, xi, s)

    def _energy_from(self, xp, c, xi, s):
        """E from xi and its half source s (None for the linear model)."""
        e = 0.5 * self.g * xp.sum(c["weight_n4"] * xp.abs(xi) ** 2, axis=(-2, -1))
        if s is not None:
            S = 2.0 * s  # L(xi,xi) = 2(xi_xx xi_yy - xi_xy^2), as in airy_source
            e = e + 0.125 * xp.sum(c["mweight_inv_m4"] * xp.abs(S) ** 2, axis=(-2, -1))
        return e

    def drift_and_energy(self, xi):
        """(drift(xi), energy(xi)) from one set of transforms: the Airy source S serves both, so
        the pair costs one force (the numbers of the two methods, bit for bit)."""
        xp, device = self._context(xi)
        c = self._consts(xp, device)
        if self.linear:
            return self.drift(xi), self._energy_from(xp, c, xi, None)
        s, f = self._source_half(xp, device, c, xi)
        e = self._energy_from(xp, c, xi, s)
        return self._nonlinear_from(xp, device, c, xi.ndim, s, f) - c["rate"] * xi, e
