"""The engine on other array namespaces: array_api_strict (the standard and nothing else) must give
the numpy numbers, so no numpy-only call hides in the model, the integrators, the noise, the
measurements or the sampler; whole simulate and sample runs, fed the same noise, agree to 1e-12.
The counter-based generator of the non-numpy backends: known answers, statistics, counters."""
import importlib.util
import json
import math

import numpy as np
import pytest

from validation.engine.backend import BACKENDS, HostConstants, namespace, resolve, to_host
from validation.engine.integrators import ETD, Euler
from validation.engine.lattice import CompactLattice, gamma_sce
from validation.engine.model import FvKModel
from validation.engine.noise import (assemble_unit_noise, draw_normals, gaussian_field, generator_from_state,
                                     generator_state, noise_generator, unit_noise_batch)

NMAX, G = 4, 0.3
STRICT = resolve("array_api_strict")


def _fields(B=3, nmax=NMAX, scale=0.1):
    lat = CompactLattice(nmax)
    return np.stack([gaussian_field(np.random.default_rng(i), lat, scale / (1.0 + lat.n4)) for i in range(B)])


def _close(strict_array, want, tol=1e-12):
    assert namespace(strict_array) is STRICT.xp  # results stay in the input's namespace
    got = to_host(strict_array)
    assert got.dtype == want.dtype and got.shape == want.shape
    assert np.abs(got - want).max() <= tol * np.abs(want).max()


@pytest.mark.parametrize("dealias", ["exact", "aliased"])
def test_model_on_array_api_strict_equals_numpy(dealias):
    xi = _fields()
    xi[:, 0, 0] = 0.5  # the decoupled zero mode, on both paths
    model = FvKModel(G, NMAX, dealias)
    xs = STRICT.asarray(xi)
    for name in ("nonlinear", "drift", "energy"):
        _close(getattr(model, name)(xs), getattr(model, name)(xi))
    _close(model.airy_source(xs)[0], model.airy_source(xi)[0])
    _close(model.nonlinear(xs[0, ...]), model.nonlinear(xi[0]))  # unbatched input
    lin = FvKModel(G, NMAX, dealias, linear=True)
    _close(lin.drift(xs), lin.drift(xi))
    assert np.all(to_host(lin.nonlinear(xs)) == 0)


@pytest.mark.parametrize("dealias", ["exact", "aliased"])
@pytest.mark.parametrize("integrator,operator", [("euler", None), ("etd", None), ("etd", "sce")])
def test_steps_on_array_api_strict_equal_numpy(dealias, integrator, operator):
    """A few steps from the same initial state and noise: the same numbers to 1e-12."""
    lat = CompactLattice(NMAX)
    model = FvKModel(G, lat, dealias)
    op = gamma_sce(G, NMAX) if operator == "sce" else None
    stepper = {"euler": Euler, "etd": ETD}[integrator](model, 1e-3, op)
    xi = _fields()
    w = unit_noise_batch([noise_generator(np.random.SeedSequence(i)) for i in range(3)], lat, 4)
    xs = STRICT.asarray(xi)
    for k in range(4):
        stepper.step(xi, w[k].copy())  # the step scales its noise argument in place
        stepper.step(xs, STRICT.asarray(w[k]))
    _close(xs, xi)
    assert np.abs(xi - _fields()).max() > 1e-3 * np.abs(xi).max()  # the steps moved the state


def test_noise_assembly_on_array_api_strict_equals_numpy():
    lat = CompactLattice(NMAX)
    z = draw_normals([np.random.default_rng(i) for i in range(3)], lat, 5)
    w = assemble_unit_noise(z, lat)
    ws = assemble_unit_noise(STRICT.asarray(z), lat)
    assert namespace(ws) is STRICT.xp and np.array_equal(to_host(ws), w)
    assert w.shape == (5, 3) + lat.shape and lat.hermitian_defect(w) == 0.0
    assert np.all(w[:, :, 0, 0].imag == 0) and np.array_equal(w[:, :, 0, 0].real, z[:, :, 0, 0, 0].T)
    # unit_noise_batch on a backend: the same numbers, on the backend
    ws = unit_noise_batch([np.random.default_rng(i) for i in range(3)], lat, 5, STRICT)
    assert np.array_equal(to_host(ws), w)


def test_generators_reproducible_and_independent_of_the_batch():
    lat = CompactLattice(NMAX)
    seqs = np.random.SeedSequence(7).spawn(3)
    assert isinstance(noise_generator(seqs[0]).bit_generator, np.random.PCG64)  # numpy: unchanged
    assert np.array_equal(noise_generator(seqs[0]).standard_normal(4),
                          np.random.default_rng(seqs[0]).standard_normal(4))
    for backend in ("numpy", "cupy"):
        gens = [noise_generator(s, backend) for s in seqs]
        if backend != "numpy":
            assert isinstance(gens[0].bit_generator, np.random.Philox)  # counter-based off numpy
        state = gens[2].bit_generator.state
        batch = unit_noise_batch(gens, lat, 3)
        alone = unit_noise_batch([generator_from_state(state)], lat, 3)  # resumed from its state
        assert np.array_equal(batch[:, 2], alone[:, 0])
        again = unit_noise_batch([noise_generator(s, backend) for s in seqs], lat, 3)
        assert np.array_equal(batch, again)
    philox = unit_noise_batch([noise_generator(seqs[0], "torch")], lat, 2)
    assert not np.array_equal(philox, unit_noise_batch([noise_generator(seqs[0])], lat, 2))


def test_host_constants_and_transfers():
    a = np.arange(6.0).reshape(2, 3)
    consts = HostConstants(a=a)
    assert consts(resolve().xp, "cpu")["a"] is a  # numpy computes with the host arrays themselves
    on = consts(STRICT.xp, STRICT.device)["a"]
    assert namespace(on) is STRICT.xp and on is consts(STRICT.xp, STRICT.device)["a"]  # copied once
    assert np.array_equal(to_host(on), a) and isinstance(to_host(on), np.ndarray)
    assert to_host(a) is a and resolve("numpy").asarray(a) is a
    assert resolve("numpy").fft.scipy and not STRICT.fft.scipy
    STRICT.synchronize()  # the CPU has no queue: returns at once


def test_resolve_names_and_missing_libraries():
    assert resolve().name == "numpy" and resolve("numpy").device == "cpu"
    assert set(BACKENDS) == {"numpy", "cupy", "torch", "array_api_strict", "auto"}
    with pytest.raises(ValueError, match="backend must be one of"):
        resolve("jax")
    for name, lib in (("cupy", "CuPy"), ("torch", "PyTorch")):
        if importlib.util.find_spec(name) is None:
            with pytest.raises(ValueError, match=f"needs {lib}.*not installed"):
                resolve(name)
    auto = resolve("auto")
    assert auto.name in ("numpy", "cupy", "torch") and (auto.name == "numpy") == (str(auto.device) == "cpu")
    if importlib.util.find_spec("cupy") is None and importlib.util.find_spec("torch") is None:
        assert auto.name == "numpy"


# ---------------------------------------------------------------------------------------------
# whole runs: simulate and sample on array_api_strict, fed numpy's noise, give numpy's numbers
def _same_noise_everywhere(monkeypatch):
    """Every backend draws from numpy's PCG64 stream (the default: Philox off numpy), so that a
    strict run and a numpy run see the same noise."""
    from validation.engine import ensemble, sampler
    pcg = lambda seq, backend="numpy": noise_generator(seq)  # noqa: E731
    monkeypatch.setattr(ensemble, "noise_stream", pcg)
    monkeypatch.setattr(sampler, "noise_generator", pcg)


def _rel(got, want):
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    return float(np.abs(got[ok] - want[ok]).max() / np.abs(want[ok]).max())


@pytest.mark.parametrize("dealias", ["exact", "aliased"])
@pytest.mark.parametrize("integrator", ["etd", "euler"])
def test_simulate_on_array_api_strict_equals_numpy(monkeypatch, dealias, integrator):
    """A whole run (noise, steps, blow-up check, correlator, statistics) from the same initial
    state and noise: every result of the strict run equals numpy's to 1e-12."""
    from validation import simulate
    _same_noise_everywhere(monkeypatch)
    dt = 2.0**-9  # 160 measured steps: the noise in three blocks, the correlator flushed twice
    kw = dict(dt=dt, steps=160, burn_in=32 * dt, realizations=3, seed=5, integrator=integrator, dealias=dealias)
    ref = simulate(0.5, 3, **kw)
    got = simulate(0.5, 3, backend="array_api_strict", **kw)
    assert got.extra["backend"] == "array_api_strict" and "backend" not in ref.extra
    assert got.summary()["backend"] == "array_api_strict" and "backend" not in ref.summary()
    for a, b in ((got.mode.variance, ref.mode.variance), (got.mode.C, ref.mode.C),
                 (got.n2class.gamma_static, ref.n2class.gamma_static),
                 (got.n2class.gamma_initial, ref.n2class.gamma_initial),
                 (got.shell.gamma_dynamic, ref.shell.gamma_dynamic), (got.shell.C, ref.shell.C)):
        assert isinstance(a, np.ndarray) and _rel(a, b) <= 1e-12
    assert not np.array_equal(ref.mode.variance, simulate(0.5, 3, **dict(kw, seed=6)).mode.variance)


@pytest.mark.slow
def test_strict_run_resumes_bit_identically_and_draws_philox(tmp_path):
    """Off numpy the noise is Philox: checkpoints (its state as JSON) resume to the same numbers,
    and the numbers are not numpy's (another stream)."""
    from validation import simulate
    kw = dict(steps=200, burn_in=0.0, realizations=2, seed=3, segment=64, batch=1, backend="array_api_strict")
    ref = simulate(0.3, 2, **kw)
    ck = str(tmp_path / "ck")
    assert simulate(0.3, 2, checkpoint=ck, stop_after_segments=1, **kw) is None
    resumed = simulate(0.3, 2, checkpoint=ck, **kw)
    assert np.array_equal(ref.mode.variance, resumed.mode.variance) and np.array_equal(ref.mode.C, resumed.mode.C)
    numpy = simulate(0.3, 2, **dict(kw, backend="numpy"))
    assert not np.allclose(numpy.mode.variance, ref.mode.variance, rtol=1e-3)
    assert simulate(0.3, 2, checkpoint=str(tmp_path / "ck2"), stop_after_segments=1, **kw) is None
    with pytest.raises(ValueError, match="different parameters"):  # the backend is part of the identity
        simulate(0.3, 2, checkpoint=str(tmp_path / "ck2"), **dict(kw, backend="numpy"))


def test_philox_noise_has_the_exact_linear_statistics():
    """The Philox stream of a non-numpy backend drives the exact (etd, linear) step: Γ_stat of
    every class matches 1/(2 g|n|^4) within 4 standard errors."""
    from validation import simulate
    g = 1.0
    res = simulate(g, 2, linear=True, time=10.0, realizations=8, seed=2, backend="array_api_strict")
    z = (res.n2class.gamma_static - g * res.n2class.labels.astype(float) ** 2) / res.n2class.gamma_static_err
    print("z", z)
    assert np.all(np.abs(z) < 4.0)


def test_sample_on_array_api_strict_equals_numpy(monkeypatch):
    """A tuned chain (burn-in, frozen ε, measured trajectories) from the same state and momenta:
    the strict chain's numbers equal numpy's to 1e-12."""
    from validation import sample
    _same_noise_everywhere(monkeypatch)
    kw = dict(chains=2, trajectories=12, burn_in=8, seed=4)
    ref = sample(0.2, 3, **kw)
    got = sample(0.2, 3, backend="array_api_strict", **kw)
    assert got.backend == "array_api_strict" and got.summary()["backend"] == "array_api_strict"
    assert "backend" not in ref.summary() and ref.acceptance == got.acceptance
    assert np.array_equal(ref.nleap_chains, got.nleap_chains)
    for a, b in ((got.states, ref.states), (got.mode_variance, ref.mode_variance),
                 (got.shell.gamma_static, ref.shell.gamma_static), (got.eps_chains, ref.eps_chains)):
        assert isinstance(a, np.ndarray) and _rel(np.abs(a), np.abs(b)) <= 1e-12
    assert _rel(got.states.real, ref.states.real) <= 1e-12 and _rel(got.states.imag, ref.states.imag) <= 1e-12


def test_leapfrog_and_hamiltonian_on_array_api_strict_equal_numpy():
    from validation.engine import sampler as S
    lat, model, mass, v0 = S._setup(0.3, NMAX, "exact")
    rng = np.random.default_rng(1)
    q = np.stack([gaussian_field(rng, lat, v0) for _ in range(2)])
    p = np.stack([gaussian_field(rng, lat, 2 * mass) for _ in range(2)])
    q[..., 0, 0] = p[..., 0, 0] = 0
    f, U = S._force_energy(model, q)
    out = S.leapfrog(model, lat, mass, q, p, f, 0.2, 5)
    qs, ps, ms = STRICT.asarray(q), STRICT.asarray(p), STRICT.asarray(mass)
    fs, Us = S._force_energy(model, qs)
    _close(fs, f)
    _close(Us, U)
    for got, want in zip(S.leapfrog(model, lat, ms, qs, ps, fs, 0.2, 5), out):
        _close(got, want)
    _close(S.kinetic(lat, ms, ps), S.kinetic(lat, mass, p))
    assert np.abs(out[0] - q).max() > 0.1 * np.abs(q).max()  # the trajectory moved


def test_multitau_on_array_api_strict_equals_numpy():
    from validation.engine.measure import MultiTau
    rng = np.random.default_rng(3)
    x = rng.standard_normal((150, 2, 5)) + 1j * rng.standard_normal((150, 2, 5))
    host, dev = MultiTau(3, 4, (2, 5), block=8), MultiTau(3, 4, (2, 5), block=8, backend=STRICT)
    for t in range(150):
        host.add(x[t])
        dev.add(STRICT.asarray(x[t]))
    st = dev.state()
    assert isinstance(st["hist"], np.ndarray) and isinstance(st["acc"], np.ndarray)
    for a, b in zip(dev.sums(), host.sums()):
        assert isinstance(a, np.ndarray) and np.abs(a - b).max() <= 1e-12 * np.abs(b).max()


def test_backend_in_the_spec_hash_only_off_numpy():
    import dataclasses
    from validation import build_spec
    from validation.engine.runner import spec_hash
    spec = build_spec(0.5, 4)
    assert spec.backend == "numpy"
    d = dataclasses.asdict(spec)
    del d["backend"]
    assert spec_hash(spec) == spec_hash(d)  # numpy: the hash of a spec without a backend
    strict = build_spec(0.5, 4, backend="array_api_strict")
    assert strict.backend == "array_api_strict" and spec_hash(strict) != spec_hash(spec)
    assert build_spec(0.5, 4, backend="auto").backend in ("numpy", "cupy", "torch")
    with pytest.raises(ValueError, match="backend must be one of"):
        build_spec(0.5, 4, backend="jax")


@pytest.mark.parametrize("command", ["simulate", "sample"])
def test_cli_backend_option(command, capsys):
    from validation.cli import main
    args = [command, "--g", "0.5", "--nmax", "2", "--json", "--no-progress"]
    args += ["--time", "0.1", "--realizations", "2"] if command == "simulate" else \
        ["--chains", "2", "--trajectories", "5", "--burn-in", "4"]
    assert main(args + ["--backend", "array_api_strict"]) == 0
    assert '"backend": "array_api_strict"' in capsys.readouterr().out
    for name in ("cupy", "torch"):
        if importlib.util.find_spec(name) is None:
            assert main(args + ["--backend", name]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "not installed" in err and "Traceback" not in err


# ---------------------------------------------------------------------------------------------
# the counter-based device generator of the non-numpy backends
@pytest.mark.parametrize("counter,key,want", [
    ((0, 0, 0, 0), (0, 0), (0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8)),
    ((0xffffffff,) * 4, (0xffffffff,) * 2, (0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd)),
    ((0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344), (0xa4093822, 0x299f31d0),
     (0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1))])
def test_philox4x32_known_answers(counter, key, want):
    """The known-answer vectors of Philox4x32-10's reference implementation (Random123), in numpy
    and in the strict namespace."""
    from validation.engine.noise import philox4x32
    for xp in (np, STRICT.xp):
        words = [xp.asarray([w], dtype=xp.int64) for w in counter + key]
        assert tuple(int(to_host(o)[0]) for o in philox4x32(*words)) == want


def test_counter_normals_are_standard_normal_and_counter_based():
    from validation.engine.noise import CounterNormals, counter_normals
    seqs = np.random.SeedSequence(11).spawn(4)
    streams = [CounterNormals.from_seed(s) for s in seqs]
    z = counter_normals(streams, 50_001, np)  # odd: the last pair is cut
    assert z.shape == (4, 50_001) and all(s.block == 1 for s in streams)
    n = z.size
    assert abs(z.mean()) < 5 / math.sqrt(n) and abs(z.var() - 1) < 5 * math.sqrt(2 / n)
    assert abs(np.mean(np.abs(z) > 2) - 0.0455) < 5 * math.sqrt(0.0455 / n)  # the tails, not just two moments
    assert abs(np.mean(z[:, 1:] * z[:, :-1])) < 5 / math.sqrt(n)  # neighbours (a Box-Muller pair) uncorrelated
    # block b of a stream: a function of its key and b only (not of the batch, nor of the past)
    later = counter_normals(streams, 100, np)
    alone = counter_normals([CounterNormals(streams[2].key, 1)], 100, np)
    assert np.array_equal(alone[0], later[2]) and not np.array_equal(later[2], z[2, :100])
    resumed = generator_from_state(json.loads(json.dumps(generator_state(streams[3]))))
    assert np.array_equal(counter_normals([resumed], 100, np), counter_normals([streams[3]], 100, np))
    # on the device: the same numbers
    strict = [CounterNormals.from_seed(s) for s in seqs]
    assert np.array_equal(to_host(counter_normals(strict, 51, STRICT.xp, STRICT.device)), z[:, :51])


def test_strict_run_with_device_noise_equals_numpy_fed_the_same_stream(monkeypatch):
    """The default noise of a strict run (drawn in the strict namespace) is the counter stream's:
    a numpy run given the same streams gives the same numbers to 1e-12."""
    from validation import simulate
    from validation.engine import ensemble
    from validation.engine.noise import CounterNormals
    kw = dict(dt=2.0**-9, steps=130, burn_in=0.0, realizations=2, seed=8)
    got = simulate(0.4, 3, backend="array_api_strict", **kw)
    monkeypatch.setattr(ensemble, "noise_stream", lambda seq, backend="numpy": CounterNormals.from_seed(seq))
    ref = simulate(0.4, 3, **kw)
    assert _rel(got.mode.variance, ref.mode.variance) <= 1e-12 and _rel(got.mode.C, ref.mode.C) <= 1e-12
