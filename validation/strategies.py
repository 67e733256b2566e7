"""Strategies over the one entry `validation.drivers.execute`, written once for both drivers.

* `to_target`: a pilot, then more work until the driver's ``precision`` of the result is at most
  the target or a cap is reached (with a cost estimate from the pilot). Langevin runs add batches
  of new independent realizations (`simulate_to_target`); HMC runs extend every chain by segments
  of trajectories (`sample_to_target`).
* `richardson`: a Langevin run at dt and dt/2, the statics extrapolated to dt -> 0.

Batches of a Langevin target-error run are checkpointed as checksummed files
(`validation.engine.runner.save_arrays`): a damaged one is reported in one line and recomputed.
"""
from __future__ import annotations

import dataclasses
import math
import os
import time as _time

import numpy as np

from .drivers import HMC_DRIVER, LANGEVIN, execute
from .engine.lattice import CompactLattice
from .engine.runner import (CorruptFileError, load_arrays, log_line, note_written, resumed, save_arrays,
                            spec_hash)
from .engine.measure import Statistics
from .richardson import richardson as extrapolate
from .spec import build_spec

__all__ = ["to_target", "simulate_to_target", "sample_to_target", "richardson", "run_langevin",
           "MAX_REALIZATIONS", "EQUILIBRIUM_BURN_IN"]

#: the most realizations a target_error run may use (it stops there, converged = False)
MAX_REALIZATIONS = 100_000
#: HMC burn-in trajectories of each chain that draws the initial state of a new realization of a
#: target-error run started from equilibrium (the shell variances' autocorrelation time is 1–3
#: trajectories: validation.sample)
EQUILIBRIUM_BURN_IN = 100


def to_target(pilot, extend, precision, target, capped, on_pilot=None):
    """The target-error loop of every driver: ``run = pilot()``, then ``run = extend(run, err)``
    while ``err = precision(run)`` is above `target` and ``capped(run)`` is false. on_pilot(run,
    err) is called once after the pilot (the cost estimate). Returns (run, err)."""
    run = pilot()
    err = precision(run)
    if on_pilot is not None:
        on_pilot(run, err)
    while not (err <= target) and not capped(run):
        run = extend(run, err)
        err = precision(run)
    return run, err


# ------------------------------------------------------------------------------------------------
def run_langevin(spec, **run) -> dict | None:
    """The data of one Langevin spec through `execute`, with ``elapsed`` (this call's wall time)."""
    t0 = _time.perf_counter()
    data = execute(LANGEVIN, spec, **run)
    if data is not None:
        data["elapsed"] = _time.perf_counter() - t0
    return data


def _batch_file(checkpoint, b):
    return os.path.join(checkpoint, f"batch{b:03d}.npz")


def _load_batch(checkpoint, b, spec, offset) -> dict | None:
    """A finished batch of a target_error run, if its checkpoint holds it (same spec and offset);
    a damaged file is reported in one line and recomputed (None)."""
    path = checkpoint and _batch_file(checkpoint, b)
    if not path or not os.path.exists(path):
        return None
    try:
        z = load_arrays(path)
    except (CorruptFileError, OSError, ValueError) as e:  # a CorruptFileError names its file
        log_line(f"{e if isinstance(e, CorruptFileError) else f'{path}: {e}'}: recomputing this batch")
        return None
    if str(z["spec_hash"]) != spec_hash(spec) or int(z["offset"]) != offset:
        raise ValueError(f"checkpoint {path} was written with different parameters; remove it")
    d = {k: z[k] for k in ("var", "C_class", "C_shell", "P_class", "C_mode_sum", "lag_samples") + LANGEVIN.CONTROL_KEYS
         if k in z}
    if resumed(checkpoint):
        log_line(f"resuming from {checkpoint}: batch {b} ({spec.realizations} realizations) done")
    return dict(d, step_seconds=float(z["step_seconds"]), elapsed=0.0)  # elapsed: this call's only


def _save_batch(checkpoint, b, spec, offset, data):
    save_arrays(_batch_file(checkpoint, b), dict(data, spec_hash=np.array(spec_hash(spec)), offset=np.array(offset)))
    note_written(checkpoint)


def simulate_to_target(g, nmax, kw, fit_window, run, *, checkpoint, stop_after_segments, target_error,
                       target_class, max_realizations, log, new_states=None):
    """Batches of new realizations until the relative s.e. of Γ_dyn and Γ_stat of the class
    |n|^2 = target_class is <= target_error (`validation.simulate`). With run["initial"] the
    pilot starts from those states and every later batch from ``new_states(initial, count, b,
    run)``: new equilibrium states for batch number b >= 1."""
    E = float(target_error)
    if not (math.isfinite(E) and 0 < E < 1):
        raise ValueError(f"target_error must be a fraction in (0, 1), e.g. 0.05 for 5 %, got {target_error!r}")
    pilot_spec = build_spec(g, nmax, **kw)
    if pilot_spec.realizations < 2:
        raise ValueError("target_error needs a pilot of >= 2 realizations (errors come from their spread)")
    classes = CompactLattice(pilot_spec.nmax).classes
    if int(target_class) != target_class or int(target_class) not in classes:
        raise ValueError(f"target_class must be an |n|^2 of the lattice ({classes[0]}, {classes[1]}, ..., "
                         f"{classes[-1]}), got {target_class!r}")
    given = run["initial"]
    st = dict(parts=[], done=0, est=None, res=None, data=None)

    def batch(count):
        """Run (or load) the next batch of `count` realizations; the merged result, or None if stopped."""
        spec = build_spec(g, nmax, **dict(kw, realizations=count, batch=pilot_spec.batch))
        b = len(st["parts"])
        data = _load_batch(checkpoint, b, spec, st["done"])
        if data is None:
            if given is not None and b > 0:
                run["initial"] = new_states(given, count, b, run)
            data = run_langevin(spec, checkpoint=checkpoint and os.path.join(checkpoint, f"batch{b:03d}"),
                                stop_after_segments=stop_after_segments, offset=st["done"], **run)
            if data is None:
                return None
            if checkpoint:
                _save_batch(checkpoint, b, spec, st["done"], data)
        st["parts"].append(data)
        st["done"] += count
        st["data"] = data
        st["res"] = LANGEVIN.reduce(spec, LANGEVIN.merge(st["parts"]), fit_window)
        return st["res"]

    def precision(res):
        if res is None:
            return -math.inf  # stopped: leave the loop
        rel = LANGEVIN.precision(res, target_class)
        if not math.isfinite(rel):
            raise ValueError(f"Γ_dyn of the class |n|^2 = {int(target_class)} is not measured by this run "
                             "(nan: fewer than 3 lags in its fit window); choose another class or a longer run")
        st["needed"] = math.ceil(st["done"] * (rel / E) ** 2)
        return rel

    def on_pilot(res, rel):
        if res is None:
            return
        data, done, needed = st["data"], st["done"], st["needed"]
        chunks = -(-pilot_spec.realizations // pilot_spec.batch)
        wall = data["elapsed"] * min(int(run["workers"]), chunks) / (pilot_spec.realizations * int(run["workers"]))
        cpu = data["step_seconds"] / pilot_spec.realizations
        st["est"] = dict(pilot_realizations=pilot_spec.realizations, realizations=max(needed, done),
                         wall_seconds=max(needed - done, 0) * wall, cpu_hours=max(needed, done) * cpu / 3600.0)
        est = st["est"]
        if log:
            log(f"pilot: {done} realizations in {data['elapsed']:.3g} s, class |n|^2 = {int(target_class)}: "
                f"relative s.e. {rel:.3g} (Γ_dyn and Γ_stat); target {E:g} needs about {est['realizations']} "
                f"realizations: estimated {est['wall_seconds']:.3g} s more wall time "
                f"({int(run['workers'])} workers), {est['cpu_hours']:.3g} CPU-hours in all")

    def extend(res, rel):
        step = pilot_spec.batch  # whole chunks; at most 3x the realizations done, so a noisy pilot cannot overshoot far
        done = st["done"]
        return batch(min(-(-max(st["needed"] - done, step) // step) * step, 3 * done, max_realizations - done))

    res, rel = to_target(lambda: batch(pilot_spec.realizations), extend, precision, E,
                         lambda res: st["done"] >= max_realizations, on_pilot)
    if res is None:
        return None
    reached = rel <= E
    return dataclasses.replace(
        res, converged=reached, message="ok" if reached else
        f"target error {E:g} not reached with {st['done']} realizations (max_realizations)",
        extra=dict(res.extra, target=dict(error=E, target_class=int(target_class), relative_error=rel,
                                          batches=len(st["parts"]), estimate=st["est"])))


def sample_to_target(spec, run_to, *, trajectories, segment, target_error, target_shell, workers, log, bar):
    """Extend every chain by `segment` trajectories until the relative s.e. of Γ_stat at shell
    `target_shell` is <= target_error or `trajectories` per chain are done (`validation.sample`);
    run_to(total) advances every chain to `total` trajectories. Returns the chains' states."""
    R, burn = spec["realizations"], spec["burn_in"]
    st = dict(total=burn + min(segment, trajectories))

    def precision(states):
        return HMC_DRIVER.precision(states, target_shell)

    def on_pilot(states, err):
        total = st["total"]
        t_traj = sum(s["seconds"] for s in states) / (R * total)  # one chain's trajectory
        # the ratio capped at √trajectories (where need is the cap anyway): its square stays a float
        need = min(trajectories, math.ceil((total - burn) * min(err / target_error, math.sqrt(trajectories)) ** 2)) \
            if math.isfinite(err) else trajectories
        if log:
            wall = t_traj * R * max(0, need - (total - burn)) / min(int(workers), R)
            log(f"sample: pilot of {total - burn} trajectories per chain: relative error of Γ_stat "
                f"at shell {target_shell} {err:.3g}; ~{need} trajectories per chain needed for "
                f"{target_error:g}: estimated {wall:.3g} s more ({t_traj:.3g} s per trajectory "
                f"× {R} chains, workers = {min(int(workers), R)})")
        # the next phase's bar: from the pilot's work to the estimate (grown if the chains need more)
        bar.set_description_str("sample", refresh=False)
        bar.reset(total=R * (burn + max(need, total - burn)))

    def extend(states, err):
        st["total"] = min(st["total"] + segment, burn + trajectories)
        return run_to(st["total"])

    states, _ = to_target(lambda: run_to(st["total"]), extend, precision, target_error,
                          lambda states: st["total"] >= burn + trajectories, on_pilot)
    return states


# ------------------------------------------------------------------------------------------------
def _richardson_statics(coarse: Statistics, fine: Statistics) -> Statistics:
    """fine with its variances and static Γ's replaced by the extrapolation 2 X(dt/2) - X(dt)."""
    v, ve = extrapolate(coarse.variance, coarse.variance_err, fine.variance, fine.variance_err)
    g, ge = extrapolate(coarse.gamma_static, coarse.gamma_static_err, fine.gamma_static, fine.gamma_static_err)
    return dataclasses.replace(fine, variance=v, variance_err=ve, gamma_static=g, gamma_static_err=ge)


def richardson(g, nmax, kw, fit_window, run, checkpoint):
    """The Richardson strategy of `validation.simulate`: runs at dt and dt/2 (same seed, burn-in
    and measured time), the dt/2 result with its statics extrapolated to dt -> 0."""
    base = build_spec(g, nmax, **kw)
    # both levels measure the same time after the same burn-in time as the coarse one
    kw = dict(kw, dt=base.dt, steps=None, time=base.steps * base.dt, burn_in=base.burn_in_steps * base.dt)

    def level(dt, name):
        spec = build_spec(g, nmax, **dict(kw, dt=dt))
        return LANGEVIN.reduce(spec, run_langevin(spec, checkpoint=checkpoint and checkpoint + "/" + name,
                                                  stop_after_segments=None, **run), fit_window)

    coarse, fine = level(base.dt, "coarse"), level(base.dt / 2, "fine")
    return dataclasses.replace(
        fine, shell=_richardson_statics(coarse.shell, fine.shell),
        n2class=_richardson_statics(coarse.n2class, fine.n2class),
        wall_seconds=coarse.wall_seconds + fine.wall_seconds,
        elapsed_seconds=coarse.elapsed_seconds + fine.elapsed_seconds,
        message="statics Richardson-extrapolated in dt: 2 X(dt/2) - X(dt)",
        extra=dict(fine.extra, coarse={"shell": coarse.shell, "class": coarse.n2class, "dt": coarse.dt},
                   richardson=True))
