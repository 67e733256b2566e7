"""eq: tau min and tau_max from eq:Gamma n final with eq:A heuristic (section 'Comparison with
Simulations'), and the time step / duration rules they imply."""
import math

import sympy as sp

from . import claim, require

n, g, nm, C = sp.symbols("n g n_max C", positive=True)


@claim("eq: tau min / tau_max")
def tau_min():
    Gam = C * n**3 + (g - 3 * C / (4 * nm)) * n**4  # eq:Gamma n final with eq:A heuristic
    tmin = sp.simplify(1 / Gam.subs({n: nm, C: 1}))
    stated = 4 / (nm**3 * (1 + 4 * g * nm))
    require(sp.simplify(tmin - stated) == 0, tmin, stated)
    tmax = sp.simplify(1 / Gam.subs({n: 1, C: 1}))
    stated_max = 1 / (1 + g)
    rel = sp.simplify(tmax / stated_max - 1)
    require(sp.simplify(tmax - 1 / (1 + g - sp.Rational(3, 4) / nm)) == 0, tmax, "1/(1 + g - 3/(4 n_max))")
    require(sp.limit(rel, nm, sp.oo) == 0, rel, "-> 0 as n_max -> inf")
    # the paper's rules at n_max = 20: dt = largest power of 2 below tau_min, T = 4 * smallest power of 2 above tau_max
    rows = []
    for gv in (0.05, 0.5, 5.0):
        tm = float(stated.subs({g: gv, nm: 20}))
        dt = 2.0 ** math.floor(math.log2(tm))
        if dt >= tm:
            dt /= 2
        tM = float(stated_max.subs(g, gv))
        T = 4 * 2.0 ** math.ceil(math.log2(tM))
        if T / 4 <= tM:
            T *= 2
        rows.append(f"g={gv}: tau_min={tm:.3g}, dt=2^{int(math.log2(dt))}, T={T:g}")
    return ("Gamma_n = n^3 + (g - 3/(4n_max)) n^4 (C = 1) at n = n_max gives exactly 4/(n_max^3(1 + 4g n_max)); at n = 1 "
            "it gives tau_max = 1/(1 + g - 3/(4n_max)) (paper states 1/(1+g); derived 1/(1 + g - 3/(4 n_max)), "
            f"equal up to O(1/n_max)); n_max = 20: {'; '.join(rows)}")
