"""The theories on the simulator's own mode lattice, averaged exactly as the simulator averages.

* SCE, discrete: eq:disc integ eq solved on the box lattice |n_x|, |n_y| <= n_max by
  ``sce.lattice.solve_lattice``; per shell (round|n| = k) and per exact |n|^2 class the
  prediction for a measured Γ_stat = 1/(2 <|ξ|^2>) is the weighted harmonic mean of Γ_n over the
  same modes with the same full-plane weights (docs/numerics.md, "Shells and classes").
* SCE, continuous: eq:cont integ eq, ``sce.continuous.solve_continuous(g, nmax)``.
* SCSA: the screened lattice equations, ``sce.screened.solve_screened_lattice``; if its solve
  fails the report says so and draws the SCE only. Adding another theory is one entry in
  `THEORIES`.
* Dynamics like for like (`theory_dynamic`): a theory's C_n(t) = exp(−Γ_n t) averaged over the
  simulator's shells/classes and fitted with the simulator's own routine.

Every full-plane array of a solver goes to the compact layout through the one map
``CompactLattice.from_full_plane``.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import dataclass

import numpy as np

import sce
from sce.continuous import solve_continuous
from sce.lattice import solve_lattice
from sce.screened import solve_screened_continuous, solve_screened_lattice

from .engine.lattice import CompactLattice
from .engine.measure import fit_gamma
from .engine.runner import CorruptFileError, load_arrays, save_arrays

__all__ = ["TheoryLines", "harmonic_means", "sce_lines", "scsa_lines", "THEORIES", "all_theories",
           "continuous_gamma", "continuous_scsa_gamma", "cached_theories", "lattice_theories", "theory_dynamic"]


@dataclass(frozen=True)
class TheoryLines:
    """One theory at one (g, n_max): per-mode Γ (compact layout) and its shell/class averages."""

    name: str
    g: float
    nmax: int
    mode_gamma: np.ndarray      # compact rfft layout of validation.engine.lattice; 0 at n = 0
    shell_gamma: np.ndarray     # k = 1..nmax, harmonic mean over the shell
    class_gamma: np.ndarray     # per exact |n|^2 class (CompactLattice.classes), harmonic mean
    residual: float
    note: str = ""


def harmonic_means(mode_gamma: np.ndarray, nmax: int) -> tuple[np.ndarray, np.ndarray]:
    """(shell, class) predictions 1/(weighted mean of 1/Γ_n) -- like the measured 1/(2<|ξ|^2>)."""
    lat = CompactLattice(nmax)
    inv = np.zeros(lat.shape)
    nz = lat.nonzero
    inv[nz] = 1.0 / mode_gamma[nz]
    v = inv.ravel()
    return 1.0 / (lat.shell_matrix @ v), 1.0 / (lat.class_matrix @ v)


def _lines(name, sol, g, nmax) -> TheoryLines:
    mg = CompactLattice(nmax).from_full_plane(sol.values)
    sh, cl = harmonic_means(mg, nmax)
    return TheoryLines(name, float(g), int(nmax), mg, sh, cl, float(sol.residual))


def sce_lines(g: float, nmax: int) -> TheoryLines:
    """The first-order SCE (eq:disc integ eq) on the simulated box lattice."""
    return _lines("SCE", solve_lattice(g, nmax, lattice="box"), g, nmax)


def scsa_lines(g: float, nmax: int) -> TheoryLines:
    """The screened theory on the same lattice."""
    return _lines("SCSA", solve_screened_lattice(g, nmax, lattice="box"), g, nmax)


#: name -> solver of the lattice theories drawn beside the simulation (first = the paper's)
THEORIES = {"SCE": sce_lines, "SCSA": scsa_lines}


def continuous_gamma(g: float, nmax: int, n: np.ndarray) -> np.ndarray:
    """Γ(n) of the continuous SCE (eq:cont integ eq) at real n in (0, nmax]."""
    return np.asarray(solve_continuous(g, nmax).gamma(np.asarray(n, float)), float)


def continuous_scsa_gamma(g: float, nmax: int, n: np.ndarray):
    """Γ(n) of the continuum SCSA (``sce.screened.solve_screened_continuous``); a failed solve
    raises, and ``all_theories`` reports it in the report instead of drawing a line."""
    n = np.asarray(n, float)
    sol = solve_screened_continuous(float(g), float(nmax), n_range=(float(n.min()), float(n.max())))
    return np.asarray(sol.gamma(n), float)


def all_theories(g: float, nmax: int) -> tuple[dict, dict]:
    """{name: TheoryLines} for every theory that solves, and {name: reason} for the others."""
    out, missing = {}, {}
    for name, fn in THEORIES.items():
        try:
            out[name] = fn(g, nmax)
        except Exception as e:  # noqa: BLE001 -- reported, never silently dropped
            if name == "SCE":
                raise
            missing[name] = f"solve failed: {type(e).__name__}: {e}"
    return out, missing


def lattice_theories(g, nmax) -> dict:
    """The lattice SCE and SCSA on the box: the solvers' shell harmonic means (k = 1..nmax) and
    per-mode Γ_n in the compact layout (``*_mode``, NaN at n = 0), with the solvers' residuals."""
    a = solve_lattice(g, nmax, "box")
    b = solve_screened_lattice(g, nmax, "box")
    lat = CompactLattice(nmax)
    return dict(sce=np.asarray(a.shell, float), scsa=np.asarray(b.shell, float),
                sce_mode=lat.from_full_plane(a.values, np.nan), scsa_mode=lat.from_full_plane(b.values, np.nan),
                sce_residual=float(a.residual), scsa_residual=float(b.residual))


def theory_dynamic(gamma_mode, matrix, lags, gamma_ref, window):
    """Fitted rate of the theory's C(t) = Σ_n w_n exp(−Γ_n t) (weights = rows of `matrix`, the
    simulator's shell or class averaging) with the simulator's own fit on the same lags/window.
    Non-finite Γ_n (the zero mode) carry no weight."""
    gm = np.where(np.isfinite(gamma_mode), gamma_mode, 0.0).ravel()
    wmask = np.isfinite(gamma_mode).ravel()
    C = np.exp(-np.asarray(lags, float)[:, None] * gm[None, :]) * wmask[None, :]  # (L, modes)
    Ck = C @ np.asarray(matrix).T  # (L, K)
    return fit_gamma(lags, Ck, np.asarray(gamma_ref, float), window)


# ------------------------------------------------------------------------------------------
# a cache for the theory lines (the continuum SCSA costs seconds per g): keyed by g, n_max and
# a hash of the solvers' source files, so a changed solver is never served stale values
_SOURCES = ("continuous.py", "lattice.py", "kernel.py", "screened_lattice.py", "screened_continuous.py",
            "screened.py")


def _source_hash() -> str:
    h = hashlib.sha256()
    base = os.path.dirname(sce.__file__)
    for f in _SOURCES:
        p = os.path.join(base, f)
        if os.path.exists(p):
            with open(p, "rb") as fh:
                h.update(fh.read())
    return h.hexdigest()[:16]


def cached_theories(g: float, nmax: int, cache_dir: str, n_cont: np.ndarray):
    """(theories, missing, continuous) with continuous = {"SCE": Γ(n_cont), "SCSA": Γ(n_cont) or None},
    loaded from / saved to cache_dir/theory_<hash>.npz."""
    key = f"theory_{_source_hash()}_{float(g)!r}_{int(nmax)}_{len(n_cont)}"
    path = os.path.join(cache_dir, key + ".npz")
    z = None
    if os.path.exists(path):
        try:
            z = load_arrays(path)
        except CorruptFileError as e:  # never used: reported in one line and recomputed
            sys.stderr.write(f"validation: theory cache {key} is damaged ({e}); recomputing it\n")
    if z is not None:
        meta = json.loads(str(z["meta"]))
        th = {nm: TheoryLines(nm, float(g), int(nmax), z[f"{nm}_mode"], z[f"{nm}_shell"], z[f"{nm}_class"],
                              float(meta["residual"][nm])) for nm in meta["names"]}
        cont = {nm: z.get(f"cont_{nm}") for nm in ("SCE", "SCSA")}
        return th, meta["missing"], cont
    th, missing = all_theories(g, nmax)
    cont = {"SCE": continuous_gamma(g, nmax, n_cont),
            "SCSA": continuous_scsa_gamma(g, nmax, n_cont) if "SCSA" in th else None}
    arrays = {}
    for nm, t in th.items():
        arrays.update({f"{nm}_mode": t.mode_gamma, f"{nm}_shell": t.shell_gamma, f"{nm}_class": t.class_gamma})
    for nm, v in cont.items():
        if v is not None:
            arrays[f"cont_{nm}"] = v
    meta = dict(names=list(th), missing=missing, residual={nm: t.residual for nm, t in th.items()})
    os.makedirs(cache_dir, exist_ok=True)
    save_arrays(path, dict(arrays, meta=json.dumps(meta)))
    return th, missing, cont
