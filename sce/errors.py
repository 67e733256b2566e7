"""Exceptions and input checks shared by the solvers."""
import math


class ConvergenceError(RuntimeError):
    """A solver did not reach its tolerance.

    Attributes
    ----------
    residual : float
        The max relative residual of the equation at the last iterate.
    iterations : int
        Iterations performed.
    """

    def __init__(self, message, residual=float("nan"), iterations=0):
        super().__init__(f"{message} (residual {residual:.3e} after {iterations} iterations)")
        self.residual = float(residual)
        self.iterations = int(iterations)


def check_g(g):
    """The coupling g as a float; ValueError unless it is a finite real number >= 0."""
    try:
        g = float(g)
    except (TypeError, ValueError):
        raise ValueError(f"g must be a real number, got {g!r}") from None
    if not math.isfinite(g) or g < 0:
        raise ValueError(f"g must be finite and >= 0, got {g!r}")
    return g
