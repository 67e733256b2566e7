"""Exact Gaussian moments of a real (Hermitian) Fourier field, without Wick's theorem.

Each mode pair (k, -k) is written xi_k = u_k + i v_k, xi_-k = u_k - i v_k with u_k, v_k
independent centred real Gaussians of variance G_k/2 (so <|xi_k|^2> = G_k).  A moment of
xi's is expanded into real monomials and averaged with E[u^p] = (p-1)!! (G/2)^(p/2):
this is the brute-force route the Isserlis/Wick results are checked against.
"""
from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from itertools import product


def cross(a, b):
    """z-component of a x b for 2-vectors."""
    return a[0] * b[1] - a[1] * b[0]


def norm2(a):
    return a[0] * a[0] + a[1] * a[1]


def rep(k):
    """Representative of the pair {k, -k} and the sign s with k = s * rep."""
    k = tuple(k)
    if k[0] > 0 or (k[0] == 0 and k[1] > 0):
        return k, 1
    return (-k[0], -k[1]), -1


def square_lattice(nmax):
    """Modes n in Z^2 with |n_x|, |n_y| <= nmax, minus the zero mode."""
    return [(i, j) for i in range(-nmax, nmax + 1) for j in range(-nmax, nmax + 1) if (i, j) != (0, 0)]


def _dfact(p):
    r = 1
    while p > 1:
        r *= p - 1
        p -= 2
    return r  # (p-1)!! for even p


class GaussianField:
    """Exact moments <xi_a xi_b ...> for variances ``var[rep] = G`` (Fractions or sympy)."""

    def __init__(self, var):
        self.var = dict(var)

    @lru_cache(maxsize=None)
    def _moment_sorted(self, modes):
        # expand prod_j (u_{r_j} + i s_j v_{r_j}); only monomials even in every variable survive,
        # so the total number of v's is even and i^{#v} = (-1)^{#v/2} is real.
        reps = [rep(m) for m in modes]
        total = 0
        for pick in product((0, 1), repeat=len(modes)):  # 0 -> u, 1 -> v
            counts = {}
            sign = 1
            nv = 0
            for (r, s), p in zip(reps, pick):
                counts[(r, p)] = counts.get((r, p), 0) + 1
                if p:
                    sign *= s
                    nv += 1
            if any(c % 2 for c in counts.values()):
                continue
            term = sign * (-1) ** (nv // 2)
            for (r, _), c in counts.items():
                term = term * _dfact(c) * (self.var[r] / 2) ** (c // 2)
            total = total + term
        return total

    def moment(self, modes):
        return self._moment_sorted(tuple(sorted(tuple(m) for m in modes)))


def fr(x):
    return Fraction(x)
