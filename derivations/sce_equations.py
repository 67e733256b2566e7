"""Nonlinear regime, SCE: eq:nonlin static 2 pt zeroth order, eq:isserlis 2, the first-order
self-consistency giving eq:disc integ eq (static and dynamic routes), and eq:cont integ eq."""
import sympy as sp

from . import claim, require
from ._moments import neg, stationary_moments
from .angular import branches
from .angular import ell as aell
from .angular import n as an
from .linear_statics import _cr, wick_vsum_summand

g = sp.Symbol("g", positive=True)
t = sp.Symbol("t", nonnegative=True)


@claim("eq:nonlin static 2 pt zeroth order / eq:disc integ eq")
def disc_integ_eq():
    # zeroth order with an arbitrary linear coupling Gamma (eq:SCE at m = 0)
    A, B = (1, 0), (2, 1)
    ga, gb = sp.symbols("Gamma_a Gamma_b", positive=True)
    M = stationary_moments([A, neg(A), B, neg(B)], {A: ga, neg(A): ga, B: gb, neg(B): gb}, max_degree=2)
    require(sp.simplify(M[tuple(sorted((A, neg(A))))] - 1 / (2 * ga)) == 0 and M[tuple(sorted((A, B)))] == 0,
            M, "eq:nonlin static 2 pt zeroth order: delta/(2 Gamma)")
    # V-sum with the dressed propagator <xi_l xi_-l> = 1/(2 Gamma_l)
    Gam = sp.Function("Gamma")
    total, parts, n2, lf = wick_vsum_summand(lambda l: 1 / (2 * Gam(l[0], l[1])))
    want = _cr(n2, lf) ** 4 / (Gam(lf[0], lf[1]) * ((n2 - lf).dot(n2 - lf)) ** 2)
    require(sp.cancel(total - want) == 0, total, "|n x l|^4/(Gamma_l |n-l|^4) times <xi_n1 xi_n2>")
    # first-order static equation (F = xi_n1 xi_n2, m = 1, n2 = -n1), Sigma = sum_l of that summand
    Gn, Sig, M1, n4 = sp.symbols("Gamma_n Sigma M1 n4", positive=True)
    M0 = 1 / (2 * Gn)
    eq = 1 - 2 * Gn * M1 - (2 * g * n4 - 2 * Gn) * M0 - sp.Rational(1, 2) * (M0 * Sig + M0 * Sig)
    m1 = sp.solve(eq, M1)[0]
    stated = M0 + M0 / Gn * (Gn - g * n4 - Sig / 2)
    require(sp.simplify(m1 - stated) == 0, m1, stated)
    sc = sp.solve(sp.Eq(m1, M0), Gn)
    require(len(sc) == 1 and sp.simplify(sc[0] - (g * n4 + Sig / 2)) == 0, sc, "Gamma = g n^4 + Sigma/2")
    # dynamic: dC/dt = -Gamma C - (g n^4 - Gamma) M0 e^{-Gamma t} - 1/2 M0 Sigma e^{-Gamma t}
    X = sp.Function("X")
    inh = -(g * n4 - Gn) * M0 - sp.Rational(1, 2) * M0 * Sig
    C = sp.dsolve(sp.Eq(X(t).diff(t), -Gn * X(t) + inh * sp.exp(-Gn * t)), X(t), ics={X(0): M0}).rhs
    secular = sp.simplify(sp.diff(sp.expand(C * sp.exp(Gn * t)), t))  # coefficient of t e^{-Gamma t}
    sd = sp.solve(secular, Gn)
    require(len(sd) == 1 and sp.simplify(sd[0] - (g * n4 + Sig / 2)) == 0, sd, "Gamma = g n^4 + Sigma/2")
    return ("zeroth order <xi xi> = delta/(2Gamma); the dressed V-sum is <xi_n1 xi_n2> sum |n x l|^4/(Gamma_l|n-l|^4); "
            "<xi xi>^(1) = <xi xi>^(0) requires Gamma_n = g|n|^4 + 1/2 sum |n x l|^4/(Gamma_l|n-l|^4), and the "
            "secular t e^{-Gamma t} term of the dynamic ODE vanishes for the same Gamma "
            "(paper's dynamic ODE has typos: |n-l| for |n1-l|, <xi_n1(0) xi_n2> lacks (t))")


@claim("eq:cont integ eq")
def cont_integ_eq():
    L, nu, q, k, gq = sp.symbols("L nu q k g", positive=True)
    Gc = sp.Function("Gamma")
    # Gamma_n = L^nu Gamma(q), n = L q, l = L k; divide eq:disc integ eq by L^nu
    lin = sp.powsimp(g * (L * q) ** 4 / L**nu, force=True)
    summand = (L**4 * q**4 * L**4 * sp.Symbol("s4")) / (L**nu * Gc(k) * L**4 * sp.Symbol("d4")) / L**nu
    # sum_l f = L^2 * [ (1/L^2) sum_k f ] -> L^2 * integral d^2k
    riemann = sp.powsimp(sp.expand_power_base(summand * L**2, force=True), force=True)
    e_lin = sp.simplify(sp.log(lin / (g * q**4)) / sp.log(L))
    e_sum = sp.simplify(sp.log(riemann / (q**4 * sp.Symbol("s4") / (Gc(k) * sp.Symbol("d4")))) / sp.log(L))
    require(sp.simplify(e_lin - (4 - nu)) == 0 and sp.simplify(e_sum - (6 - 2 * nu)) == 0, (e_lin, e_sum), "(4-nu, 6-2nu)")
    nus = sp.solve(sp.Eq(e_sum, 0), nu)
    require(nus == [3], nus, "[3]")
    require(sp.simplify(e_lin.subs(nu, 3) - 1) == 0, e_lin.subs(nu, 3), "1 (coefficient L g)")
    # polar form: q = (q, 0), k = k(cos, sin): |q x k|^4 = q^4 k^4 sin^4, |q-k|^4 = (q^2+k^2-2qk cos)^2
    th = sp.Symbol("theta", real=True)
    qv, kv = sp.Matrix([q, 0]), sp.Matrix([k * sp.cos(th), k * sp.sin(th)])
    require(sp.simplify(_cr(qv, kv) ** 4 - q**4 * k**4 * sp.sin(th) ** 4) == 0
            and sp.simplify((qv - kv).dot(qv - kv) - (q**2 + k**2 - 2 * q * k * sp.cos(th))) == 0, "polar", "polar form")
    # radial integrand (1/2) q^4 k^5/Gamma(k) * angular, with the derived branches
    lt, gt = branches()
    low = sp.Rational(1, 2) * q**4 * k**5 / Gc(k) * lt.subs({an: q, aell: k})
    high = sp.Rational(1, 2) * q**4 * k**5 / Gc(k) * gt.subs({an: q, aell: k})
    require(sp.simplify(low - 3 * sp.pi / 8 * k**5 / Gc(k)) == 0, low, "(3pi/8) k^5/Gamma(k) on k < q")
    require(sp.simplify(high - 3 * sp.pi / 8 * q**4 * k / Gc(k)) == 0, high, "(3pi/8) q^4 k/Gamma(k) on k > q")
    # back to discrete-frequency units (the form sce solves): Gamma_n = L^3 Gamma(n/L), k = kappa/L
    kap, nn = sp.symbols("kappa n", positive=True)
    term = L**3 * (3 * sp.pi / 8) * (kap / L) ** 5 / (sp.Symbol("Gn") / L**3) / L  # dk = dkappa / L
    require(sp.simplify(sp.powsimp(term / (3 * sp.pi / 8 * kap**5 / sp.Symbol("Gn")))) == 1, term, "L-independent")
    return ("Gamma_n = L^nu Gamma(q): the linear term scales as L^(4-nu), the Riemann sum as L^(6-2nu), so nu = 3 "
            "and the coefficient is Lg; polar coordinates and the derived angular integral give "
            "(3pi/8)[int_0^q k^5/Gamma + q^4 int_q^qmax k/Gamma]; the same equation holds in n-units with g")
