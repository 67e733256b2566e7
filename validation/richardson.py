"""Richardson extrapolation in the time step: the one helper of the simulator, the verdict and
the report (docs/numerics.md, "Time-step bias").

For an O(dt) bias X(dt) = X_0 + a dt + O(dt^2), two runs at dt (coarse) and dt/2 (fine) give

    X_0 = 2 X(dt/2) - X(dt),   sigma_0 = sqrt(4 sigma(dt/2)^2 + sigma(dt)^2),

the error exact for independent runs and conservative for runs sharing a seed (their errors are
positively correlated).
"""
from __future__ import annotations

import numpy as np

__all__ = ["richardson"]


def richardson(coarse, coarse_err, fine, fine_err):
    """(X_0, sigma_0) = (2 fine - coarse, sqrt(4 fine_err^2 + coarse_err^2)), elementwise, float64."""
    gc, ec, gf, ef = (np.asarray(x, float) for x in (coarse, coarse_err, fine, fine_err))
    return 2.0 * gf - gc, np.sqrt(4.0 * ef**2 + ec**2)
