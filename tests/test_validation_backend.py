"""The engine on other array namespaces: array_api_strict (the standard and nothing else) must give
the numpy numbers, so no numpy-only call hides in the model, the integrators or the noise assembly."""
import importlib.util

import numpy as np
import pytest

from validation.engine.backend import BACKENDS, HostConstants, namespace, resolve, to_host
from validation.engine.integrators import ETD, Euler
from validation.engine.lattice import CompactLattice, gamma_sce
from validation.engine.model import FvKModel
from validation.engine.noise import (assemble_unit_noise, draw_normals, gaussian_field, generator_from_state,
                                     noise_generator, unit_noise_batch)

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
