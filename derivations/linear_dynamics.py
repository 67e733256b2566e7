"""Linear regime, dynamics: eq:linear dyn 2pt zeroth order, eq:lin dyn 4 pt ODE zeroth order,
eq:1st order linear dyn 2pt ODE, eq:linear dyn 2pt secular and the renormalised exponential."""
import sympy as sp

from . import claim, require
from .angular import evaluated_integral
from .angular import n as an

t = sp.Symbol("t", nonnegative=True)
n, g, wa, eps = sp.symbols("n g w_a epsilon", positive=True)


def _dsolve(rhs, init):
    X = sp.Function("X")
    sol = sp.dsolve(sp.Eq(X(t).diff(t), rhs(X(t))), X(t), ics={X(0): init})
    return sp.simplify(sol.rhs)


@claim("eq:linear dyn 2pt secular")
def secular():
    wn = n**4
    M0 = 1 / (2 * wn)
    # zeroth order two-point function: dC/dt = -|n2|^4 C
    C0 = _dsolve(lambda X: -wn * X, M0)
    require(sp.simplify(C0 - M0 * sp.exp(-wn * t)) == 0, C0, "M0 e^{-n^4 t}")
    # zeroth order 4-point function, configuration l1 = a, l2 = -a, l3 = -n1 (generic a):
    # dX/dt = -(|l1|^4+|l2|^4+|l3|^4) X + delta_{l1,-l2} <xi_n1(0) xi_l3(t)>, X(0) = Isserlis
    Ma = 1 / (2 * wa)
    X4 = _dsolve(lambda X: -(2 * wa + wn) * X + M0 * sp.exp(-wn * t), Ma * M0)
    require(sp.simplify(X4 - Ma * M0 * sp.exp(-wn * t)) == 0, X4, "<4pt> e^{-|n1|^4 t}")
    # first-order ODE: inhomogeneity -(1/(2g^2)) sum V <xi_n1(0) xi xi xi>^(0) = -(1/(2g^2)) e^{-n^4 t} M0 S(n)
    S = evaluated_integral().subs(an, n)
    inhom = sp.simplify(-sp.Rational(1, 2) / g**2 * M0 * S)
    require(sp.simplify(inhom + 3 * sp.pi / (8 * g**2) * n**2 * M0) == 0, inhom, "-(3pi/(8g^2)) n^2 M0")
    M1 = M0 * (1 - 3 * sp.pi / (8 * g**2 * n**2))  # eq:pade linear (first order), derived in linear_statics
    C1 = _dsolve(lambda X: -wn * X + inhom * sp.exp(-wn * t), M1)
    stated = (M1 - 3 * sp.pi / (8 * g**2) * n**2 * M0 * t) * sp.exp(-wn * t)
    require(sp.simplify(C1 - stated) == 0, C1, stated)
    # renormalised exponential: same to first order in eps = 1/g^2
    ren = M1 * sp.exp(-wn * (1 + 3 * sp.pi / (8 * g**2 * n**2)) * t)
    d = sp.series((ren - C1).subs(g, 1 / sp.sqrt(eps)), eps, 0, 2).removeO()
    require(sp.simplify(d) == 0, d, 0)
    d2 = sp.simplify(sp.series((ren - C1).subs(g, 1 / sp.sqrt(eps)), eps, 0, 3).removeO().coeff(eps, 2))
    require(d2 != 0, d2, "a nonzero O(1/g^4) difference (the exponential is a resummation)")
    # dimensional exponent of eq:lin dyn 2 pt dimensional: that = (2pi)^4 kappa t/(alpha L^4)
    kappa, alpha, L = sp.symbols("kappa alpha L", positive=True)
    expo = (wn * (1 + 3 * sp.pi / (8 * g**2 * n**2)) * t).subs(t, (2 * sp.pi) ** 4 * kappa * t / (alpha * L**4))
    stated_dim = (2 * sp.pi) ** 4 * kappa * n**4 / (alpha * L**4) * (1 + 3 * sp.pi / (8 * g**2 * n**2)) * t
    require(sp.simplify(expo - stated_dim) == 0, expo, stated_dim)
    return ("dsolve: C^(0) = M0 e^{-n^4 t}; the 4-point function decays as e^{-|n1|^4 t}; the V-sum gives the "
            "inhomogeneity -(3pi/(8g^2)) n^2 M0 e^{-n^4 t}, whose solution is [<xi xi>^(1) - (3pi/(8g^2)) n^2 M0 t] e^{-n^4 t} "
            "(secular); it equals <xi xi>^(1) e^{-n^4(1+3pi/(8g^2n^2))t} to O(1/g^2) (they differ at O(1/g^4)); "
            "eq:lin dyn 2 pt dimensional follows from that = (2pi)^4 kappa t/(alpha L^4)")
