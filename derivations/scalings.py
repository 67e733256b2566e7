"""eq:moment eq nondim, eq:g definition 2, eq:t scaling, eq:xi scaling, eq:langevin equ nondim.

The change of variables t -> that, xi~ -> xi^ is applied to the three coefficients of
eq:moment equ dimen by the chain rule (d/dt = c_t d/dt^, d/dxi~ = c_xi d/dxi^ for each
derivative, xi~ = xi^/c_xi for each explicit factor), and the resulting coefficients are
simplified with g of eq:g definition substituted.
"""
import sympy as sp

from . import claim, require

kB, T, E, h, L, alpha, kappa, nu = sp.symbols("k_B T E h L alpha kappa nu", positive=True)
g_def = (2 * sp.pi) ** 2 * kappa / sp.sqrt(2 * kB * T * E * h * L**2)  # eq:g definition

# eq:moment equ dimen coefficients: diffusion, linear drift, nonlinear drift
D_diff = kB * T / (alpha * L**2)
A_lin = (2 * sp.pi) ** 4 * kappa / (alpha * L**4)
A_nl = (2 * sp.pi) ** 4 * E * h / (2 * alpha * L**4)


def transformed(c_t, c_xi):
    """Coefficients of the moment equation after t' = c_t t and xi' = c_xi xi (divided by c_t).

    diffusion term has two xi-derivatives (c_xi^2), the linear drift one derivative and one
    factor (c_xi^0), the nonlinear drift one derivative and three factors (c_xi^-2)."""
    return (sp.simplify(D_diff * c_xi**2 / c_t), sp.simplify(A_lin / c_t), sp.simplify(A_nl / (c_xi**2 * c_t)))


def is_zero(e):
    e = sp.simplify(sp.powsimp(sp.expand_power_base(e, force=True), force=True))
    return e == 0


def ratio_one(a, b):
    r = sp.simplify(sp.powsimp(sp.expand_power_base(a / b, force=True), force=True))
    return r == 1


@claim("eq:moment eq nondim")
def moment_eq_nondim():
    c_t = (2 * sp.pi) ** 4 * kappa / (alpha * L**4)  # that = c_t t
    c_xi = sp.sqrt((2 * sp.pi) ** 4 * kappa / (2 * kB * T * L**2))  # xi^ = c_xi xi~
    # the diffusion coefficient from the noise: alpha dxi/dt = eta, <eta eta> = (2 alpha kB T/L^2) delta,
    # so the Fokker-Planck coefficient of d^2/dxi_n dxi_-n is (1/2)(2 alpha kB T/L^2)/alpha^2
    require(sp.simplify(D_diff - (2 * alpha * kB * T / L**2) / (2 * alpha**2)) == 0, D_diff, "kB T/(alpha L^2)")
    d, a, b = transformed(c_t, c_xi)
    require(d == sp.Rational(1, 2) and a == 1, (d, a), "(1/2, 1)")
    # nonlinear coefficient must be 1/(2 g^2) with g of eq:g definition: the single parameter
    require(ratio_one(b, 1 / (2 * g_def**2)), b, "1/(2 g^2)")
    # eq:g definition 2 from eq:bending rigidity
    kap = E * h**3 / (12 * (1 - nu**2))
    g2 = (2 * sp.pi) ** 2 / (12 * (1 - nu**2)) * sp.sqrt(E * h**5 / (2 * kB * T * L**2))
    require(ratio_one(g_def.subs(kappa, kap), g2), g_def.subs(kappa, kap), g2)
    # bar scalings: tbar = that/g, xibar = xi^/sqrt(g) -> eq:moment eq nondim nonlinear
    c_tb, c_xb = c_t / g_def, c_xi / sp.sqrt(g_def)
    d2, a2, b2 = transformed(c_tb, c_xb)
    require(sp.simplify(d2 - sp.Rational(1, 2)) == 0 and ratio_one(a2, g_def) and sp.simplify(b2 - sp.Rational(1, 2)) == 0,
            (d2, a2, b2), "(1/2, g, 1/2)")
    # explicit forms stated in eq:t scaling and eq:xi scaling
    t_stated = sp.sqrt((2 * sp.pi) ** 4 * 2 * kB * T * E * h / (alpha**2 * L**6))
    xi_stated = ((2 * sp.pi) ** 4 * E * h / (2 * kB * T * L**2)) ** sp.Rational(1, 4)
    require(ratio_one(c_tb, t_stated), c_tb, t_stated)
    require(ratio_one(c_xb, xi_stated), c_xb, xi_stated)
    # eq:langevin equ nondim: alpha dxi~/dt = -A xi~ - B sum V xi~^3 + eta~ with xi~ = xibar/c_xb, t = tbar/c_tb
    A_dim, B_dim = (2 * sp.pi) ** 4 * kappa / L**4, (2 * sp.pi) ** 4 * E * h / (2 * L**4)
    pref = c_xb / (alpha * c_tb)  # multiplies the whole right-hand side
    lin, nl = sp.simplify(pref * A_dim / c_xb), sp.simplify(pref * B_dim / c_xb**3)
    require(ratio_one(lin, g_def) and sp.simplify(nl - sp.Rational(1, 2)) == 0, (lin, nl), "(g, 1/2)")
    # noise: etabar = pref * eta~, and delta(t - t') = c_tb delta(tbar - tbar')
    noise_var = sp.simplify(pref**2 * 2 * alpha * kB * T / L**2 * c_tb)
    require(sp.simplify(noise_var - 1) == 0, noise_var, 1)
    eta_stated = (L**10 / ((2 * sp.pi) ** 4 * E * h * (2 * kB * T) ** 3)) ** sp.Rational(1, 4)
    require(ratio_one(pref, eta_stated), pref, eta_stated)
    return ("chain rule on eq:moment equ dimen gives coefficients (1/2, 1, 1/(2g^2)) with g of eq:g definition; "
            "kappa = Eh^3/(12(1-nu^2)) gives eq:g definition 2; tbar = that/g, xibar = xi^/sqrt(g) give (1/2, g, 1/2) "
            "and the stated eq:t scaling, eq:xi scaling; eq:langevin equ nondim has coefficients (g, 1/2), "
            "the stated eta scaling and unit noise <etabar etabar> = delta")
