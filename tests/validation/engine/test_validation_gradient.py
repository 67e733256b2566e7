"""Is the simulated force the gradient of the energy? (docs/numerics.md, "Gradient flow and equilibrium")

With Wirtinger derivatives the Langevin force is F_n = -∂E/∂ξ_n*, so along a Hermitian direction δ
(δ_{-n} = conj(δ_n)) dE/dh = -Σ_stored w_n Re(conj(F_n) δ_n) (w the full-plane weights, "rfft layout
weights"). Fourth-order central differences of `FvKModel.energy` against `FvKModel.drift` at n_max = 8,
g = 0.5, fields of the SCE equilibrium size: with exact dealiasing they agree to rounding (~1e-13);
on the plain (2n_max + 1)² grid ("aliased") the force is not the gradient of the aliased energy
(S_m replaced by its folded grid coefficients), by more than 1 % along every direction tried.
"""
import numpy as np

from validation.engine.lattice import CompactLattice, gamma_sce
from validation.engine.model import FvKModel
from validation.engine.noise import gaussian_field

G, NMAX, DIRECTIONS = 0.5, 8, 6


def _relative_disagreement(dealias, rng):
    lat = CompactLattice(NMAX)
    model = FvKModel(G, lat, dealias)
    gam = gamma_sce(G, NMAX)
    v = np.where(lat.nonzero, 0.5 / np.where(lat.nonzero, gam, 1.0), 0.0)
    out = []
    for _ in range(DIRECTIONS):
        q = gaussian_field(rng, lat, v)
        d = gaussian_field(rng, lat, v)
        q[0, 0] = d[0, 0] = 0.0
        h = 1e-2  # E is a quartic polynomial along a line: this stencil is exact for it, up to rounding
        e = [model.energy(q + k * h * d) for k in (-2, -1, 1, 2)]
        fd = (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * h)
        pred = -np.sum(lat.weight * (np.conj(model.drift(q)) * d).real)
        out.append(abs(fd - pred) / abs(pred))
    return np.array(out)


def test_exact_dealiasing_force_is_minus_the_gradient(rng):
    rel = _relative_disagreement("exact", rng)
    print("exact: relative disagreement", rel)
    assert np.all(rel < 1e-10), rel


def test_aliased_force_is_not_a_gradient(rng):
    """Documented failure: the aliased dynamics is not a gradient flow (no exp(-2E) equilibrium)."""
    rel = _relative_disagreement("aliased", rng)
    print(f"aliased: relative disagreement {rel.min():.3%} .. {rel.max():.3%}", rel)
    assert np.all(rel > 0.01), rel
