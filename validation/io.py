"""Result files: `save` a `SimulationResult` or `SampleResult`, `load` it back.

Formats, chosen by the suffix: .npz (numpy), .h5/.hdf5 (h5py, the optional extra [hdf5]), .nc
(netCDF through xarray, the optional extra [netcdf]: h5netcdf if installed, else scipy's
netCDF3). The .npz and .h5 files hold the result's flat record (`validation.dataset`): the run's
parameters, seed, package version, ``lags``, ``shells``/``classes`` (the labels; a sample's
``shell_labels``/``class_labels``), ``shell_<q>`` and ``class_<q>`` for every statistic q,
``mode_variance``, ``mode_variance_err``, ``mode_C``, with a control variate ``control_<q>`` for
every field q of `validation.engine.control.ControlStatistics`, ``extra_json``, ``format`` and
``result`` (what the reader checks), and ``summary_json`` (the --json summary; in HDF5 the root
attribute of that name, and every dataset carries ``units`` and ``long_name``). A .nc file is
`SimulationResult.to_xarray` / `SampleResult.to_xarray` written by xarray.

Every file is written by `validation.engine.runner.write_atomic`: a process killed while saving
leaves the previous file or none, never a partial one. `load` reads any of them (and a report
cache entry) and rebuilds the result; a damaged file, or one that holds no result, is a ValueError
of one line.
"""
from __future__ import annotations

import io

import numpy as np

import sce

from . import dataset
from .engine.runner import _MAGIC, CorruptFileError, read_checked, write_atomic

__all__ = ["HDF5_SUFFIXES", "NETCDF_SUFFIXES", "require_h5py", "flat_record", "save", "load"]

HDF5_SUFFIXES = (".h5", ".hdf5")
NETCDF_SUFFIXES = (".nc",)
#: the result classes `load` rebuilds, by the name a record stores (`validation.results` registers
#: its classes here: this module sits below it, so that results can save themselves)
RESULT_TYPES: dict = {}


def require_h5py():
    """The h5py module, or a ValueError saying how to get it."""
    try:
        import h5py  # noqa: PLC0415 -- optional extra [hdf5]
    except ImportError:
        raise ValueError('HDF5 output needs h5py: pip install ".[hdf5]" (or write .npz)') from None
    return h5py


def flat_record(res) -> dict:
    """{name: numpy array} of a result (the module docstring's names; `SimulationResult.to_record`)."""
    return res.to_record()


def _netcdf_bytes(res) -> bytes:
    ds = res.to_xarray()
    try:
        import h5netcdf  # noqa: F401, PLC0415 -- optional extra [netcdf]
        engine = "h5netcdf"
    except ImportError:
        engine = "scipy"
    return bytes(ds.to_netcdf(engine=engine))


def _hdf5_bytes(rec: dict) -> bytes:
    h5py = require_h5py()
    buf = io.BytesIO()
    with h5py.File(buf, "w") as f:
        f.attrs["summary_json"] = str(rec.pop("summary_json"))
        f.attrs["units_convention"] = dataset.UNITS_CONVENTION
        for k, v in rec.items():
            d = f.create_dataset(k, data=v.item() if v.dtype.kind == "U" else v)
            spec = dataset.describe(k, v.ndim)
            if spec is not None:
                d.attrs["units"], d.attrs["long_name"] = "1", spec[1]
    return buf.getvalue()


def save(res, path: str):
    """Write a result to path: .nc (netCDF of `to_xarray`; needs xarray), .h5/.hdf5 (one dataset
    per record entry, the summary as the root attribute 'summary_json'; needs h5py), else .npz.
    Atomically (`validation.engine.runner.write_atomic`)."""
    path = str(path)
    if path.endswith(NETCDF_SUFFIXES):
        data = _netcdf_bytes(res)
    elif path.endswith(HDF5_SUFFIXES):
        data = _hdf5_bytes(flat_record(res))
    else:
        buf = io.BytesIO()
        np.savez(buf, **flat_record(res))
        data = buf.getvalue()
    write_atomic(path, data)


def _read_npz(data: bytes) -> dict:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _read_hdf5(data: bytes) -> dict:
    h5py = require_h5py()
    with h5py.File(io.BytesIO(data), "r") as f:
        rec = {k: f[k][()] for k in f.keys()}
    return {k: np.asarray(v.decode() if isinstance(v, bytes) else v) for k, v in rec.items()}


def _read_netcdf(data: bytes) -> dict:
    xr = dataset.require_xarray()
    engine = "scipy" if data[:3] == b"CDF" else "h5netcdf"
    with xr.open_dataset(io.BytesIO(data), engine=engine) as ds:
        return dataset.from_xarray(ds.load())


def _kind_of_old(rec: dict) -> str | None:
    """The result class of a record written before files had a ``format`` entry (best effort)."""
    if "shells" in rec and "shell_gamma_dynamic" in rec:
        return "SimulationResult"
    if "shell_labels" in rec and "acceptance" in rec and "eps_chains" in rec:
        return "SampleResult"
    return None


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text else type(e).__name__


def load(path: str):
    """The result saved at path (`save`, or ``--out`` of the command line): a `SimulationResult` or
    a `SampleResult` with every field as it was saved. Reads .npz, .h5/.hdf5 and .nc files (by
    their contents, whatever the suffix) and report cache entries (checked files). Files of
    earlier versions without a ``format`` entry are read as far as they go (a sample's states were
    not saved then: ``states`` is empty). ValueError (one line) for a missing, damaged or foreign
    file."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ValueError(f"{path}: cannot read it ({e.strerror or e})") from None
    try:
        if data.startswith(_MAGIC):
            data = read_checked(path)
        if data[:4] == b"PK\x03\x04":
            rec = _read_npz(data)
        elif data[:8] == b"\x89HDF\r\n\x1a\n":
            rec = None if path.endswith(NETCDF_SUFFIXES) else _read_hdf5(data)
            if rec is None or not ("format" in rec or _kind_of_old(rec)):  # a netCDF-4 file is HDF5 too
                rec = _read_netcdf(data)
        elif data[:3] == b"CDF":
            rec = _read_netcdf(data)
        else:
            raise ValueError("neither npz, HDF5 nor netCDF")
    except CorruptFileError as e:
        raise ValueError(str(e)) from None
    except Exception as e:  # noqa: BLE001 -- zip, HDF5 and netCDF readers fail in many ways on a damaged file
        if isinstance(e, ValueError) and "pip install" in str(e):
            raise
        raise ValueError(f"{path}: damaged or not a result file ({_one_line(e)})") from None
    fmt = str(rec["format"]) if "format" in rec else None
    kind = str(rec["result"]) if "result" in rec else _kind_of_old(rec)
    if (fmt is not None and fmt != dataset.FORMAT) or kind not in RESULT_TYPES:
        raise ValueError(f"{path}: not a result file written by validation {sce.__version__} "
                         f"(format {fmt or 'unmarked'}, result {kind or 'unknown'})")
    if fmt is None and kind == "SampleResult" and "states" not in rec:
        n = int(rec["nmax"])
        rec["states"] = np.zeros((0, 2 * n + 1, n + 1), np.complex128)
    try:
        return RESULT_TYPES[kind].from_record(rec)
    except (ValueError, TypeError, KeyError) as e:
        raise ValueError(f"{path}: incomplete result file ({_one_line(e)})") from None
