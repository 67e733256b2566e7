"""Stationary moment equations of a linear (Ornstein-Uhlenbeck) Fourier field.

For F a monomial in xi_m (xi_m and xi_-m independent symbols, as in the paper), the m = 0
moment equation eq:moment eq nondim linear (or eq:SCE at zeroth order, with w_n = Gamma_n) reads
    0 = < 1/2 sum_n d^2F/dxi_n dxi_-n  -  sum_n w_n xi_n dF/dxi_n >.
Imposing it for every monomial of degree <= 4 of a finite set of modes and solving the
linear system gives the zeroth-order two- and four-point functions.
"""
from itertools import combinations_with_replacement

import sympy as sp


def neg(m):
    return (-m[0], -m[1])


def stationary_moments(modes, w, max_degree=4):
    """Solve <L F> = 0 for all monomials F of even degree <= max_degree; returns {sorted modes tuple: value}."""
    modes = list(modes)
    sym = {m: sp.Symbol(f"x_{m[0]}_{m[1]}".replace("-", "m")) for m in modes}
    back = {v: k for k, v in sym.items()}

    def key(mono):
        return tuple(sorted(mono))

    def generator(F):
        out = 0
        for n in modes:
            out += sp.Rational(1, 2) * sp.diff(F, sym[n], sym[neg(n)]) - w[n] * sym[n] * sp.diff(F, sym[n])
        return sp.expand(out)

    unknown = {}
    eqs = []
    for d in range(2, max_degree + 1, 2):
        for combo in combinations_with_replacement(modes, d):
            unknown[key(combo)] = sp.Symbol(f"M{len(unknown)}")
    for d in range(2, max_degree + 1, 2):
        for combo in combinations_with_replacement(modes, d):
            F = sp.Mul(*[sym[m] for m in combo])
            LF = generator(F)
            expr = 0
            for term in sp.Add.make_args(LF):
                coeff, mono = term.as_independent(*sym.values(), as_Add=False)
                if mono == 1:
                    expr += coeff
                else:
                    ms = []
                    for b, e in mono.as_powers_dict().items():
                        ms += [back[b]] * int(e)
                    expr += coeff * unknown[key(ms)]
            eqs.append(expr)
    sol = sp.solve(eqs, list(unknown.values()), dict=True)[0]
    return {k: sp.simplify(sol[v]) for k, v in unknown.items()}
