"""SCSA groundwork: from the energy whose gradient flow is eq:langevin equ nondim
(docs/numerics.md, "Gradient flow and equilibrium"),
    E = 1/2 sum_n g|n|^4 |xi_n|^2 + 1/8 sum_m |S_m|^2/|m|^4,  S_m = sum_{a+b=m} |a x b|^2 xi_a xi_b,
with stationary density exp(-2E) = exp(-H0 - 1/2 sum_m V_m S_m S_-m), V_m = 1/(2|m|^4):
 (i)  the Gaussian variational (Hartree-Fock) step gives eq:disc integ eq;
 (ii) RPA screening V -> V/(1 + V chi0), chi0 = <S_m S_-m>, gives
      Gamma_n = g|n|^4 + 1/2 sum_l |n x l|^4 / (Gamma_l [|n-l|^4 + P(n-l)]),  P(m) = 1/4 sum_a |a x m|^4/(Gamma_a Gamma_{m-a});
      checked against the exact second-order perturbation series on tiny lattices (brute-force Gaussian moments,
      N-component trick to isolate the bubble chain);
 (iii) P -> 0 gives eq:disc integ eq back.
"""
from fractions import Fraction

import sympy as sp

from . import claim, require
from ._gauss import GaussianField, cross, norm2, rep, square_lattice


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1])


def _S_terms(modes):
    """{m: [(a, b, |a x b|^2)]} over ordered pairs a + b = m of lattice modes (m != 0)."""
    S = {}
    for a in modes:
        for b in modes:
            m = _add(a, b)
            c = cross(a, b) ** 2
            if m != (0, 0) and c:
                S.setdefault(m, []).append((a, b, c))
    return S


def interaction_average(modes, G, Vm):
    """<1/2 sum_m V_m S_m S_-m> in a Gaussian state with <|xi_r|^2> = G[r] (exact, brute-force moments)."""
    field = GaussianField(G)
    S = _S_terms(modes)
    tot = 0
    for m, terms in S.items():
        for a, b, c1 in terms:
            for cc, d, c2 in S[(-m[0], -m[1])]:
                tot += sp.Rational(1, 2) * Vm(m) * c1 * c2 * field.moment((a, b, cc, d))
    return sp.expand(tot)


# ---- (i) -----------------------------------------------------------------------------------
@claim("SCSA: Hartree-Fock step")
def hartree_fock():
    modes = square_lattice(1)
    reps = sorted({rep(m)[0] for m in modes})
    G = {r: sp.Symbol(f"G_{r[0]}_{r[1]}".replace("-", "m"), positive=True) for r in reps}
    g = sp.Symbol("g", positive=True)
    Vsym = {}

    def Vm(m):  # a generic interaction V_m = V_-m, one symbol per pair
        return Vsym.setdefault(rep(m)[0], sp.Symbol(f"V_{rep(m)[0][0]}_{rep(m)[0][1]}".replace("-", "m")))

    Hint = interaction_average(modes, G, Vm)
    # Gibbs-Bogoliubov functional of the Gaussian trial state (per pair: density e^{-|xi|^2/G}/(pi G))
    F = sum(-sp.log(sp.pi * G[r]) - 1 + 2 * g * norm2(r) ** 2 * G[r] for r in reps) + Hint
    bad = []
    for r in reps:
        stat = sp.solve(sp.diff(F, G[r]), G[r])  # 1/G_r = 2 g |r|^4 + dHint/dG_r
        Gam = sp.simplify(1 / (2 * stat[0]))
        # generic-V self-energy: Gamma_n = g|n|^4 + sum_l V_{n-l} |n x l|^4 * 2 G_l   (2 G_l = 1/Gamma_l)
        want = g * norm2(r) ** 2 + sum(Vm(_sub(r, l)) * cross(r, l) ** 4 * 2 * G[rep(l)[0]] for l in modes if l != r)
        if len(stat) != 1 or sp.simplify(Gam - want) != 0:
            bad.append((r, Gam, want))
    require(not bad, bad, "Gamma_n = g|n|^4 + sum_l V_{n-l}|n x l|^4/Gamma_l")
    # with V_m = 1/(2|m|^4) this is eq:disc integ eq, with the factor 1/2
    Gam_ = {r: sp.Symbol(f"Gam_{r[0]}_{r[1]}".replace("-", "m"), positive=True) for r in reps}
    r0 = reps[0]
    sig = sum(sp.Rational(1, 2 * norm2(_sub(r0, l)) ** 2) * cross(r0, l) ** 4 / Gam_[rep(l)[0]] for l in modes if l != r0)
    disc = sp.Rational(1, 2) * sum(sp.Rational(cross(r0, l) ** 4, norm2(_sub(r0, l)) ** 2) / Gam_[rep(l)[0]] for l in modes if l != r0)
    require(sp.simplify(sig - disc) == 0, sig, disc)
    return ("on the 3x3 lattice, <H_int> from exact (non-Wick) Gaussian moments with a generic V_m; stationarity of "
            "the Gibbs-Bogoliubov functional gives Gamma_n = g|n|^4 + sum_l V_{n-l}|n x l|^4/Gamma_l with "
            "<|xi_n|^2> = 1/(2Gamma_n); V_m = 1/(2|m|^4) gives eq:disc integ eq with its factor 1/2")


# ---- exact perturbation series on a tiny lattice -------------------------------------------
class _Poly:
    """Real polynomials in real variables as {exponent tuple: Fraction}."""

    @staticmethod
    def mul(p, q):
        out = {}
        for e1, c1 in p.items():
            for e2, c2 in q.items():
                e = tuple(x + y for x, y in zip(e1, e2))
                out[e] = out.get(e, 0) + c1 * c2
        return {e: c for e, c in out.items() if c}

    @staticmethod
    def add(p, q, s=1):
        out = dict(p)
        for e, c in q.items():
            out[e] = out.get(e, 0) + s * c
        return {e: c for e, c in out.items() if c}


def _dfact(p):
    r = 1
    while p > 1:
        r *= p - 1
        p -= 2
    return r


def exact_second_order(modes, w, N, n):
    """Exact G_n = <|xi^1_n|^2> to O(lambda^2) for H = sum_alpha sum_n w_n |xi_n^alpha|^2 (over all n)
    + lambda/4 sum_m |sum_alpha S^alpha_m|^2/|m|^4, by expanding into real monomials."""
    reps = sorted({rep(m)[0] for m in modes})
    idx = {}
    for al in range(N):
        for r in reps:
            idx[(al, r, 0)] = len(idx)
            idx[(al, r, 1)] = len(idx)
    nv = len(idx)
    var = [None] * nv
    for (al, r, _), i in idx.items():
        var[i] = Fraction(1, 2 * w[r]) / 2  # variance of u and v: G/2 with G = 1/(2 w)

    def mono(i, p=1):
        e = [0] * nv
        e[i] = p
        return tuple(e)

    def xi(al, m):  # (re, im) of xi^al_m
        r, s = rep(m)
        return ({mono(idx[(al, r, 0)]): Fraction(1)}, {mono(idx[(al, r, 1)]): Fraction(s)})

    def cmul(x, y):
        return (_Poly.add(_Poly.mul(x[0], y[0]), _Poly.mul(x[1], y[1]), -1),
                _Poly.add(_Poly.mul(x[0], y[1]), _Poly.mul(x[1], y[0])))

    S = _S_terms(modes)
    Smat = {}
    for m, terms in S.items():
        re, im = {}, {}
        for al in range(N):
            for a, b, c in terms:
                pr = cmul(xi(al, a), xi(al, b))
                re = _Poly.add(re, {e: c * v for e, v in pr[0].items()})
                im = _Poly.add(im, {e: c * v for e, v in pr[1].items()})
        Smat[m] = (re, im)
    H = {}
    for m, (re, im) in Smat.items():
        sq = _Poly.add(_Poly.mul(re, re), _Poly.mul(im, im))
        H = _Poly.add(H, {e: Fraction(1, 4 * norm2(m) ** 2) * c for e, c in sq.items()})
    r, _ = rep(n)
    A = {mono(idx[(0, r, 0)], 2): Fraction(1), mono(idx[(0, r, 1)], 2): Fraction(1)}
    cache = {}

    def moment(e):  # E[prod x_i^e_i] of independent centred Gaussians: prod (e_i - 1)!! var_i^(e_i/2)
        if any(x % 2 for x in e):
            return 0
        val = cache.get(e)
        if val is None:
            val = Fraction(1)
            for i, x in enumerate(e):
                if x:
                    val *= _dfact(x) * var[i] ** (x // 2)
            cache[e] = val
        return val

    def E(p):
        return sum((c * moment(e) for e, c in p.items()), Fraction(0))

    def E2(p, q):  # E[p q] without forming p q
        qi = list(q.items())
        return sum((c1 * c2 * moment(tuple(x + y for x, y in zip(e1, e2)))
                    for e1, c1 in p.items() for e2, c2 in qi), Fraction(0))

    AH = _Poly.mul(A, H)
    eA, eH, eAH, eHH, eAHH = E(A), E(H), E(AH), E2(H, H), E2(AH, H)
    G1 = -(eAH - eA * eH)
    G2 = (eAHH - 2 * eAH * eH - eA * eHH + 2 * eA * eH**2) / 2
    return eA, G1, G2


class _Ser:
    """Power series in lambda truncated after lambda^2, exact Fraction coefficients."""

    K = 3

    def __init__(self, c):
        c = [Fraction(x) for x in c] + [Fraction(0)] * self.K
        self.c = c[: self.K]

    def __add__(self, o):
        o = o if isinstance(o, _Ser) else _Ser([o])
        return _Ser([a + b for a, b in zip(self.c, o.c)])

    __radd__ = __add__

    def __mul__(self, o):
        o = o if isinstance(o, _Ser) else _Ser([o])
        out = [Fraction(0)] * self.K
        for i, a in enumerate(self.c):
            for j, b in enumerate(o.c):
                if i + j < self.K:
                    out[i + j] += a * b
        return _Ser(out)

    __rmul__ = __mul__

    def inv(self):
        a0 = self.c[0]
        out = [1 / a0]
        for k in range(1, self.K):
            out.append(-sum(self.c[j] * out[k - j] for j in range(1, k + 1)) / a0)
        return _Ser(out)


def screened_second_order(modes, w, N, n, screened=True):
    """Expand the screened SC equation (bare coupling w_n in place of g|n|^4) to O(lambda^2):
    Gamma_n = w_n + sum_l lambda V/(1 + lambda N V chi0[Gamma]) |n x l|^4/Gamma_l, V = 1/(2|n-l|^4),
    chi0(m) = 1/2 sum_a |a x m|^4/(Gamma_a Gamma_{m-a}).  Returns the coefficients of 1/(2 Gamma_n)."""
    reps = sorted({rep(m)[0] for m in modes})
    lat = set(modes)
    lam = _Ser([0, 1])

    def step(Gam):
        inv = {r: Gam[r].inv() for r in reps}
        new = {}
        for r in reps:
            tot = _Ser([w[r]])
            for l in modes:
                if l == r:
                    continue
                m = _sub(r, l)
                V = Fraction(1, 2 * norm2(m) ** 2)
                chi0 = _Ser([0])
                for a in modes:
                    b = _sub(m, a)
                    if b in lat:
                        chi0 = chi0 + Fraction(cross(a, m) ** 4, 2) * inv[rep(a)[0]] * inv[rep(b)[0]]
                Veff = lam * V * (1 + lam * N * V * chi0).inv() if screened else lam * V
                tot = tot + Veff * cross(r, l) ** 4 * inv[rep(l)[0]]
            new[r] = tot
        return new

    Gam = {r: _Ser([w[r]]) for r in reps}
    for _ in range(2):  # each fixed-point iteration gains one order in lambda
        Gam = step(Gam)
    return tuple((Gam[rep(n)[0]] * 2).inv().c)


@claim("SCSA: RPA screening")
def rpa_screening():
    # chi0 = <S_m S_-m> with the dressed propagator, brute force on the 3x3 lattice
    modes = square_lattice(1)
    reps = sorted({rep(m)[0] for m in modes})
    G = {r: sp.Symbol(f"G{i}", positive=True) for i, r in enumerate(reps)}
    field = GaussianField(G)
    S = _S_terms(modes)
    for m in S:
        chi = sp.expand(sum(c1 * c2 * field.moment((a, b, cc, d)) for a, b, c1 in S[m] for cc, d, c2 in S[(-m[0], -m[1])]))
        want = sp.expand(sum(sp.Rational(1, 2) * cross(a, m) ** 4 / ((1 / (2 * G[rep(a)[0]])) * (1 / (2 * G[rep(_sub(m, a))[0]])))
                             for a in modes if _sub(m, a) in set(modes)))
        require(sp.simplify(chi - want) == 0, (m, chi), want)
    # algebra: Gamma = g n^4 + sum V_eff |n x l|^4/Gamma_l with V_eff = V/(1 + V chi0), V = 1/(2|m|^4)
    m4, chi0, cr4, Gl = sp.symbols("m4 chi0 cr4 Gamma_l", positive=True)
    V = 1 / (2 * m4)
    term = V / (1 + V * chi0) * cr4 / Gl
    P = chi0 / 2
    require(sp.simplify(term - sp.Rational(1, 2) * cr4 / (Gl * (m4 + P))) == 0, term, "1/2 |n x l|^4/(Gamma_l(|n-l|^4 + chi0/2))")
    # exact O(lambda^2) series vs the screened formula, N-component trick (S_m = sum_alpha S^alpha_m):
    # exact G2(N) = a + b N; the bubble chain (the only closed S-loop) is the N-linear part b
    lattices = {"plus": ([(1, 0), (-1, 0), (0, 1), (0, -1)], {(1, 0): 1, (0, 1): 3}),
                "3x3": (modes, {(0, 1): 2, (1, -1): 5, (1, 0): 1, (1, 1): 4})}
    n = (1, 0)
    rows = []
    for name, (lat, w) in lattices.items():
        ex = {N: exact_second_order(lat, w, N, n) for N in (1, 2)}
        sc = {N: screened_second_order(lat, w, N, n) for N in (1, 2)}
        for N in (1, 2):
            require(ex[N][0] == sc[N][0] and ex[N][1] == sc[N][1], (name, N, ex[N][:2], sc[N][:2]),
                    "G0, G1 equal (HF exact to O(lambda))")
        b_ex, b_sc = ex[2][2] - ex[1][2], sc[2][2] - sc[1][2]
        require(b_ex == b_sc and b_ex != 0, (name, b_ex), b_sc)
        vert = ex[1][2] - sc[1][2]  # what the screened (GW-like) formula misses at O(lambda^2)
        rows.append(f"{name}: bubble {b_ex} = {b_sc}, missing N^0 part {vert} = {float(vert / ex[1][2]):.1%} of G2")
    return ("<S_m S_-m> = 2 sum |a x b|^4 G_a G_b = (1/2) sum |a x m|^4/(Gamma_a Gamma_{m-a}) (brute force, 3x3); "
            "V/(1+V chi0) with V = 1/(2|m|^4) gives 1/2 |n x l|^4/(Gamma_l[|n-l|^4 + P]) with P = chi0/2 = "
            "(1/4) sum |a x m|^4/(Gamma_a Gamma_{m-a}): the prefactors of the screened equation are right. Exact perturbation series "
            "of G_n = <|xi_n|^2> (brute-force moments, N-component field, anisotropic bare couplings): O(lambda) equal; "
            "the N-linear (bubble-chain) O(lambda^2) coefficient equals the screened formula's exactly; the "
            "N-independent O(lambda^2) remainder (vertex corrections) is absent from the screened formula, as in any "
            "SCSA: " + "; ".join(rows))


@claim("SCSA: P->0 limit")
def p_to_zero():
    g, n4, cr4, Gl, m4, P = sp.symbols("g n4 cr4 Gamma_l m4 P", positive=True)
    screened = g * n4 + sp.Rational(1, 2) * cr4 / (Gl * (m4 + P))
    require(sp.simplify(screened.subs(P, 0) - (g * n4 + sp.Rational(1, 2) * cr4 / (Gl * m4))) == 0, screened, "eq:disc integ eq")
    # and to first order in P the correction is the bubble: -1/2 |n x l|^4 P/(Gamma_l |n-l|^8)
    d = sp.series(screened, P, 0, 2).removeO().coeff(P, 1)
    require(sp.simplify(d + sp.Rational(1, 2) * cr4 / (Gl * m4**2)) == 0, d, "-cr4/(2 Gamma_l m4^2)")
    return ("P = 0 term by term gives Gamma_n = g|n|^4 + 1/2 sum |n x l|^4/(Gamma_l|n-l|^4) = eq:disc integ eq; "
            "the O(P) correction is -1/2 |n x l|^4 P(n-l)/(Gamma_l |n-l|^8)")
