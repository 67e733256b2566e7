"""Exact equilibrium statics by Hybrid Monte Carlo (the validation report's statics).

Why: the statics of eq:langevin equ nondim are an equilibrium property -- the stationary density
is proportional to exp(-2E) (docs/numerics.md, "Gradient flow and equilibrium";
``FvKModel.energy``). The Langevin simulator must resolve the fastest mode (dt ~ 0.05/Γ_max)
while ⟨|ξ_1|²⟩ needs ~200 correlation times 1/Γ_1 for a 5% error: ~10⁷ steps at g = 0.01,
n_max = 20. A Metropolis-corrected sampler has no time-step bias and can be preconditioned so
that every mode decorrelates at the same rate.

Method: HMC on the independent real coordinates (Re, Im of each stored mode except the mirrored
half of the n_y = 0 column and the decoupled zero mode) with potential U = 2E and a diagonal mass
m_n = 4 Γ_n^SCE (eq:disc integ eq on the same lattice, ``validation.engine.lattice.gamma_sce``),
so that in the Gaussian (SCE) approximation every coordinate oscillates with angular frequency 1.
With the Wirtinger convention (force F_n = -dE/dξ_n*), dp/dt = 4 F(q), dq/dt = p/m in
complex notation, and the kinetic energy is sum over stored modes of (w_n/2) |p_n|²/(2 m_n)
(w = full-plane weight 2 / 1). Leapfrog with L steps of size ε (ε jittered by ±20% per trajectory
against resonances, L ε ≈ π/2: a quarter period, which decorrelates a harmonic mode fully), then
accept with probability min(1, exp(-ΔH)). The chain is exact for any ε: only the acceptance rate
depends on it.

Chains: R independent chains seeded by SeedSequence(seed).spawn(R); each chain is one task of
`validation.engine.runner` (``run_chains``), advanced in segments of trajectories, so numbers do
not depend on the number of workers. Statistics: ⟨|ξ_n|²⟩ per chain after burn-in; Γ_stat per
shell/class and its standard error from the spread of the R chain means
(``validation.engine.measure.static_statistics``, as for the Langevin runs).

spec: a dict with g, nmax, dealias, seed, realizations, eps, nleap, burn_in (trajectories),
trajectories (after burn-in) and optionally linear.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .lattice import CompactLattice, gamma_sce
from .measure import static_statistics
from .model import FvKModel
from .noise import gaussian_field, unit_noise
from .runner import run_tasks

#: trajectories per segment of a chain
SEGMENT = 250

_CACHE: dict = {}


def _setup(g: float, nmax: int, dealias: str, linear: bool = False):
    key = (float(g), int(nmax), dealias, bool(linear))
    if key not in _CACHE:
        _CACHE.clear()
        lat = CompactLattice(int(nmax))
        model = FvKModel(float(g), lat, dealias, linear=bool(linear))
        # preconditioner: the SCE rates (nonlinear) or the exact g|n|^4 (linear model)
        gam = g * lat.n4 if linear else gamma_sce(float(g), int(nmax))
        mass = 4.0 * np.where(lat.nonzero, gam, 1.0)
        v0 = np.where(lat.nonzero, 0.5 / np.where(lat.nonzero, gam, 1.0), 0.0)
        _CACHE[key] = (lat, model, mass, v0)
    return _CACHE[key]


def hamiltonian_parts(model: FvKModel, lat: CompactLattice, mass, q, p):
    """(U = 2E(q), K(p)) per chain for arrays (B, 2n+1, n+1)."""
    U = 2.0 * model.energy(q)
    K = np.sum(0.5 * lat.weight * (p.real**2 + p.imag**2) / (2.0 * mass), axis=(-2, -1))
    return U, K


def _force(model, lat, q):
    f = model.drift(q)
    lat.symmetrize(f)
    f[..., 0, 0] = 0.0
    return f


def init_chain(spec: dict, r: int) -> dict:
    """Chain r: an initial field with the SCE variance 1/(2Γ_n^SCE) and its generator state."""
    lat, model, mass, v0 = _setup(spec["g"], spec["nmax"], spec["dealias"], spec.get("linear", False))
    sq = np.random.SeedSequence(spec["seed"]).spawn(spec["realizations"])[r]
    init_seq, mc_seq = sq.spawn(2)
    q = gaussian_field(np.random.default_rng(init_seq), lat, v0)[None]
    q[..., 0, 0] = 0.0
    rng = np.random.default_rng(mc_seq)
    return dict(r=r, step=0, q=q, rng_state=rng.bit_generator.state,
                var_sum=np.zeros(lat.shape), nsamp=0, accepted=0, seconds=0.0)


def run_chain(spec: dict, state: dict, ntraj: int) -> dict:
    """Advance one chain by `ntraj` HMC trajectories (``step`` counts trajectories)."""
    lat, model, mass, v0 = _setup(spec["g"], spec["nmax"], spec["dealias"], spec.get("linear", False))
    rng = np.random.default_rng()
    rng.bit_generator.state = state["rng_state"]
    q = state["q"].copy()
    var_sum = state["var_sum"].copy()
    nsamp, acc, traj = int(state["nsamp"]), int(state["accepted"]), int(state["step"])
    eps0, L, burn = spec["eps"], spec["nleap"], spec["burn_in"]
    sqm = np.sqrt(2.0 * mass)
    t0 = time.perf_counter()
    f = _force(model, lat, q)
    U0 = 2.0 * model.energy(q)
    for _ in range(ntraj):
        p = unit_noise(rng, lat, 1) * sqm  # E|p|^2 = 2m: p_x, p_y ~ N(0, m)
        p[..., 0, 0] = 0.0
        eps = eps0 * (0.8 + 0.4 * rng.random())
        K0 = np.sum(0.5 * lat.weight * (p.real**2 + p.imag**2) / (2.0 * mass), axis=(-2, -1))
        qn, fn = q.copy(), f
        pn = p + (0.5 * eps) * 4.0 * fn
        for k in range(L):
            qn = qn + eps * pn / mass
            lat.symmetrize(qn)
            qn[..., 0, 0] = 0.0
            fn = _force(model, lat, qn)
            pn = pn + (eps if k < L - 1 else 0.5 * eps) * 4.0 * fn
        U1, K1 = hamiltonian_parts(model, lat, mass, qn, pn)
        dH = float((U1 + K1 - U0 - K0)[0])
        if math.isfinite(dH) and rng.random() < math.exp(min(0.0, -dH)):
            q, f, U0 = qn, fn, U1
            if traj >= burn:
                acc += 1
        traj += 1
        if traj > burn:
            var_sum += q[0].real**2 + q[0].imag**2
            nsamp += 1
    return dict(r=state["r"], step=traj, q=q, rng_state=rng.bit_generator.state, var_sum=var_sum,
                nsamp=nsamp, accepted=acc, seconds=state["seconds"] + time.perf_counter() - t0)


def summarize_chains(spec: dict, states: list) -> dict:
    """Per shell/class Γ_stat = 1/(2<|ξ|²>) and standard errors from the spread of chain means."""
    lat = CompactLattice(spec["nmax"])
    var = np.stack([s["var_sum"].ravel() / max(s["nsamp"], 1) for s in states])
    var[:, 0] = 0.0
    out = dict(acceptance=float(sum(s["accepted"] for s in states)
                                / max(1, sum(s["nsamp"] for s in states))),
               wall_seconds=float(sum(s["seconds"] for s in states)),
               shells=lat.shells, classes=lat.classes,
               mode_variance=var.mean(0).reshape(lat.shape))
    for name, mat in (("shell", lat.shell_matrix), ("class", lat.class_matrix)):
        (out[f"{name}_variance"], out[f"{name}_variance_err"], out[f"{name}_gamma_static"],
         out[f"{name}_gamma_static_err"]) = static_statistics(var, mat)
    return out


def run_chains(spec: dict, executor, *, checkpoint=None, on_progress=None, segment=SEGMENT,
               stop_after_segments=None) -> dict | None:
    """All R chains of spec to burn_in + trajectories, summarized (`summarize_chains`); None if
    stopped by stop_after_segments (testing aid, see `run_tasks`)."""
    states = run_tasks(spec, init_chain, run_chain, spec["realizations"],
                       spec["trajectories"] + spec["burn_in"], segment, executor=executor,
                       checkpoint=checkpoint, on_progress=on_progress,
                       stop_after_segments=stop_after_segments)
    return None if states is None else summarize_chains(spec, states)
