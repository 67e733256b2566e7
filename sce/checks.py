"""The input rules every solver of the package applies, one function (and one message) per rule.

* ``check_g``: the coupling g of eq:g definition is a finite real number >= 0.
* ``check_nmax``: the cut-off n_max is a finite integer >= 1 (an integer-valued float counts) or
  +∞ (``math.inf``, ``float("inf")``); ``lattice=True`` refuses ∞ (a lattice is finite).
* ``check_scale``: Γ at the cut-off, ≈ g·n_max⁴ (and ~ n_max³ when g is small), is at most
  ``MAX_G_NMAX4`` = 1e300: g·n_max⁴ and n_max³ are bounded by it, so that every Γ, lattice sum and
  reciprocal of the solvers is a normal float64.
* ``check_no_cutoff_scale``: without a cut-off the scale n = 1/g is representable: g = 0 or
  ``MIN_G_NO_CUTOFF`` <= g <= 1/``MIN_G_NO_CUTOFF``.
* ``check_lattice_kind``: a lattice is ``"box"`` (|n_x|, |n_y| <= n_max) or ``"disk"`` (|n| <= n_max).
* ``check_tol``: a tolerance (max relative residual) lies in (0, 1].
* ``check_maxiter``: an iteration budget is an integer >= 1.
* ``check_memory``: a solve's memory estimate is at most the machine's physical memory
  (``machine_memory``), checked before anything is allocated.

Each raises ``ValueError`` naming the argument, the rule and the value given.
"""
from __future__ import annotations

import math
import numbers
import os

__all__ = ["LATTICES", "MAX_G_NMAX4", "MIN_G_NO_CUTOFF", "check_g", "check_nmax", "check_scale",
           "check_no_cutoff_scale", "check_lattice_kind", "check_tol",
           "check_maxiter", "check_memory", "machine_memory"]

LATTICES = ("box", "disk")
#: The largest g·n_max⁴ (≈ Γ at the cut-off) the solvers accept: the lattice sums reach a few
#: times it and the reciprocals 1/Γ must stay normal numbers.
MAX_G_NMAX4 = 1e300
#: For n_max = ∞, the smallest g > 0 (and 1/it the largest) whose scale 1/g is representable.
MIN_G_NO_CUTOFF = 1e-90


def check_g(g) -> float:
    """g as a float; ValueError unless it is a finite real number >= 0."""
    try:
        v = float(g)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond float64
        v = math.nan
    if isinstance(g, bool) or not math.isfinite(v) or v < 0:
        raise ValueError(f"g must be a finite real number >= 0, got {g!r}")
    return v


def check_nmax(nmax, *, lattice=False):
    """n_max as an ``int``, or ``math.inf``; ValueError unless it is a finite integer >= 1 or
    (unless ``lattice``) +∞."""
    ok = False
    if isinstance(nmax, numbers.Real) and not isinstance(nmax, bool):
        try:
            v = float(nmax)
        except OverflowError:  # an int beyond float64: too large for any solver
            v = math.nan
        if v == math.inf:
            ok = not lattice
            out = math.inf
        elif math.isfinite(v) and v >= 1 and v == int(v):
            ok, out = True, int(v)
    if not ok:
        rule = "a finite integer >= 1" if lattice else "a finite integer >= 1 or inf"
        raise ValueError(f"nmax must be {rule}, got {nmax!r}")
    return out


def check_scale(g, n, name="n_max"):
    """ValueError unless Γ(n) — ≈ g n⁴ in the linear tail, ≈ √(π/2) n³ in the nonlinear range; n =
    n_max, or the largest n asked for without a cut-off, called ``name`` in the message — is a
    float64 with room to spare: g·n⁴ and n³ at most ``MAX_G_NMAX4``."""
    big = math.log10(MAX_G_NMAX4)
    if g > 0 and math.log10(g) + 4 * math.log10(n) > big:
        raise ValueError(f"g*{name}^4 = {g:.3g}*{n:.6g}^4 is too large: the largest representable is "
                         f"{MAX_G_NMAX4:g} (Γ({name}) ≈ g*{name}^4 in float64)")
    if 3 * math.log10(n) > big:
        raise ValueError(f"{name}^3 = {n:.6g}^3 is too large: the largest representable is {MAX_G_NMAX4:g} "
                         f"(Γ({name}) ~ {name}^3 in float64)")


def check_no_cutoff_scale(g):
    """For n_max = ∞: ValueError unless g = 0 or ``MIN_G_NO_CUTOFF`` <= g <= 1/``MIN_G_NO_CUTOFF``.
    The solution's scale is n = 1/g, where Γ ≈ g⁻³; its nodes span e^{±14} of it, so g⁻³ e^{±56}
    must stay a normal float64."""
    if g != 0 and not MIN_G_NO_CUTOFF <= g <= 1 / MIN_G_NO_CUTOFF:
        raise ValueError(f"with nmax = inf, g must be 0 or in [{MIN_G_NO_CUTOFF:g}, {1 / MIN_G_NO_CUTOFF:g}] "
                         f"(Γ(1/g) ≈ g^-3 in float64), got {g!r}")


def check_lattice_kind(kind) -> str:
    """The lattice kind; ValueError unless it is one of ``LATTICES``."""
    if not isinstance(kind, str) or kind not in LATTICES:
        raise ValueError(f"lattice must be one of {LATTICES}, got {kind!r}")
    return kind


def check_tol(tol, name="tol") -> float:
    """A tolerance as a float; ValueError unless it is a real number in (0, 1]."""
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not 0 < float(tol) <= 1:
        raise ValueError(f"{name} must be a real number in (0, 1], got {tol!r}")
    return float(tol)


def check_maxiter(maxiter, name="maxiter") -> int:
    """An iteration budget as an int; ValueError unless it is an integer >= 1."""
    if isinstance(maxiter, bool) or not isinstance(maxiter, numbers.Integral) or maxiter < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {maxiter!r}")
    return int(maxiter)


def machine_memory() -> int:
    """The machine's physical memory in bytes (``os.sysconf``; else ``MemTotal`` of /proc/meminfo)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return 1024 * int(line.split()[1])
    raise OSError("cannot determine the machine's memory")


def check_memory(nbytes, what):
    """ValueError unless ``nbytes`` (the memory estimate of ``what``) is at most ``machine_memory()``."""
    have = machine_memory()
    if nbytes > have:
        raise ValueError(f"{what} needs about {nbytes / 2**30:.1f} GiB (estimated from its padded FFT grid), "
                         f"more than this machine's {have / 2**30:.1f} GiB")
