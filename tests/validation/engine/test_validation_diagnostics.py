"""Markov-chain diagnostics (validation.engine.diagnostics) and the sampler's error bars built on
them: ESS and MCSE against AR(1) chains of known integrated time, split-R̂ on mixed and unmixed
chains, the class batch means, and χ² of the linear model's exact variances with the new errors."""
import json

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import chi2

from validation import sample
from validation.cli import main
from validation.engine import diagnostics as D
from validation.engine import sampler as S


def _ar1(rng, phi, R, T, K):
    """R chains x T draws x K independent columns of x_t = φ x_{t-1} + √(1-φ²) ε_t, stationary
    (unit variance) from the first draw: integrated time τ = (1+φ)/(1-φ)."""
    burn = int(50 / (1 - phi))
    e = rng.standard_normal((R, T + burn, K))
    x = lfilter([np.sqrt(1 - phi**2)], [1.0, -phi], e, axis=1)
    return x[:, burn:]


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.8])
def test_ess_and_mcse_of_ar1_chains(rng, phi):
    """Mean over K = 300 columns of ESS / (N/τ) within 10% of 1 (the estimator's bias is a few %,
    its spread over the mean of 300 columns ~1%), MCSE / (σ √(τ/N)) within 5%; and the MCSE is
    the actual spread of the column means: their variance / mean MCSE² within 1 ± 4√(2/K)."""
    R, T, K = 4, 2000, 300
    x = _ar1(rng, phi, R, T, K)
    d = D.diagnose(x)
    tau, N = (1 + phi) / (1 - phi), R * T
    assert abs(np.mean(d.ess) / (N / tau) - 1) < 0.10, np.mean(d.ess) / (N / tau)
    assert abs(np.mean(d.mcse) / np.sqrt(tau / N) - 1) < 0.05
    ratio = np.mean(d.mean**2) / np.mean(d.mcse**2)  # the true mean is 0
    assert abs(ratio - 1) < 4 * np.sqrt(2 / K), ratio
    np.testing.assert_allclose(d.mean, x.mean(axis=(0, 1)), rtol=1e-12)


def test_rhat_of_mixed_and_unmixed_chains(rng):
    """Chains of one distribution: every split-R̂ < 1.01 (R̂ - 1 ~ 1/T here); one chain shifted by
    one standard deviation: every R̂ > 1.01 (R̂² - 1 ≈ between/within variance ~ 0.19)."""
    x = _ar1(rng, 0.5, 4, 2000, 50)
    assert np.all(D.diagnose(x).rhat < D.RHAT_THRESHOLD)
    x[0] += 1.0
    assert np.all(D.diagnose(x).rhat > D.RHAT_THRESHOLD)


def test_too_short_or_constant_series_are_nan(rng):
    d = D.diagnose(rng.standard_normal((3, D.MIN_DRAWS - 1, 2)))
    assert np.isnan(d.ess).all() and np.isnan(d.mcse).all() and np.isnan(d.rhat).all()
    d = D.diagnose(np.ones((3, 20, 2)))
    assert np.isnan(d.mcse).all()


def test_gamma_static_delta_method(rng):
    """σ_Γ of Γ = 1/(2v) by the delta method against the spread of 1/(2v) over draws of v with a
    small relative error (first order exact to O(σ_v/v)^2)."""
    v0, s = 3.0, 0.003
    g, ge = D.gamma_static(v0, s)
    draws = 1.0 / (2.0 * (v0 + s * rng.standard_normal(200_000)))
    assert g == 1 / 6
    assert abs(ge / draws.std() - 1) < 0.01


def test_class_batches_are_batch_means_of_the_series(rng):
    """ClassBatches fed one trajectory at a time, cut into segments anywhere, hold the batch means
    of the full series: batch size doubling when 2 CLASS_BATCHES are full (T = 200 with 32: 50
    batches of 4), and the sum of squares of every draw."""
    nb = S.CLASS_BATCHES
    T, K = 200, 5
    x = rng.random((T, K))
    state = dict(class_batches=np.zeros((0, K)), class_batch=1, class_part=np.zeros(K), class_part_n=0,
                 class_sq=np.zeros(K))
    for seg in np.split(np.arange(T), [7, 64, 65, 131]):
        b = S.ClassBatches(state)
        for t in seg:
            b.add(x[t])
        state = b.state()
    size = 1
    while T // size >= 2 * nb:
        size *= 2
    assert state["class_batch"] == size == 4
    full = (T // size) * size
    np.testing.assert_allclose(state["class_batches"], x[:full].reshape(-1, size, K).mean(1), rtol=1e-13)
    np.testing.assert_allclose(state["class_sq"], (x**2).sum(0), rtol=1e-13)
    assert state["class_part_n"] == T - full


@pytest.mark.slow
def test_linear_model_errors_are_honest():
    """Linear model, exact ⟨|ξ_n|²⟩ = 1/(2g|n|⁴), 16 chains (default), n_max = 8, three seeds:
    z = (Γ_stat - exact)/σ per shell (independent modes, so independent z) and per class. With
    honest errors Σz² ~ χ² with K dof: it must lie between the 0.1% and 99.9% quantiles, which
    excludes errors off by a factor 1.6 either way (shells: 24 dof; classes: 123 dof)."""
    g, nmax = 1.0, 8
    zs, zc = [], []
    for seed in (1, 2, 3):
        res = sample(g, nmax, trajectories=300, burn_in=40, seed=seed, linear=True)
        assert res.chains == 16 and not res.flagged, res.rhat_max
        lat = S.CompactLattice(nmax)
        n4 = np.where(lat.nonzero, lat.n4, 1.0)
        exact_shell = 1.0 / (2.0 * (lat.shell_matrix @ (0.5 / (g * n4)).ravel()))
        zs.append((res.shell.gamma_static - exact_shell) / res.shell.gamma_static_err)
        zc.append((res.n2class.gamma_static - g * res.n2class.labels.astype(float) ** 2)
                  / res.n2class.gamma_static_err)
    for name, z in (("shells", np.concatenate(zs)), ("classes", np.concatenate(zc))):
        q = np.sum(z**2)
        print(f"linear model, {name}: chi2 = {q:.1f} over {z.size} (chi2/dof = {q / z.size:.2f})")
        assert chi2.ppf(0.001, z.size) < q < chi2.ppf(0.999, z.size), (name, q, z.size)


def test_cli_flags_unassessed_errors(capsys):
    """Fewer than MIN_DRAWS trajectories: R̂ unknown, one warning line on stderr, JSON flagged."""
    argv = ["sample", "--g", "0.5", "--nmax", "2", "--chains", "2", "--burn-in", "4", "--no-progress", "--json"]
    assert main(argv + ["--trajectories", "3"]) == 0
    cap = capsys.readouterr()
    s = json.loads(cap.out)
    assert s["flagged"] is True and s["rhat_max"] is None
    assert cap.err.count("\n") == 1 and "split-R̂ unknown" in cap.err
    assert main(argv + ["--trajectories", "200"]) == 0
    cap = capsys.readouterr()
    s = json.loads(cap.out)
    assert s["flagged"] is False and s["rhat_max"] < D.RHAT_THRESHOLD and cap.err == ""
    assert all(r["ess"] > 0 and r["rhat"] < 1.1 for r in s["shells"])
