"""eq:V — the Fourier-space FvK kernel, derived from eqs. fvk xi, fvk airy.

The operator L(f, g) of the paper is applied to plane waves by real differentiation; the
Airy equation nabla^4 chi = -(E/2) L(xi, xi) is solved mode by mode; the nonlinear pressure
-h L(xi, chi) is expanded into Fourier modes and compared with eq:langevin equ dimen, i.e.
-(2 pi)^4 E h / (2 L^4) * sum V xi xi xi with V of eq:V.  A zero-mode amplitude c0 is
carried along to show that the zero mode decouples (eq: zeroth mode equ).
"""
from fractions import Fraction
from itertools import permutations

import sympy as sp

from . import claim, require
from ._gauss import cross, norm2, square_lattice

x, y = sp.symbols("x y", real=True)
Lbox, E, h, kappa, alpha = sp.symbols("L E h kappa alpha", positive=True)
K = 2 * sp.pi / Lbox  # wavenumber unit of the L x L sheet


def Lop(f, g):
    """L(f,g) = f_xx g_yy + f_yy g_xx - 2 f_xy g_xy (paper, below eq:bending rigidity)."""
    return (sp.diff(f, x, 2) * sp.diff(g, y, 2) + sp.diff(f, y, 2) * sp.diff(g, x, 2)
            - 2 * sp.diff(f, x, y) * sp.diff(g, x, y))


def biharm(f):
    return sp.diff(f, x, 4) + 2 * sp.diff(f, x, 2, y, 2) + sp.diff(f, y, 4)


def wave(m):
    return sp.exp(sp.I * K * (m[0] * x + m[1] * y))


def fourier(expr):
    """Fourier coefficients {m: coeff} of a finite sum of plane waves."""
    expr = sp.powsimp(sp.expand(expr), combine="exp")
    out = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:
            continue
        coeff, rest = term.as_independent(x, y, as_Add=False)
        if rest == 1:
            m = (0, 0)
        else:
            rest = sp.powsimp(rest, combine="exp")
            if rest.func != sp.exp:
                raise ValueError(f"not a plane wave: {rest}")
            arg = sp.expand(rest.args[0] / (sp.I * K))
            m = (int(sp.diff(arg, x)), int(sp.diff(arg, y)))
        out[m] = sp.expand(out.get(m, 0) + coeff)
    return {m: c for m, c in out.items() if c != 0}


def V(n, l1, l2, l3):
    """eq:V with the Kronecker delta imposed by the caller."""
    return Fraction(cross(n, l1) ** 2 * cross(l2, l3) ** 2, norm2((n[0] - l1[0], n[1] - l1[1])) ** 2)


@claim("eq:V")
def fvk_kernel():
    ax, ay, bx, by = sp.symbols("a_x a_y b_x b_y", real=True)
    # L on plane waves: L(e^{ia.r}, e^{ib.r}) = K^4 |a x b|^2 e^{i(a+b).r}
    lw = sp.simplify(Lop(wave((ax, ay)), wave((bx, by))) / (wave((ax, ay)) * wave((bx, by))))
    require(sp.simplify(lw - K**4 * (ax * by - ay * bx) ** 2) == 0, lw, "K^4 |a x b|^2")
    c0, c1, c2, c3 = sp.symbols("c0:4")
    for ls in (((1, 0), (1, 1), (-2, 1)), ((2, -1), (1, 3), (-1, 1))):
        xi = c0 + sum(c * wave(l) for c, l in zip((c1, c2, c3), ls))
        F = fourier(Lop(xi, xi))
        require((0, 0) not in F, F.get((0, 0)), "no zero mode in L(xi,xi) (Airy eq. solvable)")
        # Airy solve, mode by mode: K^4 |m|^4 chi_m = -(E/2) F_m
        chi = sum(-E / 2 * Fm / (K**4 * norm2(m) ** 2) * wave(m) for m, Fm in F.items())
        resid = fourier(biharm(chi) + E / 2 * Lop(xi, xi))
        require(not resid, resid, "chi solves eq:fvk airy")
        # alpha dxi/dt = -P_elastic + ... ; nonlinear part of -P_elastic is +h L(xi, chi)
        N = fourier(h * Lop(xi, chi))
        require(all(sp.diff(cN, c0) == 0 for cN in N.values()), "c0 appears", "zero mode decoupled")
        require(N.get((0, 0), 0) == 0, N.get((0, 0)), "no nonlinear force on the zero mode")
        n = tuple(sum(l[i] for l in ls) for i in (0, 1))
        got = sp.Poly(N[n], c0, c1, c2, c3).coeff_monomial(c1 * c2 * c3)
        ksum = sum(V(n, *p) for p in permutations(ls))
        want = -(2 * sp.pi) ** 4 * E * h / (2 * Lbox**4) * sp.Rational(ksum.numerator, ksum.denominator)
        require(sp.simplify(got - want) == 0, got, want)
    # linear part: -kappa nabla^4 on a plane wave gives -(2pi)^4 kappa |n|^4 / L^4 (zero at n=0)
    nx, ny = sp.symbols("n_x n_y", real=True)
    lin = sp.simplify(-kappa * biharm(wave((nx, ny))) / wave((nx, ny)))
    require(sp.simplify(lin + (2 * sp.pi) ** 4 * kappa * (nx**2 + ny**2) ** 2 / Lbox**4) == 0, lin, "-(2pi)^4 kappa |n|^4/L^4")
    # symbolic V vanishes when any l_i = 0 (and for n = 0)
    v = [sp.symbols(f"v{i}x v{i}y", real=True) for i in range(4)]
    cr = lambda a, b: a[0] * b[1] - a[1] * b[0]
    Vs = lambda n, a, b, c: cr(n, a) ** 2 * cr(b, c) ** 2
    zero = (0, 0)
    require(all(sp.expand(Vs(*args)) == 0 for args in
                ((v[0], zero, v[2], v[3]), (v[0], v[1], zero, v[3]), (v[0], v[1], v[2], zero), (zero, v[1], v[2], v[3]))),
            "nonzero", "V = 0 when l_i = 0 or n = 0")
    return ("L(e^{ia.r},e^{ib.r}) = (2pi/L)^4|a x b|^2 e^{i(a+b).r}; Airy solve + h L(xi,chi) give "
            "-(2pi)^4 Eh/(2L^4) sum V xi xi xi with V = |n x l1|^2|l2 x l3|^2/|n-l1|^4 (two mode triples); "
            "zero-mode amplitude drops out, V = 0 if any l_i = 0 (eq: zeroth mode equ)")


def _energy_gradient_check(nmax=1, g=Fraction(1, 3)):
    """On the lattice |n_i| <= nmax: -dE/dxi_n^* (E of docs/numerics.md, "Gradient flow and equilibrium") equals the eq:langevin equ nondim drift."""
    modes = square_lattice(nmax)
    sym = {m: sp.Symbol(f"z_{m[0]}_{m[1]}".replace("-", "m")) for m in modes}
    gq = sp.Rational(g.numerator, g.denominator)
    Elin = sp.Rational(1, 2) * sum(gq * norm2(m) ** 2 * sym[m] * sym[(-m[0], -m[1])] for m in modes)
    S = {}
    for a in modes:
        for b in modes:
            m = (a[0] + b[0], a[1] + b[1])
            if m != (0, 0):
                S[m] = S.get(m, 0) + cross(a, b) ** 2 * sym[a] * sym[b]
    Enl = sp.Rational(1, 8) * sum(S[m] * S[(-m[0], -m[1])] / norm2(m) ** 2 for m in S)
    Etot = sp.expand(Elin + Enl)
    bad = []
    for n in modes[: len(modes) // 2 + 1]:
        # Wirtinger d/dxi_n^*: xi_n^* = xi_{-n} for a real field, the pair's variables independent
        grad = sp.expand(sp.diff(Etot, sym[(-n[0], -n[1])]))
        drift = gq * norm2(n) ** 2 * sym[n]
        for l1 in modes:
            if l1 == n:
                continue
            for l2 in modes:
                l3 = (n[0] - l1[0] - l2[0], n[1] - l1[1] - l2[1])
                if l3 in sym:
                    vv = V(n, l1, l2, l3)
                    drift += sp.Rational(vv.numerator, 2 * vv.denominator) * sym[l1] * sym[l2] * sym[l3]
        if sp.expand(grad - drift) != 0:
            bad.append(n)
    return bad, len(modes)


@claim("eq:V (gradient form)")
def gradient_form():
    bad, nm = _energy_gradient_check()
    require(not bad, f"mismatch at {bad}", "dE/dxi_n^* = g|n|^4 xi_n + 1/2 sum V xi xi xi")
    return (f"on the 3x3 lattice ({nm} modes) dE/dxi_n^* of E = 1/2 sum g|n|^4|xi_n|^2 + 1/8 sum |S_m|^2/|m|^4 "
            "equals g|n|^4 xi_n + 1/2 sum_{l1!=n} V xi xi xi exactly (polynomial identity), so eq:langevin equ "
            "nondim is a gradient flow with stationary density exp(-2E)")
