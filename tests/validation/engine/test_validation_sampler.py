"""The HMC sampler of exp(-2E) (validation.engine.sampler, validation.sampling, ``sample``).

Exactness: the linear model's 1/(2g|n|⁴); at n_max = 1 an independent importance-sampling
integral of a directly summed energy; leapfrog reversibility and ⟨exp(-ΔH)⟩ = 1; force and energy from one set of transforms (a
trajectory costs L forces); an unadjusted
chain at a large step is biased where the Metropolis-adjusted one is not. Reproducibility:
resume and worker count give bit-identical numbers. Then τ_int on a series with a known answer,
the tuning rule, the target-error mode, the states file and the command line.
"""
import json
import math

import numpy as np
import pytest

from validation import load_states, sample
from validation.cli import main
from validation.engine import sampler as S
from validation.engine.lattice import CompactLattice


def _z(st, exact):
    return (st.gamma_static - exact) / st.gamma_static_err


# ------------------------------------------------------------------------------------------
def _linear_shell_gamma(g, nmax):
    """Γ_stat per shell of the linear model: 1/(2 · shell mean of 1/(2g|n|⁴))."""
    lat = CompactLattice(nmax)
    n4 = np.where(lat.nonzero, lat.n4, 1.0)
    return 1.0 / (2.0 * (lat.shell_matrix @ (0.5 / (g * n4)).ravel()))


def test_linear_model_exact_per_class_and_shell():
    """Linear model: ⟨|ξ_n|²⟩ = 1/(2g|n|⁴) exactly. z per class and per shell from R = 16 chains
    (t with 15 dof, E z² = 15/13); χ²/K must stay below 2.2 and every |z| below 4.5."""
    g = 1.0
    res = sample(g, 3, chains=16, trajectories=200, burn_in=40, seed=5, linear=True)
    for st, exact in ((res.n2class, g * res.n2class.labels.astype(float) ** 2),
                      (res.shell, _linear_shell_gamma(g, 3))):
        z = _z(st, exact)
        print("linear model: chi2/K =", np.mean(z**2), "max |z| =", np.abs(z).max())
        assert np.all(np.abs(z) < 4.5), z
        assert np.mean(z**2) < 2.2
    assert 0.6 < res.acceptance < 0.95


def _direct_energy(g, xi):
    """E of docs/numerics.md, "Gradient flow and equilibrium", summed directly over the full plane
    for n_max = 1; xi: {(nx, ny): array of samples} for all 8 modes n != 0."""
    modes = list(xi)
    e = 0.5 * g * sum((nx * nx + ny * ny) ** 2 * np.abs(xi[(nx, ny)]) ** 2 for nx, ny in modes)
    S_m = {}
    for a in modes:
        for b in modes:
            cross = (a[0] * b[1] - a[1] * b[0]) ** 2
            if cross:
                m = (a[0] + b[0], a[1] + b[1])
                S_m[m] = S_m.get(m, 0) + cross * xi[a] * xi[b]
    for m, s in S_m.items():
        if m != (0, 0):
            e = e + 0.125 * np.abs(s) ** 2 / (m[0] ** 2 + m[1] ** 2) ** 2
    return e


@pytest.mark.slow
def test_tiny_lattice_against_importance_sampling(rng):
    """n_max = 1, g = 0.05 (8 real coordinates): ⟨|ξ_n|²⟩ per class from the chains against an
    independent i.i.d. importance-sampling estimate of ∫ |ξ_n|² exp(-2E) with E summed directly
    (proposal: a Gaussian with 1.5× the mass matrix's variance; delta-method errors)."""
    g = 0.05
    v0 = S._setup(g, 1, "exact")[3]
    N = 400_000
    half = {(1, 0): v0[1, 0], (0, 1): v0[0, 1], (1, 1): v0[1, 1], (-1, 1): v0[2, 1]}  # n and -n mirror
    xi, logq = {}, 0.0
    for n, v in half.items():
        s2 = 1.5 * v
        z = (rng.standard_normal(N) + 1j * rng.standard_normal(N)) * math.sqrt(s2 / 2)
        xi[n], xi[(-n[0], -n[1])] = z, np.conj(z)
        logq = logq - np.abs(z) ** 2 / s2
    logw = -2.0 * _direct_energy(g, xi) - logq
    w = np.exp(logw - logw.max())
    est, err = {}, {}
    for c, group in ((1, [(1, 0), (0, 1)]), (2, [(1, 1), (-1, 1)])):
        f = np.mean([np.abs(xi[n]) ** 2 for n in group], axis=0)
        mu = np.sum(w * f) / np.sum(w)
        est[c] = mu
        err[c] = math.sqrt(np.sum(w**2 * (f - mu) ** 2)) / np.sum(w)
    res = sample(g, 1, chains=16, trajectories=300, burn_in=50, seed=11)
    for i, c in enumerate(res.n2class.labels):
        d = res.n2class.variance[i] - est[c]
        sd = math.hypot(res.n2class.variance_err[i], err[c])
        print(f"|n|²={c}: HMC {res.n2class.variance[i]:.5f} ± {res.n2class.variance_err[i]:.5f}, "
              f"importance sampling {est[c]:.5f} ± {err[c]:.5f}")
        assert abs(d) < 4.0 * sd, (c, d, sd)
    # the nonlinear term matters here: the linear answer 1/(2g|n|⁴) is far away
    assert res.n2class.variance[0] < 0.5 * 1.0 / (2 * g)


def test_leapfrog_is_reversible(rng):
    lat, model, mass, v0 = S._setup(0.5, 4, "exact")
    from validation.engine.noise import gaussian_field

    q = gaussian_field(rng, lat, v0)[None]
    q[..., 0, 0] = 0
    p = gaussian_field(rng, lat, 2 * mass)[None]
    p[..., 0, 0] = 0
    f = S._force(model, lat, q)
    q1, p1, f1, _ = S.leapfrog(model, lat, mass, q, p, f, 0.3, 7)
    q2, p2, _, _ = S.leapfrog(model, lat, mass, q1, -p1, f1, 0.3, 7)
    assert np.max(np.abs(q2 - q)) < 1e-12 * np.max(np.abs(q))
    assert np.max(np.abs(-p2 - p)) < 1e-12 * np.max(np.abs(p))
    assert np.max(np.abs(q1 - q)) > 0.1 * np.max(np.abs(q))  # it moved


def test_mean_exp_minus_dH_is_one(rng):
    """At equilibrium ⟨exp(-ΔH)⟩ = 1 for a volume-preserving reversible integrator; (q, p) from 32
    equilibrated chains × 16 fresh momenta, at a step where ΔH is far from 0."""
    g, nmax, eps, L = 0.5, 2, 0.7, 3
    res = sample(g, nmax, chains=32, trajectories=40, burn_in=60, seed=2)
    lat, model, mass, _ = S._setup(g, nmax, "exact")
    q = np.repeat(res.states, 16, axis=0)
    from validation.engine.noise import unit_noise

    p = unit_noise(rng, lat, q.shape[0]) * np.sqrt(2 * mass)
    p[..., 0, 0] = 0
    U0, K0 = S.hamiltonian_parts(model, lat, mass, q, p)
    q1, p1, _, _ = S.leapfrog(model, lat, mass, q, p, S._force(model, lat, q), eps, L)
    U1, K1 = S.hamiltonian_parts(model, lat, mass, q1, p1)
    x = np.exp(-(U1 + K1 - U0 - K0))
    m, se = x.mean(), x.std(ddof=1) / math.sqrt(x.size)
    print(f"<exp(-dH)> = {m:.4f} ± {se:.4f}, std dH = {np.std(U1 + K1 - U0 - K0):.3f}")
    assert np.std(U1 + K1 - U0 - K0) > 0.4
    assert abs(m - 1.0) < 4.0 * se


def test_unadjusted_chain_is_biased_adjusted_is_not(rng):
    """Linear model, ε = 1.2: leapfrog without the accept step samples a shadow Hamiltonian
    (q variance ×~1/(1 − ε²/4)), while the Metropolis-adjusted chain stays exact."""
    g, nmax, eps, L = 1.0, 2, 1.2, 3
    res = sample(g, nmax, chains=8, trajectories=300, burn_in=20, seed=4, eps=eps, nleap=L, linear=True)
    exact = _linear_shell_gamma(g, nmax)
    rel = res.shell.gamma_static / exact - 1
    print("adjusted: rel. deviation", rel, "z", _z(res.shell, exact))
    assert np.all(np.abs(_z(res.shell, exact)) < 4.5)
    lat, model, mass, v0 = S._setup(g, nmax, "exact", linear=True)
    from validation.engine.noise import gaussian_field, unit_noise

    q = np.stack([gaussian_field(rng, lat, v0) for _ in range(8)])
    acc = np.zeros(lat.shape)
    for t in range(320):
        p = unit_noise(rng, lat, 8) * np.sqrt(2 * mass)
        q, _, _, _ = S.leapfrog(model, lat, mass, q, p, S._force(model, lat, q), eps * (0.8 + 0.4 * rng.random()), L)
        if t >= 20:
            acc += np.mean(np.abs(q) ** 2, axis=0)
    var = lat.shell_matrix @ (acc / 300).ravel()
    rel_un = 1.0 / (2 * var) / exact - 1
    print("unadjusted: rel. deviation", rel_un)
    assert np.all(rel_un < -0.2)


@pytest.mark.parametrize("linear", [False, True])
def test_force_and_energy_from_one_set_of_transforms(rng, linear):
    """drift_and_energy gives drift's and energy's numbers bit for bit, and a trajectory of L
    leapfrog steps costs L Airy sources (one per force; the end point's energy comes free)."""
    from validation.engine.noise import gaussian_field

    lat, model, mass, v0 = S._setup(0.3, 3, "exact", linear=linear)
    q = np.stack([gaussian_field(rng, lat, v0) for _ in range(2)])
    f, e = model.drift_and_energy(q)
    assert np.array_equal(f, model.drift(q)) and np.array_equal(e, model.energy(q))
    if linear:
        return
    calls = []
    source = model._source_half
    model._source_half = lambda *a: calls.append(1) or source(*a)
    try:
        spec = dict(g=0.3, nmax=3, dealias="exact", mass="sce", seed=1, realizations=1, eps=0.3, nleap=5,
                    burn_in=0)
        S.run_chain(spec, S.init_chain(spec, 0), 4)
    finally:
        del model._source_half
    assert len(calls) == 1 + 4 * 5  # the start of the segment, then L per trajectory


def test_resume_and_workers_are_bit_identical(tmp_path):
    kw = dict(chains=3, trajectories=30, burn_in=10, seed=9, segment=10)
    ref = sample(0.5, 3, **kw)
    ck = str(tmp_path / "ck")
    assert sample(0.5, 3, checkpoint=ck, stop_after_segments=2, **kw) is None
    resumed = sample(0.5, 3, checkpoint=ck, **kw)
    two = sample(0.5, 3, workers=2, **kw)
    for other in (resumed, two):
        for a, b in ((ref.shell.gamma_static, other.shell.gamma_static),
                     (ref.n2class.variance, other.n2class.variance), (ref.tau_int, other.tau_int),
                     (ref.states, other.states), (ref.eps_chains, other.eps_chains)):
            assert np.array_equal(a, b)
        assert ref.acceptance == other.acceptance


def test_tau_int_of_an_ar1_series(rng):
    """AR(1) x_t = φ x_{t-1} + e_t has τ_int = (1 + φ)/(1 − φ) (= 9 at φ = 0.8)."""
    phi, R, T = 0.8, 8, 4000
    x = np.zeros((R, T, 1))
    e = rng.standard_normal((R, T))
    for t in range(1, T):
        x[:, t, 0] = phi * x[:, t - 1, 0] + e[:, t]
    tau, err = S.integrated_time(x)
    print(f"tau = {tau[0]:.3f} ± {err[0]:.3f} (exact 9)")
    assert abs(tau[0] - 9.0) < 3.5 * err[0]
    assert err[0] < 1.0
    tau0, _ = S.integrated_time(rng.standard_normal((R, T, 1)))
    assert abs(tau0[0] - 1.0) < 0.15


def test_tuning_freezes_eps_and_reaches_the_target_acceptance():
    a = sample(0.05, 6, chains=2, trajectories=60, burn_in=150, seed=3)
    b = sample(0.05, 6, chains=2, trajectories=120, burn_in=150, seed=3)
    assert np.array_equal(a.eps_chains, b.eps_chains)  # frozen after the burn-in
    assert np.array_equal(a.nleap_chains, [S.nleap_rule(e) for e in a.eps_chains])
    assert 0.6 < b.acceptance < 0.95, b.acceptance


def test_target_error_stops_at_the_target(capsys):
    lines = []
    res = sample(1.0, 3, chains=4, trajectories=2000, burn_in=30, seed=1, target_error=0.03,
                 log=lines.append, segment=20)
    rel = res.shell.gamma_static_err[0] / res.shell.gamma_static[0]
    assert rel <= 0.03 and res.trajectories < 2000
    assert len(lines) == 1 and "estimated" in lines[0]
    # the segments change nothing: a fixed run of the same length gives the same numbers
    fixed = sample(1.0, 3, chains=4, trajectories=res.trajectories, burn_in=30, seed=1, segment=20)
    assert np.array_equal(fixed.shell.gamma_static, res.shell.gamma_static)


@pytest.mark.slow
def test_the_two_masses_sample_the_same_density():
    a = sample(0.2, 3, chains=8, trajectories=150, burn_in=40, seed=6, mass="scsa")
    b = sample(0.2, 3, chains=8, trajectories=150, burn_in=40, seed=6, mass="sce")
    z = (a.shell.gamma_static - b.shell.gamma_static) / np.hypot(a.shell.gamma_static_err, b.shell.gamma_static_err)
    assert np.all(np.abs(z) < 4.5), z
    assert not np.array_equal(a.eps_chains, b.eps_chains)


@pytest.mark.parametrize("kw, word", [(dict(g=-1.0), "g"), (dict(nmax=0), "nmax"), (dict(chains=0), "chains"),
                                      (dict(dealias="aliased"), "exact"), (dict(mass="x"), "mass"),
                                      (dict(eps=0.0), "eps"), (dict(target_error=0.01, chains=1), "chains"),
                                      (dict(target_shell=9), "target_shell"), (dict(burn_in=1), "burn_in")])
def test_bad_arguments(kw, word):
    args = dict(g=0.5, nmax=3) | kw
    with pytest.raises(ValueError, match=word):
        sample(args.pop("g"), args.pop("nmax"), **args)


def test_cli_json_states_file_and_bad_input(tmp_path, capsys):
    st = tmp_path / "states.npz"
    assert main(["sample", "--g", "0.5", "--nmax", "3", "--chains", "2", "--trajectories", "20", "--burn-in", "10",
                 "--seed", "7", "--json", "--no-progress", "--save-states", str(st),
                 "--out", str(tmp_path / "res")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert [r["n"] for r in s["shells"]] == [1, 2, 3]
    assert {"gamma_static", "gamma_static_err", "variance", "variance_err", "tau_int", "tau_int_err"} <= set(s["shells"][0])
    assert {"n2", "gamma_static", "gamma_static_err", "variance", "variance_err"} <= set(s["classes"][0])
    assert {"acceptance", "eps", "nleap"} <= set(s)
    d = load_states(str(st))
    assert d["states"].shape == (2, 7, 4) and d["states"].dtype == np.complex128
    assert (d["g"], d["nmax"], d["dealias"], d["seed"]) == (0.5, 3, "exact", 7)
    assert CompactLattice(3).hermitian_defect(d["states"]) == 0.0
    with np.load(tmp_path / "res.npz") as z:
        assert np.array_equal(z["shell_gamma_static"], s_arr := np.array([r["gamma_static"] for r in s["shells"]]))
        assert s_arr.shape == (3,)
    assert main(["sample", "--g", "0.5", "--nmax", "3", "--target-error", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "target-error" in err[0]
