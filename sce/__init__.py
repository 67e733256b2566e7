"""sce — the self-consistent expansion (SCE) of thermally driven elastic sheets.

Reference implementation of Steinbock & Katzav, "Thermally driven elastic membranes
are quasi-linear across all scales". Equation labels in docstrings are the paper's.
"""
__version__ = "0.1.0"

from .errors import ConvergenceError
from .continuous import ContinuousSolution, solve_continuous, solve_continuous_mp
from .kernel import first_order_sum, first_order_sum_integral, get_lattice
from .lattice import LatticeSolution, solve_lattice
from .analysis import fit_cubic_quartic, heuristic_A, regime
from . import theories  # the registry: sce.theories.get("scsa"), sce.theories.register(...)
from .theories import Theory

__all__ = [
    "__version__", "ConvergenceError", "ContinuousSolution", "solve_continuous", "solve_continuous_mp",
    "LatticeSolution", "solve_lattice", "first_order_sum", "first_order_sum_integral", "get_lattice",
    "fit_cubic_quartic", "heuristic_A", "regime", "Theory",
]
