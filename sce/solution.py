r"""What every solution object of the package answers, and how (the contract of the solvers).

Each solver of ``sce`` — ``solve_continuous``, ``solve_lattice``, ``solve_screened_lattice``,
``solve_screened_continuous`` — either returns a solution or raises: ``ValueError`` for bad
arguments, ``sce.ConvergenceError`` (with ``.residual`` and ``.iterations``) when it misses its
tolerance.  A returned solution has converged, and answers:

``residual``
    The max relative residual of the solved equation at the returned Γ (float, <= the solver's
    ``tol``).
``iterations``
    Newton iterations (int) of the solve.
``grid``
    Where the solution is stored: the nodes n (1-D array) of a continuum solution; the integer
    mode coordinates ``(nx, ny)`` (two (2n_max+1)² arrays, ``indexing="ij"``) of a lattice solution.
``values``
    Γ on ``grid``: Γ(n) at the nodes (continuum); the (2n_max+1)² array of Γ at mode
    (nx[i, j], ny[i, j]), NaN off the lattice and at n = 0 (lattice).
``gamma(...)``
    Γ anywhere the solution is defined, vectorised: a continuum solution takes n (real |n| > 0,
    array or scalar); a lattice solution takes a mode (nx, ny) (integers, arrays or scalars).
    A scalar argument gives a float.  ValueError outside the domain.
``structure_factor(...)``
    The static structure factor ⟨ξ_n ξ_−n⟩ = 1/(2Γ) (eq:nonlin static 2 pt zeroth order), same
    arguments as ``gamma``.

Calling a solution is ``gamma``.
"""
from __future__ import annotations

__all__ = ["Solution"]


class Solution:
    """Base class of the solution objects (module docstring: ``residual``, ``iterations``, ``grid``,
    ``values``, ``gamma(...)``, ``structure_factor(...)``).  Subclasses define ``gamma``."""

    residual: float
    iterations: int

    @property
    def grid(self):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def gamma(self, *where):  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def structure_factor(self, *where):
        """⟨ξ_n ξ_−n⟩ = 1/(2Γ) (eq:nonlin static 2 pt zeroth order), bar units; arguments as ``gamma``."""
        return 0.5 / self.gamma(*where)

    def __call__(self, *where):
        return self.gamma(*where)
