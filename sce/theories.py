r"""The registry of theories of Γ_n: one place that says which theories exist and how each is solved.

A theory is a `Theory`: its lower-case key ``name`` (used everywhere in code, ``--theory`` and JSON),
its ``label`` (for tables and plots), its exponent η in the nonlinear range (Γ_n ∝ n^{4−η}), and its
two solvers, each returning the existing solution objects of ``sce.solution``:

* ``"sce"`` — the paper's first-order self-consistent expansion, eq:cont integ eq and eq:disc integ eq
  (Γ ∝ n³ at small n: η = 1);
* ``"scsa"`` — the screened theory (beyond the paper; ``sce.screened``), η = 4/(1+√15).

>>> from sce.theories import get
>>> get("scsa").label
'SCSA'

``register`` adds a theory (``registered`` for a ``with`` block that removes it again); ``python -m
sce.solve --theory NAME`` and ``sce.accuracy`` read the registry when they run.
"""
from __future__ import annotations

import contextlib
import math
import re
from dataclasses import dataclass
from typing import Callable

from .continuous import solve_continuous as _sce_continuous
from .lattice import solve_lattice as _sce_lattice
from .screened import ETA_SCSA, solve_screened_continuous, solve_screened_lattice

__all__ = ["Theory", "THEORIES", "RESERVED", "register", "unregister", "registered", "get", "names", "labels"]

#: names that are no theory: ``--theory both`` means every registered theory
RESERVED = ("both", "all")
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


@dataclass(frozen=True)
class Theory:
    """One theory of Γ_n.

    name : lower-case key (``[a-z][a-z0-9_]*``), e.g. ``"sce"``; label : display form, e.g. ``"SCE"``.
    exponent_eta : η of the nonlinear range, Γ_n ∝ n^{4−η}.
    continuous, lattice : the solvers behind `solve_continuous` and `solve_lattice`.
    description : one line for ``--help``; equation / lattice_equation : the equation labels solved.
    summary : the header line of its table (its equations), or "".
    takes_n_range : whether ``continuous`` takes ``n_range`` (where Γ is wanted; the SCSA's grid is built
        for it).
    """

    name: str
    label: str
    exponent_eta: float
    continuous: Callable
    lattice: Callable
    description: str = ""
    equation: str = ""
    lattice_equation: str = ""
    takes_n_range: bool = False
    summary: str = ""

    def solve_continuous(self, g, nmax, *, n_range=None, **kw):
        """The continuum solution at (g, n_max); ``n_range`` = (lo, hi), where Γ is wanted, is passed
        on when the solver takes it and ignored otherwise."""
        if n_range is not None and self.takes_n_range:
            kw["n_range"] = n_range
        return self.continuous(g, nmax, **kw)

    def solve_lattice(self, g, nmax, lattice="box", **kw):
        """The lattice solution on the ``lattice`` ("box" or "disk") of cut-off n_max."""
        return self.lattice(g, nmax, lattice, **kw)


def _scsa_continuous(g, nmax=math.inf, **kw):
    if not math.isfinite(float(nmax)) and g == 0:  # the CLI's wording for the case with no solution
        raise ValueError("the screened theory has no solution for g = 0 without a cut-off (the bubble diverges)")
    return solve_screened_continuous(g, nmax, **kw)


#: name -> Theory, in the order they are shown
THEORIES: dict[str, Theory] = {}


def register(theory: Theory) -> Theory:
    """Add ``theory`` to `THEORIES`; ValueError for a name that is taken, reserved or not a lower-case key."""
    if not isinstance(theory, Theory):
        raise ValueError(f"register takes a sce.theories.Theory, got {type(theory).__name__}")
    name = theory.name
    if not isinstance(name, str) or not _NAME.match(name) or name in RESERVED:
        raise ValueError(f"a theory name is a lower-case key [a-z][a-z0-9_]* other than {', '.join(RESERVED)}; "
                         f"got {name!r}")
    if name in THEORIES:
        raise ValueError(f"a theory named {name!r} is already registered")
    if not theory.label or any(t.label == theory.label for t in THEORIES.values()):
        raise ValueError(f"a theory needs a label of its own, got {theory.label!r}")
    THEORIES[name] = theory
    return theory


def unregister(name: str) -> Theory:
    """Remove the theory ``name`` (see `get`) from `THEORIES` and return it."""
    t = get(name)
    del THEORIES[t.name]
    return t


@contextlib.contextmanager
def registered(theory: Theory):
    """``with registered(t):`` — ``t`` is registered inside the block and removed after it."""
    register(theory)
    try:
        yield theory
    finally:
        THEORIES.pop(theory.name, None)


def get(name: str) -> Theory:
    """The theory called ``name`` (its key, or its label: "SCE" is "sce"); ValueError naming the known ones."""
    key = str(name).strip()
    if key not in THEORIES:
        key = next((t.name for t in THEORIES.values() if t.label == key or t.name == key.lower()), key)
    if key not in THEORIES:
        raise ValueError(f"unknown theory {name!r} (known: {', '.join(THEORIES)})")
    return THEORIES[key]


def names() -> tuple[str, ...]:
    """The registered names, in order."""
    return tuple(THEORIES)


def labels() -> tuple[str, ...]:
    """The registered labels, in order."""
    return tuple(t.label for t in THEORIES.values())


register(Theory(
    "sce", "SCE", 1.0, _sce_continuous, _sce_lattice,
    description="the paper's first-order self-consistent expansion",
    equation="eq:cont integ eq", lattice_equation="eq:disc integ eq"))
register(Theory(
    "scsa", "SCSA", ETA_SCSA, _scsa_continuous, solve_screened_lattice,
    description="the screened theory, where the bare vertex 1/|m|^4 becomes 1/(|m|^4 + P(m)) with the bubble P "
                "(beyond the paper; see sce.screened)",
    equation="sce.screened_continuous", lattice_equation="sce.screened_lattice", takes_n_range=True,
    summary="SCSA (screened theory, beyond the paper): Γ_n = g|n|⁴ + ½ Σ |n×ℓ|⁴/(Γ_ℓ[|n−ℓ|⁴ + P(n−ℓ)]), "
            "P(m) = ¼ Σ |a×m|⁴/(Γ_a Γ_{m−a})"))
