"""Linear regime, statics: eq:linear stat 2pt zeroth order, eq:linear stat 4pt zeroth order,
eq:V sum, eq:pade linear, eq:lin stat 2 pt w cutoff, eq:lin stat 2 pt dimensional."""
from fractions import Fraction
from itertools import product

import sympy as sp

from . import claim, require
from ._gauss import GaussianField, cross, norm2, rep, square_lattice
from ._moments import neg, stationary_moments
from .angular import evaluated_integral


def isserlis(two, a, b, c, d):
    return two(a, b) * two(c, d) + two(a, c) * two(b, d) + two(a, d) * two(b, c)


@claim("eq:linear stat 2pt zeroth order / eq:linear stat 4pt zeroth order")
def zeroth_order_moments():
    A, B = (1, 0), (1, 2)
    wa, wb = sp.symbols("w_a w_b", positive=True)  # |n|^4 of the two mode pairs (any values)
    modes = [A, neg(A), B, neg(B)]
    w = {A: wa, neg(A): wa, B: wb, neg(B): wb}
    M = stationary_moments(modes, w)

    def two(p, q):
        return M[tuple(sorted((p, q)))]

    bad = [(p, q) for p, q in product(modes, repeat=2)
           if sp.simplify(two(p, q) - (1 / (w[p] + w[q]) if p == neg(q) else 0)) != 0]
    require(not bad, bad, "<xi_n1 xi_n2> = delta_{n1,-n2}/(|n1|^4+|n2|^4)")
    bad4 = [k for k in M if len(k) == 4 and sp.simplify(M[k] - isserlis(two, *k)) != 0]
    require(not bad4, bad4, "Isserlis")
    return ("solving <L F> = 0 for all 10 quadratic and 35 quartic monomials of two mode pairs gives "
            "<xi_n1 xi_n2> = delta_{n1,-n2}/(|n1|^4+|n2|^4) = delta/(2|n1|^4) and every 4-point function = Isserlis sum")


# ---- eq:V sum -------------------------------------------------------------------------------
def _vec(name):
    return sp.Matrix(sp.symbols(f"{name}_x {name}_y", real=True))


def _cr(a, b):
    return a[0] * b[1] - a[1] * b[0]


def wick_vsum_summand(prop):
    """Contract sum_{l1 != n2, l2, l3} V_{n2,l1,l2,l3} <xi_n1 xi_l1 xi_l2 xi_l3> pairing by pairing.

    prop(l) = <xi_l xi_-l>.  Each pairing imposes two Kronecker deltas, solved for the l's; the
    momentum delta of V then becomes delta_{n1,-n2}.  Returns the summand over the remaining free
    wavevector (called l), for n1 = -n2, summed over the three pairings, and the per-pairing parts."""
    n2, l1, l2, l3, lf = _vec("n2"), _vec("l1"), _vec("l2"), _vec("l3"), _vec("l")
    n1 = -n2  # the momentum delta forces this (checked below)
    slots = {"n1": n1, "l1": l1, "l2": l2, "l3": l3}
    pairings = [(("n1", "l1"), ("l2", "l3")), (("n1", "l2"), ("l1", "l3")), (("n1", "l3"), ("l1", "l2"))]
    parts = []
    for (a, b), (c, d) in pairings:
        unknowns = list(l1) + list(l2) + list(l3)
        eqs = list(slots[a] + slots[b]) + list(slots[c] + slots[d])
        # keep l1 free where the pairing allows it (it is the summation variable of eq:V sum)
        sol = None
        for unk in (list(l2) + list(l3), list(l1) + list(l3)):
            cand = sp.solve(eqs, unk, dict=True)
            if cand and all(sp.expand(e.subs(cand[0])) == 0 for e in eqs):
                sol = cand[0]
                break
        free = [s for s in unknowns if s not in sol]
        # name the free wavevector l
        sol = {k: v.subs({free[0]: lf[0], free[1]: lf[1]}) for k, v in sol.items()}
        sol.update({free[0]: lf[0], free[1]: lf[1]})
        L1, L2, L3 = (sp.Matrix([v[0].subs(sol), v[1].subs(sol)]) for v in (l1, l2, l3))
        mom = sp.expand(n2 - (L1 + L2 + L3))
        require(mom == sp.zeros(2, 1), mom, "momentum delta = delta_{n1,-n2}")
        if sp.expand(L1 - n2) == sp.zeros(2, 1):
            # l1 = n2 is excluded from the sum (and |l2 x l3| = |l2 x -l2| = 0 there anyway)
            require(sp.simplify(_cr(L2, L3)) == 0, _cr(L2, L3), 0)
            parts.append(sp.Integer(0))
            continue
        P = {"n1": n1, "l1": L1, "l2": L2, "l3": L3}
        num = _cr(n2, L1) ** 2 * _cr(L2, L3) ** 2
        den = ((n2 - L1).dot(n2 - L1)) ** 2
        # propagators: <xi_a xi_b> = prop(a) with b = -a; the n1 factor stays as <xi_n1 xi_n2>
        other = (c, d) if a == "n1" else (a, b)
        parts.append(sp.factor(num / den * prop(P[other[0]])))
    return sp.factor(sum(parts)), parts, n2, lf


@claim("eq:V sum")
def v_sum():
    prop = lambda l: 1 / (2 * (l.dot(l)) ** 2)
    total, parts, n2, lf = wick_vsum_summand(prop)
    want = _cr(n2, lf) ** 4 / ((lf.dot(lf)) ** 2 * ((n2 - lf).dot(n2 - lf)) ** 2)
    require(parts[0] == 0, parts[0], "0 (pairing (n1 l1)(l2 l3) forces the excluded l1 = n2)")
    require(sp.cancel(total - want) == 0, total, want)
    # brute force on the lattice |l_i| <= 1 (all n1, n2) and |l_i| <= 2 (n1 = -n2), exact Gaussian moments
    checked = 0
    for nm, pairs in ((1, None), (2, [((-1, 0), (1, 0)), ((-2, 1), (2, -1)), ((1, 1), (-1, -1)), ((0, 1), (1, 2))])):
        modes = square_lattice(nm)
        G = GaussianField({rep(m)[0]: Fraction(1, 2 * norm2(m) ** 2) for m in modes})
        lat = set(modes)
        for p1, p2 in (pairs or product(modes, repeat=2)):
            lhs = Fraction(0)
            for L1 in modes:
                if L1 == p2:
                    continue
                for L2 in modes:
                    L3 = (p2[0] - L1[0] - L2[0], p2[1] - L1[1] - L2[1])
                    if L3 not in lat:
                        continue
                    v = Fraction(cross(p2, L1) ** 2 * cross(L2, L3) ** 2, norm2((p2[0] - L1[0], p2[1] - L1[1])) ** 2)
                    if v:
                        lhs += v * G.moment((p1, L1, L2, L3))
            rhs = G.moment((p1, p2)) * sum(Fraction(cross(p2, l) ** 4, norm2(l) ** 2 * norm2((p2[0] - l[0], p2[1] - l[1])) ** 2)
                                           for l in modes if l != p2)
            require(lhs == rhs, (p1, p2, lhs), rhs)
            checked += 1
    return ("three Wick pairings: (n1 l1)(l2 l3) forces l1 = n2 (excluded; |l2 x -l2| = 0), the other two each give "
            "<xi_n1 xi_n2>|n2 x l|^4/(2|l|^4|n2-l|^4), total <xi_n1 xi_n2> sum |n2 x l|^4/(|l|^4|n2-l|^4); "
            f"brute-force triple sum with exact (non-Wick) Gaussian moments equal as rationals for {checked} (n1,n2) "
            "on the 3x3 and 5x5 lattices")


# ---- first-order statics -------------------------------------------------------------------
g, nn, nmax, kB, T, E, h, L, kappa = sp.symbols("g n n_max k_B T E h L kappa", positive=True)


def first_order_static(S):
    """Solve eq:linear 2pt func derivation for <xi_n xi_-n>^(1) given the V-sum of eq:V sum:
    sum V <xi_n2 xi_l1 xi_l2 xi_l3>^(0) = <xi_n1 xi_n2>^(0) S(n)."""
    M1 = sp.Symbol("M1")
    M0 = 1 / (2 * nn**4)  # eq:linear stat 2pt zeroth order
    eq = 1 - 2 * nn**4 * M1 - sp.Rational(1, 2) / g**2 * (M0 * S + M0 * S)
    return sp.simplify(sp.solve(eq, M1)[0]), M0


@claim("eq:pade linear / eq:lin stat 2 pt w cutoff")
def pade_linear():
    eps = sp.Symbol("epsilon", positive=True)  # 1/g^2
    from .angular import n as an, nmax as anmax
    S_full = evaluated_integral().subs(an, nn)
    M1, M0 = first_order_static(S_full)
    stated = 1 / (2 * nn**4) * (1 - 3 * sp.pi / (8 * g**2 * nn**2))
    require(sp.simplify(M1 - stated) == 0, M1, stated)
    pade = 1 / (2 * nn**4 * (1 + 3 * sp.pi / (8 * g**2 * nn**2)))
    ser = sp.series(pade.subs(g, 1 / sp.sqrt(eps)), eps, 0, 2).removeO()
    require(sp.simplify(ser - M1.subs(g, 1 / sp.sqrt(eps))) == 0, ser, M1)
    S_cut = evaluated_integral(anmax).subs({an: nn, anmax: nmax})
    M1c, _ = first_order_static(S_cut)
    padec = 1 / (2 * nn**4 * (1 + 3 * sp.pi / (8 * g**2 * nn**2) * (1 - (nn / nmax) ** 2 / 2)))
    serc = sp.series(padec.subs(g, 1 / sp.sqrt(eps)), eps, 0, 2).removeO()
    require(sp.simplify(serc - M1c.subs(g, 1 / sp.sqrt(eps))) == 0, serc, M1c)
    # dimensional: xi~ = xi^ / c_xi, 1/g^2 from eq:g definition
    c_xi2 = (2 * sp.pi) ** 4 * kappa / (2 * kB * T * L**2)
    gdef = (2 * sp.pi) ** 2 * kappa / sp.sqrt(2 * kB * T * E * h * L**2)
    dim = (pade / c_xi2).subs(g, gdef)
    stated_dim = kB * T * L**2 / ((2 * sp.pi) ** 4 * kappa * nn**4 * (1 + 3 * sp.pi / (8 * (2 * sp.pi) ** 4) * 2 * kB * T * E * h * L**2 / kappa**2 / nn**2))
    require(sp.simplify(dim / stated_dim - 1) == 0, dim, stated_dim)
    return ("eq:linear 2pt func derivation with the eq:V sum and eq:evaluated integral gives "
            "<xi xi>^(1) = (1/(2n^4))(1 - 3pi/(8g^2n^2)); the Pade form agrees to O(1/g^2) (it is a resummation, "
            "not an identity); with the cut-off (1 - 3pi/(8g^2n^2)[1 - (n/n_max)^2/2]) -> eq:lin stat 2 pt w cutoff; "
            "xi~ = xi^/c_xi with g of eq:g definition gives eq:lin stat 2 pt dimensional")
