"""eq:angular integral and eq:evaluated integral.

The angular integral int_0^{2pi} sin^4(theta)/(n^2 + l^2 - 2 n l cos theta)^2 dtheta is done by
residues (z = e^{i theta}) for both branches l < n and l > n, and spot-checked with mpmath at
40 digits; the radial integral of eq:explicit integral is then done with sympy, with and without
the cut-off n_max, and the 2-D integral is cross-checked by scipy quadrature.
"""
import math

import mpmath
import numpy as np
import sympy as sp
from scipy import integrate

from . import claim, require

n, ell, nmax, r = sp.symbols("n ell n_max r", positive=True)
z = sp.Symbol("z")


def _residue_integral(nn, ll, inside):
    """Contour integral over |z| = 1 of the angular integrand, summing residues at `inside`."""
    s, c = (z - 1 / z) / (2 * sp.I), (z + 1 / z) / 2
    f = sp.factor(sp.together(s**4 / (nn**2 + ll**2 - 2 * nn * ll * c) ** 2 / (sp.I * z)))
    return sp.simplify(2 * sp.pi * sp.I * sum(sp.residue(f, z, p) for p in inside))


def angular_branches():
    """Derived (l < n, l > n) values of the angular integral, as functions of n, ell."""
    # l < n: l = r n with 0 < r < 1; poles inside the unit circle at z = 0 and z = r (z = 1/r outside)
    lt = _residue_integral(n, r * n, (0, r)).subs(r, ell / n)
    # l > n: n = r l
    gt = _residue_integral(r * ell, ell, (0, r)).subs(r, n / ell)
    return sp.simplify(lt), sp.simplify(gt)


_cache = {}


def branches():
    if "b" not in _cache:
        _cache["b"] = angular_branches()
    return _cache["b"]


def evaluated_integral(cutoff=None):
    """n^4 int_0^{cutoff} dl l * (angular integral), eq:explicit integral, for cutoff >= n."""
    lt, gt = branches()
    upper = sp.oo if cutoff is None else cutoff
    return sp.simplify(n**4 * (sp.integrate(ell * lt, (ell, 0, n)) + sp.integrate(ell * gt, (ell, n, upper))))


@claim("eq:angular integral")
def angular_integral():
    lt, gt = branches()
    require(sp.simplify(lt - 3 * sp.pi / (4 * n**4)) == 0, lt, "3 pi/(4 n^4) for l < n")
    require(sp.simplify(gt - 3 * sp.pi / (4 * ell**4)) == 0, gt, "3 pi/(4 l^4) for l > n")
    # at l = n the integrand is (1 + cos)^2/(4 n^4): continuous with both branches
    th, c = sp.Symbol("theta", real=True), sp.Symbol("c")
    reduced = sp.cancel((1 - c**2) ** 2 / (2 * n**2 - 2 * n**2 * c) ** 2)  # sin^4 = (1 - c^2)^2, c = cos
    on = sp.integrate(reduced.subs(c, sp.cos(th)), (th, 0, 2 * sp.pi))
    require(sp.simplify(on - 3 * sp.pi / (4 * n**4)) == 0, on, "3 pi/(4 n^4) at l = n")
    mpmath.mp.dps = 40
    worst = mpmath.mpf(0)
    for a, b in ((1, 0.3), (1, 0.999), (2, 1), (1, 1.001), (1, 1.7), (3, 11), (0.5, 4)):
        a, b = mpmath.mpf(a), mpmath.mpf(b)
        val = mpmath.quad(lambda t: mpmath.sin(t) ** 4 / (a**2 + b**2 - 2 * a * b * mpmath.cos(t)) ** 2,
                          [0, mpmath.pi / 8, mpmath.pi, 2 * mpmath.pi - mpmath.pi / 8, 2 * mpmath.pi])
        want = 3 * mpmath.pi / 4 / max(a, b) ** 4
        worst = max(worst, abs(val / want - 1))
    require(worst < mpmath.mpf(10) ** -30, mpmath.nstr(worst, 5), "< 1e-30 relative (mpmath, 40 digits)")
    return (f"residues at z = 0 and z = l/n (resp. n/l) give 3pi/4 n^-4 (l <= n) and 3pi/4 l^-4 (l >= n); "
            f"equal at l = n; mpmath 40-digit quadrature at 7 points agrees to {mpmath.nstr(worst, 2)}")


@claim("eq:evaluated integral")
def evaluated():
    full = evaluated_integral()
    require(sp.simplify(full - 3 * sp.pi / 4 * n**2) == 0, full, "3 pi n^2/4")
    cut = evaluated_integral(nmax)
    want = 3 * sp.pi / 4 * n**2 * (1 - (n / nmax) ** 2 / 2)
    require(sp.simplify(cut - want) == 0, cut, want)
    # independent: the 2-D integral over the disc |l| < n_max by scipy quadrature (n = 1, n_max = 3)
    nn, nm = 1.0, 3.0
    f = lambda th, l: l * nn**4 * math.sin(th) ** 4 / (nn**2 + l**2 - 2 * nn * l * math.cos(th)) ** 2
    num = sum(integrate.dblquad(f, a, b, 0, 2 * math.pi, epsabs=1e-13, epsrel=1e-12)[0] for a, b in ((0, nn), (nn, nm)))
    ref = 3 * math.pi / 4 * nn**2 * (1 - 0.5 * (nn / nm) ** 2)
    require(abs(num / ref - 1) < 1e-9, num, ref)
    # how good is eq:sum integ approx? the lattice sum itself, for n = (n, 0), on |l_i| <= 400
    M = 400
    lx, ly = np.meshgrid(np.arange(-M, M + 1, dtype=float), np.arange(-M, M + 1, dtype=float), indexing="ij")
    ratios = []
    for nn_ in (1, 2, 5):
        mask = ~(((lx == 0) & (ly == 0)) | ((lx == nn_) & (ly == 0)))
        X, Y = lx[mask], ly[mask]
        summ = np.sum((nn_ * Y) ** 4 / ((X**2 + Y**2) ** 2 * ((nn_ - X) ** 2 + Y**2) ** 2))
        ratios.append(f"{summ / (3 * math.pi / 4 * nn_**2):.3f}")
    return ("radial integral of the derived angular result gives (3pi/4) n^2 and, cut at n_max, "
            "(3pi/4) n^2 [1 - (n/n_max)^2/2]; scipy 2-D quadrature agrees to 1e-9 "
            f"(loose: the lattice sum of eq:sum integ approx over Z^2 is {', '.join(ratios)} times (3pi/4) n^2 "
            "at n = (1,0), (2,0), (5,0))")
