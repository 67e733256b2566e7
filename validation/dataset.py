"""The one record of a result (`validation.results`) that every file format holds, and its
labelled view as an ``xarray.Dataset``.

A record is a flat ``{name: numpy array}``: the result's scalar fields under their own names, each
statistic q of a nested table under ``<prefix>q`` (``shell_``, ``class_``, ``mode_``, ``control_``),
the labels of the shells and classes, ``extra_json`` (the strategy's records, tagged JSON that
rebuilds arrays and nested tables exactly), ``format`` (`FORMAT`) and ``result`` (the class name).
`encode` and `decode` go between a result and its record; `to_xarray` and `from_xarray` between a
record and a Dataset with named dimensions (``shell``, ``n2class``, ``lag``, ``mode_x``/``mode_y``,
``chain``, ``control_lag``), coordinates (``n``, ``n2``, ``t``, ``nx``, ``ny``, ``control_t``), CF
``units`` and ``long_name`` on every variable and the run's scalars as global attributes.

All quantities are in the bar units of eq:langevin equ nondim (lengths in units of the sheet,
times in units of the bare relaxation time), hence dimensionless: CF unit "1".
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

__all__ = ["FORMAT", "UNITS_CONVENTION", "encode", "decode", "describe", "to_xarray", "from_xarray",
           "require_xarray"]

#: the value of the ``format`` entry of every result file (the reader's check)
FORMAT = "sce.validation.result/1"
UNITS_CONVENTION = "bar units (eq:langevin equ nondim): every quantity is dimensionless"

# the coordinates: record name -> (dimension, coordinate name, long name)
_COORDS = {
    "shells": ("shell", "n", "shell k = round(|n|)"),
    "shell_labels": ("shell", "n", "shell k = round(|n|)"),
    "classes": ("n2class", "n2", "exact |n|^2 class"),
    "class_labels": ("n2class", "n2", "exact |n|^2 class"),
    "lags": ("lag", "t", "lag time of the correlation C(t)"),
    "control_lags": ("control_lag", "control_t", "lag time of the control-variate correlation"),
}
_GROUPS = {"shell_": ("shell", "per shell"), "class_": ("n2class", "per |n|^2 class"),
           "mode_": (("mode_x", "mode_y"), "per mode (compact rfft layout)")}
_QUANTITIES = {
    "variance": "<|xi_n|^2>, averaged over the modes",
    "gamma_static": "static rate Gamma_stat = 1/(2<|xi_n|^2>) (eq:Gamma static)",
    "gamma_dynamic": "dynamic rate Gamma_dyn, fit of ln C over the fit window",
    "gamma_initial": "initial decay rate -dC/dt(0+)",
    "C": "normalised time correlation C(t)",
    "tau_int": "integrated autocorrelation time of the shell mean of |xi_n|^2, in trajectories",
    "plain_C": "normalised time correlation C(t), plain estimate",
    "plain_gamma_static": "static rate Gamma_stat, plain estimate",
    "plain_gamma_dynamic": "dynamic rate Gamma_dyn, plain estimate",
    "variance_ratio": "var(P_xi - P_y)/var(P_xi) at the lag nearest 1/Gamma_stat",
    "rate": "rate of the companion Ornstein-Uhlenbeck process",
    "K": "|n|^2 class of the control variate",
    "eps_chains": "frozen leapfrog step of each chain",
    "nleap_chains": "frozen leapfrog steps per trajectory of each chain",
    "states_real": "final state of each chain, real part (compact rfft layout)",
    "states_imag": "final state of each chain, imaginary part (compact rfft layout)",
}


def require_xarray():
    """The xarray module, or a ValueError saying how to get it."""
    try:
        import xarray  # noqa: PLC0415 -- optional extra [netcdf]
    except ImportError:
        raise ValueError("netCDF and to_xarray need xarray: pip install 'sce[netcdf]'") from None
    return xarray


# ------------------------------------------------------------------------------------------------
# result <-> record
def _tag(x):
    """A JSON value of x: arrays and dataclasses tagged so that `_untag` rebuilds them exactly."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {"__dataclass__": type(x).__name__, "fields": {f.name: _tag(getattr(x, f.name))
                                                                for f in dataclasses.fields(x)}}
    if isinstance(x, np.ndarray):
        return {"__ndarray__": x.ravel().tolist(), "dtype": x.dtype.str, "shape": list(x.shape)}
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {str(k): _tag(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_tag(v) for v in x]
    return x


def _untag(x, registry):
    if isinstance(x, dict):
        if "__ndarray__" in x:
            return np.array(x["__ndarray__"], dtype=np.dtype(x["dtype"])).reshape(x["shape"])
        if "__dataclass__" in x:
            return registry[x["__dataclass__"]](**{k: _untag(v, registry) for k, v in x["fields"].items()})
        return {k: _untag(v, registry) for k, v in x.items()}
    if isinstance(x, list):
        return [_untag(v, registry) for v in x]
    return x


def _type_name(f) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return t.split("|")[0].strip().removeprefix("np.")


def encode(res, layout: dict, timings=()) -> dict:
    """The record of a result dataclass. layout: {field: (prefix, labels name)} for the nested
    tables (labels name None: the table has no labels field); every other field is stored under
    its own name, ``extra`` as ``extra_json`` without its entries named in `timings` (so that two
    runs with the same numbers have the same record but for their wall_seconds, elapsed_seconds
    and summary_json)."""
    d = {"format": FORMAT, "result": type(res).__name__}
    for f in dataclasses.fields(res):
        v = getattr(res, f.name)
        if f.name in layout:
            prefix, labels = layout[f.name]
            if v is not None:
                d.update({(labels if s.name == "labels" else prefix + s.name): getattr(v, s.name)
                          for s in dataclasses.fields(v)})
        elif f.name == "extra":
            d["extra_json"] = json.dumps(_tag({k: x for k, x in v.items() if k not in timings}))
        else:
            d[f.name] = v
    return {k: np.asarray(v) for k, v in d.items()}


_CAST = {"float": float, "int": int, "bool": bool, "str": str}


def _value(f, v, registry):
    t = _type_name(f)
    if t in _CAST:
        return _CAST[t](np.asarray(v).item())
    if t == "tuple":
        return tuple(float(x) for x in np.asarray(v).ravel())
    if t == "dict":
        return _untag(json.loads(str(np.asarray(v).item())), registry)
    return np.asarray(v)


def decode(cls, rec: dict, layout: dict, registry: dict):
    """The result of class `cls` from its record (`encode`); registry: {class name: class} of the
    nested tables. Fields missing from the record (files of older versions) keep their defaults;
    a missing required one is a ValueError naming it."""
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name in layout:
            prefix, labels = layout[f.name]
            sub = registry[_type_name(f)]
            names = {s.name: (labels if s.name == "labels" else prefix + s.name) for s in dataclasses.fields(sub)}
            required = [s for s in dataclasses.fields(sub) if s.default is dataclasses.MISSING]
            if all(names[s.name] in rec for s in required):  # optional columns of older files keep their defaults
                kw[f.name] = sub(**{s.name: _value(s, rec[names[s.name]], registry) for s in dataclasses.fields(sub)
                                    if names[s.name] in rec})
            elif f.default is not dataclasses.MISSING:
                kw[f.name] = f.default
            else:
                raise ValueError(f"no {f.name} table (entries {prefix}*)")
        else:
            key = "extra_json" if f.name == "extra" else f.name
            if key in rec:
                kw[f.name] = _value(f, rec[key], registry)
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ValueError(f"no entry {key!r}")
    return cls(**kw)


# ------------------------------------------------------------------------------------------------
# record <-> xarray.Dataset
def describe(name: str, ndim: int) -> tuple | None:
    """(dims, long_name) of the record entry `name` as a Dataset variable, or None for an entry
    that is a global attribute (a scalar of the run) or a coordinate."""
    if name in _COORDS or name in ("format", "result", "extra_json", "summary_json", "fit_window"):
        return None
    err = name.endswith("_err")
    base = name[:-4] if err else name
    for prefix, (dim, where) in _GROUPS.items():
        if base.startswith(prefix):
            q = base[len(prefix):]
            dims = dim if isinstance(dim, tuple) else (dim,)
            if q == "C":
                dims = ("lag",) + dims
            long = f"{_QUANTITIES.get(q, q)}, {where}"
            return dims, ("standard error of " + long) if err else long
    if base.startswith("control_"):
        q = base[len("control_"):]
        if ndim == 0 and q not in ("gamma_static", "gamma_dynamic", "plain_gamma_static", "plain_gamma_dynamic",
                                   "variance_ratio", "rate", "K"):
            return None
        long = f"{_QUANTITIES.get(q, q)}, control variate"
        return ("control_lag",) * ndim, ("standard error of " + long) if err else long
    if base in ("tau_int",):
        long = f"{_QUANTITIES[base]}, per shell"
        return ("shell",), ("standard error of " + long) if err else long
    if base in ("eps_chains", "nleap_chains"):
        return ("chain",), _QUANTITIES[base]
    if ndim == 0:
        return None
    return tuple(f"{name}_dim{i}" for i in range(ndim)), name


def to_xarray(rec: dict, lattice_coords: tuple | None = None):
    """The labelled Dataset of a record (module docstring). lattice_coords: (nx, ny), the mode
    coordinates of the compact layout. Complex ``states`` become ``states_real``/``states_imag``;
    booleans become 0/1 integers in the attributes (netCDF has no boolean attribute)."""
    xr = require_xarray()
    rec = dict(rec)
    if "states" in rec:
        s = rec.pop("states")
        rec["states_real"], rec["states_imag"] = s.real.copy(), s.imag.copy()
    coords, data, attrs = {}, {}, {"Conventions": "CF-1.8", "units_convention": UNITS_CONVENTION}
    # the control variate of several classes (a ControlSet): one row per class, its lags per row
    several = "control_lags" in rec and np.ndim(rec["control_lags"]) == 2
    for k, v in rec.items():
        if several and k.startswith("control_"):
            if k == "control_K":
                coords["control_n2"] = ("control_class", v, {"units": "1", "long_name": "|n|^2 class of the control variate"})
            else:
                dims = ("control_class",) + ("control_lag",) * (v.ndim - 1)
                what = "lag time of the control-variate correlation" if k == "control_lags" else (describe(k, 0) or (0, k))[1]
                (coords if k == "control_lags" else data)["control_t" if k == "control_lags" else k] = (
                    dims, v, {"units": "1", "long_name": what})
            continue
        if k in _COORDS:
            dim, name, long = _COORDS[k]
            coords[name] = (dim, v, {"units": "1", "long_name": long})
            continue
        spec = describe(k, v.ndim)
        if spec is None:
            if k != "summary_json":
                attrs[k] = (int(v) if v.dtype == bool else v.item() if v.ndim == 0 else v)
            continue
        dims, long = spec
        if k.startswith("states_"):
            dims = ("chain", "mode_x", "mode_y")
        data[k] = (dims, v, {"units": "1", "long_name": long})
    if lattice_coords is not None:
        nx, ny = lattice_coords
        coords["nx"] = ("mode_x", np.asarray(nx), {"units": "1", "long_name": "wavenumber n_x (FFT order)"})
        coords["ny"] = ("mode_y", np.asarray(ny), {"units": "1", "long_name": "wavenumber n_y"})
    return xr.Dataset(data, coords=coords, attrs=attrs)


def from_xarray(ds) -> dict:
    """The record of a Dataset written by `to_xarray` (the inverse: coordinates back to labels,
    ``states_real``/``states_imag`` back to complex ``states``, attributes back to entries)."""
    rec = {k: np.asarray(v) for k, v in ds.attrs.items() if k not in ("Conventions", "units_convention")}
    kind = str(rec.get("result", ""))
    for k, (dim, name, _) in _COORDS.items():
        sample_labels = k in ("shell_labels", "class_labels")
        if name in ds.coords and sample_labels == (kind == "SampleResult"):
            rec[k] = np.asarray(ds[name].values)
    if "control_n2" in ds.coords:  # the control variate of several classes
        rec["control_K"] = np.asarray(ds["control_n2"].values)
        rec["control_lags"] = np.asarray(ds["control_t"].values)
    for k, v in ds.data_vars.items():
        rec[k] = np.asarray(v.values)
    if "states_real" in rec:
        rec["states"] = rec.pop("states_real") + 1j * rec.pop("states_imag")
    return rec
