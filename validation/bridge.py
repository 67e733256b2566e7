"""The theories on the simulator's own mode lattice, averaged exactly as the simulator averages.

Every theory registered in `sce.theories.THEORIES` is drawn: the registry is read when a function
here runs, so a theory registered from outside (``sce.theories.register``) shows up without an
edit of this module. The built-in ones:

* SCE, discrete: eq:disc integ eq solved on the box lattice |n_x|, |n_y| <= n_max by
  ``sce.lattice.solve_lattice``; per shell (round|n| = k) and per exact |n|^2 class the
  prediction for a measured Γ_stat = 1/(2 <|ξ|^2>) is the weighted harmonic mean of Γ_n over the
  same modes with the same full-plane weights (docs/numerics.md, "Shells and classes").
* SCE, continuous: eq:cont integ eq, ``sce.continuous.solve_continuous(g, nmax)``.
* SCSA: the screened lattice equations, ``sce.screened.solve_screened_lattice``; if its solve
  fails the report says so and draws the SCE only.
* Dynamics like for like (`theory_dynamic`): a theory's C_n(t) = exp(−Γ_n t) averaged over the
  simulator's shells/classes and fitted with the simulator's own routine.

Keys: `lattice_theories` (the verdict's input) is keyed by the registry's lower-case ``name``;
`all_theories` and `cached_theories` (the report's input) by the theory's ``label``, which is how
the report's tables, figures and CSV columns name a theory (docs/names.md).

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
from sce import theories as _registry

from .engine.lattice import CompactLattice
from .engine.measure import fit_gamma
from .engine.runner import CorruptFileError, load_arrays, save_arrays

__all__ = ["TheoryLines", "harmonic_means", "theory_lines", "sce_lines", "scsa_lines", "THEORIES", "all_theories",
           "continuous_gamma", "continuous_scsa_gamma", "cached_theories", "lattice_theories", "theory_dynamic"]

#: the registry itself (``sce.theories.THEORIES``: name -> Theory), read at every call
THEORIES = _registry.THEORIES


@dataclass(frozen=True)
class TheoryLines:
    """One theory at one (g, n_max): per-mode Γ (compact layout) and its shell/class averages.

    ``name`` is the theory's label (``sce.theories.Theory.label``, e.g. "SCE"): the report keys
    its theories by label."""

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


def theory_lines(name: str, g: float, nmax: int) -> TheoryLines:
    """The registered theory ``name`` (key or label, `sce.theories.get`) on the simulated box lattice."""
    t = _registry.get(name)
    return _lines(t.label, t.solve_lattice(g, nmax, "box"), g, nmax)


def sce_lines(g: float, nmax: int) -> TheoryLines:
    """The first-order SCE (eq:disc integ eq) on the simulated box lattice."""
    return theory_lines("sce", g, nmax)


def scsa_lines(g: float, nmax: int) -> TheoryLines:
    """The screened theory on the same lattice."""
    return theory_lines("scsa", g, nmax)


def continuous_gamma(g: float, nmax: int, n: np.ndarray, theory: str = "sce") -> np.ndarray:
    """Γ(n) of a registered theory's continuum solution (default the SCE, eq:cont integ eq) at real n
    in (0, nmax]; a theory whose solver takes it is solved for n_range = (min n, max n)."""
    n = np.asarray(n, float)
    t = _registry.get(theory)
    sol = t.solve_continuous(float(g), float(nmax), n_range=(float(n.min()), float(n.max())))
    return np.asarray(sol.gamma(n), float)


def continuous_scsa_gamma(g: float, nmax: int, n: np.ndarray):
    """Γ(n) of the continuum SCSA (``sce.screened.solve_screened_continuous``); a failed solve raises."""
    return continuous_gamma(g, nmax, n, "scsa")


def all_theories(g: float, nmax: int, skip=()) -> tuple[dict, dict]:
    """{label: TheoryLines} for every registered theory that solves, and {label: reason} for the
    others (labels in ``skip`` are left out). The first registered theory (the paper's SCE) must
    solve: its failure raises."""
    out, missing = {}, {}
    for i, t in enumerate(_registry.THEORIES.values()):
        if t.label in skip:
            continue
        try:
            out[t.label] = theory_lines(t.name, g, nmax)
        except Exception as e:  # noqa: BLE001 -- reported, never silently dropped
            if i == 0:
                raise
            missing[t.label] = f"solve failed: {type(e).__name__}: {e}"
    return out, missing


def lattice_theories(g, nmax) -> dict:
    """Every registered theory on the box, keyed by its name: ``NAME`` the shell harmonic means
    (k = 1..nmax; the solver's own ``.shell`` where it has one), ``NAME_mode`` the per-mode Γ_n in
    the compact layout (NaN at n = 0), ``NAME_residual`` the solver's residual; ``names`` the names
    in registry order."""
    lat = CompactLattice(nmax)
    out = {"names": _registry.names()}
    for name, t in _registry.THEORIES.items():
        sol = t.solve_lattice(g, nmax, "box")
        shell = getattr(sol, "shell", None)
        if shell is None:
            shell = harmonic_means(lat.from_full_plane(sol.values), int(nmax))[0]
        out.update({name: np.asarray(shell, float), f"{name}_mode": lat.from_full_plane(sol.values, np.nan),
                    f"{name}_residual": float(sol.residual)})
    return out


def theory_dynamic(gamma_mode, matrix, lags, gamma_ref, window):
    """Fitted rate of the theory's C(t) = Σ_n w_n exp(−Γ_n t) (weights = rows of `matrix`, the
    simulator's shell or class averaging) with the simulator's own fit on the same lags/window.
    Non-finite Γ_n (the zero mode) carry no weight."""
    gm = np.where(np.isfinite(gamma_mode), gamma_mode, 0.0).ravel()
    wmask = np.isfinite(gamma_mode).ravel()
    C = np.exp(-np.asarray(lags, float)[:, None] * gm[None, :]) * wmask[None, :]  # (L, modes)
    Ck = C @ matrix.T  # (L, K); an `Averaging` or a dense matrix
    return fit_gamma(lags, Ck, np.asarray(gamma_ref, float), window)


# ------------------------------------------------------------------------------------------
# a cache for the theory lines (the continuum SCSA costs seconds per g): keyed by g, n_max and
# a hash of every source file of sce/ (any of them may change a solver's values), so a changed
# solver is never served stale values
def _source_files() -> list[str]:
    base = os.path.dirname(sce.__file__)
    return sorted(os.path.join(dp, f) for dp, _, fs in os.walk(base) for f in fs if f.endswith(".py"))


def _source_hash() -> str:
    h = hashlib.sha256()
    base = os.path.dirname(sce.__file__)
    for p in _source_files():
        with open(p, "rb") as fh:
            h.update(os.path.relpath(p, base).encode() + b"\0" + hashlib.sha256(fh.read()).digest())
    return h.hexdigest()[:16]


def _builtin(t) -> bool:
    """Whether a theory's solvers are sce's own (covered by `_source_hash`, so cacheable)."""
    return all(getattr(f, "__module__", "").split(".")[0] == "sce" for f in (t.continuous, t.lattice))


def cached_theories(g: float, nmax: int, cache_dir: str, n_cont: np.ndarray):
    """(theories, missing, continuous), keyed by label: `all_theories` and continuous = {label:
    Γ(n_cont), or None where the lattice solve failed}, loaded from / saved to
    cache_dir/theory_<hash>.npz. Only theories whose solvers are sce's own are cached (the hash
    covers sce's solver files); one registered from outside is solved at every call."""
    key = f"theory_{_source_hash()}_{float(g)!r}_{int(nmax)}_{len(n_cont)}"
    path = os.path.join(cache_dir, key + ".npz")
    order = [t.label for t in _registry.THEORIES.values()]
    cacheable = [t.label for t in _registry.THEORIES.values() if _builtin(t)]
    z = None
    if os.path.exists(path):
        try:
            z = load_arrays(path)
        except CorruptFileError as e:  # never used: reported in one line and recomputed
            sys.stderr.write(f"validation: theory cache {key} is damaged ({e}); recomputing it\n")
    th, missing, cont = {}, {}, {}
    if z is not None:
        meta = json.loads(str(z["meta"]))
        if set(cacheable) <= set(meta["names"]) | set(meta["missing"]):
            th = {nm: TheoryLines(nm, float(g), int(nmax), z[f"{nm}_mode"], z[f"{nm}_shell"], z[f"{nm}_class"],
                                  float(meta["residual"][nm])) for nm in meta["names"] if nm in cacheable}
            missing = {nm: why for nm, why in meta["missing"].items() if nm in cacheable}
            cont = {nm: z.get(f"cont_{nm}") for nm in cacheable}
        else:  # a built-in theory the cached file does not know: solve them all again
            z = None
    solved, failed = all_theories(g, nmax, skip=set(th) | set(missing))
    th.update(solved)
    missing.update(failed)
    for t in _registry.THEORIES.values():
        if t.label not in cont:
            cont[t.label] = continuous_gamma(g, nmax, n_cont, t.name) if t.label in th else None
    th = {nm: th[nm] for nm in order if nm in th}
    missing = {nm: missing[nm] for nm in order if nm in missing}
    cont = {nm: cont[nm] for nm in order}
    if z is None:
        keep = [nm for nm in th if nm in cacheable]
        arrays = {}
        for nm in keep:
            t = th[nm]
            arrays.update({f"{nm}_mode": t.mode_gamma, f"{nm}_shell": t.shell_gamma, f"{nm}_class": t.class_gamma})
        arrays.update({f"cont_{nm}": cont[nm] for nm in keep if cont[nm] is not None})
        meta = dict(names=keep, missing={nm: w for nm, w in missing.items() if nm in cacheable},
                    residual={nm: th[nm].residual for nm in keep})
        os.makedirs(cache_dir, exist_ok=True)
        save_arrays(path, dict(arrays, meta=json.dumps(meta)))
    return th, missing, cont
