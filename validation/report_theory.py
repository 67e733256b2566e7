"""Theory lines for the validation report: the solved SCE (and the screened SCSA) on the
simulator's own mode lattice, averaged exactly as the simulator averages.

* SCE, discrete: eq:disc integ eq solved on the box lattice |n_x|, |n_y| <= n_max by
  ``sce.lattice.solve_lattice``; per shell (round|n| = k) and per exact |n|^2 class the
  prediction for a measured Γ_stat = 1/(2 <|ξ|^2>) is the weighted harmonic mean of Γ_n over the
  same modes with the same full-plane weights (``validation.lattice.Lattice.shell_matrix``).
* SCE, continuous: eq:cont integ eq, ``sce.continuous.solve_continuous(g, nmax)``.
* SCSA (issue 8): the RPA-screened lattice equations, ``sce.screened_lattice`` — optional: if the
  module (or a solve) is not available the report says so and draws the SCE only. Adding another
  theory is one entry in `THEORIES`.

All theory values are deterministic and cheap (< 1 s per g at n_max = 20), so they are recomputed
on every report run and never cached.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lattice import Lattice


@dataclass(frozen=True)
class TheoryLines:
    """One theory at one (g, n_max): per-mode Γ (compact layout) and its shell/class averages."""

    name: str
    g: float
    nmax: int
    mode_gamma: np.ndarray      # compact rfft layout of validation.lattice; 0 at n = 0
    shell_gamma: np.ndarray     # k = 1..nmax, harmonic mean over the shell
    class_gamma: np.ndarray     # per exact |n|^2 class (Lattice.classes), harmonic mean
    residual: float
    note: str = ""


def to_compact(full: np.ndarray, nmax: int) -> np.ndarray:
    """A lattice array indexed [n_x + nmax, n_y + nmax] (sce.lattice) -> compact layout."""
    lat = Lattice(nmax)
    rows = (lat.kx[:, 0].astype(int) + nmax)
    cols = np.arange(nmax + 1) + nmax
    out = np.array(full[np.ix_(rows, cols)], dtype=float)
    out[0, 0] = 0.0
    return out


def harmonic_means(mode_gamma: np.ndarray, nmax: int) -> tuple[np.ndarray, np.ndarray]:
    """(shell, class) predictions 1/(weighted mean of 1/Γ_n) -- like the measured 1/(2<|ξ|^2>)."""
    lat = Lattice(nmax)
    inv = np.zeros(lat.shape)
    nz = lat.nonzero
    inv[nz] = 1.0 / mode_gamma[nz]
    v = inv.ravel()
    return 1.0 / (lat.shell_matrix @ v), 1.0 / (lat.class_matrix @ v)


def sce_lines(g: float, nmax: int) -> TheoryLines:
    """The first-order SCE (eq:disc integ eq) on the simulated box lattice."""
    from sce.lattice import solve_lattice

    sol = solve_lattice(g, nmax, lattice="box")
    mg = to_compact(sol.gamma, nmax)
    sh, cl = harmonic_means(mg, nmax)
    return TheoryLines("SCE", float(g), int(nmax), mg, sh, cl, float(sol.residual))


def scsa_lines(g: float, nmax: int) -> TheoryLines:
    """The screened theory (issue 8) on the same lattice; raises ImportError if not available."""
    from sce.screened_lattice import solve_screened_lattice  # noqa: PLC0415 -- optional module

    sol = solve_screened_lattice(g, nmax, lattice="box")
    mg = to_compact(np.asarray(sol.gamma), nmax)
    sh, cl = harmonic_means(mg, nmax)
    return TheoryLines("SCSA", float(g), int(nmax), mg, sh, cl, float(sol.residual))


#: name -> solver of the lattice theories drawn beside the simulation (first = the paper's)
THEORIES = {"SCE": sce_lines, "SCSA": scsa_lines}


def continuous_gamma(g: float, nmax: int, n: np.ndarray) -> np.ndarray:
    """Γ(n) of the continuous SCE (eq:cont integ eq) at real n in (0, nmax]."""
    from sce.continuous import solve_continuous

    return np.asarray(solve_continuous(g, nmax).gamma(np.asarray(n, float)), float)


def continuous_scsa_gamma(g: float, nmax: int, n: np.ndarray):
    """Γ(n) of the continuum SCSA (``sce.screened.solve_screened_continuous``); a failed solve
    raises, and ``all_theories`` reports it in the report instead of drawing a line."""
    from sce.screened import solve_screened_continuous

    n = np.asarray(n, float)
    sol = solve_screened_continuous(float(g), float(nmax), n_range=(float(n.min()), float(n.max())))
    return np.asarray(sol.gamma(n), float)


def all_theories(g: float, nmax: int) -> tuple[dict, dict]:
    """{name: TheoryLines} for every theory that solves, and {name: reason} for the others."""
    out, missing = {}, {}
    for name, fn in THEORIES.items():
        try:
            out[name] = fn(g, nmax)
        except ImportError as e:
            missing[name] = f"not available ({e})"
        except Exception as e:  # noqa: BLE001 -- reported, never silently dropped
            if name == "SCE":
                raise
            missing[name] = f"solve failed: {type(e).__name__}: {e}"
    return out, missing


def sce_fit_cubic_quartic(lines: TheoryLines):
    """eq:static fit applied to the theory's own shell values (relative LS): its C and A."""
    from sce.analysis import fit_cubic_quartic

    k = np.arange(1, lines.nmax + 1, dtype=float)
    return fit_cubic_quartic(k, lines.shell_gamma)


def finite(x) -> bool:
    return x is not None and math.isfinite(float(x))


# ------------------------------------------------------------------------------------------
# a cache for the theory lines (the continuum SCSA costs seconds per g): keyed by g, n_max and
# a hash of the solvers' source files, so a changed solver is never served stale values
_SOURCES = ("continuous.py", "lattice.py", "kernel.py", "screened_lattice.py", "screened_continuous.py",
            "screened.py")


def _source_hash() -> str:
    import hashlib
    import os

    import sce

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
    import json
    import os

    key = f"theory_{_source_hash()}_{float(g)!r}_{int(nmax)}_{len(n_cont)}"
    path = os.path.join(cache_dir, key + ".npz")
    if os.path.exists(path):
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            th = {nm: TheoryLines(nm, float(g), int(nmax), z[f"{nm}_mode"], z[f"{nm}_shell"], z[f"{nm}_class"],
                                  float(meta["residual"][nm])) for nm in meta["names"]}
            cont = {nm: (z[f"cont_{nm}"] if f"cont_{nm}" in z.files else None) for nm in ("SCE", "SCSA")}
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
    tmp = path + ".tmp.npz"
    np.savez(tmp, meta=json.dumps(meta), **arrays)
    os.replace(tmp, path)
    return th, missing, cont
