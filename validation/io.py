"""Files of a `SimulationResult`: .npz (numpy) or .h5/.hdf5 (h5py, the optional extra [hdf5]).

One flat record: the run's parameters, seed, package version, ``lags``, ``shells``/``classes``
(the labels), ``shell_<q>`` and ``class_<q>`` for every statistic q of `Statistics`,
``mode_variance``, ``mode_variance_err``, ``mode_C``, with a control variate
``control_<q>`` for every field q of `validation.engine.control.ControlStatistics`, and
``summary_json`` (the --json summary; in HDF5 the root attribute of that name).
"""
from __future__ import annotations

import dataclasses
import io

import numpy as np

from sce.cli_util import dumps

from .engine.runner import write_atomic

__all__ = ["HDF5_SUFFIXES", "require_h5py", "flat_record", "save"]

HDF5_SUFFIXES = (".h5", ".hdf5")
_RUN_FIELDS = ("g", "nmax", "dt", "steps", "burn_in_steps", "realizations", "seed", "integrator",
               "dealias", "linear", "operator", "sample_every", "fit_window", "wall_seconds",
               "elapsed_seconds", "version")
_STATUS_FIELDS = ("converged", "message", "residual", "iterations")


def require_h5py():
    """The h5py module, or a ValueError saying how to get it."""
    try:
        import h5py  # noqa: PLC0415 -- optional extra [hdf5]
    except ImportError:
        raise ValueError('HDF5 output needs h5py: pip install ".[hdf5]" (or write .npz)') from None
    return h5py


def flat_record(res) -> dict:
    """{name: numpy array} of a SimulationResult (the module docstring's names)."""
    d = {k: getattr(res, k) for k in _RUN_FIELDS}
    d["fit_window"] = np.asarray(res.fit_window)
    d["shells"], d["classes"], d["lags"] = res.shell.labels, res.n2class.labels, res.lags
    for prefix, st in (("shell", res.shell), ("class", res.n2class)):
        for f in dataclasses.fields(st):
            if f.name != "labels":
                d[f"{prefix}_{f.name}"] = getattr(st, f.name)
    d["mode_variance"], d["mode_variance_err"], d["mode_C"] = res.mode.variance, res.mode.variance_err, res.mode.C
    if getattr(res, "control", None) is not None:
        d.update({f"control_{f.name}": getattr(res.control, f.name) for f in dataclasses.fields(res.control)})
    d.update({k: getattr(res, k) for k in _STATUS_FIELDS})
    d["summary_json"] = dumps(res.summary())
    return {k: np.asarray(v) for k, v in d.items()}


def save(res, path: str):
    """Write `flat_record(res)` to path: .h5/.hdf5 (one dataset per name, the summary as the root
    attribute 'summary_json'; needs h5py), else .npz. Atomically: a process killed while saving
    leaves the previous file or none, never a partial one (`validation.engine.runner.write_atomic`)."""
    arrays = flat_record(res)
    if str(path).endswith(HDF5_SUFFIXES):
        h5py = require_h5py()
        buf = io.BytesIO()
        with h5py.File(buf, "w") as f:
            f.attrs["summary_json"] = arrays.pop("summary_json").item()
            for k, v in arrays.items():
                f.create_dataset(k, data=v.item() if v.dtype.kind == "U" else v)
    else:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
    write_atomic(str(path), buf.getvalue())
