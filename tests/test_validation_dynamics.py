"""Dynamics at the largest scales: runs started from equilibrium states (no transient), their
argument checks, and runs to a requested precision."""
import json
import subprocess
import sys

import numpy as np
import pytest

from validation import simulate
from validation.engine import sampler
from validation.engine.lattice import CompactLattice
from validation.engine.noise import gaussian_field

G, NMAX = 0.5, 3


@pytest.fixture(scope="module")
def hmc():
    """16 independent HMC chains (exact equilibrium): their final states and their statics."""
    spec = dict(g=G, nmax=NMAX, dealias="exact", seed=7, realizations=16, eps=0.25, nleap=6,
                burn_in=50, trajectories=250)
    states = [sampler.run_chain(spec, sampler.init_chain(spec, r), 300) for r in range(16)]
    stats = sampler.summarize_chains(spec, states)
    d = dict(states=np.stack([s["q"][0] for s in states]), g=G, nmax=NMAX, dealias="exact", seed=7)
    return d, stats


def _z(res, stats):
    return (res.n2class.gamma_static - stats["class_gamma_static"]) / np.hypot(
        res.n2class.gamma_static_err, stats["class_gamma_static_err"])


def test_equilibrium_start_has_no_transient(hmc, tmp_path):
    """Over a window far shorter than the slowest relaxation time 1/Γ_1, a run started from the
    sampler's states has the sampler's statics in every |n|^2 class; the same run from states
    twice too large does not (so the comparison can fail)."""
    d, stats = hmc
    path = tmp_path / "states.npz"
    np.savez(path, **d)
    res = simulate(G, NMAX, time=0.1, initial=str(path), seed=1)
    assert res.realizations == 16 and res.burn_in_steps == 0
    assert 0.1 * res.n2class.gamma_static[0] < 0.2
    assert np.all(np.abs(_z(res, stats)) < 4), _z(res, stats)
    off = simulate(G, NMAX, time=0.1, initial=dict(d, states=2 * d["states"]), seed=1)
    assert np.abs(_z(off, stats))[:2].min() > 4, _z(off, stats)


def test_linear_stationary_start_is_exact():
    """The linear model from its exact stationary state: <|xi_n|^2> = 1/(2 g|n|^4) at once."""
    lat = CompactLattice(NMAX)
    v = np.where(lat.nonzero, 0.5 / np.where(lat.nonzero, G * lat.n4, 1.0), 0.0)
    rng = np.random.default_rng(3)
    states = np.stack([gaussian_field(rng, lat, v) for _ in range(16)])
    res = simulate(G, NMAX, time=0.02, linear=True, seed=2,
                   initial=dict(states=states, g=G, nmax=NMAX, dealias="exact", seed=3))
    want = G * res.n2class.labels.astype(float) ** 2
    z = (res.n2class.gamma_static - want) / res.n2class.gamma_static_err
    assert np.all(np.abs(z) < 4), z


def _linear_states(R=4, g=G, nmax=NMAX, dealias="exact", seed=0):
    lat = CompactLattice(nmax)
    v = np.where(lat.nonzero, 0.5 / np.where(lat.nonzero, lat.n4, 1.0), 0.0)
    rng = np.random.default_rng(0)
    return dict(states=np.stack([gaussian_field(rng, lat, v) for _ in range(R)]), g=g, nmax=nmax,
                dealias=dealias, seed=seed)


@pytest.mark.parametrize("change, match", [
    (dict(g=0.4), "g = 0.4"), (dict(dealias="aliased"), "dealias"),
    (dict(nmax=4), "nmax = 4"), (dict(seed=None), None)])
def test_initial_must_match_the_run(change, match):
    d = _linear_states()
    if "seed" in change:
        del d["seed"]
        match = "lack seed"
    else:
        d.update(change)
    with pytest.raises(ValueError, match=match):
        simulate(G, NMAX, time=0.01, initial=d)


def test_initial_shape_count_and_symmetry_are_checked(tmp_path):
    d = _linear_states(R=4)
    with pytest.raises(ValueError, match="one per realization"):
        simulate(G, NMAX, time=0.01, initial=d, realizations=3)
    with pytest.raises(ValueError, match="shape"):
        simulate(G, NMAX, time=0.01, initial=dict(d, states=d["states"][:, :, :2]))
    bad = d["states"].copy()
    bad[:, 1, 0] += 1.0j  # the n_y = 0 column no longer Hermitian
    with pytest.raises(ValueError, match="Hermitian"):
        simulate(G, NMAX, time=0.01, initial=dict(d, states=bad))
    with pytest.raises(ValueError, match="complex128"):
        simulate(G, NMAX, time=0.01, initial=dict(d, states=d["states"].real))
    with pytest.raises(ValueError, match="not a states file"):
        simulate(G, NMAX, time=0.01, initial=str(tmp_path / "missing.npz"))
    with pytest.raises(ValueError, match="g must be"):  # the run's own arguments come first
        simulate(-1.0, NMAX, time=0.01, initial=d)


def test_checkpoint_remembers_the_initial_states(tmp_path):
    d = _linear_states(R=2)
    ck = str(tmp_path / "ck")
    args = dict(steps=256, seed=5, burn_in=0.0, _segment=64)
    assert simulate(G, NMAX, realizations=2, checkpoint=ck, _stop_after_segments=1, **args) is None
    with pytest.raises(ValueError, match="different initial states"):
        simulate(G, NMAX, initial=d, checkpoint=ck, **args)
    ck2 = str(tmp_path / "ck2")
    ref = simulate(G, NMAX, initial=d, **args)
    assert simulate(G, NMAX, initial=d, checkpoint=ck2, _stop_after_segments=2, **args) is None
    res = simulate(G, NMAX, initial=d, checkpoint=ck2, **args)
    assert np.array_equal(ref.n2class.C, res.n2class.C) and np.array_equal(ref.mode.variance, res.mode.variance)


def test_cli_initial(tmp_path):
    path = tmp_path / "s.npz"
    np.savez(path, **_linear_states(R=2))
    cmd = [sys.executable, "-m", "validation", "simulate", "--g", str(G), "--nmax", str(NMAX), "--steps", "64",
           "--no-progress", "--initial", str(path)]
    p = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["realizations"] == 2 and s["burn_in_steps"] == 0
    for bad in (["--realizations", "3"], ["--dealias", "aliased"]):
        q = subprocess.run(cmd + bad, capture_output=True, text=True, timeout=120)
        assert q.returncode == 2 and q.stderr.count("\n") == 1 and "Traceback" not in q.stderr, q.stderr
    q = subprocess.run(cmd[:-1] + [str(tmp_path / "nope.npz")], capture_output=True, text=True, timeout=120)
    assert q.returncode == 2 and q.stderr.count("\n") == 1 and "not a states file" in q.stderr, q.stderr
