"""Asymptotics of eq:cont integ eq: eq:large q asymptotic, eq:A>, the nu = 3 branch, the small-q
analysis, the exact solutions, the derivative identity / eq:A heuristic / n_c, and the
equivalent autonomous ODE (beyond the paper)."""
import math

import numpy as np
import sympy as sp
from scipy import integrate, optimize

from . import claim, require

q, k, qmax, A, Lg, lam, gam = sp.symbols("q k q_max A Lg lambda gamma", positive=True)
nu = sp.Symbol("nu", real=True)
C3 = 3 * sp.pi / 8


def power_coeffs(expr, var, exps):
    """Coefficients of var**e for the given symbolic exponents (expr a sum of such powers)."""
    expr = sp.expand(sp.powsimp(sp.expand(expr), force=True))
    out = {e: 0 for e in exps}
    for term in sp.Add.make_args(expr):
        e = sp.simplify(var * sp.diff(term, var) / term)  # log-derivative: exact for c * var**e
        c = sp.simplify(term / var**e)
        require(not c.has(var), term, "a pure power of " + str(var))
        for ee in exps:
            if sp.simplify(e - ee) == 0:
                out[ee] += c
                break
        else:
            raise ValueError(f"unexpected power {e}")
    return {e: sp.simplify(c) for e, c in out.items()}


def _int(f, a, b):
    return sp.integrate(f, (k, a, b), conds="none")


@claim("eq:large q asymptotic / eq:A>")
def large_q():
    # eq:integ eq large q from eq:cont integ eq: same q-derivative and same value at q = q_max
    f = sp.Function("f")
    orig = sp.Integral(k**5 * f(k), (k, 0, q)) + q**4 * sp.Integral(k * f(k), (k, q, qmax))
    new = sp.Integral(k * (q**4 - k**4) * f(k), (k, q, qmax)) + sp.Integral(k**5 * f(k), (k, 0, qmax))
    require(sp.simplify(sp.diff(orig - new, q).doit()) == 0 and sp.simplify((orig - new).subs(q, qmax).doit()) == 0,
            "rewrite", "eq:integ eq large q")
    Cinf = sp.Symbol("C_inf")
    rhs = Lg * q**4 + C3 * _int(k * (q**4 - k**4) / (A * k**nu), q, qmax) + Cinf
    co = power_coeffs(rhs, q, [4, 6 - nu, 0])
    want = {4: Lg - C3 / A * qmax ** (2 - nu) / (nu - 2), 6 - nu: C3 / A * 4 / ((6 - nu) * (nu - 2)),
            0: Cinf - C3 / A * qmax ** (6 - nu) / (6 - nu)}
    bad = {e: co[e] for e in want if sp.simplify(co[e] - want[e]) != 0}
    require(not bad, bad, want)
    # dominant balance at large q: nu equals the largest exponent whose coefficient is nonzero
    allowed = {}
    exps = (sp.Integer(4), 6 - nu, sp.Integer(0))
    for e in exps:  # candidate: the LHS power nu balances the RHS power e
        for v in sp.solve(sp.Eq(nu, e), nu) if e.has(nu) else [e]:
            above = [ee for ee in exps if ee.subs(nu, v) > v]  # RHS powers that would dominate
            conds = [sp.simplify(co[ee].subs(nu, v)) for ee in above]
            # they must vanish: the q^(6-nu) coefficient never does, the q^4 one can (a condition on Lg)
            if all(c.has(Lg) for c in conds) and v not in (2, 6):
                allowed[int(v)] = conds
    require(sorted(allowed) == [3, 4], sorted(allowed), "[3, 4]")
    # nu = 4: A = Lg - (3pi/(8A))/(2 q_max^2)
    roots = sp.solve(sp.Eq(A, co[4].subs(nu, 4)), A)
    Aplus = Lg / 2 * (1 + sp.sqrt(1 - 3 * sp.pi / 4 / (Lg * qmax) ** 2))
    Aminus = Lg / 2 * (1 - sp.sqrt(1 - 3 * sp.pi / 4 / (Lg * qmax) ** 2))
    require(len(roots) == 2 and any(sp.simplify(r - Aplus) == 0 for r in roots)
            and any(sp.simplify(r - Aminus) == 0 for r in roots), roots, "eq:A> (+ root) and the - root")
    disc = sp.solve(sp.Eq(1 - 3 * sp.pi / 4 / gam**2, 0), gam)
    thr = float(disc[0])
    require(abs(thr - math.sqrt(3 * math.pi / 4)) < 1e-15 and f"{thr:.2f}" == "1.53", thr, "sqrt(3pi/4) ~ 1.53")
    eps = sp.Symbol("epsilon", positive=True)
    ser = sp.series((Aplus / Lg).subs(Lg, 1 / (eps * qmax)), eps, 0, 3).removeO()
    require(sp.simplify(ser - (1 - 3 * sp.pi / 16 * eps**2)) == 0, ser, "1 - 3pi/(16 (g n_max)^2)")
    # the linear-theory n^4 coefficient of eq:lin stat 2 pt w cutoff, g(1 - 3pi/(16 g^2 n_max^2)), is the same
    g, n, nm = sp.symbols("g n n_max", positive=True)
    lin = g * n**4 * (1 + 3 * sp.pi / (8 * g**2 * n**2) * (1 - (n / nm) ** 2 / 2))
    require(sp.simplify(sp.expand(lin).coeff(n, 4) - g * (1 - 3 * sp.pi / (16 * g**2 * nm**2))) == 0, lin, "agreement")
    # nu = 3: A^2 = pi/2 and the q^4 coefficient must vanish
    A3 = sp.solve(sp.Eq(A, co[6 - nu].subs(nu, 3)), A)
    require(A3 == [sp.sqrt(sp.pi / 2)], A3, "[sqrt(pi/2)]")
    gc = sp.solve(sp.Eq(co[4].subs({nu: 3, A: A3[0]}), 0), Lg)[0] * qmax
    require(sp.simplify(gc - 3 * sp.sqrt(2 * sp.pi) / 8) == 0 and f"{float(gc):.2f}" == "0.94", gc, "3 sqrt(2pi)/8 ~ 0.94")
    return ("q^4, q^(6-nu), q^0 coefficients as in eq:large q asymptotic (its A_inf^(0) is A_inf); dominant balance "
            f"allows only nu_inf in {{3, 4}}; nu = 4 gives A = (Lg/2)[1 +- sqrt(1 - 3pi/(4 gamma^2))] (paper keeps the + root, "
            f"the - root -> 0 as gamma -> inf), real only for gamma >= sqrt(3pi/4) = {thr:.6f}, and g(1 - 3pi/(16 gamma^2)) "
            f"as in the linear theory; nu = 3 gives A = sqrt(pi/2) with gamma_c = 3 sqrt(2pi)/8 = {float(gc):.6f} "
            "(loose: Gamma = n_max^3 G(n/n_max; gamma), so at finite gamma there is no separate large-q regime: heuristic)")


@claim("eq:small q integ equ (nu_0 = 3, A_0 = sqrt(pi/2))")
def small_q():
    C0, g = sp.symbols("C_0 g", positive=True)
    nu_ = sp.Symbol("nu", positive=True)
    rhs = (Lg + C0) * q**4 + C3 * (_int(k**5 / (A * k**nu_), 0, q) - q**4 * _int(k / (A * k**nu_), lam, q))
    co = power_coeffs(rhs.subs(nu_, nu), q, [4, 6 - nu])
    want4 = Lg + C0 - C3 / A * lam ** (2 - nu) / (nu - 2)
    want6 = C3 / A * 4 / ((6 - nu) * (nu - 2))
    require(sp.simplify(co[4] - want4) == 0 and sp.simplify(co[6 - nu] - want6) == 0, co, (want4, want6))
    # small q: the smallest exponent dominates; nu = 6 - nu (= 3 < 4) is consistent; nu = 4 is not
    # (q^2 would dominate with the never-vanishing coefficient 4/((6-nu)(nu-2)) 3pi/(8A))
    cands = set(sp.solve(sp.Eq(nu, 6 - nu), nu)) | {4}
    ok = [v for v in cands if all((sp.sympify(e).subs(nu, v) - v) >= 0 or co[e].subs(nu, v).has(Lg) for e in (4, 6 - nu))]
    require(ok == [3], ok, "[3]")
    A0 = sp.solve(sp.Eq(A, want6.subs(nu, 3)), A)
    require(A0 == [sp.sqrt(sp.pi / 2)] and not A0[0].has(Lg), A0, "[sqrt(pi/2)], independent of g")
    # the lambda-divergence cancels: C_0 = (3pi/8) int_lambda k/Gamma with Gamma = A k^3 near lambda
    c0 = C3 * _int(k / (A * k**3), lam, sp.Symbol("q1", positive=True))
    require(sp.simplify(sp.diff(c0 + (want4 - Lg - C0).subs(nu, 3), lam)) == 0, "lambda-dependent", "lambda drops out")
    return ("coefficients of q^4 and q^(6-nu) as stated; the lowest power must balance A q^nu: only nu_0 = 3 "
            "(nu = 4 leaves an unbalanced q^2), A_0 = sqrt(pi/2) for every g (g sits only in the q^4 coefficient); "
            "the lambda^-1 pieces of C_0 and of the q^4 coefficient cancel")


@claim("eq:cont integ eq (exact solutions)")
def exact_solutions():
    G = sp.sqrt(sp.pi / 2) * k**3
    rhs = Lg * q**4 + C3 * (_int(k**5 / G, 0, q) + q**4 * _int(k / G, q, qmax))
    resid = sp.simplify(rhs - sp.sqrt(sp.pi / 2) * q**3)
    sol = sp.solve(resid, Lg)
    require(len(sol) == 1 and sp.simplify(sol[0] * qmax - 3 * sp.sqrt(2 * sp.pi) / 8) == 0, sol, "Lg q_max = 3 sqrt(2pi)/8")
    rhs0 = C3 * (_int(k**5 / G, 0, q) + q**4 * sp.integrate(k / G, (k, q, sp.oo)))
    require(sp.simplify(rhs0 - sp.sqrt(sp.pi / 2) * q**3) == 0, rhs0, "sqrt(pi/2) q^3")
    return ("substituting sqrt(pi/2) q^3 leaves q^4 [Lg - 3 sqrt(2pi)/(8 q_max)]: an exact solution iff "
            "g n_max = 3 sqrt(2pi)/8 = 0.93999; with g = 0, q_max = inf it solves the equation exactly")


@claim("eq:A heuristic / eq:crossover def (derivative identity)")
def derivative_identity():
    Gf = sp.Function("Gamma")
    Gam = Lg * q**4 + C3 * (sp.Integral(k**5 / Gf(k), (k, 0, q)) + q**4 * sp.Integral(k / Gf(k), (k, q, qmax)))
    d = sp.diff(Gam, q)
    want = 4 * Lg * q**3 + 3 * sp.pi / 2 * q**3 * sp.Integral(k / Gf(k), (k, q, qmax))
    require(sp.simplify(d - want) == 0, d, want)
    require(sp.simplify(want.subs(q, qmax).doit() - 4 * Lg * qmax**3) == 0, want.subs(q, qmax), "4 Lg q_max^3")
    C, Aa, g, nm, n = sp.symbols("C A g n_max n", positive=True)
    Ah = sp.solve(sp.Eq(sp.diff(C * q**3 + Aa * q**4, q).subs(q, qmax), 4 * Lg * qmax**3), Aa)[0]
    require(sp.simplify(Ah - (Lg - 3 * C / (4 * qmax))) == 0, Ah, "Lg - 3C/(4 q_max)")
    # discrete units: Gamma_n = L^3 Gamma(n/L) -> A_n = A/L with Lg = L g, q_max = n_max/L
    L = sp.Symbol("L", positive=True)
    An = sp.simplify(Ah.subs({Lg: L * g, qmax: nm / L}) / L)
    require(sp.simplify(An - (g - 3 * C / (4 * nm))) == 0, An, "g - 3C/(4 n_max)")
    nc = C / (g - 3 * C / (4 * nm))
    require(sp.simplify(nc - C / (g * nm - 3 * C / 4) * nm) == 0, nc, "C n_max/(g n_max - 3C/4)")
    # consistency with the exact solution: A = 0 at g n_max = 3C/4 = gamma_c when C = sqrt(pi/2)
    require(sp.simplify(sp.solve(An.subs(C, sp.sqrt(sp.pi / 2)), g)[0] * nm - 3 * sp.sqrt(2 * sp.pi) / 8) == 0, An, "gamma_c")
    # regimes with C = 1: n_c <= 1 (all quartic) and n_c >= n_max (all cubic)
    gam_ = sp.Symbol("gamma", positive=True)  # g n_max, on the branch g n_max > 3C/4
    quartic = sp.solve(sp.Eq(nm / (gam_ - sp.Rational(3, 4)), 1), gam_)[0] / nm
    cubic = sp.solve(sp.Eq(nm / (gam_ - sp.Rational(3, 4)), nm), gam_)[0]
    require(sp.simplify(quartic - (1 + 3 / (4 * nm))) == 0 and cubic == sp.Rational(7, 4), (quartic, cubic), "(1 + 3/(4n_max), 7/4)")
    cubic_c = float(sp.Rational(7, 4) * sp.sqrt(sp.pi / 2))
    return ("Leibniz rule gives Gamma' = 4Lg q^3 + (3pi/2) q^3 int_q^qmax k/Gamma, Gamma'(q_max) = 4Lg q_max^3; with "
            "Gamma = Cq^3 + Aq^4, A = Lg - 3C/(4q_max), i.e. A(g, n_max) = g - 3C/(4n_max) (zero at gamma_c when C = "
            "sqrt(pi/2)), n_c = |C/(g n_max - 3C/4)| n_max; with C = 1, n_c <= 1 for g >= 1 + 3/(4n_max) and "
            f"n_c >= n_max for g <= 7/(4n_max) (paper states g <~ 2/n_max; derived 1.75/n_max, {cubic_c:.2f}/n_max with C = sqrt(pi/2))")


@claim("eq:cont integ eq (ODE form)")
def ode_form():
    t, s = sp.symbols("t s", real=True)
    f = sp.Function("f")  # f = 1/y
    J1, J2 = sp.Function("J1"), sp.Function("J2")
    # y = gamma e^t + (3pi/8)[int_{-inf}^t e^{-3(t-s)} f ds + int_t^0 e^{t-s} f ds], with
    # J1 = int_{-inf}^t e^{3s} f ds (J1' = e^{3t} f), J2 = int_t^0 e^{-s} f ds (J2' = -e^{-t} f, J2(0) = 0)
    y = gam * sp.exp(t) + C3 * (sp.exp(-3 * t) * J1(t) + sp.exp(t) * J2(t))
    # check the change of variables k = n_max e^s on the two integrals of eq:cont integ eq divided by n^3
    nm, kk, nn = sp.symbols("n_max k n", positive=True)
    Y = sp.Function("Y")  # Gamma(k) = k^3 Y(ln(k/n_max))
    low = (kk**5 / (kk**3 * Y(s)) * kk / nn**3).subs({kk: nm * sp.exp(s), nn: nm * sp.exp(t)})  # dk = k ds
    high = (nn**4 * kk / (kk**3 * Y(s)) * kk / nn**3).subs({kk: nm * sp.exp(s), nn: nm * sp.exp(t)})
    require(sp.simplify(low - sp.exp(-3 * (t - s)) / Y(s)) == 0 and sp.simplify(high - sp.exp(t - s) / Y(s)) == 0,
            (low, high), "kernels e^{-3(t-s)}, e^{t-s}")
    rules = {sp.Derivative(J1(t), t): sp.exp(3 * t) * f(t), sp.Derivative(J2(t), t): -sp.exp(-t) * f(t)}

    def D(e):
        return sp.expand(sp.diff(e, t).subs(rules))

    y1 = D(y)
    y2 = D(y1)
    res = sp.simplify(y2 + 2 * y1 - 3 * y + 3 * sp.pi / 2 * f(t))
    require(res == 0, res, "y'' + 2y' - 3y + (3pi/2) f = 0")
    bc = sp.simplify((y1 + 3 * y).subs(t, 0).subs(J2(0), 0))
    require(sp.simplify(bc - 4 * gam) == 0, bc, "y'(0) + 3y(0) = 4 gamma")
    # fixed point and its linearisation
    Y0 = sp.Symbol("Y0", positive=True)
    fp = sp.solve(-3 * Y0 + 3 * sp.pi / 2 / Y0, Y0)
    require(fp == [sp.sqrt(sp.pi / 2)], fp, "[sqrt(pi/2)]")
    lm = sp.Symbol("lambda_")
    lin = sp.diff(-3 * Y0 + 3 * sp.pi / 2 / Y0, Y0).subs(Y0, fp[0])
    roots = sp.solve(lm**2 + 2 * lm + lin, lm)
    require(set(roots) == {-1 + sp.sqrt(7), -1 - sp.sqrt(7)}, roots, "-1 +- sqrt(7)")
    # an O(n) = O(e^t) correction is not allowed: e^t is not a solution of the linearised equation
    c1 = sp.Symbol("c1")
    lhs = sp.simplify((sp.diff(c1 * sp.exp(t), t, 2) + 2 * sp.diff(c1 * sp.exp(t), t) + lin * c1 * sp.exp(t)) / sp.exp(t))
    require(sp.solve(lhs, c1) == [0], lhs, "c1 = 0")
    # gamma_c: the fixed point satisfies the boundary condition iff 3 sqrt(pi/2) = 4 gamma
    gc = sp.solve(sp.Eq(3 * fp[0], 4 * gam), gam)[0]
    require(sp.simplify(gc - 3 * sp.sqrt(2 * sp.pi) / 8) == 0, gc, "3 sqrt(2pi)/8")
    # numerical cross-check: shoot along the unstable manifold, then verify the *integral* equation by quadrature
    worst = _shoot_and_verify((0.5, 2.0, 10.0))
    require(worst < 1e-10, worst, "< 1e-10 (integral equation residual of the ODE solution)")
    return ("with y = Gamma/n^3, t = ln(n/n_max) the integrals are convolutions with e^{-3(t-s)} (s<t), e^{t-s} (s>t); "
            "(d/dt+3)(d/dt-1) gives y'' + 2y' - 3y + (3pi/2)/y = 0, y'(0) + 3y(0) = 4 gamma (= Gamma'(n_max) = 4g n_max^3), "
            "y -> sqrt(pi/2) as t -> -inf; linearisation exponents -1 +- sqrt(7); at gamma_c the fixed point solves it. "
            "Beyond the paper. No O(n) term (e^t is not a linearised solution), "
            "Gamma/n^3 = sqrt(pi/2) + c n^(sqrt7-1) + O(n^(2(sqrt7-1))); shooting solutions for gamma = 0.5, 2, 10 satisfy "
            f"eq:cont integ eq by quadrature to {worst:.1e}")


_YS = math.sqrt(math.pi / 2)
_LAM = math.sqrt(7) - 1


def solve_ode_form(gamma, t0=-12.0):
    """Gamma/n^3 = y(t), t = ln(n/n_max), for eq:cont integ eq at gamma = g n_max, via the ODE form
    y'' + 2y' - 3y + (3pi/2)/y = 0, y'(0) + 3y(0) = 4 gamma, y(-inf) = sqrt(pi/2).

    Shooting along the unstable manifold of the fixed point, y = y* + c e^{(sqrt7-1) t} at t0 (valid
    where c e^{(sqrt7-1) t0} is small), solved for c by brentq.  Returns (c, eta) with eta(t) = y - y*
    a dense-output callable on [t0, 0].  An independent cross-check for the continuous solver."""
    ys, lam_ = _YS, _LAM

    # in eta = y - y* (3y* = (3pi/2)/y*), so that the tiny departure from the fixed point keeps its digits:
    # eta'' = -2 eta' + eta (3 + (3pi/2)/(y*(y* + eta)))
    def rhs(t, u):
        return [u[1], -2 * u[1] + u[0] * (3 + 1.5 * math.pi / (ys * (ys + u[0])))]

    def hit_zero(t, u):
        return ys + u[0] - 1e-3

    hit_zero.terminal = True

    def solve(c):
        e = c * math.exp(lam_ * t0)
        return integrate.solve_ivp(rhs, (t0, 0.0), [e, lam_ * e], method="DOP853", rtol=1e-12, atol=1e-22,
                                   dense_output=True, events=hit_zero)

    def F(c):
        sol = solve(c)
        if sol.status != 0 or sol.t[-1] < 0:
            return -1e6  # y reached 0 before t = 0: c too negative
        return sol.y[1, -1] + 3 * (ys + sol.y[0, -1]) - 4 * gamma

    lo, hi = (-1.0, 0.0) if gamma < 3 * ys / 4 else (0.0, 1e4)
    c = optimize.brentq(F, lo, hi, xtol=1e-15, rtol=1e-15)
    return c, solve(c).sol


def _shoot_and_verify(gammas, t0=-12.0):
    """Worst relative residual of the original integral equation, evaluated by Simpson quadrature on
    the ODE-form solutions for the given gammas."""
    ys, lam_ = _YS, _LAM
    worst = 0.0
    for gmm in gammas:
        c, eta_f = solve_ode_form(gmm, t0)
        tt = np.linspace(t0, 0.0, 48001)
        eta = eta_f(tt)[0]
        inv = 1 / ys - eta / (ys * (ys + eta))
        et0 = c * math.exp(lam_ * t0)
        for ti in (-8.0, -3.0, -1.0, -0.3, 0.0):
            m = tt <= ti + 1e-12
            # tail s < t0 on the linear manifold: 1/y = 1/y* - c e^{lambda s}/y*^2
            tail = math.exp(-3 * (ti - t0)) * (1 / (3 * ys) - et0 / (ys**2 * (3 + lam_)))
            low = integrate.simpson(np.exp(-3 * (ti - tt[m])) * inv[m], x=tt[m]) + tail
            mh = tt >= ti - 1e-12
            high = integrate.simpson(np.exp(ti - tt[mh]) * inv[mh], x=tt[mh]) if mh.sum() > 2 else 0.0
            val = gmm * math.exp(ti) + 3 * math.pi / 8 * (low + high)
            worst = max(worst, abs(val / (ys + eta_f(ti)[0]) - 1))
    return worst
