"""The public API of the equilibrium sampler: `sample` -> `SampleResult`.

Samples the equilibrium density ∝ exp(-2E) of eq:langevin equ nondim with exact dealiasing
(docs/numerics.md, "Gradient flow and equilibrium") by Metropolis-corrected Hybrid Monte Carlo
(`validation.engine.sampler`: mass 4Γ_n of the screened theory by default, leapfrog, ε and L
tuned in the burn-in, then frozen) and
measures Γ_stat = 1/(2⟨|ξ_n|²⟩) (eq:Gamma static) per shell (round|n| = k) and per exact |n|² class
with standard errors from the spread of R independent chains -- the static fields of
`validation.simulate`, without time-step bias.

>>> from validation import sample
>>> res = sample(g=0.5, nmax=8, chains=4, trajectories=2000, seed=1)      # doctest: +SKIP
>>> res.shell.gamma_static[0], res.shell.gamma_static_err[0], res.tau_int[0]   # doctest: +SKIP

Chains run through any ``concurrent.futures.Executor`` (``executor``; else ``workers`` > 1 starts a
process pool) via `validation.engine.runner`; chain r is seeded by SeedSequence(seed).spawn(R)[r],
so results do not depend on the executor or the number of workers, and a run resumed from its
``checkpoint`` directory ends with the numbers of an uninterrupted one.

``target_error=E``: after the burn-in the chains run in checkpointed segments of `SEGMENT`
trajectories until the relative standard error of Γ_stat at shell ``target_shell`` is <= E (or
``trajectories`` per chain are done, the cap); after the first segment (the pilot) the estimated
cost -- seconds per trajectory × trajectories still needed, assuming the error falls as 1/√T --
goes to ``log``.

States file (``SampleResult.save_states``, ``--save-states``): an .npz with ``states``, complex128
of shape (R, 2n_max+1, n_max+1), the final state of each chain in the compact rfft layout of
`validation.engine.lattice` (docs/numerics.md, "rfft layout weights"; the R chains are independent
equilibrium samples), and the scalars ``g``, ``nmax``, ``dealias``, ``seed``.

``backend`` (`validation.engine.backend`: "numpy", the default, "cupy", "torch",
"array_api_strict" or "auto"): the chains' state, leapfrog, kinetic energy and accept step on
that library's device; the momenta and accept uniforms come from each chain's generator (numpy:
PCG64; any other backend: Philox from the same SeedSequence child), so a backend is reproducible
on its own and agrees with numpy statistically, not bit for bit. Results and states are numpy
on the host; the backend is part of the checkpoints' identity unless numpy, and of the result
(``backend``, in the JSON summary when not numpy).
"""
from __future__ import annotations

import math
import tempfile
import time
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np

import sce
from sce.checks import check_scale
from sce.cli_util import json_value
from sce.kernel import solve_memory
from sce.lattice import SOLVE_ARRAYS
from sce.screened_lattice import SCREENED_ARRAYS

from .api import _BYTES_MODEL, _BYTES_STEP, available_memory
from .engine import sampler
from .engine.backend import run_backend
from .engine.lattice import CompactLattice
from .engine.model import grid_size
from .engine.measure import static_statistics
from .engine.runner import make_executor, progress_bar, run_tasks
from .initial import read_states

__all__ = ["sample", "SampleResult", "StaticStatistics", "load_states", "memory_estimate", "SEGMENT"]

#: trajectories per chain per segment (checkpoints, target-error checks)
SEGMENT = 100
#: the most leapfrog steps per trajectory a run accepts (given, or from a given ε)
MAX_NLEAP = 10**6


@dataclass(frozen=True)
class StaticStatistics:
    """Per shell (labels k) or class (labels |n|²): ⟨|ξ|²⟩ and Γ_stat with standard errors."""

    labels: np.ndarray
    variance: np.ndarray
    variance_err: np.ndarray
    gamma_static: np.ndarray
    gamma_static_err: np.ndarray


@dataclass(frozen=True)
class SampleResult:
    """A sampler run: parameters, statics, acceptance, the frozen ε and L, and τ_int.

    eps, nleap: the median over chains of the frozen values (``eps_chains``, ``nleap_chains`` per
    chain); tau_int, tau_int_err: per shell, the integrated autocorrelation time of the shell
    mean of |ξ_n|² in trajectories (`validation.engine.sampler.integrated_time`); states: the final
    state of each chain (R, 2n_max+1, n_max+1)."""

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

    def summary(self) -> dict:
        """The --json summary (strict JSON values: NaN -> None)."""
        def rows(key, st, extra=None):
            out = [{key: int(k), "gamma_static": a, "gamma_static_err": b, "variance": c, "variance_err": d}
                   for k, a, b, c, d in zip(st.labels, st.gamma_static, st.gamma_static_err,
                                            st.variance, st.variance_err)]
            for r, e in zip(out, extra or ()):
                r.update(e)
            return out
        tau = [{"tau_int": t, "tau_int_err": e} for t, e in zip(self.tau_int, self.tau_int_err)]
        return json_value({
            "g": self.g, "nmax": self.nmax, "dealias": self.dealias, "linear": self.linear,
            "mass": self.mass, "chains": self.chains, "trajectories": self.trajectories,
            "burn_in": self.burn_in, "seed": self.seed, "acceptance": self.acceptance,
            "eps": self.eps, "nleap": self.nleap, "wall_seconds": self.wall_seconds,
            "version": self.version, **({} if self.backend == "numpy" else {"backend": self.backend}),
            "shells": rows("n", self.shell, tau), "classes": rows("n2", self.n2class)})

    def save(self, path: str):
        """Write the result (parameters, per-mode variances, shell and class statics, τ_int) to .npz."""
        arrays = {f"{name}_{f}": getattr(st, f) for name, st in (("shell", self.shell), ("class", self.n2class))
                  for f in ("labels", "variance", "variance_err", "gamma_static", "gamma_static_err")}
        np.savez(path, **arrays, mode_variance=self.mode_variance, tau_int=self.tau_int,
                 tau_int_err=self.tau_int_err, eps_chains=self.eps_chains, nleap_chains=self.nleap_chains,
                 **{k: getattr(self, k) for k in ("g", "nmax", "dealias", "linear", "mass", "chains",
                                                  "trajectories", "burn_in", "seed", "acceptance", "eps",
                                                  "nleap", "wall_seconds", "version")})

    def save_states(self, path: str):
        """Write the states file (module docstring)."""
        np.savez(path, states=self.states, g=self.g, nmax=self.nmax, dealias=self.dealias, seed=self.seed)


def load_states(path: str) -> dict:
    """Read a states file: dict(states, g, nmax, dealias, seed); ValueError if it is not one."""
    d = read_states(path)
    n = int(d["nmax"])
    if d["states"].ndim != 3 or d["states"].shape[1:] != (2 * n + 1, n + 1):
        raise ValueError(f"{path}: states have shape {d['states'].shape}, not (R, {2 * n + 1}, {n + 1})")
    return dict(states=d["states"].astype(np.complex128), g=float(d["g"]), nmax=n,
                dealias=str(d["dealias"]), seed=int(d["seed"]))


def _bad(msg):
    raise ValueError(msg)


def _check_int(name, x, lo):
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < lo:
        _bad(f"{name} must be an integer >= {lo}, got {x!r}")
    return int(x)


def memory_estimate(nmax: int, chains: int, trajectories: int, burn_in: int, workers: int, mass: str,
                    linear: bool) -> int:
    """Bytes a sampler run needs, from its array sizes: every chain's state (field, variance sums,
    the shell series of its measured trajectories, twice while a segment is joined) held by the
    driver; in each busy process a chain's state three times (in, its working copy, out), the
    model's fixed arrays and the leapfrog's scratch arrays on the M x M grid and the shell and class
    averaging matrices (also in the driver); the lattice solve of the mass matrix (none for the
    linear model)."""
    M = grid_size(nmax, "exact")
    nm = (2 * nmax + 1) * (nmax + 1)
    state = nm * (16 + 8) + 2 * 8 * nmax * (trajectories + burn_in)
    procs = min(workers, chains)
    averaging = 8 * nm * (2 * nmax**2 + 1 + nmax)  # classes: at most 2 nmax^2 + 1 values of |n|^2
    solve = 0 if linear else solve_memory(nmax, SCREENED_ARRAYS if mass == "scsa" else SOLVE_ARRAYS)
    return int(chains * state + procs * (3 * state + (_BYTES_STEP + _BYTES_MODEL) * M * M + averaging)
               + averaging + solve)


#: the largest mode variance the linear model may have: its square (the errors' second moments)
#: must stay a finite float64
MAX_LINEAR_VARIANCE = 1e150


def _check_args(g, nmax, chains, trajectories, burn_in, seed, workers, mass, eps, nleap, dealias, linear,
                target_error, target_shell, backend):
    if not isinstance(g, (int, float, np.floating, np.integer)) or isinstance(g, bool) \
            or not math.isfinite(g) or g < 0:
        _bad(f"g must be a finite number >= 0, got {g!r}")
    _check_int("nmax", nmax, 1)
    for name, x, lo in (("chains", chains, 1), ("trajectories", trajectories, 1), ("burn_in", burn_in, 0),
                        ("seed", seed, 0), ("workers", workers, 1)):
        _check_int(name, x, lo)
    check_scale(g, nmax)
    if dealias != "exact":
        _bad(f"the sampler needs dealias='exact' (the aliased force is not a gradient), got {dealias!r}")
    if mass not in sampler.MASSES:
        _bad(f"mass must be one of {list(sampler.MASSES)}, got {mass!r}")
    if eps is not None and not (isinstance(eps, (int, float, np.floating)) and math.isfinite(eps) and eps > 0):
        _bad(f"eps must be a finite number > 0, got {eps!r}")
    if nleap is not None:
        if _check_int("nleap", nleap, 1) > MAX_NLEAP:
            _bad(f"nleap must be at most {MAX_NLEAP} leapfrog steps per trajectory, got {nleap}")
    elif eps is not None and sampler.TRAJECTORY_LENGTH / eps > MAX_NLEAP:
        _bad(f"eps = {eps:g} means ceil((π/2)/eps) > {MAX_NLEAP} leapfrog steps per trajectory: "
             "give a larger eps, or nleap")
    if linear and g == 0:
        _bad("the linear model needs g > 0 (g = 0 has no stationary state)")
    if linear and 0.5 / MAX_LINEAR_VARIANCE > g:
        _bad(f"the linear model's variance 1/(2 g |n|^4) at |n| = 1 must stay below {MAX_LINEAR_VARIANCE:g} "
             f"(its square enters the errors, in float64), so g >= {0.5 / MAX_LINEAR_VARIANCE:g}; got {g!r}")
    if eps is None and burn_in < 2:
        _bad("tuning eps needs burn_in >= 2 trajectories (or give eps)")
    if target_error is not None:
        if not (isinstance(target_error, (int, float, np.floating)) and math.isfinite(target_error)
                and target_error > 0):
            _bad(f"target_error must be a finite number > 0, got {target_error!r}")
        if chains < 2:
            _bad("target_error needs chains >= 2 (the error is the spread of the chains)")
    _check_int("target_shell", target_shell, 1)
    if target_shell > nmax:
        _bad(f"target_shell must be <= nmax = {nmax}, got {target_shell}")
    need, have = memory_estimate(int(nmax), int(chains), int(trajectories), int(burn_in), int(workers), mass,
                                 bool(linear)), available_memory()
    if need > have:
        gib = f"about {need / 2**30:.3g}" if need < 1e300 else "more than 1e290"  # an int beyond float64
        _bad(f"the run needs {gib} GiB of memory (grid {grid_size(int(nmax), 'exact')}^2, {chains} chains of "
             f"{trajectories} + {burn_in} trajectories) but {have / 2**30:.3g} GiB is available: lower nmax, "
             "chains or trajectories")
    return run_backend(backend, workers)


def _relative_error(states: list, lat: CompactLattice, k: int) -> float:
    """The current relative standard error of Γ_stat at shell k (NaN before two measured chains)."""
    if len(states) < 2 or min(s["nsamp"] for s in states) == 0:
        return float("nan")
    v, ve, _, _ = static_statistics(sampler.chain_variances(states), lat.shell_matrix[k - 1:k])
    return float(ve[0] / v[0])


def _result(spec, states, wall, mass, linear) -> SampleResult:
    lat = CompactLattice(spec["nmax"])
    var = sampler.chain_variances(states)
    st = {}
    for name, labels, mat in (("shell", lat.shells, lat.shell_matrix), ("class", lat.classes, lat.class_matrix)):
        st[name] = StaticStatistics(labels, *static_statistics(var, mat))
    tau, tau_err = sampler.integrated_time(np.stack([s["series"] for s in states]))
    eps_c = np.array([float(s["eps"]) for s in states])
    nleap_c = np.array([int(s["nleap"]) for s in states])
    nsamp = sum(int(s["nsamp"]) for s in states)
    return SampleResult(
        g=spec["g"], nmax=spec["nmax"], dealias=spec["dealias"], linear=linear, mass=mass,
        chains=len(states), trajectories=int(states[0]["nsamp"]), burn_in=spec["burn_in"], seed=spec["seed"],
        acceptance=float(sum(int(s["accepted"]) for s in states) / max(1, nsamp)),
        eps=float(np.median(eps_c)), nleap=int(np.median(nleap_c)), eps_chains=eps_c, nleap_chains=nleap_c,
        tau_int=tau, tau_int_err=tau_err, wall_seconds=wall, version=sce.__version__,
        shell=st["shell"], n2class=st["class"], mode_variance=var.mean(0).reshape(lat.shape),
        states=np.stack([s["q"][0] for s in states]), backend=spec["backend"])


def sample(g, nmax, *, chains=4, trajectories=1000, burn_in=200, seed=0, executor: Executor | None = None,
           workers=1, checkpoint=None, target_error=None, target_shell=1, mass="scsa", eps=None, nleap=None,
           dealias="exact", linear=False, progress=False, log=None, segment=SEGMENT,
           stop_after_segments=None, backend="numpy") -> SampleResult | None:
    """Sample exp(-2E) with R = `chains` HMC chains and measure the statics (module docstring).

    trajectories: measured trajectories per chain after `burn_in` (with target_error: the cap).
    eps, nleap: fixed leapfrog step and steps (default: tuned in the burn-in; nleap given alone is
    kept while ε is tuned). mass: 4Γ_n with "scsa" (the screened lattice theory's rates, the
    default: fewer force evaluations per independent sample than "sce" at g = 0.01, n_max = 20,
    benchmarks/bench_sampler.py --masses) or "sce" (eq:disc integ eq). progress: a tqdm bar on stderr with the current relative
    standard error of shell `target_shell` and an ETA. log: a callable receiving text lines (the
    target-error cost estimate). segment: trajectories per checkpointed segment; stop_after_segments
    (for tests of resume): stop as if interrupted (see
    `validation.engine.runner.run_tasks`; a stopped run returns None). backend: the array backend
    of the chains (module docstring; a missing library is a ValueError).
    """
    backend = _check_args(g, nmax, chains, trajectories, burn_in, seed, workers, mass, eps, nleap, dealias,
                          linear, target_error, target_shell, backend)
    _check_int("segment", segment, 1)
    spec = dict(g=float(g), nmax=int(nmax), dealias=dealias, linear=bool(linear), mass=mass, seed=int(seed),
                realizations=int(chains), eps=None if eps is None else float(eps),
                nleap=None if nleap is None else int(nleap), burn_in=int(burn_in), tune=True, backend=backend)
    lat = CompactLattice(spec["nmax"])
    R, burn, seg = spec["realizations"], spec["burn_in"], int(segment)
    own = executor is None
    ex, close = make_executor(int(workers), tasks=R) if own else (executor, lambda: None)
    tmp = None
    if checkpoint is None and target_error is not None:  # the segments need somewhere to live
        tmp = tempfile.TemporaryDirectory(prefix="sample-")
        checkpoint = tmp.name
    bar = progress_bar(R * (burn + trajectories), "sample", bool(progress))
    t0 = time.perf_counter()

    def on_progress(states):
        bar.update(sum(s["step"] for s in states) - bar.n)
        err = _relative_error(states, lat, target_shell)
        if math.isfinite(err):
            bar.set_postfix_str(f"rel. err. Γ_{target_shell} {err:.2%}", refresh=False)

    def run_to(total, stop=None):
        return run_tasks(spec, sampler.init_chain, sampler.run_chain, R, total, seg, executor=ex,
                         checkpoint=checkpoint, on_progress=on_progress, stop_after_segments=stop)

    try:
        if target_error is None:
            states = run_to(burn + trajectories, stop_after_segments)
        else:
            total = burn + min(seg, trajectories)
            states = run_to(total)
            t_traj = sum(s["seconds"] for s in states) / (R * total)  # one chain's trajectory
            err = _relative_error(states, lat, target_shell)
            # the ratio capped at √trajectories (where need is the cap anyway): its square stays a float
            need = min(trajectories, math.ceil((total - burn) * min(err / target_error, math.sqrt(trajectories)) ** 2)) \
                if math.isfinite(err) else trajectories
            if log:
                wall = t_traj * R * max(0, need - (total - burn)) / min(int(workers), R)
                log(f"sample: pilot of {total - burn} trajectories per chain: relative error of Γ_stat "
                    f"at shell {target_shell} {err:.3g}; ~{need} trajectories per chain needed for "
                    f"{target_error:g}: estimated {wall:.3g} s more ({t_traj:.3g} s per trajectory "
                    f"× {R} chains, workers = {min(int(workers), R)})")
            bar.reset(total=R * (burn + max(need, total - burn)))
            while not (err <= target_error) and total < burn + trajectories:
                total = min(total + seg, burn + trajectories)
                states = run_to(total)
                err = _relative_error(states, lat, target_shell)
    finally:
        bar.close()
        if own:
            close()
    if states is None:
        return None
    res = _result(spec, states, time.perf_counter() - t0, mass, bool(linear))
    if tmp is not None:
        tmp.cleanup()
    return res
