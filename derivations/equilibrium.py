"""The initial-decay identity of equilibrium overdamped dynamics (docs/numerics.md, "Gradient flow and equilibrium").

For dxi = -dE/dxi^* dt + dW with E|dW|^2 = dt (d/dxi^* = (d_u + i d_v)/2 for xi = u + i v), the
stationary density is exp(-2E), and C(t) = <xi(t) xi^*(0)> has C'(0+) = -<xi^* dE/dxi^*> (Ito:
the increment is independent of the past).  Integrating by parts against exp(-2E) gives
<xi^* dE/dxi^*> = 1/2 for *any* E, so -C'(0+)/C(0) = 1/(2<|xi|^2>) = Gamma_stat.
"""
import mpmath
import sympy as sp

from . import claim, require

u, v, w, r, r2 = sp.symbols("u v w r r2", real=True)


def wirtinger_conj(E):
    return (sp.diff(E, u) + sp.I * sp.diff(E, v)) / 2


@claim("initial decay identity")
def initial_decay():
    E = sp.Function("E")(u, v, w)  # any energy; w stands for all the other modes
    p = sp.exp(-2 * E)
    # 1) exp(-2E) is stationary: Fokker-Planck with drift -(E_u, E_v)/2 and diffusion 1/4 per coordinate
    fp = (-sp.diff(-sp.diff(E, u) / 2 * p, u) - sp.diff(-sp.diff(E, v) / 2 * p, v)
          + sp.Rational(1, 4) * (sp.diff(p, u, 2) + sp.diff(p, v, 2)))
    require(sp.simplify(fp) == 0, fp, "0 (exp(-2E) stationary)")
    # 2) (xi^* dE/dxi^* - 1/2) exp(-2E) = -(1/4)(d_u + i d_v)(xi^* exp(-2E)): a total derivative
    xs = u - sp.I * v
    lhs = (xs * wirtinger_conj(E) - sp.Rational(1, 2)) * p
    tot = -sp.Rational(1, 4) * (sp.diff(xs * p, u) + sp.I * sp.diff(xs * p, v))
    require(sp.simplify(lhs - tot) == 0, sp.simplify(lhs - tot), "0 (integration by parts)")
    # 3) explicit quartic single mode E = a|xi|^2 + b|xi|^4, polar coordinates, exact integrals
    a, b = sp.symbols("a b", positive=True)
    xi, xic = sp.symbols("xi xi_c")
    Ew = a * xi * xic + b * (xi * xic) ** 2
    dE = sp.diff(Ew, xic)  # Wirtinger derivative with xi, xi^* independent
    Eu = Ew.subs({xi: u + sp.I * v, xic: u - sp.I * v})
    require(sp.simplify(sp.expand(dE.subs({xi: u + sp.I * v, xic: u - sp.I * v}) - wirtinger_conj(sp.expand(Eu)))) == 0,
            dE, "Wirtinger derivative consistent")
    force = sp.expand((xic * dE).subs({xi: r, xic: r}))  # xi^* dE/dxi^* is real and depends on |xi| = r only
    weight = r * sp.exp(-2 * (a * r**2 + b * r**4))
    Z = sp.integrate(weight, (r, 0, sp.oo))
    N = sp.integrate(force * weight, (r, 0, sp.oo))
    require(sp.simplify(N / Z - sp.Rational(1, 2)) == 0, sp.simplify(N / Z), "1/2")
    # 4) a two-mode model with a quartic coupling, E = a1|x1|^2 + a2|x2|^2 + b|x1|^4 + c|x1|^2|x2|^2,
    #    mpmath at 30 digits (the r2 integral done exactly), for mode 1 and mode 2
    mpmath.mp.dps = 30
    worst = mpmath.mpf(0)
    for a1, a2, bb, cc in ((1, 2, 0.7, 0.3), (0.2, 1.5, 3, 2), (2, 0.1, 0.05, 5)):
        a1, a2, bb, cc = map(mpmath.mpf, (a1, a2, bb, cc))
        # int r2 exp(-2(a2 + c r1^2) r2^2) r2^k dr2 for k = 0, 2
        m0 = lambda s: 1 / (4 * (a2 + cc * s**2))
        m2 = lambda s: 1 / (8 * (a2 + cc * s**2) ** 2)
        wt = lambda s: s * mpmath.exp(-2 * (a1 * s**2 + bb * s**4))
        Zt = mpmath.quad(lambda s: wt(s) * m0(s), [0, mpmath.inf])
        # mode 1: xi1^* dE/dxi1^* = a1 r1^2 + 2b r1^4 + c r1^2 r2^2
        f1 = mpmath.quad(lambda s: wt(s) * ((a1 * s**2 + 2 * bb * s**4) * m0(s) + cc * s**2 * m2(s)), [0, mpmath.inf]) / Zt
        # mode 2: xi2^* dE/dxi2^* = a2 r2^2 + c r1^2 r2^2
        f2 = mpmath.quad(lambda s: wt(s) * (a2 + cc * s**2) * m2(s), [0, mpmath.inf]) / Zt
        worst = max(worst, abs(f1 - mpmath.mpf(1) / 2), abs(f2 - mpmath.mpf(1) / 2))
    require(worst < mpmath.mpf(10) ** -28, mpmath.nstr(worst, 3), "< 1e-28")
    return ("exp(-2E) annihilates the Fokker-Planck operator; (xi^* dE/dxi^* - 1/2) e^{-2E} is the total derivative "
            "-(1/4)(d_u + i d_v)(xi^* e^{-2E}) for any E, so <xi^* dE/dxi^*> = 1/2 and -C'(0+)/C(0) = 1/(2<|xi|^2>) "
            "= Gamma_stat whatever the nonlinearity; exact sympy integrals for E = a|xi|^2 + b|xi|^4 give 1/2 "
            "(while <|xi|^2> is a ratio of erfc's), and a coupled two-mode quartic model gives 1/2 for both modes "
            f"to {'all 30 digits' if worst == 0 else mpmath.nstr(worst, 2)} (mpmath quadrature)")
