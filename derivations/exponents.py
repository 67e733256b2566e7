"""eq:zeta definition and the Fourier form of the dynamic scaling: zeta and z in each regime,
and eq:exponent relationship z = 2 zeta + 2."""
import sympy as sp

from . import claim, require

n, t, g, C, A, eps, nm = sp.symbols("n t g C A epsilon n_max", positive=True)
d = 2


def local_exponent(S, limit):
    """-d ln S/d ln n in the limit n -> `limit`."""
    return sp.limit(sp.simplify(-n * sp.diff(S, n) / S), n, limit)


@claim("eq:zeta definition / eq:exponent relationship")
def exponents():
    out = {}
    # linear regime: eq:pade linear (hat units) and its decay rate, eq:lin dyn 2 pt dimensional
    a = 3 * sp.pi / (8 * g**2)
    S_lin = 1 / (2 * n**4 * (1 + a / n**2))
    rate_lin = n**4 * (1 + a / n**2)
    # nonlinear regime: <xi xi> = 1/(2 n^3 (C + A n)), decay rate n^3 (C + A n)
    S_nl = 1 / (2 * n**3 * (C + A * n))
    rate_nl = n**3 * (C + A * n)
    cases = {
        "linear (n >> 1/g)": (S_lin, rate_lin, sp.oo),
        "nonlinear, large scales (n -> 0)": (S_nl, rate_nl, 0),
        "crossover tail (n >> n_c)": (S_nl, rate_nl, sp.oo),
    }
    for name, (S, rate, lim) in cases.items():
        p = local_exponent(S, lim)
        zeta = sp.solve(sp.Eq(d + 2 * sp.Symbol("zeta"), p), sp.Symbol("zeta"))[0]
        # dynamic scaling <xi(0) xi(t)> = <xi xi> Phi(n^z t): exponential decay with rate ~ n^z
        z = local_exponent(1 / rate, lim)
        out[name] = (zeta, z)
        require(sp.simplify(z - (2 * zeta + 2)) == 0, (name, zeta, z), "z = 2 zeta + 2")
    require(out["linear (n >> 1/g)"] == (1, 4) and out["nonlinear, large scales (n -> 0)"] == (sp.Rational(1, 2), 3)
            and out["crossover tail (n >> n_c)"] == (1, 4), out, "(1,4), (1/2,3), (1,4)")
    # general: any <xi xi> = 1/(2 Gamma) with decay rate Gamma ~ n^nu gives d + 2 zeta = nu = z
    nu_ = sp.Symbol("nu", positive=True)
    zeta_g = sp.solve(sp.Eq(d + 2 * sp.Symbol("zeta"), local_exponent(1 / (2 * n**nu_), 0)), sp.Symbol("zeta"))[0]
    require(sp.simplify(local_exponent(n**-nu_, 0) - (2 * zeta_g + 2)) == 0, zeta_g, "z = 2 zeta + 2 for all nu")
    # caveat: the Pade form of the linear regime has exponent 2 (zeta = 0) as n -> 0, outside its validity
    p0 = local_exponent(S_lin, 0)
    return ("log-derivatives of the structure factors and decay rates: linear (1/(2n^4(1+3pi/(8g^2n^2))), n >> 1/g) "
            "zeta = 1, z = 4; nonlinear (n -> 0) zeta = 1/2, z = 3; quartic tail zeta = 1, z = 4; any Gamma ~ n^nu "
            "with <xi xi> = 1/(2Gamma) and rate Gamma gives z = 2 zeta + 2 (paper's 'very large scale' zeta = 1 of the "
            f"linear regime holds for n >> 1/g, i.e. all lattice n when g >> 1; the n -> 0 limit of eq:pade linear gives n^-{p0})")
