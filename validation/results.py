"""The result of each driver (`validation.drivers`): `SimulationResult` of a Langevin run,
`SampleResult` of an HMC run. Both carry their run's parameters, statistics per shell (round|n| =
k) and per exact |n|^2 class, the wall time and the package version, give the --json summary
(`summary`), their labelled view (`to_xarray`, an ``xarray.Dataset``) and write themselves to a
file (`save`; read back by `validation.load`). Their record (`to_record`, `from_record`) is the
flat ``{name: array}`` every file format holds (`validation.dataset`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from sce.cli_util import dumps, json_value

from . import dataset
from .io import RESULT_TYPES, save
from .engine.control import ControlSet, ControlStatistics
from .engine.lattice import CompactLattice
from .engine.measure import Statistics
from .initial import read_states
from .spec import RunParameters

__all__ = ["ModeStatistics", "SimulationResult", "StaticStatistics", "SampleResult", "Statistics",
           "ControlStatistics", "load_states"]


@dataclass(frozen=True)
class ModeStatistics:
    """Per mode, compact layout: <|xi_n|^2> with its standard error, and C_n at the lag times."""

    variance: np.ndarray
    variance_err: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class SimulationResult(RunParameters):
    """A Langevin run (`validation.simulate`): its parameters (`RunParameters`), the lag times
    ``lags``, statistics per shell (``shell``) and per |n|^2 class (``n2class``: variances, Γ_stat,
    Γ_dyn and the initial-slope Γ with errors), per mode (``mode``), the control variate's
    estimates (``control``, or None), wall time and version; ``converged``/``message`` say whether
    a target error was reached; ``extra`` holds the strategy's records (target, Richardson).

    Unlike the solvers' solutions (`sce.solution`) a run has no residual and no iteration count:
    its precision is the standard errors of its estimates (``*_err``), its size ``realizations``
    x ``steps``."""

    sample_every: int
    fit_window: tuple
    wall_seconds: float
    elapsed_seconds: float
    version: str
    lags: np.ndarray
    shell: Statistics
    n2class: Statistics
    mode: ModeStatistics
    converged: bool = True
    message: str = "ok"
    extra: dict = field(default_factory=dict)
    control: ControlStatistics | None = None

    def summary(self) -> dict:
        """The --json summary: run data, then per shell and per class the three Γ's with errors
        (strict JSON values: NaN -> None)."""
        def rows(key, st):
            return [{key: int(k), "gamma_static": a, "gamma_static_err": b, "gamma_dynamic": c,
                     "gamma_dynamic_err": d, "gamma_initial": e, "gamma_initial_err": h}
                    for k, a, b, c, d, e, h in zip(st.labels, st.gamma_static, st.gamma_static_err,
                                                   st.gamma_dynamic, st.gamma_dynamic_err,
                                                   st.gamma_initial, st.gamma_initial_err)]
        return json_value({
            "g": self.g, "nmax": self.nmax, "dt": self.dt, "steps": self.steps,
            "burn_in_steps": self.burn_in_steps, "realizations": self.realizations,
            "seed": self.seed, "integrator": self.integrator, "dealias": self.dealias,
            "linear": self.linear, "operator": self.operator, "fit_window": list(self.fit_window),
            "wall_seconds": self.wall_seconds, "version": self.version,
            **({"backend": self.extra["backend"]} if "backend" in self.extra else {}),
            **({"C_estimator": self.extra["C_estimator"]} if "C_estimator" in self.extra else {}),
            "shells": rows("n", self.shell), "classes": rows("n2", self.n2class),
            **({} if self.control is None else {"control": self.control.summary()})})

    _LAYOUT = {"shell": ("shell_", "shells"), "n2class": ("class_", "classes"), "mode": ("mode_", None),
               "control": ("control_", None)}
    #: entries of ``extra`` that are timings: not saved (a rerun with the same numbers saves the same record)
    _TIMINGS = ("chunk_step_seconds",)

    def to_record(self) -> dict:
        """The flat record of every result file (`validation.dataset`; also ``summary_json``):
        every field, ``extra`` without its timing ``chunk_step_seconds``."""
        return dict(dataset.encode(self, self._LAYOUT, self._TIMINGS), summary_json=np.asarray(dumps(self.summary())))

    @classmethod
    def from_record(cls, rec: dict) -> "SimulationResult":
        """The result of a record (`to_record`); ValueError naming a missing entry. A control
        variate of several classes (its ``control_K`` a list) comes back as a `ControlSet`."""
        rec, several = dict(rec), None
        if np.ndim(rec.get("control_K", 0)) == 1:
            several = ControlSet(**{f.name: np.asarray(rec.pop("control_" + f.name))
                                    for f in dataclasses.fields(ControlSet)})
        res = dataset.decode(cls, rec, cls._LAYOUT, _REGISTRY)
        return res if several is None else dataclasses.replace(res, control=several)

    def to_xarray(self):
        """The result as an ``xarray.Dataset`` (`validation.dataset.to_xarray`: dims shell, n2class,
        lag, mode_x/mode_y, control_lag; coords n, n2, t, nx, ny; units and long names; the run's
        parameters as attributes). Needs xarray (pip install 'sce[netcdf]')."""
        ds = dataset.to_xarray(self.to_record(), _mode_coords(self.nmax))
        ds.attrs["backend"] = self.extra.get("backend", "numpy")
        return ds

    def save(self, path: str):
        """Write the result to .npz, .h5/.hdf5 or .nc (see `validation.io`)."""

        save(self, path)


@dataclass(frozen=True)
class StaticStatistics:
    """Per shell (labels k) or class (labels |n|²): ⟨|ξ|²⟩ and Γ_stat with standard errors; from
    the sampler also the bulk effective sample size ``ess`` (in trajectories, all chains) and the
    rank-normalised split-R̂ ``rhat`` (`validation.engine.diagnostics`), else None."""

    labels: np.ndarray
    variance: np.ndarray
    variance_err: np.ndarray
    gamma_static: np.ndarray
    gamma_static_err: np.ndarray
    ess: np.ndarray | None = None
    rhat: np.ndarray | None = None


@dataclass(frozen=True)
class SampleResult:
    """A sampler run: parameters, statics, acceptance, the frozen ε and L, and τ_int.

    eps, nleap: the median over chains of the frozen values (``eps_chains``, ``nleap_chains`` per
    chain); tau_int, tau_int_err: per shell, the integrated autocorrelation time of the shell
    mean of |ξ_n|² in trajectories (`validation.engine.sampler.integrated_time`); states: the final
    state of each chain (R, 2n_max+1, n_max+1); rhat_max: the largest split-R̂ over the shells
    (NaN with too few trajectories), flagged: rhat_max is above
    `validation.engine.diagnostics.RHAT_THRESHOLD` or unknown (the errors are then not to be
    trusted)."""

    g: float
    nmax: int
    dealias: str
    linear: bool
    mass: str
    chains: int
    trajectories: int
    burn_in: int
    seed: int
    acceptance: float
    eps: float
    nleap: int
    eps_chains: np.ndarray
    nleap_chains: np.ndarray
    tau_int: np.ndarray
    tau_int_err: np.ndarray
    wall_seconds: float
    version: str
    shell: StaticStatistics
    n2class: StaticStatistics
    mode_variance: np.ndarray
    states: np.ndarray
    backend: str = "numpy"
    rhat_max: float = float("nan")
    flagged: bool = False

    def summary(self) -> dict:
        """The --json summary (strict JSON values: NaN -> None)."""
        def rows(key, st, extra=None):
            none = [None] * len(st.labels)
            out = [{key: int(k), "gamma_static": a, "gamma_static_err": b, "variance": c, "variance_err": d,
                    "ess": e, "rhat": r}
                   for k, a, b, c, d, e, r in zip(st.labels, st.gamma_static, st.gamma_static_err, st.variance,
                                                  st.variance_err, none if st.ess is None else st.ess,
                                                  none if st.rhat is None else st.rhat)]
            for r, e in zip(out, extra or ()):
                r.update(e)
            return out
        tau = [{"tau_int": t, "tau_int_err": e} for t, e in zip(self.tau_int, self.tau_int_err)]
        return json_value({
            "g": self.g, "nmax": self.nmax, "dealias": self.dealias, "linear": self.linear,
            "mass": self.mass, "chains": self.chains, "trajectories": self.trajectories,
            "burn_in": self.burn_in, "seed": self.seed, "acceptance": self.acceptance,
            "eps": self.eps, "nleap": self.nleap, "rhat_max": self.rhat_max, "flagged": bool(self.flagged),
            "wall_seconds": self.wall_seconds,
            "version": self.version, **({} if self.backend == "numpy" else {"backend": self.backend}),
            "shells": rows("n", self.shell, tau), "classes": rows("n2", self.n2class)})

    _LAYOUT = {"shell": ("shell_", "shell_labels"), "n2class": ("class_", "class_labels")}

    def to_record(self) -> dict:
        """The flat record of every result file (`validation.dataset`; also ``summary_json``)."""
        return dict(dataset.encode(self, self._LAYOUT), summary_json=np.asarray(dumps(self.summary())))

    @classmethod
    def from_record(cls, rec: dict) -> "SampleResult":
        """The result of a record (`to_record`); ValueError naming a missing entry."""
        return dataset.decode(cls, rec, cls._LAYOUT, _REGISTRY)

    def to_xarray(self):
        """The result as an ``xarray.Dataset`` (`validation.dataset.to_xarray`: dims shell, n2class,
        mode_x/mode_y, chain; coords n, n2, nx, ny; units and long names; the run's parameters as
        attributes). Needs xarray (pip install 'sce[netcdf]')."""
        return dataset.to_xarray(self.to_record(), _mode_coords(self.nmax))

    def save(self, path: str):
        """Write the result (every field, the chains' final states included) to .npz, .h5/.hdf5 or
        .nc (see `validation.io`)."""

        save(self, path)

    def save_states(self, path: str):
        """Write the states file (module docstring)."""
        np.savez(path, states=self.states, g=self.g, nmax=self.nmax, dealias=self.dealias, seed=self.seed)


_REGISTRY = {c.__name__: c for c in (Statistics, StaticStatistics, ModeStatistics, ControlStatistics)}


def _mode_coords(nmax):
    """(n_x, n_y) of the rows and columns of the compact layout."""
    lat = CompactLattice(int(nmax))
    return lat.kx.ravel().astype(np.int64), lat.ky.ravel().astype(np.int64)


def load_states(path: str) -> dict:
    """Read a states file: dict(states, g, nmax, dealias, seed); ValueError if it is not one."""
    d = read_states(path)
    n = int(d["nmax"])
    if d["states"].ndim != 3 or d["states"].shape[1:] != (2 * n + 1, n + 1):
        raise ValueError(f"{path}: states have shape {d['states'].shape}, not (R, {2 * n + 1}, {n + 1})")
    return dict(states=d["states"].astype(np.complex128), g=float(d["g"]), nmax=n,
                dealias=str(d["dealias"]), seed=int(d["seed"]))


RESULT_TYPES.update(SimulationResult=SimulationResult, SampleResult=SampleResult)
