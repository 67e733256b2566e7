"""Physical estimates of the text: aluminium g ~ 1e5, graphene g ~ 0.02, lipid bilayers ~0.003 to ~0.3,
and the graphene extreme-regime criterion ('roughly 8'), computed from the inputs the text states
(eq:g definition, eq:g definition 2, eq:bending rigidity, n_max = L/(2a))."""
import math

from . import claim, require

kB = 1.380649e-23  # J/K, exact (SI 2019)


def g_def(kappa, T, E, h, L):
    """eq:g definition."""
    return (2 * math.pi) ** 2 * kappa / math.sqrt(2 * kB * T * E * h * L**2)


def g_def2(nu, T, E, h, L):
    """eq:g definition 2 (kappa from eq:bending rigidity)."""
    return (2 * math.pi) ** 2 / (12 * (1 - nu**2)) * math.sqrt(E * h**5 / (2 * kB * T * L**2))


def within(x, target, factor):
    return target / factor <= x <= target * factor


@claim("eq:g definition (physical estimates)")
def estimates():
    notes = []
    # aluminium: L ~ 20 cm, h ~ 0.02 mm, E ~ 70 GPa, nu ~ 0.35, T ~ 300 K
    E, h, nu, L, T = 70e9, 0.02e-3, 0.35, 0.20, 300.0
    kap = E * h**3 / (12 * (1 - nu**2))
    gA = g_def(kap, T, E, h, L)
    require(abs(gA / g_def2(nu, T, E, h, L) - 1) < 1e-12, gA, g_def2(nu, T, E, h, L))
    require(within(kap, 5e-5, 1.5) and within(gA, 1e5, 2), (kap, gA), "kappa ~ 5e-5 N m, g ~ 1e5")
    notes.append(f"aluminium kappa = {kap:.3g} N m, g = {gA:.3g} (~1e5)")
    # graphene: h ~ 1 A, L ~ 250 nm, E ~ 2 TPa, kappa ~ 2e-19 N m, T ~ 300 K
    E, h, L, kap, T = 2e12, 1e-10, 250e-9, 2e-19, 300.0
    gG = g_def(kap, T, E, h, L)
    require(within(gG, 0.02, 1.5), gG, "~0.02")
    notes.append(f"graphene g = {gG:.3g} (~0.02)")
    # criterion g <~ 2/n_max with n_max = L/(2a): (2pi)^2 kappa / sqrt(2 kB T E h (4a)^2) <~ 1
    a = 0.15e-9
    crit = (2 * math.pi) ** 2 * kap / math.sqrt(2 * kB * T * E * h * (4 * a) ** 2)
    nmax = L / (2 * a)
    require(abs(crit / (gG * nmax / 2) - 1) < 1e-12, crit, "g n_max / 2")
    require(crit > 1, crit, "> 1 (graphene not in the extreme regime)")
    notes.append(f"graphene criterion = {crit:.2f} (paper states 'roughly 8'; derived {crit:.1f} = g n_max/2 with "
                 f"n_max = {nmax:.0f}; 'roughly 8' is what g rounded to 0.02 gives: {0.02 * nmax / 2:.1f}); still > 1, "
                 "so the conclusion stands")
    # lipid bilayers: h ~ 5 nm, E ~ 20 MPa, L ~ 1-100 um; nu not stated
    E, h, T = 20e6, 5e-9, 300.0
    lo0, hi0 = g_def2(0.0, T, E, h, 100e-6), g_def2(0.0, T, E, h, 1e-6)
    lo5, hi5 = g_def2(0.5, T, E, h, 100e-6), g_def2(0.5, T, E, h, 1e-6)
    require(within(lo0, 0.003, 1.5) and within(hi0, 0.3, 1.5), (lo0, hi0), "~0.003 to ~0.3")
    notes.append(f"lipids g = {lo0:.3g} to {hi0:.3g} with nu = 0 (nu not stated; {lo5:.3g} to {hi5:.3g} with nu = 1/2)")
    return "; ".join(notes)
