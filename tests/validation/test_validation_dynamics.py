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


@pytest.mark.slow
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
    args = dict(steps=256, seed=5, burn_in=0.0, segment=64)
    assert simulate(G, NMAX, realizations=2, checkpoint=ck, stop_after_segments=1, **args) is None
    with pytest.raises(ValueError, match="different initial states"):
        simulate(G, NMAX, initial=d, checkpoint=ck, **args)
    ck2 = str(tmp_path / "ck2")
    ref = simulate(G, NMAX, initial=d, **args)
    assert simulate(G, NMAX, initial=d, checkpoint=ck2, stop_after_segments=2, **args) is None
    res = simulate(G, NMAX, initial=d, checkpoint=ck2, **args)
    assert np.array_equal(ref.n2class.C, res.n2class.C) and np.array_equal(ref.mode.variance, res.mode.variance)


@pytest.mark.slow
def test_cli_initial(tmp_path):
    path = tmp_path / "s.npz"
    np.savez(path, **_linear_states(R=2))
    cmd = [sys.executable, "-m", "validation", "simulate", "--g", str(G), "--nmax", str(NMAX), "--steps", "64",
           "--no-progress", "--initial", str(path)]
    p = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["realizations"] == 2 and s["burn_in_steps"] == 0
    q = subprocess.run(cmd + ["--realizations", "3"], capture_output=True, text=True, timeout=120)
    assert q.returncode == 2 and q.stderr.count("\n") == 1 and "one per realization" in q.stderr, q.stderr
    q = subprocess.run(cmd[:-1] + [str(tmp_path / "nope.npz")], capture_output=True, text=True, timeout=120)
    assert q.returncode == 2 and q.stderr.count("\n") == 1 and "not a states file" in q.stderr, q.stderr


TARGET = dict(g=G, nmax=NMAX, time=1.0, realizations=32, seed=1)


@pytest.mark.slow
def test_target_error_is_reached_at_the_estimated_cost():
    """Batches of new realizations until the relative s.e. of Γ_dyn and Γ_stat of |n|^2 = 1 is
    <= 0.08; the pilot's estimate of the realizations and of the wall time is within a factor 2
    of what the run took."""
    lines = []
    res = simulate(**TARGET, target_error=0.08, log=lines.append)
    t = res.extra["target"]
    c = res.n2class
    assert res.converged and t["batches"] > 1 and res.realizations > 32
    assert c.gamma_dynamic_err[0] <= 0.08 * c.gamma_dynamic[0] and c.gamma_static_err[0] <= 0.08 * c.gamma_static[0]
    est = t["estimate"]
    assert len(lines) == 1 and f"about {est['realizations']} realizations" in lines[0] and "CPU-hours" in lines[0]
    assert 0.5 < res.realizations / est["realizations"] < 2
    pilot_seconds = float(lines[0].split(" in ")[1].split(" s")[0])
    assert 0.5 < res.wall_seconds / (pilot_seconds + est["wall_seconds"]) < 2


@pytest.mark.slow
def test_target_error_with_the_control_variate_stops_on_its_errors():
    """With control_class = target_class the target is judged on the control variate's Γ_dyn and
    Γ_stat (their relative s.e. <= E when it stops), which needs fewer realizations than the plain
    estimates' target, and the result is that of one run of all its realizations."""
    args = dict(TARGET, target_error=0.08, control_class=1)
    res = simulate(**args)
    c, t = res.control, res.extra["target"]
    rel = max(c.gamma_dynamic_err / c.gamma_dynamic, c.gamma_static_err / c.gamma_static)
    assert res.converged and t["relative_error"] == rel <= 0.08
    plain = simulate(**dict(TARGET, target_error=0.08))
    assert res.realizations < plain.realizations
    one = simulate(**dict(TARGET, realizations=res.realizations, control_class=1))
    assert one.control.gamma_dynamic == c.gamma_dynamic and np.array_equal(one.control.C, c.C)


@pytest.mark.slow
def test_target_error_resumes(tmp_path):
    """Interrupted and resumed, a target_error run ends with the numbers of an uninterrupted one,
    which are those of one run of all its realizations (bit for bit; the per-mode C to rounding,
    its sum over chunks being grouped by batch)."""
    args = dict(TARGET, time=0.5, realizations=8, target_error=0.2, segment=64)
    ref = simulate(**args)
    assert ref.extra["target"]["batches"] > 1
    ck = str(tmp_path / "ck")
    for _ in range(50):  # interrupted after every 3 segments, resumed
        res = simulate(**args, checkpoint=ck, stop_after_segments=3)
        if res is not None:
            break
    assert res is not None and res.realizations == ref.realizations
    assert np.array_equal(res.n2class.gamma_dynamic, ref.n2class.gamma_dynamic)
    assert np.array_equal(res.shell.C, ref.shell.C) and np.array_equal(res.mode.C, ref.mode.C)
    one = simulate(**dict(args, realizations=ref.realizations, target_error=None))
    for a, b in ((one.n2class, ref.n2class), (one.shell, ref.shell)):
        assert all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
                   for f in ("gamma_dynamic", "gamma_dynamic_err", "gamma_static", "gamma_static_err", "C"))
    assert np.array_equal(one.mode.variance, ref.mode.variance)
    assert np.allclose(one.mode.C, ref.mode.C, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("kw, match", [
    (dict(target_error=0.0), "target_error"), (dict(target_error=0.1, target_class=3), "target_class"),
    (dict(target_error=0.1, realizations=1), "pilot"), (dict(target_error=0.1, richardson=True), "richardson")])
def test_target_error_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        simulate(G, NMAX, steps=64, **kw)


def test_cli_target_error(tmp_path):
    cmd = [sys.executable, "-m", "validation", "simulate", "--g", str(G), "--nmax", str(NMAX), "--time", "0.5",
           "--realizations", "8", "--no-progress", "--target-error", "0.3", "--json"]
    p = subprocess.run(cmd + ["--out", str(tmp_path / "r.npz")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "pilot: 8 realizations" in p.stderr and "CPU-hours" in p.stderr
    assert json.loads(p.stdout)["realizations"] >= 8 and not (tmp_path / "r.ckpt").exists()
    q = subprocess.run(cmd + ["--target-class", "3"], capture_output=True, text=True, timeout=120)
    assert q.returncode == 2 and q.stderr.count("\n") == 1 and "target_class" in q.stderr, q.stderr


@pytest.mark.slow
def test_target_error_from_equilibrium_states(hmc, monkeypatch, tmp_path):
    """--initial with --target-error: the pilot starts from the given states, each later batch from
    new equilibrium states of validation.sample seeded from (the states' seed, batch); the result
    equals one run of all realizations from all those states, and a rerun resumes to it."""
    import validation.api as A
    from validation import sample

    d, _ = hmc
    d = dict(d, states=d["states"][:4])
    calls = []
    real = A._batch_states

    def spy(initial, g, nmax, count, batch, run):
        out = real(initial, g, nmax, count, batch, run)
        calls.append((count, batch, out.states))
        return out

    monkeypatch.setattr(A, "_batch_states", spy)
    args = dict(time=0.5, seed=3, target_error=0.15)
    res = simulate(G, NMAX, initial=d, **args)
    assert calls and res.realizations == 4 + sum(c for c, _, _ in calls) and res.burn_in_steps == 0
    for count, b, states in calls:  # each batch's states are the sampler's, independently recomputed
        seed = int(np.random.SeedSequence((7, b)).generate_state(1, np.uint64)[0] >> np.uint64(1))
        ref = sample(G, NMAX, chains=count, trajectories=1, burn_in=A.EQUILIBRIUM_BURN_IN, seed=seed)
        assert np.array_equal(states, ref.states)
    every = np.concatenate([d["states"]] + [s for _, _, s in calls])
    one = simulate(G, NMAX, time=0.5, seed=3, initial=dict(d, states=every))
    assert np.allclose(one.n2class.variance, res.n2class.variance, rtol=1e-13, atol=0)
    assert np.allclose(one.n2class.gamma_dynamic, res.n2class.gamma_dynamic, rtol=1e-12, equal_nan=True)
    c = res.n2class
    assert c.gamma_dynamic_err[0] / c.gamma_dynamic[0] <= 0.15 and c.gamma_static_err[0] / c.gamma_static[0] <= 0.15
    # interrupted after the pilot's first segment, then resumed: the same numbers
    ck = str(tmp_path / "ck")
    assert simulate(G, NMAX, initial=d, checkpoint=ck, stop_after_segments=1, **args) is None
    again = simulate(G, NMAX, initial=d, checkpoint=ck, **args)
    assert np.array_equal(again.n2class.variance, res.n2class.variance)
