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

Reproducibility: each realization owns a `numpy.random.Generator` (`noise_generator`, from
SeedSequence(seed).spawn(R)); noise for `block` steps is drawn in one call per realization, so a
realization's numbers depend neither on the batch it is stepped in nor on the number of workers.

Backends (`validation.engine.backend`): the standard normals are always drawn on the host, in
blocks, and the increments are assembled in the namespace and on the device of the run
(`assemble_unit_noise` takes its namespace from its input). numpy runs use numpy's default
generator (PCG64). Every other backend uses the counter-based Philox generator
(``numpy.random.Philox``) seeded from the same SeedSequence, whose blocks are transferred to the
device: a run is reproducible per backend and independent of the number of workers, while runs
on different backends (FFT rounding, other streams) agree statistically, not bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from .backend import Backend, complex_from, namespace
from .lattice import CompactLattice

_SQRT_HALF = math.sqrt(0.5)


def noise_generator(seed: np.random.SeedSequence, backend: str = "numpy") -> np.random.Generator:
    """A realization's generator: PCG64 (numpy's default) for numpy, Philox for other backends."""
    if backend == "numpy":
        return np.random.default_rng(seed)
    return np.random.Generator(np.random.Philox(seed))


def generator_state(rng: np.random.Generator) -> dict:
    """The state of a generator as plain JSON values (Philox keeps its counter, key and buffer in
    uint64 arrays; they become lists of ints), for checkpoints."""
    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v.tolist() if isinstance(v, np.ndarray) else v
    return plain(rng.bit_generator.state)


def generator_from_state(state: dict) -> np.random.Generator:
    """The generator whose ``bit_generator.state`` is `state` (PCG64 or Philox; as returned by
    ``bit_generator.state`` or by `generator_state`)."""
    bits = {"PCG64": np.random.PCG64, "Philox": np.random.Philox}[state["bit_generator"]]()
    bits.state = state
    return np.random.Generator(bits)


def draw_normals(rngs, lattice: CompactLattice, block: int) -> np.ndarray:
    """Standard normals for `block` steps of each generator on the host, shape
    (B, block, 2, 2n+1, n+1) ([:, :, 0] for Re, [:, :, 1] for Im): generator b fills z[b] with
    one draw, so its numbers do not depend on B."""
    z = np.empty((len(rngs), block, 2) + lattice.shape)
    for b, r in enumerate(rngs):
        r.standard_normal(out=z[b])
    return z


def assemble_unit_noise(z, lattice: CompactLattice):
    """Unit increments (block, B, 2n+1, n+1), complex128, from normals z (B, block, 2, 2n+1, n+1)
    of any array namespace: w = (z_Re + i z_Im)/sqrt 2, Hermitian on the n_y = 0 column, and
    w_0 = z_Re at n = 0 (real, unit variance)."""
    xp, n = namespace(z), lattice.nmax
    z = xp.permute_dims(z, (1, 0, 2, 3, 4))
    re, im = z[..., 0, :, :], z[..., 1, :, :]
    w = complex_from(re, im)
    w *= _SQRT_HALF
    w[..., 0, 0] = xp.astype(re[..., 0, 0], xp.complex128)
    w[..., n + 1:, 0] = xp.conj(xp.flip(w[..., 1:n + 1, 0], axis=-1))
    return w


def unit_noise_batch(rngs, lattice: CompactLattice, block: int, backend: Backend | None = None):
    """Noise for a batch of realizations: shape (block, B, 2n+1, n+1), one draw per generator
    (the numbers of `unit_noise` for each generator: realization b's stream does not depend on B),
    as arrays of `backend` (default: numpy on the host)."""
    z = draw_normals(rngs, lattice, block)
    return assemble_unit_noise(z if backend is None else backend.asarray(z), lattice)


def unit_noise(rng: np.random.Generator, lattice: CompactLattice, block: int) -> np.ndarray:
    """`block` unit increments for one realization, shape (block, 2n+1, n+1), complex128.

    E|w_n|^2 = 1 for every n (n = 0 included, real), Hermitian on the n_y = 0 column.
    """
    return unit_noise_batch([rng], lattice, block)[:, 0]


def gaussian_field(rng: np.random.Generator, lattice: CompactLattice, variance: np.ndarray) -> np.ndarray:
    """A Hermitian Gaussian field with E|xi_n|^2 = variance_n (used for initial conditions)."""
    w = unit_noise(rng, lattice, 1)[0]
    return w * np.sqrt(variance)
