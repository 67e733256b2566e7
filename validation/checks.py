"""The input rules and the memory estimates of both drivers (`validation.drivers`): one function,
and one message, per rule.

g and n_max follow `sce.checks` (the solvers' rules); the rest are the runs' own:

* `integer`, `positive`, `step_count`: counts, times and rates of a run;
* `simulation_memory`, `sample_memory`: bytes a Langevin or an HMC run needs, from its array
  sizes; `check_run_memory` refuses a run whose estimate exceeds `available_memory` before
  anything is computed, with the estimate in the message.

Each raises ``ValueError`` naming the argument, the rule and the value given.
"""
from __future__ import annotations

import math
import numbers
import os

import numpy as np

from sce.kernel import solve_memory
from sce.lattice import SOLVE_ARRAYS
from sce.screened_lattice import SCREENED_ARRAYS

from .engine.model import grid_size
from .engine.sampler import CLASS_BATCHES

__all__ = ["bad", "integer", "positive", "step_count", "available_memory", "check_run_memory",
           "simulation_memory", "sample_memory", "MAX_STEPS", "MIN_DT", "MAX_RATE"]

#: the largest step count a run accepts: the step counters are int64
MAX_STEPS = 2**62
#: the smallest dt a run accepts: the correlator's fits take moments of the lag times up to ~dt^3,
#: which must stay normal float64 numbers
MIN_DT = 1e-92
#: the largest rate Γ_n a run accepts (4 g n_max^4 at the corner of the linear model), so that
#: every default dt (>= 0.025 / Γ_max) is above MIN_DT
MAX_RATE = 1e88
#: memory-estimate coefficients, bytes per grid point: the step's scratch arrays per realization,
#: the model's fixed arrays, the lattice SCE solve per point of its (4 nmax + 1)^2 padded grid
#: (peaks measured with tracemalloc, rounded up: docs/numerics.md, "Memory")
BYTES_STEP, BYTES_MODEL, BYTES_SCE = 256, 64, 256


def bad(msg):
    """Raise the ValueError of a rule."""
    raise ValueError(msg)


def integer(name, x, lo=1, *, floats=True) -> int:
    """x as an int; ValueError unless it is an integer >= lo (with ``floats``, an integer-valued
    finite float counts)."""
    v = None
    if isinstance(x, (bool, np.bool_)):
        pass
    elif isinstance(x, numbers.Integral):
        v = int(x)
    elif floats and isinstance(x, numbers.Real) and math.isfinite(x) and float(x).is_integer():
        v = int(x)
    if v is None or v < lo:
        bad(f"{name} must be an integer >= {lo}, got {x!r:.60}")
    return v


def positive(name, x, zero_ok=False) -> float:
    """x as a float; ValueError unless it is a finite real number > 0 (>= 0 if zero_ok)."""
    try:
        v = float(x) if not isinstance(x, (bool, str)) else math.nan
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not (math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
        bad(f"{name} must be a finite number {'>=' if zero_ok else '>'} 0, got {x!r}")
    return v


def step_count(name, t, dt) -> int:
    """Steps covering time t at step dt; ValueError past MAX_STEPS."""
    n = t / dt
    if not n <= MAX_STEPS:
        bad(f"{name} = {t:.4g} at dt = {dt:.4g} is {n:.3g} steps, more than the {MAX_STEPS:.3g} a run can count")
    return int(math.ceil(n - 1e-9))


def available_memory() -> int:
    """Bytes of memory available: MemAvailable of /proc/meminfo, else physical pages x page size."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_run_memory(need: int, detail: str, lower: str):
    """ValueError if a run needing `need` bytes does not fit in `available_memory`: the estimate,
    the run's sizes (`detail`) and what to lower."""
    have = available_memory()
    if need > have:
        gib = f"about {need / 2**30:.3g}" if need < 1e300 else "more than 1e290"  # an int beyond float64
        bad(f"the run needs {gib} GiB of memory ({detail}) but {have / 2**30:.3g} GiB is available: lower {lower}")


#: bytes per mode of the shell and class averagings (`validation.engine.lattice.Averaging`: one
#: value and index per mode each, and the temporaries of their construction, tracemalloc peak
#: rounded up: docs/numerics.md, "Memory")
BYTES_AVERAGING = 128


def _averaging(nmax: int) -> int:
    """Bytes of the class and shell averagings: one entry per mode each (memory ∝ modes)."""
    return BYTES_AVERAGING * (2 * nmax + 1) * (nmax + 1)


def class_count_bound(nmax: int) -> int:
    """An upper bound on the number of |n|^2 classes with |n_x|, |n_y| <= nmax, without building them:
    they are sums of two squares <= x = 2 nmax^2, whose count is about 0.764 x / sqrt(ln x)
    (Landau-Ramanujan); 1.5 times that plus 16 bounds it from below x = 2 on, and the mode count
    bounds it too."""
    x = 2.0 * nmax * nmax
    lr = 1.5 * 0.7642 * x / math.sqrt(math.log(x)) + 16 if x > 1 else 16
    return int(min((2 * nmax + 1) * (nmax + 1), math.ceil(lr)))


def simulation_memory(nmax: int, dealias: str, batch: int, realizations: int, workers: int,
                      levels: int, p: int, linear: bool) -> int:
    """Bytes a Langevin run needs, from its array sizes: every chunk's state (field, variances, a
    block of noise with its temporaries, the multiple-tau correlator's 5p values per level and
    mode) held by the driver, plus in each busy process a chunk's state three times (in, its
    working copy, out), the step's scratch arrays on the M x M grid per realization of the batch
    and the model's fixed arrays, the class and shell averaging matrices, and (nonlinear) the
    lattice SCE solve."""
    M = grid_size(nmax, dealias)
    nm = (2 * nmax + 1) * (nmax + 1)
    state = nm * (16 + 8 + 3 * 64 * 16 + 8 * 5 * p * levels)  # xi, var_sum, noise, correlator
    procs = min(workers, -(-realizations // batch))
    averaging = _averaging(nmax)
    sce_solve = 0 if linear else BYTES_SCE * (4 * nmax + 1) ** 2
    return int(realizations * state + procs * (3 * batch * state + BYTES_STEP * batch * M * M
                                               + BYTES_MODEL * M * M + averaging) + averaging + sce_solve)


def sample_memory(nmax: int, chains: int, trajectories: int, burn_in: int, workers: int, mass: str,
                  linear: bool) -> int:
    """Bytes an HMC run needs, from its array sizes: every chain's state (field, variance sums,
    the shell series of its measured trajectories and the class batch means
    (`validation.engine.sampler.ClassBatches`), twice while a segment is joined) held by the
    driver; in each busy process a chain's state three times (in, its working copy, out), the
    model's fixed arrays and the leapfrog's scratch arrays on the M x M grid and the shell and class
    averagings (also in the driver); the lattice solve of the mass matrix (none for the
    linear model)."""
    M = grid_size(nmax, "exact")
    nm = (2 * nmax + 1) * (nmax + 1)
    state = nm * (16 + 8) + 2 * 8 * (nmax * (trajectories + burn_in) + (2 * CLASS_BATCHES + 3) * class_count_bound(nmax))
    procs = min(workers, chains)
    averaging = _averaging(nmax)
    solve = 0 if linear else solve_memory(nmax, SCREENED_ARRAYS if mass == "scsa" else SOLVE_ARRAYS)
    return int(chains * state + procs * (3 * state + (BYTES_STEP + BYTES_MODEL) * M * M + averaging)
               + averaging + solve)
