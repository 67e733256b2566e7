"""The driver contract: how a run of independent tasks becomes a result, for every driver.

A driver is a stateless object (like scipy's ``OdeSolver`` subclasses, one per method) with

    tasks(spec) -> int                   independent tasks (Langevin: chunks of realizations; HMC: chains)
    total(spec) -> int                   steps each task is advanced to (time steps; trajectories)
    default_segment(spec) -> int         steps per checkpointed segment; check_segment(n) refuses a bad one
    init(spec, i, **options) -> state    task i's initial state (options: e.g. initial states, offset)
    advance(spec, state, n) -> state     n more steps; advance(a) then advance(b) == advance(a + b)
    work(states) -> float                progress units done (realization-steps; trajectories)
    prepare(spec, checkpoint, **options) what a checkpoint directory must record before the run
    finalize(spec, states, executor) -> data   the per-realization arrays of the finished tasks
    merge(parts) -> data                 the data of independent runs, in realization order
    reduce(spec, data, **options) -> result    the result object (`validation.results`)
    precision(result, target) -> float   the relative standard error of the target quantity

`execute` is the one entry that runs any driver over an executor (any ``concurrent.futures``
executor, or a process pool of ``workers``), checkpoints (`validation.engine.runner.run_tasks`:
atomic, checksummed, bit-identical resumes) and one progress bar; the strategies over it (a
target error, Richardson extrapolation in dt: `validation.strategies`) are written once for
both drivers. Specs are frozen (`validation.spec`): the same spec gives the same numbers whatever
the executor, the number of workers or the interruptions.
"""
from __future__ import annotations

import functools
from concurrent.futures import Executor

import numpy as np

import sce

from .engine import diagnostics, ensemble, sampler
from .engine import trackers as TR
from .engine.lattice import CompactLattice
from .engine.runner import InlineExecutor, process_pool, progress_bar, run_tasks
from .results import ModeStatistics, SampleResult, SimulationResult, StaticStatistics

__all__ = ["execute", "Langevin", "HMC", "LANGEVIN", "HMC_DRIVER"]


def execute(driver, spec, *, executor: Executor | None = None, workers: int = 1, checkpoint=None,
            progress=False, segment=None, stop_after_segments=None, total=None, on_states=None, **options):
    """Run every task of `spec` to `total` steps (default ``driver.total(spec)``) and return
    ``driver.finalize``'s data, or None if stopped by stop_after_segments (testing aid:
    `validation.engine.runner.run_tasks`).

    executor: any Executor (results do not depend on it); else ``workers`` > 1 starts a process
    pool of at most ``tasks`` processes (a fork-started pool starts all of its workers at once),
    workers = 1 runs in-process. progress: True for a bar on stderr, or a callable receiving the
    work done (``driver.work``). on_states: a callable receiving the tasks' states after each
    segment (e.g. a target-error check's live estimate). options go to ``driver.init`` and
    ``driver.prepare``.
    """
    ntasks = driver.tasks(spec)
    total = driver.total(spec) if total is None else int(total)
    segment = driver.default_segment(spec) if segment is None else driver.check_segment(segment)
    own = executor is None and workers > 1
    ex = executor or (process_pool(min(workers, ntasks)) if workers > 1 else InlineExecutor())
    bar = None if callable(progress) else progress_bar(driver.total_work(spec, total), driver.label, bool(progress))
    report = progress if callable(progress) else (lambda done: bar.update(done - bar.n))

    def on_progress(states):
        report(driver.work(states))
        if on_states is not None:
            on_states(states)

    if checkpoint:
        driver.prepare(spec, checkpoint, **options)
    init = functools.partial(driver.init, **options) if options else driver.init
    try:
        states = run_tasks(spec, init, driver.advance, ntasks, total, segment, executor=ex,
                           checkpoint=checkpoint, on_progress=on_progress,
                           stop_after_segments=stop_after_segments)
        return None if states is None else driver.finalize(spec, states, ex)
    finally:
        if bar is not None:
            bar.close()
        if own:
            ex.shutdown(cancel_futures=True)


# ------------------------------------------------------------------------------------------------
class Langevin:
    """The Langevin ensemble of eq:langevin equ nondim (`validation.engine.ensemble`): a task is a
    chunk of ``spec.batch`` realizations advanced in time steps; init options ``initial``
    (`validation.initial.InitialStates`) and ``offset`` (the first realization's number)."""

    name, label = "langevin", "simulate"
    #: per-realization pair sums of the control variate (`validation.engine.control`)
    CONTROL_PER_REAL = tuple(k[len("ctl_"):] for k in TR.TRACKERS["control"].per_realization)
    #: every data key of the control variate's tracker
    CONTROL_KEYS = TR.TRACKERS["control"].keys
    #: the per-realization arrays of the data, concatenated by `merge`
    PER_REALIZATION = tuple(k for t in TR.TRACKERS.values() for k in t.per_realization)

    @staticmethod
    def tasks(spec) -> int:
        return -(-spec.realizations // spec.batch)

    @staticmethod
    def total(spec) -> int:
        return spec.total_steps

    @staticmethod
    def total_work(spec, total) -> float:
        return total * spec.realizations

    @staticmethod
    def work(states) -> float:
        return sum(s["step"] * s["count"] for s in states)

    default_segment = staticmethod(ensemble.default_segment)

    @staticmethod
    def check_segment(segment) -> int:
        if segment % ensemble.NOISE_BLOCK:
            raise ValueError(f"segment must be a multiple of {ensemble.NOISE_BLOCK}")
        return segment

    @staticmethod
    def init(spec, i, initial=None, offset=0):
        return ensemble.init_task(spec, i, initial=initial, offset=int(offset))

    advance = staticmethod(ensemble.run_segment)

    @staticmethod
    def prepare(spec, checkpoint, initial=None, offset=0):
        ensemble.check_initial_marker(checkpoint, initial)

    @staticmethod
    def finalize(spec, states, executor) -> dict:
        """Every tracker's arrays of the chunks (`validation.engine.trackers`), realizations in order."""
        finals = list(executor.map(ensemble.finalize_chunk, [spec] * len(states), states))
        return dict(TR.combine(TR.TRACKERS.values(), finals),
                    step_seconds=float(sum(c["step_seconds"] for c in finals)))

    @staticmethod
    def merge(parts: list) -> dict:
        return dict(TR.combine(TR.TRACKERS.values(), parts), step_seconds=float(sum(d["step_seconds"] for d in parts)),
                    elapsed=float(sum(d["elapsed"] for d in parts)))

    @staticmethod
    def reduce(spec, data: dict, fit_window=(0.0, 2.0)) -> SimulationResult:
        """The result: each active tracker's statistics (`validation.engine.trackers`) in its fields
        (the correlator's: lags, shell, n2class, mode; the control variate's: control)."""
        stats = {t.name: t.reduce(spec, data, fit_window) for t in TR.active(spec)}
        cor = stats["correlator"]
        elapsed = data["elapsed"]
        return SimulationResult(
            g=spec.g, nmax=spec.nmax, dt=spec.dt, steps=spec.steps, burn_in_steps=spec.burn_in_steps,
            realizations=data["var"].shape[0], seed=spec.seed, integrator=spec.integrator, dealias=spec.dealias,
            linear=spec.linear, operator=spec.operator, sample_every=spec.sample_every,
            fit_window=tuple(float(x) for x in fit_window), wall_seconds=elapsed, elapsed_seconds=elapsed,
            extra=dict(chunk_step_seconds=data["step_seconds"],
                       # how C(t) was formed (docs/numerics.md, "C(t): ratio of means"); data of older runs lack P_class
                       C_estimator="ratio of means" if "P_class" in data else "per-realization normalised",
                       **({} if spec.backend == "numpy" else {"backend": spec.backend})),
            version=sce.__version__, lags=cor["lags"], shell=cor["shell"], n2class=cor["n2class"],
            mode=ModeStatistics(cor["mode_variance"], cor["mode_variance_err"], cor["mode_C"]),
            control=stats.get("control"))

    @staticmethod
    def precision(result: SimulationResult, target_class: int) -> float:
        """max of the relative s.e. of Γ_dyn and Γ_stat of the class |n|^2 = target_class (the
        control variate's estimates where it measures that class)."""
        if result.control is not None and int(target_class) in result.control:
            cv = result.control[int(target_class)]
            return max(abs(cv.gamma_dynamic_err / cv.gamma_dynamic), abs(cv.gamma_static_err / cv.gamma_static))
        c = result.n2class
        k = int(np.searchsorted(c.labels, int(target_class)))
        return max(abs(c.gamma_dynamic_err[k] / c.gamma_dynamic[k]), abs(c.gamma_static_err[k] / c.gamma_static[k]))


# ------------------------------------------------------------------------------------------------
class HMC:
    """Hybrid Monte Carlo chains of exp(-2E) (`validation.engine.sampler`): a task is a chain
    advanced in trajectories (burn-in, then measured)."""

    name, label = "hmc", "sample"

    @staticmethod
    def tasks(spec) -> int:
        return spec["realizations"]

    @staticmethod
    def total(spec) -> int:
        return spec["burn_in"] + spec["trajectories"]

    @staticmethod
    def total_work(spec, total) -> float:
        return total * spec["realizations"]

    @staticmethod
    def work(states) -> float:
        return sum(s["step"] for s in states)

    @staticmethod
    def default_segment(spec) -> int:
        return sampler.SEGMENT

    @staticmethod
    def check_segment(segment) -> int:
        return int(segment)

    @staticmethod
    def init(spec, i):
        return sampler.init_chain(spec, i)

    advance = staticmethod(sampler.run_chain)

    @staticmethod
    def prepare(spec, checkpoint):
        pass

    @staticmethod
    def finalize(spec, states, executor) -> list:
        return states  # the chains' states are the data: `reduce` and `precision` read them

    @staticmethod
    def merge(parts: list) -> list:
        return [s for p in parts for s in p]

    @staticmethod
    def statics(states: list, lat: CompactLattice, var: np.ndarray) -> dict:
        """Per shell and per class ``StaticStatistics``: the means of every measured trajectory
        (the chains' variance sums) with errors = MCSE from the bulk ESS, and the split-R̂
        (`validation.engine.diagnostics`), of the shell series and of the class batch means; var:
        the chains' variances (`validation.engine.sampler.chain_variances`)."""
        nsamp = min(int(s["nsamp"]) for s in states)
        out = {}
        for name, labels, mat in (("shell", lat.shells, lat.shell_matrix), ("class", lat.classes, lat.class_matrix)):
            v = (var @ mat.T).mean(0)
            if name == "shell":
                d = diagnostics.diagnose(np.stack([s["series"] for s in states]))
                mcse, ess = d.mcse, d.ess
            else:
                d = diagnostics.diagnose(np.stack([s["class_batches"] for s in states]))
                used = int(states[0]["class_batches"].shape[0]) * int(states[0]["class_batch"])
                # the batches cover `used` of the nsamp trajectories of each chain: the mean of all has
                # the error of theirs times sqrt(used / nsamp)
                mcse = d.mcse * np.sqrt(used / max(nsamp, 1))
                with np.errstate(invalid="ignore", divide="ignore"):
                    sq = sum(s["class_sq"] for s in states) / (len(states) * max(nsamp, 1))
                    ess = (sq - v * v) / (mcse * mcse)  # ESS = (variance of a draw) / MCSE^2
            g, ge = diagnostics.gamma_static(v, mcse)
            out[name] = StaticStatistics(labels, v, mcse, g, ge, ess=ess, rhat=d.rhat)
        return out

    @classmethod
    def reduce(cls, spec, states: list, wall: float = float("nan")) -> SampleResult:
        lat = CompactLattice(spec["nmax"])
        var = sampler.chain_variances(states)
        st = cls.statics(states, lat, var)
        tau, tau_err = sampler.integrated_time(np.stack([s["series"] for s in states]))
        eps_c = np.array([float(s["eps"]) for s in states])
        nleap_c = np.array([int(s["nleap"]) for s in states])
        nsamp = sum(int(s["nsamp"]) for s in states)
        rhat = st["shell"].rhat
        rhat_max = float(np.max(rhat)) if np.isfinite(rhat).all() and rhat.size else float("nan")
        return SampleResult(
            g=spec["g"], nmax=spec["nmax"], dealias=spec["dealias"], linear=bool(spec["linear"]), mass=spec["mass"],
            chains=len(states), trajectories=int(states[0]["nsamp"]), burn_in=spec["burn_in"], seed=spec["seed"],
            acceptance=float(sum(int(s["accepted"]) for s in states) / max(1, nsamp)),
            eps=float(np.median(eps_c)), nleap=int(np.median(nleap_c)), eps_chains=eps_c, nleap_chains=nleap_c,
            tau_int=tau, tau_int_err=tau_err, wall_seconds=wall, version=sce.__version__,
            shell=st["shell"], n2class=st["class"], mode_variance=var.mean(0).reshape(lat.shape),
            states=np.stack([s["q"][0] for s in states]), backend=spec["backend"],
            rhat_max=rhat_max, flagged=not rhat_max <= diagnostics.RHAT_THRESHOLD)

    @staticmethod
    def precision(states: list, target_shell: int) -> float:
        """The current relative standard error of Γ_stat at shell `target_shell`: the MCSE from
        the bulk ESS of the shell's series over every chain (`validation.engine.diagnostics`;
        NaN before `diagnostics.MIN_DRAWS` measured trajectories); reads the chains' states, so
        that it can run after every segment."""
        k, T = int(target_shell), min(int(s["nsamp"]) for s in states)  # chains may stand at different steps
        if T < diagnostics.MIN_DRAWS:
            return float("nan")
        d = diagnostics.diagnose(np.stack([s["series"][:T, k - 1:k] for s in states]))
        return float(d.mcse[0] / d.mean[0])  # relative errors of v and of Γ = 1/(2v) agree


LANGEVIN = Langevin()
HMC_DRIVER = HMC()
