"""sce.newton: the damped Newton driver and GMRES, on problems with known solutions."""
import numpy as np
import pytest

from sce.errors import ConvergenceError
from sce.newton import damped_newton, forcing_term, gmres


def test_gmres_solves_a_nonsymmetric_system():
    rng = np.random.default_rng(1)
    A = np.eye(50) + 0.3 * rng.standard_normal((50, 50)) / np.sqrt(50)
    b = rng.standard_normal(50)
    x, nmv = gmres(lambda v: A @ v, b, 1e-12, 20, 500)
    assert np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b) and 0 < nmv <= 500
    x0, n0 = gmres(lambda v: A @ v, np.zeros(50), 1e-12, 20, 500)
    assert n0 == 0 and not x0.any()


def _sqrt_problem(c):
    """F(x) = x² − c componentwise (root √c), with the exact Newton step."""
    def residual(x):
        r = (x * x - c) / c
        return r, float(np.max(np.abs(r))), None

    def step(x, r, _state, _eta):
        return -r * c / (2 * x), 1
    return residual, step


def test_converges_quadratically_to_the_root():
    c = np.array([2.0, 9.0, 1e-6])
    residual, step = _sqrt_problem(c)
    res = damped_newton(residual, np.ones(3), step, tol=1e-14, maxiter=60, name="sqrt")
    np.testing.assert_allclose(res.x, np.sqrt(c), rtol=1e-14)
    assert res.residual <= 1e-14 and res.iterations == res.linear_iterations


def test_admissible_damping_keeps_the_iterate_positive():
    c = np.array([1e-8])
    residual, step = _sqrt_problem(c)
    seen = []
    res = damped_newton(residual, np.array([10.0]), step, tol=1e-13, maxiter=200, name="sqrt",
                        admissible=lambda x: seen.append(float(x[0])) or bool(x[0] > 0))
    assert res.x[0] == pytest.approx(1e-4, rel=1e-12) and all(v > 0 for v in seen[-5:])


def test_failure_raises_with_the_residual():
    residual, step = _sqrt_problem(np.array([2.0]))
    with pytest.raises(ConvergenceError) as e:
        damped_newton(residual, np.array([1.0]), step, tol=1e-14, maxiter=1, name="sqrt(2)")
    assert "sqrt(2) missed tol=1e-14" in str(e.value) and 0 < e.value.residual < 1 and e.value.iterations == 1
    # a wrong step never reduces the residual: the line search gives up
    with pytest.raises(ConvergenceError, match="no damped Newton step reduces"):
        damped_newton(residual, np.array([1.0]), lambda x, r, s, eta: (-step(x, r, s, eta)[0], 1),
                      tol=1e-14, maxiter=10, name="sqrt(2)")


def test_forcing_term():
    assert forcing_term(1e-12, 1.0) == 0.1 and forcing_term(1e-12, 1e-3) == pytest.approx(1e-4)
    assert forcing_term(1e-12, 1e-11) == pytest.approx(0.02)
