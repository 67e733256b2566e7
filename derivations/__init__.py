"""Symbolic derivation checks of Steinbock & Katzav, "Thermally driven elastic membranes
are quasi-linear across all scales".

Every check *derives* a result of the paper from the model's definitions (integrate,
expand, substitute, solve, enumerate) and compares it with what the paper states.
Where the paper is loose or wrong, the check derives the correct result and says so
in its PASS line ("paper states X; derived Y"); derivations are never bent to match.

Usage (from any directory once the package is installed; from the repository root otherwise)::

    python -m derivations          # one line per claim, then "N passed, M failed"
    sce-derivations                # the same (console script)

The checks only compute and print: nothing is written to disk.

Registry: a module defines ``@claim("<eq label>")`` functions.  A claim returns the
one-line description of what was derived (PASS), or raises :class:`ClaimFailed` with
what it got and what was expected (FAIL).
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from typing import Callable

__all__ = ["claim", "ClaimFailed", "require", "all_claims", "run_claim", "MODULES"]

#: topic modules, in the paper's order
MODULES = (
    "kernel",
    "scalings",
    "linear_statics",
    "angular",
    "linear_dynamics",
    "sce_equations",
    "asymptotics",
    "exponents",
    "timescales",
    "estimates",
    "equilibrium",
    "scsa",
)


class ClaimFailed(Exception):
    """A derivation disagreed with its expectation."""

    def __init__(self, got, expected):
        super().__init__(f"{got} vs {expected}")
        self.got = got
        self.expected = expected


def require(ok, got, expected):
    """Raise :class:`ClaimFailed` (``got`` vs ``expected``) unless ``ok``."""
    if not bool(ok):
        raise ClaimFailed(got, expected)


@dataclass(frozen=True)
class Claim:
    label: str
    func: Callable[[], str]
    module: str

    @property
    def id(self):
        return f"{self.module.rsplit('.', 1)[-1]}::{self.label}"


_REGISTRY: list[Claim] = []


def claim(label: str):
    """Register the decorated zero-argument function as the check of ``label``."""

    def deco(func):
        _REGISTRY.append(Claim(label, func, func.__module__))
        return func

    return deco


def all_claims() -> list[Claim]:
    """Import every topic module and return the registered claims in order."""
    for name in MODULES:
        importlib.import_module(f"{__name__}.{name}")
    return list(_REGISTRY)


@dataclass(frozen=True)
class Outcome:
    claim: Claim
    passed: bool
    line: str
    seconds: float


def run_claim(c: Claim) -> Outcome:
    """Run one claim; never raises (an unexpected exception is a FAIL)."""
    t0 = time.perf_counter()
    try:
        what = c.func()
        ok, line = True, f"PASS {c.label}: {what}"
    except ClaimFailed as exc:
        ok, line = False, f"FAIL {c.label}: {exc.got} vs {exc.expected}"
    except Exception as exc:  # a crash is a failed derivation, reported as such
        ok, line = False, f"FAIL {c.label}: {type(exc).__name__}: {exc} vs a completed derivation"
    return Outcome(c, ok, line, time.perf_counter() - t0)
