"""Initial states of a Langevin run: equilibrium states from the sampler, one per realization.

States file: an .npz with ``states``, complex128 of shape (R, 2n_max+1, n_max+1) in the compact
rfft layout of `validation.engine.lattice` (docs/numerics.md, "rfft layout weights"), and the
scalars ``g``, ``nmax``, ``dealias`` and ``seed`` of the sampling run. Realization r of the run
starts from states[r]; with exact dealiasing the sampler's states are distributed as the
stationary density ∝ exp(-2E) (docs/numerics.md, "Gradient flow and equilibrium"), so no
burn-in is needed.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import numpy as np

from .engine.lattice import CompactLattice

__all__ = ["InitialStates", "read_states", "initial_states"]

_KEYS = ("states", "g", "nmax", "dealias", "seed")


@dataclass(frozen=True, eq=False)
class InitialStates:
    """Validated initial states (R, 2n_max+1, n_max+1) and the sampler's seed."""

    states: np.ndarray
    seed: int

    @property
    def digest(self) -> str:
        """sha256 of the states and the seed (what a checkpoint was started from)."""
        h = hashlib.sha256(np.ascontiguousarray(self.states).tobytes())
        h.update(str(self.seed).encode())
        return h.hexdigest()


def read_states(path) -> dict:
    """The five fields of a states file; ValueError if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in _KEYS}
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise ValueError(f"{path} is not a states file (an .npz with {', '.join(_KEYS)}): {e}") from None


def initial_states(source, g: float, nmax: int, dealias: str, realizations: int | None) -> InitialStates:
    """Check a states file (a path) or a mapping with its fields against the run: the same g,
    n_max and dealias, one state per realization (realizations None: as many as the file holds),
    finite and Hermitian (xi_-n = conj(xi_n) on the n_y = 0 column)."""
    d = read_states(source) if isinstance(source, (str, os.PathLike)) else source
    missing = [k for k in _KEYS if k not in d]
    if missing:
        raise ValueError(f"initial states lack {', '.join(missing)}")
    name = source if isinstance(source, (str, os.PathLike)) else "initial states"
    states = np.asarray(d["states"])
    if states.dtype != np.complex128:
        raise ValueError(f"{name}: states must be complex128, got {states.dtype}")
    if float(d["g"]) != float(g):
        raise ValueError(f"{name} were sampled at g = {float(d['g'])!r}, not g = {float(g)!r}")
    if int(d["nmax"]) != nmax:
        raise ValueError(f"{name} were sampled at nmax = {int(d['nmax'])}, not nmax = {nmax}")
    if str(d["dealias"]) != dealias:
        raise ValueError(f"{name} were sampled with dealias = {str(d['dealias'])!r}, not {dealias!r}")
    lat = CompactLattice(nmax)
    if states.ndim != 3 or states.shape[1:] != lat.shape:
        raise ValueError(f"{name}: states have shape {states.shape}, not (R,) + {lat.shape}")
    R = states.shape[0]
    if realizations is not None and R != realizations:
        raise ValueError(f"{name} hold {R} states, one per realization, but realizations = {realizations}")
    if not np.isfinite(states).all():
        raise ValueError(f"{name}: states are not finite")
    if lat.hermitian_defect(states) > 1e-12 * max(float(np.abs(states).max()), 1e-300):
        raise ValueError(f"{name}: states are not Hermitian on the n_y = 0 column (not a real field)")
    return InitialStates(states.copy(), int(d["seed"]))
