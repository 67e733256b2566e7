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

Reproducibility: each realization owns a noise stream (`noise_stream`, from its SeedSequence
child); noise for `block` steps is drawn in one call per realization, so a realization's numbers
depend neither on the batch it is stepped in nor on the number of workers.

Backends (`validation.engine.backend`): numpy runs use numpy's default generator (PCG64) on the
host. Every other backend draws the simulator's noise on its device from the
counter-based Philox4x32-10 generator (`CounterNormals`: Salmon, Moraes, Dror & Shaw, SC'11,
checked against the known answers of its reference implementation, Random123), keyed per
realization by 64 bits of the same SeedSequence child: the normals of block b of realization r
are a pure function of (key_r, b, their index), computed with int64 array arithmetic in the
run's namespace, so nothing is drawn on the host or copied to the device, and the state is the
key and the block counter. A run is reproducible per backend and independent of the batch, the
number of workers and resuming, while runs on different backends (other streams, FFT rounding)
agree statistically, not bit for bit. The HMC sampler's few random numbers per trajectory
(momenta, the accept uniform) are drawn on the host: PCG64 with numpy, ``numpy.random.Philox``
(also counter-based) with the other backends (`noise_generator`).
"""
from __future__ import annotations

import math

import numpy as np

from .backend import Backend, complex_from, namespace
from .lattice import CompactLattice

_SQRT_HALF = math.sqrt(0.5)


def noise_generator(seed: np.random.SeedSequence, backend: str = "numpy") -> np.random.Generator:
    """A host generator: PCG64 (numpy's default) for numpy, Philox for other backends (the sampler's)."""
    if backend == "numpy":
        return np.random.default_rng(seed)
    return np.random.Generator(np.random.Philox(seed))


def noise_stream(seed: np.random.SeedSequence, backend: str = "numpy"):
    """A realization's Langevin noise stream: PCG64 on the host for numpy, `CounterNormals` (drawn
    on the device) for every other backend."""
    if backend == "numpy":
        return np.random.default_rng(seed)
    return CounterNormals.from_seed(seed)


_MASK32 = 0xFFFFFFFF
#: Philox4x32 multipliers and Weyl key increments (Salmon et al., SC'11)
_PHILOX_M = (0xD2511F53, 0xCD9E8D57)
_PHILOX_W = (0x9E3779B9, 0xBB67AE85)


def _mulhilo32(a, m: int):
    """(hi, lo) 32-bit words of a * m for int64 arrays 0 <= a < 2^32 and m < 2^32, without any
    intermediate beyond 2^49 (int64 is the widest integer type every array library supports)."""
    p_hi, p_lo = a * (m >> 16), a * (m & 0xFFFF)
    mid = p_lo + ((p_hi & 0xFFFF) << 16)
    return (p_hi >> 16) + (mid >> 32), mid & _MASK32


def philox4x32(c0, c1, c2, c3, k0, k1, rounds: int = 10):
    """The Philox4x32 bijection of the counter (c0..c3) under the key (k0, k1): four int64 arrays
    of 32-bit words (broadcast together), any array namespace."""
    for r in range(rounds):
        if r:
            k0, k1 = (k0 + _PHILOX_W[0]) & _MASK32, (k1 + _PHILOX_W[1]) & _MASK32
        hi0, lo0 = _mulhilo32(c0, _PHILOX_M[0])
        hi1, lo1 = _mulhilo32(c2, _PHILOX_M[1])
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    return c0, c1, c2, c3


class CounterNormals:
    """A realization's counter-based stream of standard normals (Philox4x32-10, Box-Muller).

    Block b (the b-th call of `normals_batch` for this stream) holds K normals; pair i of them
    comes from the counter (i mod 2^32, i div 2^32, b mod 2^32, b div 2^32) under the stream's key:
    two 53-bit uniforms from the four output words (as numpy makes a double from two words),
    u1, u2 -> sqrt(-2 ln(1 - u1)) (cos 2pi u2, sin 2pi u2)."""

    kind = "Philox4x32-10"

    def __init__(self, key, block: int = 0):
        self.key, self.block = (int(key[0]), int(key[1])), int(block)

    @classmethod
    def from_seed(cls, seed: np.random.SeedSequence) -> "CounterNormals":
        return cls(seed.generate_state(2, np.uint32))

    def state(self) -> dict:
        return {"bit_generator": self.kind, "key": list(self.key), "block": self.block}


def counter_normals(streams, count: int, xp, device=None):
    """`count` standard normals of the next block of each stream, shape (len(streams), count), as
    float64 arrays of the namespace xp on `device`; advances each stream by one block."""
    npair = -(-count // 2)
    i = xp.arange(npair, dtype=xp.int64, device=device)[None, :]
    col = lambda v: xp.asarray(v, dtype=xp.int64, device=device)[:, None]  # noqa: E731
    blocks = [s.block for s in streams]
    w = philox4x32(i & _MASK32, i >> 32, col([b & _MASK32 for b in blocks]), col([b >> 32 for b in blocks]),
                   col([s.key[0] for s in streams]), col([s.key[1] for s in streams]))
    # 53-bit integers (a >> 5) 2^26 + (b >> 6) from two words, exact in float64
    u1, u2 = (xp.astype(w[0] >> 5, xp.float64) * 67108864.0 + xp.astype(w[1] >> 6, xp.float64),
              xp.astype(w[2] >> 5, xp.float64) * 67108864.0 + xp.astype(w[3] >> 6, xp.float64))
    r = xp.sqrt(-2.0 * xp.log1p(-u1 * 2.0**-53))
    t = (2.0 * math.pi * 2.0**-53) * u2
    z = xp.reshape(xp.stack([r * xp.cos(t), r * xp.sin(t)], axis=-1), (len(streams), 2 * npair))
    for s in streams:
        s.block += 1
    return z[:, :count]


def generator_state(rng) -> dict:
    """The state of a generator (a numpy Generator or `CounterNormals`) as plain JSON values
    (Philox keeps its counter, key and buffer in uint64 arrays; they become lists of ints), for
    checkpoints."""
    if isinstance(rng, CounterNormals):
        return rng.state()

    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v.tolist() if isinstance(v, np.ndarray) else v
    return plain(rng.bit_generator.state)


def generator_from_state(state: dict):
    """The generator whose state is `state` (PCG64, Philox: a numpy Generator, as from
    ``bit_generator.state`` or `generator_state`; Philox4x32-10: `CounterNormals`)."""
    if state["bit_generator"] == CounterNormals.kind:
        return CounterNormals(state["key"], state["block"])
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
    as arrays of `backend` (default: numpy on the host). Numpy generators draw on the host (then
    the normals are copied to the backend's device); `CounterNormals` streams draw on the device."""
    if rngs and isinstance(rngs[0], CounterNormals):
        xp, device = (np, None) if backend is None else (backend.xp, backend.device)
        z = counter_normals(rngs, block * 2 * lattice.shape[0] * lattice.shape[1], xp, device)
        return assemble_unit_noise(xp.reshape(z, (len(rngs), block, 2) + lattice.shape), lattice)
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


def substep_weights(rate, dt: float, k: int) -> np.ndarray:
    """Weights c (k, *rate.shape) that make one unit increment of a step dt from the k unit
    increments w_1..w_k of its substeps h = dt/k (coupled time-step levels: `coarse_unit_noise`).

    For the OU part of a step with linear rate λ (ETD's operator; λ = 0 for Euler, whose noise is
    a plain Wiener increment) the exact noise of the step dt is Σ_j e^{-λh(k-j)} s_h w_j with
    s_h² = (1 − e^{-2λh})/(2λ), of variance s_dt² = (1 − e^{-2λdt})/(2λ); the step expects it as
    s_dt w, so c_j = e^{-λh(k-j)} s_h / s_dt (Σ c_j² = 1; 1/√k at λ = 0)."""
    lam = np.asarray(rate, float)
    h = float(dt) / k
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(lam > 0, np.expm1(-2.0 * lam * h) / np.expm1(-2.0 * lam * float(dt)), 1.0 / k)
    j = np.arange(1, k + 1, dtype=float).reshape((k,) + (1,) * lam.ndim)
    return np.exp(-lam * h * (k - j)) * np.sqrt(ratio)


def coarse_unit_noise(w, weights):
    """Unit increments (block, B, ...) of a coarse step from the k fine increments of each, w
    (k block, B, ...) in time order, with `substep_weights` (k, ...) as an array of w's namespace:
    w_c = Σ_j c_j w_j (the one place the levels' noise is combined)."""
    xp = namespace(w)
    k = weights.shape[0]
    w = xp.reshape(w, (w.shape[0] // k, k) + tuple(w.shape[1:]))
    return xp.sum(w * xp.reshape(weights, (k, 1) + tuple(weights.shape[1:])), axis=1)


def unit_noise_levels(rngs, lattice: CompactLattice, block: int, weights=None, backend: Backend | None = None):
    """`unit_noise_batch` for a run whose steps are k = len(weights) substeps of a finer level:
    k consecutive blocks of the finer level's numbers (the same calls on the same streams as that
    level's run makes), combined by `coarse_unit_noise`; weights None: `unit_noise_batch` itself."""
    if weights is None:
        return unit_noise_batch(rngs, lattice, block, backend)
    xp = np if backend is None else backend.xp
    fine = [unit_noise_batch(rngs, lattice, block, backend) for _ in range(weights.shape[0])]
    return coarse_unit_noise(xp.concat(fine, axis=0), weights)
