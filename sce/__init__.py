"""sce — the self-consistent expansion (SCE) of thermally driven elastic sheets.

Reference implementation of Steinbock & Katzav, "Thermally driven elastic membranes
are quasi-linear across all scales". Equation labels in docstrings are the paper's.
"""
from .errors import ConvergenceError

__version__ = "0.1.0"
__all__ = ["ConvergenceError", "__version__"]
