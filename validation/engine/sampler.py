"""Exact equilibrium statics by Hybrid Monte Carlo (``validation.sampling`` and the report's statics).

Why: with exact dealiasing the statics of eq:langevin equ nondim are an equilibrium property -- the
stationary density is proportional to exp(-2E) (docs/numerics.md, "Gradient flow and equilibrium";
``FvKModel.energy``). The Langevin simulator must resolve the fastest mode (dt ~ 0.05/Γ_max) while
⟨|ξ_1|²⟩ needs ~200 correlation times 1/Γ_1 for a 5% error. A Metropolis-corrected sampler has no
time-step bias and can be preconditioned so that every mode decorrelates at the same rate. With
``dealias="aliased"`` the Langevin force is not the gradient of the aliased energy, so
this sampler (which needs U and its gradient) is defined for ``dealias="exact"`` only.

Method: HMC on the independent real coordinates (Re, Im of each stored mode except the mirrored
half of the n_y = 0 column and the decoupled zero mode) with potential U = 2E and a diagonal mass
m_n = 4 Γ_n, Γ_n the discrete SCE rates (eq:disc integ eq on the same lattice,
``validation.engine.lattice.gamma_sce``; spec ``mass="sce"``, the spec's default), the screened
theory's lattice rates (``mass="scsa"``, ``sce.screened.solve_screened_lattice``; the default of
``validation.sample``) or g|n|⁴ (the linear model), so that in the Gaussian approximation every coordinate oscillates with angular frequency 1.
With the Wirtinger convention (force F_n = -dE/dξ_n*), dp/dt = 4 F(q), dq/dt = p/m in complex
notation, and the kinetic energy is the sum over stored modes of (w_n/2) |p_n|²/(2 m_n) (w the
full-plane weight, docs/numerics.md, "rfft layout weights"). Leapfrog with L steps of size ε (ε
jittered uniformly by ±20% per trajectory against resonances), then accept with probability
min(1, exp(-ΔH)). The chain is exact for any ε: only the acceptance rate depends on it.

Tuning (spec ``tune=True``): during the burn-in, after trajectory t (t = 0, 1, ...) with acceptance
probability a_t, log ε ← log ε + (a_t − TARGET_ACCEPTANCE)/(t + 1)^0.6 (a Robbins–Monro
multiplicative rule toward acceptance 0.8) and L = ceil((π/2)/ε) (L ε ≈ π/2, a quarter period of
the preconditioned Gaussian, which decorrelates a harmonic mode fully; or the spec's ``nleap``
if given). At the end of the burn-in ε is frozen at the geometric mean of the ε used over its
second half, and L with it, so the measured chain is a fixed, exact Markov chain.

Chains: R independent chains seeded by SeedSequence(seed).spawn(R); each chain is one task of
`validation.engine.runner` (driven by ``validation.drivers.HMC``), advanced in segments of trajectories, so numbers do
not depend on the number of workers. A chain records, per measured trajectory, ⟨|ξ_n|²⟩ sums,
the shell means of |ξ_n|² (the series for the autocorrelation time, ``integrated_time``, and the
ESS, MCSE and split-R̂ of `validation.engine.diagnostics`) and the class means as batch means
(`ClassBatches`: memory bounded however long the chain), averaged on the host by index
(`validation.engine.lattice.Averaging`).

Cost: a trajectory is L force evaluations; the last one also returns the energy at the end
point from the same transforms (``FvKModel.drift_and_energy``), so the accept step costs no
further transform, and the force and energy of the current state are carried to the next
trajectory.

Backends (`validation.engine.backend`, spec ``backend``, default numpy): within a segment the
chain's state, the leapfrog, the kinetic energy, the accept step's ΔH and the measured sums live
on the backend's device (everything takes its namespace from its inputs); the momenta and the
accept uniform are drawn on the host from the chain's generator (numpy: PCG64; other backends:
the counter-based Philox from the same SeedSequence child, `validation.engine.noise`), and a
segment's result is numpy on the host (checkpoints too).

spec: a mapping (``validation.spec.SampleSpec``, or a dict) with g, nmax, dealias, seed, realizations,
eps, nleap, burn_in (trajectories), optionally trajectories, linear, mass ("sce" | "scsa"), tune and backend.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .backend import HostConstants, device_of, namespace, resolve, to_host
from .lattice import CompactLattice, gamma_sce
from .measure import static_statistics
from .model import FvKModel
from .noise import gaussian_field, generator_from_state, generator_state, noise_generator, unit_noise


#: trajectories per segment of a chain
SEGMENT = 250
#: the acceptance rate the burn-in tunes ε toward
TARGET_ACCEPTANCE = 0.8
#: the trajectory length L ε of the tuning rule: a quarter period of the preconditioned Gaussian
TRAJECTORY_LENGTH = 0.5 * math.pi
#: the first ε of a tuned chain
EPS_START = 0.3
MASSES = ("sce", "scsa")

_CACHE: dict = {}
_CONSTS: dict = {}  # per _CACHE key: the chain's constant arrays, copied once to each device
_WEIGHTS: dict = {}  # per lattice: its full-plane weights, copied once to each device


def _rates(g: float, nmax: int, linear: bool, mass: str) -> np.ndarray:
    """The Γ_n of the mass matrix, compact layout (0 at n = 0)."""
    lat = CompactLattice(nmax)
    if linear:
        return g * lat.n4
    if mass == "sce":
        return gamma_sce(g, nmax)
    if mass == "scsa":
        from sce.screened import solve_screened_lattice  # noqa: PLC0415 -- only for this mass
        return lat.from_full_plane(solve_screened_lattice(g, nmax).values)
    raise ValueError(f"mass must be one of {MASSES}, got {mass!r}")


def _setup(g: float, nmax: int, dealias: str, linear: bool = False, mass: str = "sce"):
    """(lattice, model, mass m_n, initial variance 1/(2Γ_n)) on the host, cached."""
    return _CACHE[_cached_key(g, nmax, dealias, linear, mass)]


def _cached_key(g, nmax, dealias, linear, mass) -> tuple:
    """The cache key of a setup, built (and the constants of its chains) if missing."""
    key = (float(g), int(nmax), dealias, bool(linear), mass)
    if key not in _CACHE:
        _CACHE.clear()
        _CONSTS.clear()
        lat = CompactLattice(int(nmax))
        model = FvKModel(float(g), lat, dealias, linear=bool(linear))
        gam = _rates(float(g), int(nmax), bool(linear), mass)
        mass_n = 4.0 * np.where(lat.nonzero, gam, 1.0)
        v0 = np.where(lat.nonzero, 0.5 / np.where(lat.nonzero, gam, 1.0), 0.0)
        _CACHE[key] = (lat, model, mass_n, v0)
        _CONSTS[key] = HostConstants(mass=mass_n, sqm=np.sqrt(2.0 * mass_n))
    return key


def _spec_args(spec: dict) -> tuple:
    return (spec["g"], spec["nmax"], spec["dealias"], spec.get("linear", False), spec.get("mass", "sce"))


def _spec_setup(spec: dict):
    return _setup(*_spec_args(spec))


def _chain_consts(spec: dict, backend) -> dict:
    """mass m_n and sqrt(2 m_n) of spec's chains as arrays of `backend`."""
    return _CONSTS[_cached_key(*_spec_args(spec))](backend.xp, backend.device)


def spec_backend(spec: dict):
    """The `Backend` of spec's chains (numpy unless spec["backend"] names another)."""
    return resolve(spec.get("backend", "numpy"))


def kinetic(lat: CompactLattice, mass, p):
    """K(p) = Σ_stored (w/2) |p|²/(2m) per chain (mass in p's namespace)."""
    xp = namespace(p)
    if lat not in _WEIGHTS:
        _WEIGHTS[lat] = HostConstants(weight=lat.weight)
    w = _WEIGHTS[lat](xp, device_of(p))["weight"]
    return xp.sum(0.5 * w * (xp.real(p) ** 2 + xp.imag(p) ** 2) / (2.0 * mass), axis=(-2, -1))


def hamiltonian_parts(model: FvKModel, lat: CompactLattice, mass, q, p):
    """(U = 2E(q), K(p)) per chain for arrays (B, 2n+1, n+1)."""
    return 2.0 * model.energy(q), kinetic(lat, mass, p)


def _real_field(x):
    """Impose x_{-n} = conj(x_n) on the n_y = 0 column (rows n_x < 0 follow n_x > 0) and zero the
    decoupled mode n = 0, in place, in x's namespace; returns x."""
    xp, n = namespace(x), (x.shape[-2] - 1) // 2
    x[..., n + 1:, 0] = xp.conj(xp.flip(x[..., 1:n + 1, 0], axis=-1))
    x[..., 0, 0] = 0.0
    return x


def _force(model, lat, q):
    """F(q) on the independent coordinates (the real-field projection of the drift)."""
    return _real_field(model.drift(q))


def _force_energy(model, q):
    """(F(q), U(q) = 2E(q)) from one set of transforms."""
    f, e = model.drift_and_energy(q)
    return _real_field(f), 2.0 * e


def leapfrog(model, lat, mass, q, p, f, eps: float, nleap: int):
    """`nleap` leapfrog steps of size eps from (q, p) with force f = F(q): (q', p', F(q'), U(q')),
    U = 2E; the last force and U come from the same transforms.

    dp/dt = 4F (U = 2E, F = -∂E/∂ξ*), dq/dt = p/m; the map is volume-preserving and reversible:
    (q', -p') maps back to (q, -p)."""
    qn, fn = q, f
    pn = p + (0.5 * eps) * 4.0 * fn
    for k in range(nleap):
        qn = _real_field(qn + eps * pn / mass)
        if k < nleap - 1:
            fn = _force(model, lat, qn)
            pn = pn + eps * 4.0 * fn
        else:
            fn, un = _force_energy(model, qn)
            pn = pn + (0.5 * eps) * 4.0 * fn
    return qn, pn, fn, un


def nleap_rule(eps: float) -> int:
    """L = ceil((π/2)/ε): trajectory length L ε ≈ π/2."""
    return max(1, math.ceil(TRAJECTORY_LENGTH / eps - 1e-12))


def init_chain(spec: dict, r: int) -> dict:
    """Chain r: an initial field with the mass matrix's variance 1/(2Γ_n) (drawn on the host with
    PCG64 on every backend) and the state of its generator (`noise_generator` of the backend)."""
    lat, model, mass, v0 = _spec_setup(spec)
    sq = np.random.SeedSequence(spec["seed"]).spawn(spec["realizations"])[r]
    init_seq, mc_seq = sq.spawn(2)
    q = gaussian_field(np.random.default_rng(init_seq), lat, v0)[None]
    q[..., 0, 0] = 0.0
    rng = noise_generator(mc_seq, spec.get("backend", "numpy"))
    state = dict(r=r, step=0, q=q, rng_state=generator_state(rng),
                 var_sum=np.zeros(lat.shape), nsamp=0, accepted=0, seconds=0.0)
    if spec.get("tune", False):
        eps = float(spec["eps"] or EPS_START)
        ncls = lat.classes.size
        state.update(eps=eps, nleap=int(spec["nleap"] or nleap_rule(eps)), log_eps_sum=0.0, log_eps_n=0,
                     series=np.zeros((0, lat.nmax)), class_batches=np.zeros((0, ncls)), class_batch=1,
                     class_part=np.zeros(ncls), class_part_n=0, class_sq=np.zeros(ncls))
    return state


def run_chain(spec: dict, state: dict, ntraj: int) -> dict:
    """Advance one chain by `ntraj` HMC trajectories (``step`` counts trajectories)."""
    lat, model, _, v0 = _spec_setup(spec)
    backend = spec_backend(spec)
    xp, c = backend.xp, _chain_consts(spec, backend)
    mass, sqm = c["mass"], c["sqm"]
    tune = spec.get("tune", False)
    rng = generator_from_state(state["rng_state"])
    q = backend.asarray(state["q"].copy())
    var_sum = backend.asarray(state["var_sum"].copy())
    nsamp, acc, traj = int(state["nsamp"]), int(state["accepted"]), int(state["step"])
    burn = spec["burn_in"]
    if tune:
        eps0, L = float(state["eps"]), int(state["nleap"])
        log_sum, log_n = float(state["log_eps_sum"]), int(state["log_eps_n"])
        series = []
        batches = ClassBatches(state)
    else:
        eps0, L = spec["eps"], spec["nleap"]
    t0 = time.perf_counter()
    f, U0 = _force_energy(model, q)
    for _ in range(ntraj):
        p = backend.asarray(unit_noise(rng, lat, 1)) * sqm  # E|p|^2 = 2m: p_x, p_y ~ N(0, m)
        p[..., 0, 0] = 0.0
        eps = eps0 * (0.8 + 0.4 * rng.random())
        K0 = kinetic(lat, mass, p)
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged trajectory: dH not finite, rejected
            qn, pn, fn, U1 = leapfrog(model, lat, mass, q, p, f, eps, L)
            K1 = kinetic(lat, mass, pn)
            dH = float((U1 + K1 - U0 - K0)[0])
        accept_prob = math.exp(min(0.0, -dH)) if math.isfinite(dH) else 0.0
        if math.isfinite(dH) and rng.random() < accept_prob:
            q, f, U0 = qn, fn, U1
            if traj >= burn:
                acc += 1
        if tune and traj < burn and spec["eps"] is None:  # the tuning rule (module docstring)
            eps0 = math.exp(math.log(eps0) + (accept_prob - TARGET_ACCEPTANCE) / (traj + 1) ** 0.6)
            if traj >= burn // 2:
                log_sum += math.log(eps0)
                log_n += 1
            if traj == burn - 1:
                eps0 = math.exp(log_sum / log_n)
            L = int(spec["nleap"] or nleap_rule(eps0))
        traj += 1
        if traj > burn:
            a2 = xp.real(q[0, ...]) ** 2 + xp.imag(q[0, ...]) ** 2
            var_sum += a2
            nsamp += 1
            if tune:  # the shell and class means of this trajectory, on the host (memory ∝ modes)
                a2h = to_host(a2).ravel()
                series.append(lat.shell_matrix @ a2h)
                batches.add(lat.class_matrix @ a2h)
    backend.synchronize()
    out = dict(r=state["r"], step=traj, q=to_host(q), rng_state=generator_state(rng), var_sum=to_host(var_sum),
               nsamp=nsamp, accepted=acc, seconds=state["seconds"] + time.perf_counter() - t0)
    if tune:
        out.update(eps=eps0, nleap=L, log_eps_sum=log_sum, log_eps_n=log_n,
                   series=np.concatenate([state["series"]] + ([np.stack(series)] if series else [])),
                   **batches.state())
    return out


#: a chain keeps between CLASS_BATCHES and 2 CLASS_BATCHES batch means of its class series
CLASS_BATCHES = 32


class ClassBatches:
    """A chain's per-trajectory class means of |ξ_n|² kept as batch means (memory: at most
    2 CLASS_BATCHES rows of the classes, however long the chain) and the sum of their squares.

    Batches hold `class_batch` consecutive trajectories; when 2 CLASS_BATCHES are full,
    neighbours are merged and the batch size doubles. This depends on the trajectory count
    only, so a chain cut into segments anywhere keeps the same batches. The mean of batch means
    is the chain's mean, and the Monte Carlo error of it from the batch series
    (`validation.engine.diagnostics`) is the batch-means estimate: valid while a batch is longer
    than the autocorrelation (with ``class_batch = 1``, the series itself)."""

    def __init__(self, state: dict):
        self.rows = list(state["class_batches"])
        self.size, self.part, self.n = int(state["class_batch"]), state["class_part"].copy(), int(state["class_part_n"])
        self.sq = state["class_sq"].copy()

    def add(self, x: np.ndarray):
        self.sq += x * x
        self.part += x
        self.n += 1
        if self.n == self.size:
            self.rows.append(self.part / self.size)
            self.part, self.n = np.zeros_like(self.part), 0
            if len(self.rows) == 2 * CLASS_BATCHES:
                self.rows = [0.5 * (a + b) for a, b in zip(self.rows[0::2], self.rows[1::2])]
                self.size *= 2

    def state(self) -> dict:
        ncls = self.part.size
        return dict(class_batches=np.array(self.rows).reshape(-1, ncls), class_batch=self.size,
                    class_part=self.part, class_part_n=self.n, class_sq=self.sq)


def chain_variances(states: list) -> np.ndarray:
    """Per chain the measured ⟨|ξ_n|²⟩, shape (R, nmodes) (0 at n = 0)."""
    var = np.stack([s["var_sum"].ravel() / max(s["nsamp"], 1) for s in states])
    var[:, 0] = 0.0
    return var


def summarize_chains(spec: dict, states: list) -> dict:
    """Per shell/class Γ_stat = 1/(2<|ξ|²>) and standard errors from the spread of chain means."""
    lat = CompactLattice(spec["nmax"])
    var = chain_variances(states)
    out = dict(acceptance=float(sum(s["accepted"] for s in states)
                                / max(1, sum(s["nsamp"] for s in states))),
               wall_seconds=float(sum(s["seconds"] for s in states)),
               shells=lat.shells, classes=lat.classes,
               mode_variance=var.mean(0).reshape(lat.shape))
    for name, mat in (("shell", lat.shell_matrix), ("class", lat.class_matrix)):
        (out[f"{name}_variance"], out[f"{name}_variance_err"], out[f"{name}_gamma_static"],
         out[f"{name}_gamma_static_err"]) = static_statistics(var, mat)
    return out


def integrated_time(series: np.ndarray, c: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """Integrated autocorrelation time of each column of series (R, T, K), in trajectories.

    Estimator: the normalised autocorrelation ρ(t) of each chain about its own mean (FFT),
    averaged over the R chains; τ(W) = 1 + 2 Σ_{t=1}^{W} ρ(t) (so var(mean) = τ σ²/T; τ = 1 for
    independent samples) with Sokal's automatic window, the smallest W >= c τ(W) (c = 5); error by
    the Madras–Sokal formula σ_τ = τ √(2(2W + 1)/(R T)). Returns (τ, σ_τ), shape (K,); NaN where
    the series is too short (T < 2) or constant.
    """
    R, T, K = series.shape
    if T < 2:
        return np.full(K, np.nan), np.full(K, np.nan)
    x = series - series.mean(axis=1, keepdims=True)
    nfft = 1 << (2 * T - 1).bit_length()
    fx = np.fft.rfft(x, n=nfft, axis=1)
    acf = np.fft.irfft(fx * np.conj(fx), n=nfft, axis=1)[:, :T].mean(axis=0)  # (T, K)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = acf / acf[0]
    tau_w = 1.0 + 2.0 * np.cumsum(rho[1:], axis=0)  # τ(W) for W = 1..T-1
    W = np.arange(1, T)[:, None]
    ok = W >= c * tau_w
    has = ok.any(axis=0)
    w = np.where(has, ok.argmax(axis=0), T - 2)  # no window found: the whole series (flagged by size)
    tau = tau_w[w, np.arange(K)]
    tau = np.where(np.isfinite(acf[0]) & (acf[0] > 0), tau, np.nan)
    return tau, tau * np.sqrt(2.0 * (2.0 * (w + 1) + 1.0) / (R * T))
