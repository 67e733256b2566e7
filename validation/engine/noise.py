"""THE noise convention of the simulator (the one place it is defined).

eq:langevin equ nondim has <eta_n(t) eta_n'(t')> = delta(t - t') delta_{n,-n'} with eta
Hermitian (eta_{-n} = conj(eta_n), the field is real). Over a step dt the Wiener increment
dW_n = int eta_n dt therefore has

    E[dW_n conj(dW_n)] = dt,   E[dW_n dW_n] = 0 (n != 0),   dW_{-n} = conj(dW_n),   dW_0 real with E dW_0^2 = dt.

`unit_noise` draws w with dW = sqrt(dt) * w (or the OU-weighted increment of the ETD step),
directly on the lattice in the compact rfft layout of `validation.engine.lattice`: Re and Im of each
stored mode are independent N(0, 1/2); the n_y = 0 column is then made Hermitian (rows
n_x < 0 are the conjugates of rows n_x > 0 -- independent draws there would halve the
variance of a real field); w_0 is real N(0, 1). This is distributed exactly as
rfft2(norm="forward") of real white noise of unit variance times M on an M x M grid,
masked to the lattice (docs/numerics.md, "Noise"), without the extra transform.

Reproducibility: each realization owns a `numpy.random.Generator` (from
SeedSequence(seed).spawn(R)); noise for `block` steps is drawn in one call per realization.
"""
from __future__ import annotations

import numpy as np

from .lattice import CompactLattice

_SQRT_HALF = np.sqrt(0.5)


def unit_noise(rng: np.random.Generator, lattice: CompactLattice, block: int) -> np.ndarray:
    """`block` unit increments for one realization, shape (block, 2n+1, n+1), complex128.

    E|w_n|^2 = 1 for every n (n = 0 included, real), Hermitian on the n_y = 0 column.
    """
    return unit_noise_batch([rng], lattice, block)[:, 0]


def unit_noise_batch(rngs, lattice: CompactLattice, block: int) -> np.ndarray:
    """Noise for a batch of realizations: shape (block, B, 2n+1, n+1), one draw per generator
    (the numbers of `unit_noise` for each generator: realization b's stream does not depend on B)."""
    w = np.empty((block, len(rngs)) + lattice.shape, np.complex128)
    w0 = np.empty((block, len(rngs)))
    for b, r in enumerate(rngs):  # one draw per realization: its stream does not depend on B
        z = r.standard_normal((block, 2) + lattice.shape)
        wb = w[:, b]
        wb.real = z[:, 0]
        wb.imag = z[:, 1]
        w0[:, b] = z[:, 0, 0, 0]
    w *= _SQRT_HALF
    w[:, :, 0, 0] = w0  # the zero mode is real with unit variance
    lattice.symmetrize(w)
    return w


def gaussian_field(rng: np.random.Generator, lattice: CompactLattice, variance: np.ndarray) -> np.ndarray:
    """A Hermitian Gaussian field with E|xi_n|^2 = variance_n (used for initial conditions)."""
    w = unit_noise(rng, lattice, 1)[0]
    return w * np.sqrt(variance)
