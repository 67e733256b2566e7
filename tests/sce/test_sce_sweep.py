"""The numeric-robustness sweep (benchmarks/sweep_solvers.py): γ = g·n_max from 0 to 1e12, n_max from 1 to 1e9
and ∞, the continuous solver everywhere and both lattices up to n_max = 256."""
import math

import pytest

from benchmarks.sweep_solvers import GAMMAS, NMAXES, sweep


@pytest.mark.slow
def test_every_solve_converges_or_reports_its_residual():
    rows = sweep(lattice_max=256)
    assert len(rows) == len(GAMMAS) * (len(NMAXES) + 2 * sum(1 for n in NMAXES if n <= 256))
    for r in rows:
        if r["status"] == "ok":
            assert r["residual"] <= r["tol"], r
        else:  # a ConvergenceError carries the residual it stopped at
            assert r["status"] == "ConvergenceError" and math.isfinite(r["residual"]) and r["residual"] > r["tol"], r
