"""The simulated mode lattice |n_x|, |n_y| <= nmax in a compact rfft layout, and the discrete SCE
rates on it.

The state of a realization is a complex array of shape ``(2*nmax+1, nmax+1)``: rows are
n_x = 0, 1, ..., nmax, -nmax, ..., -1 (FFT order), columns n_y = 0, ..., nmax. This is
exactly the ``rfft2(norm="forward")`` layout of a (2 nmax+1)^2 grid, so a stored mode
with n_y > 0 stands for itself and its mirror -n (weight 2 in full-plane averages), and
the n_y = 0 column holds both n and -n (weight 1 each, and they must be conjugate:
xi_{-n} = conj(xi_n), the field is real; eq:langevin equ nondim).

Relation to ``sce.kernel.Lattice(nmax, "box")``: that is the same set of modes on the full
(2 nmax+1)^2 plane, index [n_x + nmax, n_y + nmax]; `CompactLattice.from_full_plane` is the one
map from it to this layout (docs/numerics.md, "rfft layout weights").

Shells and classes (docs/numerics.md, "Shells and classes"): shell k = modes with round(|n|) = k
over the full plane, k = 1..nmax (corner modes with round(|n|) > nmax belong to no shell).
Classes: modes sharing the exact integer |n|^2 (they share Gamma up to lattice anisotropy).
Their averages are `Averaging` operators: each mode belongs to at most one row, so they are stored
by index (a CSR matrix with one entry per mode), memory and work proportional to the modes.

`gamma_sce` is the discrete SCE Γ_n of eq:disc integ eq on this lattice (solved by
``sce.lattice.solve_lattice``, box lattice): the ETD linear operator, the initial variance
1/(2Γ_n) and the HMC masses.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import scipy.sparse as sp

from sce.lattice import solve_lattice


@dataclass(frozen=True)
class CompactLattice:
    """Wavenumbers, masks, weights, shells and |n|^2 classes of the compact layout."""

    nmax: int

    def __post_init__(self):
        if int(self.nmax) != self.nmax or self.nmax < 1:
            raise ValueError(f"nmax must be an integer >= 1, got {self.nmax!r}")

    @property
    def shape(self) -> tuple[int, int]:
        return (2 * self.nmax + 1, self.nmax + 1)

    @cached_property
    def kx(self) -> np.ndarray:
        """n_x of each row, broadcastable (2n+1, 1)."""
        n = self.nmax
        return np.fft.fftfreq(2 * n + 1, 1.0 / (2 * n + 1)).astype(np.float64)[:, None]

    @cached_property
    def ky(self) -> np.ndarray:
        """n_y of each column, broadcastable (1, n+1)."""
        return np.arange(self.nmax + 1, dtype=np.float64)[None, :]

    @cached_property
    def n2(self) -> np.ndarray:
        """|n|^2 (exact integers stored as float64), shape (2n+1, n+1)."""
        return self.kx**2 + self.ky**2

    @cached_property
    def n4(self) -> np.ndarray:
        return self.n2**2

    @cached_property
    def weight(self) -> np.ndarray:
        """Full-plane weight of each stored mode: 2 for n_y > 0, 1 for n_y = 0, 0 for n = 0."""
        w = np.where(self.ky > 0, 2.0, 1.0) * np.ones(self.shape)
        w[0, 0] = 0.0
        return w

    @cached_property
    def mirror_rows(self) -> np.ndarray:
        """Row index of -n_x for each row (for the Hermitian n_y = 0 column)."""
        m = 2 * self.nmax + 1
        return (-np.arange(m)) % m

    @cached_property
    def nonzero(self) -> np.ndarray:
        """Boolean mask of the modes n != 0."""
        msk = np.ones(self.shape, bool)
        msk[0, 0] = False
        return msk

    # --- shells: round(|n|) = k -------------------------------------------------------
    @cached_property
    def shell_index(self) -> np.ndarray:
        """Shell k of each stored mode (0 for n = 0 and for corner modes with k > nmax)."""
        k = np.rint(np.sqrt(self.n2)).astype(int)
        k[k > self.nmax] = 0
        k[0, 0] = 0
        return k

    @cached_property
    def shells(self) -> np.ndarray:
        return np.arange(1, self.nmax + 1)

    @cached_property
    def shell_matrix(self) -> "Averaging":
        """(nshells, nmodes) averaging of normalised full-plane weights: row k averages shell k."""
        return self._average_matrix(self.shell_index.ravel() - 1, self.nmax)

    # --- exact |n|^2 classes ------------------------------------------------------------
    @cached_property
    def classes(self) -> np.ndarray:
        """Distinct |n|^2 > 0 on the lattice, ascending (int)."""
        return np.unique(self.n2[self.nonzero]).astype(int)

    @cached_property
    def class_matrix(self) -> "Averaging":
        """(nclasses, nmodes) averaging of normalised weights: row c averages class c."""
        n2 = self.n2.astype(int).ravel()
        row = np.searchsorted(self.classes, n2)
        row[0] = -1  # n = 0 is in no class
        return self._average_matrix(row, self.classes.size)

    @cached_property
    def class_shell(self) -> np.ndarray:
        """round(sqrt(|n|^2)) of each class (its shell; may exceed nmax for corners)."""
        return np.rint(np.sqrt(self.classes)).astype(int)

    def _average_matrix(self, row: np.ndarray, nrows: int) -> "Averaging":
        """The averaging whose row r < nrows holds the modes with ``row == r`` (-1: in no row), each
        with its full-plane weight divided by the row's total."""
        w = self.weight.ravel()
        mode = np.flatnonzero((row >= 0) & (w > 0))
        r = row[mode]
        total = np.bincount(r, weights=w[mode], minlength=nrows)
        m = sp.csr_array((w[mode] / total[r], (r, mode)), shape=(nrows, w.size))
        return Averaging(m)

    def shell_counts(self) -> np.ndarray:
        """Number of full-plane modes in each shell."""
        return np.bincount(self.shell_index.ravel(), weights=self.weight.ravel(), minlength=self.nmax + 1)[1:]

    def from_full_plane(self, full: np.ndarray, zero: float = 0.0) -> np.ndarray:
        """A full-plane array indexed [n_x + nmax, n_y + nmax] (``sce.kernel.Lattice``) in this
        layout, float64, with `zero` at n = 0 (the decoupled zero mode has no Γ)."""
        n = self.nmax
        out = np.asarray(full, float)[self.kx[:, 0].astype(int) + n][:, n:].copy()
        out[0, 0] = zero
        return out

    # --- Hermitian symmetry -------------------------------------------------------------
    def hermitian_defect(self, xi: np.ndarray) -> float:
        """max |xi_{-n} - conj(xi_n)| over the n_y = 0 column, and |Im xi_0|."""
        col = xi[..., :, 0]
        d = np.abs(col[..., self.mirror_rows] - np.conj(col))
        return float(d.max())

    def symmetrize(self, xi: np.ndarray) -> np.ndarray:
        """Impose xi_{-n} = conj(xi_n) on the n_y = 0 column in place (rows n_x < 0 follow n_x > 0)."""
        n = self.nmax
        col = xi[..., :, 0]
        col[..., n + 1:] = np.conj(col[..., 1:n + 1][..., ::-1])
        col[..., 0] = col[..., 0].real
        return xi

    def full_plane(self, xi: np.ndarray) -> dict:
        """Map {(nx, ny): xi_n} over the full plane (for direct-sum tests; small nmax only)."""
        n = self.nmax
        out = {}
        for r in range(2 * n + 1):
            nx = int(self.kx[r, 0])
            for c in range(n + 1):
                out[(nx, c)] = xi[r, c]
                out[(-nx, -c)] = np.conj(xi[r, c])
        return out


class Averaging:
    """A shell or class averaging (rows: averages, columns: modes of the compact layout) stored by
    index, used like the dense matrix it stands for: ``A @ x`` (x of shape (nmodes,) or (nmodes, P))
    and ``X @ A.T`` (X of shape (..., nmodes), any leading axes) give the averages; ``A[k]`` and
    ``A[i:j]`` are dense rows, ``A.sum(axis)`` sums like numpy, ``A.toarray()`` (or ``np.asarray(A)``)
    is the dense matrix (small lattices only: it is n_max^4 in size).

    ``sparse`` is the scipy CSR (or, transposed, CSC) matrix; products go through it, so each
    average sums its own entries only, in mode order.
    """

    __array_ufunc__ = None  # numpy defers ``ndarray @ A`` to ``A.__rmatmul__``

    def __init__(self, sparse):
        self.sparse = sparse

    @property
    def shape(self) -> tuple[int, int]:
        return self.sparse.shape

    @property
    def nbytes(self) -> int:
        """Bytes held: values, column indices and row pointers."""
        m = self.sparse
        return int(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes)

    @property
    def T(self) -> "Averaging":
        return Averaging(self.sparse.T)

    def __matmul__(self, x):
        x = np.asarray(x)
        if x.ndim <= 2:
            return self.sparse @ x
        return (self.sparse @ x.reshape(x.shape[0], -1)).reshape((self.shape[0],) + x.shape[1:])

    def __rmatmul__(self, x):
        x = np.asarray(x)
        flat = x.reshape(-1, x.shape[-1])
        out = (self.sparse.T @ flat.T).T  # (A^T X^T)^T = X A: the sparse operand on the left
        return out.reshape(x.shape[:-1] + (self.shape[1],))

    def __getitem__(self, key) -> np.ndarray:
        return self.sparse.tocsr()[key].toarray()

    def sum(self, axis=None):
        return np.asarray(self.sparse.sum(axis=axis))

    def toarray(self) -> np.ndarray:
        return self.sparse.toarray()

    def __array__(self, dtype=None, copy=None):
        a = self.toarray()
        return a if dtype is None else a.astype(dtype)


@lru_cache(maxsize=32)
def _gamma_sce(g: float, nmax: int) -> np.ndarray:
    gam = CompactLattice(nmax).from_full_plane(solve_lattice(g, nmax, "box").values)
    gam.flags.writeable = False
    return gam


def gamma_sce(g: float, nmax: int) -> np.ndarray:
    """Γ_n of the discrete SCE (eq:disc integ eq) on the box lattice, compact layout, 0 at n = 0."""
    return _gamma_sce(float(g), int(nmax)).copy()
