"""validation.load: every field of a saved result round-trips (.npz, .h5, .nc); to_xarray's
dimensions, coordinates and units against the result's own arrays; damaged or foreign files are
one-line ValueErrors."""
import dataclasses

import numpy as np
import pytest

import validation
from validation import dataset, io as vio, sample, simulate

SUFFIXES = ("npz", "h5", "nc")


@pytest.fixture(scope="module")
def sim():
    return simulate(g=0.5, nmax=3, time=0.05, realizations=2, seed=3)


@pytest.fixture(scope="module")
def sim_control():
    return simulate(g=0.5, nmax=3, time=0.05, realizations=3, seed=4, control_class=1)


@pytest.fixture(scope="module")
def smp():
    return sample(g=0.5, nmax=3, chains=2, trajectories=3, burn_in=2, seed=5)


def _assert_same(x, y, where="result"):
    """Equal values of equal types, recursively through dataclasses, dicts and arrays."""
    if dataclasses.is_dataclass(x):
        assert type(x) is type(y), where
        for f in dataclasses.fields(x):
            _assert_same(getattr(x, f.name), getattr(y, f.name), f"{where}.{f.name}")
    elif isinstance(x, dict):
        assert isinstance(y, dict) and x.keys() == y.keys(), where
        for k in x:
            _assert_same(x[k], y[k], f"{where}[{k!r}]")
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape, where
        assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), where
    else:
        assert type(x) is type(y), (where, type(x), type(y))
        assert x == y or (x != x and y != y), (where, x, y)


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("which", ["sim", "sim_control", "smp"])
def test_every_field_round_trips(which, suffix, request, tmp_path):
    if suffix == "h5":
        pytest.importorskip("h5py")
    if suffix == "nc":
        pytest.importorskip("xarray")
    res = request.getfixturevalue(which)
    path = tmp_path / f"r.{suffix}"
    res.save(str(path))
    back = validation.load(str(path))
    assert type(back) is type(res)
    if which != "smp":  # a timing, not saved: reruns with the same numbers save the same record
        assert "chunk_step_seconds" in res.extra and "chunk_step_seconds" not in back.extra
        res = dataclasses.replace(res, extra={k: v for k, v in res.extra.items() if k != "chunk_step_seconds"})
    _assert_same(res, back)
    assert back.summary() == res.summary()


def test_extra_with_nested_statistics_round_trips(sim, tmp_path):
    # a Richardson run keeps the coarse level's Statistics in extra: rebuilt as Statistics
    res = dataclasses.replace(sim, extra=dict(backend="numpy", coarse={"shell": sim.shell, "class": sim.n2class,
                                                                 "dt": 0.01}, richardson=True,
                                                 target=dict(error=0.1, batches=2, estimate={"cpu_hours": 1e-5})))
    for suffix in ("npz", "nc"):
        res.save(str(tmp_path / f"e.{suffix}"))
        back = validation.load(str(tmp_path / f"e.{suffix}"))
        assert isinstance(back.extra["coarse"]["shell"], validation.Statistics)
        _assert_same(res, back)


def test_stray_solver_fields_are_gone(sim):
    names = {f.name for f in dataclasses.fields(sim)}
    assert not {"residual", "iterations"} & names
    assert not {"residual", "iterations"} & set(sim.to_record())


def test_to_xarray_dims_coords_units(sim_control):
    xr = pytest.importorskip("xarray")
    res = sim_control
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset)
    np.testing.assert_array_equal(ds["n"].values, res.shell.labels)
    np.testing.assert_array_equal(ds["n2"].values, res.n2class.labels)
    np.testing.assert_array_equal(ds["t"].values, res.lags)
    assert ds["n"].dims == ("shell",) and ds["n2"].dims == ("n2class",) and ds["t"].dims == ("lag",)
    assert ds["shell_gamma_static"].dims == ("shell",)
    np.testing.assert_array_equal(ds["shell_gamma_static"].values, res.shell.gamma_static)
    assert ds["class_C"].dims == ("lag", "n2class")
    np.testing.assert_array_equal(ds["class_C"].values, res.n2class.C)
    assert ds["mode_C"].dims == ("lag", "mode_x", "mode_y")
    np.testing.assert_array_equal(ds["mode_C"].values, res.mode.C)
    # the compact layout's wavenumbers: rows n_x = 0, 1, ..., n_max, -n_max, ..., -1; columns n_y = 0..n_max
    n = res.nmax
    assert ds["nx"].values.tolist() == list(range(n + 1)) + list(range(-n, 0))
    assert ds["ny"].values.tolist() == list(range(n + 1))
    assert ds["nx"].dims == ("mode_x",) and ds["ny"].dims == ("mode_y",)
    assert ds["control_C"].dims == ("control_lag",)
    np.testing.assert_array_equal(ds["control_t"].values, res.control.lags)
    assert float(ds["control_gamma_static"]) == res.control.gamma_static
    for name in list(ds.data_vars) + list(ds.coords):
        assert ds[name].attrs["units"] == "1", name
        assert ds[name].attrs["long_name"], name
    assert ds["shell_gamma_static_err"].attrs["long_name"].startswith("standard error of")
    assert "eq:langevin equ nondim" in ds.attrs["units_convention"]
    for k in ("g", "nmax", "dt", "seed", "realizations", "version", "backend", "integrator"):
        assert k in ds.attrs, k
    assert ds.attrs["g"] == res.g and ds.attrs["seed"] == res.seed and ds.attrs["backend"] == "numpy"


def test_sample_to_xarray(smp):
    pytest.importorskip("xarray")
    ds = smp.to_xarray()
    np.testing.assert_array_equal(ds["n"].values, smp.shell.labels)
    np.testing.assert_array_equal(ds["tau_int"].values, smp.tau_int)
    assert ds["tau_int"].dims == ("shell",) and ds["eps_chains"].dims == ("chain",)
    np.testing.assert_array_equal(ds["states_real"].values + 1j * ds["states_imag"].values, smp.states)
    assert ds.attrs["chains"] == smp.chains and ds.attrs["trajectories"] == smp.trajectories
    assert all(ds[v].attrs["units"] == "1" for v in ds.data_vars)


def test_without_xarray_is_a_clear_error(sim, tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_xarray(name, *a, **k):
        if name == "xarray":
            raise ImportError("no xarray here")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_xarray)
    with pytest.raises(ValueError, match=r"pip install 'sce\[netcdf\]'"):
        sim.to_xarray()
    with pytest.raises(ValueError, match=r"pip install 'sce\[netcdf\]'"):
        vio.save(sim, str(tmp_path / "x.nc"))
    assert not (tmp_path / "x.nc").exists()


def _one_line_value_error(path):
    with pytest.raises(ValueError) as e:
        validation.load(str(path))
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg
    return msg


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_damaged_file_is_a_one_line_value_error(sim, suffix, tmp_path):
    if suffix == "h5":
        pytest.importorskip("h5py")
    if suffix == "nc":
        pytest.importorskip("xarray")
    path = tmp_path / f"d.{suffix}"
    sim.save(str(path))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated
    assert "damaged" in _one_line_value_error(path)


def test_corrupted_npz_member_is_detected(sim, tmp_path):
    # flip bytes inside the stored data of one member: the zip's CRC catches it
    path = tmp_path / "c.npz"
    sim.save(str(path))
    data = bytearray(path.read_bytes())
    i = data.find(b"\x93NUMPY", data.find(b"shell_gamma_static.npy"))
    data[i + 200:i + 208] = b"\xff" * 8
    path.write_bytes(bytes(data))
    assert "damaged" in _one_line_value_error(path)


def test_foreign_and_missing_files(tmp_path):
    p = tmp_path / "other.npz"
    np.savez(p, a=np.arange(3))
    assert "not a result file written by validation" in _one_line_value_error(p)
    q = tmp_path / "text.npz"
    q.write_text("hello\n")
    assert "damaged or not a result file" in _one_line_value_error(q)
    assert "cannot read" in _one_line_value_error(tmp_path / "missing.npz")
    r = tmp_path / "future.npz"
    np.savez(r, format=np.asarray("sce.validation.result/99"), result=np.asarray("SimulationResult"))
    assert "format sce.validation.result/99" in _one_line_value_error(r)


def test_two_runs_save_the_same_record_but_timings(sim):
    again = simulate(g=0.5, nmax=3, time=0.05, realizations=2, seed=3)
    a, b = sim.to_record(), again.to_record()
    assert a.keys() == b.keys()
    for k in a.keys() - {"wall_seconds", "elapsed_seconds", "summary_json"}:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind in "fc"), k


def test_old_flat_files_still_load(sim, smp, tmp_path):
    """Files written before the format entry (the same flat names, no marker) load, best effort."""
    old = {k: v for k, v in sim.to_record().items() if k not in ("format", "result", "extra_json")}
    old.update(residual=np.asarray(np.nan), iterations=np.asarray(0))
    np.savez(tmp_path / "old_sim.npz", **old)
    back = validation.load(str(tmp_path / "old_sim.npz"))
    _assert_same(dataclasses.replace(sim, extra={}), back)
    # the sampler's old file: statics and scalars, no states, no summary
    keep = ("shell_labels", "shell_variance", "shell_variance_err", "shell_gamma_static", "shell_gamma_static_err",
            "class_labels", "class_variance", "class_variance_err", "class_gamma_static", "class_gamma_static_err",
            "mode_variance", "tau_int", "tau_int_err", "eps_chains", "nleap_chains", "g", "nmax", "dealias",
            "linear", "mass", "chains", "trajectories", "burn_in", "seed", "acceptance", "eps", "nleap",
            "wall_seconds", "version")
    np.savez(tmp_path / "old_smp.npz", **{k: v for k, v in smp.to_record().items() if k in keep})
    back = validation.load(str(tmp_path / "old_smp.npz"))
    assert back.states.shape == (0, 7, 4)
    # files from before the MCMC diagnostics: no ESS, R̂ (their defaults)
    bare = {f.name: f.default for f in dataclasses.fields(type(smp)) if f.name in ("rhat_max", "flagged")}
    _assert_same(dataclasses.replace(smp, states=back.states, shell=dataclasses.replace(smp.shell, ess=None, rhat=None),
                                     n2class=dataclasses.replace(smp.n2class, ess=None, rhat=None), **bare), back)


def test_report_cache_entry_loads(sim, tmp_path):
    from validation.engine.runner import save_arrays

    save_arrays(str(tmp_path / "key.npz"), sim.to_record())
    kept = {k: v for k, v in sim.extra.items() if k not in type(sim)._TIMINGS}   # the timings are not saved
    assert kept == {"C_estimator": "ratio of means"}
    _assert_same(dataclasses.replace(sim, extra=kept), validation.load(str(tmp_path / "key.npz")))


def test_describe_names_every_record_entry(sim_control, smp):
    # every array entry of a record is a variable with dims of its own rank, or a coordinate
    for res in (sim_control, smp):
        for k, v in res.to_record().items():
            d = dataset.describe(k, v.ndim)
            if d is not None and k != "states":
                assert len(d[0]) == v.ndim, k


@pytest.mark.parametrize("suffix", [".npz", ".h5", ".nc"])
def test_control_variate_of_every_class_round_trips(tmp_path, suffix):
    """control_class="all": the ControlSet (one row per class, NaN-padded lags) saved and loaded
    equal in every format, and its Dataset has a class dimension with the classes as coordinate."""
    from validation.engine.control import ControlSet

    res = validation.simulate(0.5, 3, time=0.2, realizations=2, seed=4, control_class="all")
    path = str(tmp_path / f"all{suffix}")
    res.save(path)
    back = validation.load(path)
    assert isinstance(back.control, ControlSet) and list(back.control) == list(res.control)
    for f in dataclasses.fields(ControlSet):
        assert np.array_equal(getattr(back.control, f.name), getattr(res.control, f.name), equal_nan=True), f.name
    if suffix == ".nc":
        ds = res.to_xarray()
        assert ds["control_C"].dims == ("control_class", "control_lag")
        assert list(ds["control_n2"].values) == list(res.control)
