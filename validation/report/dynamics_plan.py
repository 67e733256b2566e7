"""The runs of the dynamics map (`validation.report.dynamics`): one cell per (g, n_max), each exact
equilibrium statics and initial states from HMC chains and the Langevin dynamics at coupled time-step
levels (`validation.multilevel.simulate_levels`) with the control variate of |n|² = 1; cached by the
cell's resolved parameters, checkpointed and resumable.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import time as _time
from dataclasses import asdict, dataclass, fields

import numpy as np

import sce

from .. import sampling
from ..api import EQUILIBRIUM_BURN_IN, build_spec, control_rate_default
from ..engine.runner import load_arrays, read_checked, save_arrays, write_checked
from ..multilevel import simulate_levels
from . import cache as RR
from .plan import MS_PER_UNIT, budget_prefix, gamma_1

__all__ = ["WINDOWS", "DEPARTURE_K", "MAIN_WINDOW", "TARGET_N1", "TARGET_OTHER", "control_every_class", "FULL_G", "QUICK_G", "NMAX", "NMAX_LARGE", "NMAX_LARGE_G", "LARGEST_G", "LARGEST_TARGET", "step_constant",
           "Cell", "plan", "refine", "largest_plan", "worst_class_plan", "class_plan", "within_budget", "cell_key", "cell_cost", "run_cell", "load_cell", "cached", "cached_alternative"]

FULL_G = (0.001, 0.003, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
QUICK_G = (0.05, 1.0)
NMAX = (4, 8)
#: n_max = 16 where the budget reaches (the plan's order puts these last): the smallest g for the dynamic
#: exponent z in the nonlinear range, g = 0.01 beside it, and the linear end
NMAX_LARGE = 16
NMAX_LARGE_G = (0.001, 0.01, 1.0, 2.0, 5.0)
#: the strong-coupling cells whose |n|² = 1 ratio Γ_dyn/Γ_stat must reach LARGEST_TARGET (total error)
LARGEST_G = (0.01, 0.02, 0.05)
LARGEST_TARGET = 0.03
#: the error from R0 = 10 realizations is itself uncertain by ~1/√(2·9) ≈ 24 %: realizations sized with this margin
LARGEST_SAFETY = 1.25
#: the fit windows (units of 1/Γ_stat; MAIN_WINDOW the map's ratio), the departure times k/Γ_stat and
#: the coverage goals of the map: total error of |n|² = 1 (LARGEST_G) and of every class |n|² >= 2
WINDOWS = (1.0, 2.0, 3.0)
DEPARTURE_K = (1, 2, 3)
MAIN_WINDOW = 2.0
TARGET_N1, TARGET_OTHER = LARGEST_TARGET, 0.02
#: bump when the meaning of a cached cell changes
VERSION = 1


def step_constant(g) -> float:
    """The coarse level's step constant C of dt = C/Γ_nl (Γ_nl the largest explicit rate,
    `validation.spec.build_spec`'s gamma_explicit). From the measured stability table at n_max = 8
    (docs/numerics.md, "Coupled time-step levels": the top class's statics bias is 0.35 % at C = 0.4,
    g = 0.01, and −0.26 % at C = 0.2, g = 0.05, where C = 0.4 costs −1.2 %): C = 0.4 for g <= 0.02,
    0.2 for g <= 0.2; above, where γ = g n_max reaches the default rule's regime (C = 0.1 at γ >= 10),
    0.1. The remaining O(dt) bias is extrapolated away by the levels."""
    return 0.4 if g <= 0.02 else (0.2 if g <= 0.2 else 0.1)


@dataclass(frozen=True)
class Cell:
    """One cell of the dynamics map: a coupling g and a lattice n_max with its run parameters."""

    g: float
    nmax: int
    levels: int
    dt: float            # the coarsest level's step
    time: float          # measured duration per realization
    max_lag: float
    realizations: int
    trajectories: int    # measured HMC trajectories per chain (the sampler's Γ_stat)
    seed: int
    #: the control variate of every |n|² class (each companion at its default rate), not only |n|² = 1
    control_all: bool = False

    def spec(self) -> dict:
        d = asdict(self)
        d.update(kind="dynamics-map", version=sce.__version__, cache_version=VERSION, burn_in=EQUILIBRIUM_BURN_IN)
        if self.control_all:
            d.update(control_class="all", control_rate="default")
        else:   # the cells of |n|² = 1 alone keep the keys they had before control_all existed
            d.pop("control_all")
            d.update(control_class=1, control_rate=float(f"{control_rate_default(self.g, self.nmax, 1):.10g}"))
        return d

    def control(self) -> dict:
        """simulate_levels' control_class and control_rate of this cell."""
        return (dict(control_class="all", control_rate=None) if self.control_all
                else dict(control_class=1, control_rate=self.spec()["control_rate"]))


def _cell(g, nmax, seed, quick, tiny, control_all=False):
    G1 = gamma_1(g, nmax)
    gnl = build_spec(g, nmax).gamma_explicit
    # the step resolves the slowest class's window too: at least 20 steps per 1/Γ_1
    dt = float(f"{min(step_constant(g) / gnl, 0.05 / G1):.4g}")
    if tiny:
        return Cell(g, nmax, 2, dt, 2.0 / G1, 1.5 / G1, 3, 10, seed, control_all)
    # T = 8/Γ_1 (the measured Γ_stat of |n|² = 1 is 0.5–1 Γ_1), lags to 6/Γ_1: 3/Γ_stat at Γ_stat >= Γ_1/2
    R = 4 if quick else 10
    T = (4.0 if quick else 8.0) / G1
    levels = 3 if (nmax == 4 and not quick) else 2   # the cheap cells check the observed order
    return Cell(g, nmax, levels, dt, T, 0.75 * T, R, 40 if quick else 200, seed, control_all)


def control_every_class(g, nmax) -> bool:
    """Whether a map cell measures every class with the control variate: yes, except at n_max = 16,
    g < 0.1, where the fast classes' series (recorded every step over T = 8/Γ_1) would need 72–80 GiB
    (`validation.spec.build_spec` refuses them); those cells control |n|² = 1 alone."""
    return not (int(nmax) >= 16 and float(g) < 0.1)


def plan(gs=FULL_G, nmaxs=None, *, quick=False, tiny=False, seed=2024, large=True) -> list:
    """The cells in the order they run: n_max = 4 at every g, then 8, then NMAX_LARGE at
    NMAX_LARGE_G (large=True; `nmaxs` overrides the n_max list). Cell (g_i, n_max) is seeded
    seed + 1000 i + n_max; the control variate of every class where `control_every_class`."""
    gs = [float(g) for g in gs]
    default = nmaxs is None
    if default:
        nmaxs = list(NMAX) + ([NMAX_LARGE] if large and not (quick or tiny) else [])
    cells = []
    for n in nmaxs:
        for i, g in enumerate(gs):
            if default and n == NMAX_LARGE and g not in NMAX_LARGE_G:
                continue
            cells.append(_cell(g, int(n), seed + 1000 * i + int(n), quick, tiny, control_all=control_every_class(g, n)))
    return cells


def refine(r0, levels0, e0, target, stat=None, extrap=None, safety=LARGEST_SAFETY, more_levels=2):
    """(realizations, levels) that bring a measured total error e0 (R0 = r0 realizations, levels0
    levels) to `target` at the least cost R (2^L − 1). A cell at or below the target keeps (r0, levels0).
    With the error's parts known (`stat`, the jackknife error, ∝ 1/√R; `extrap`, the extrapolation
    term |Q_0 − Q(h)|, first order in the finest step so halved by each added level) every L in
    levels0 … levels0 + more_levels is tried: R = ceil(safety · r0 (stat/s)²) with s = √(target² − x_L²);
    without them the error is taken as statistical: R = ceil(safety · r0 (e0/target)²), levels0."""
    if not e0 > target:
        return int(r0), int(levels0)
    if stat is None or extrap is None or not (math.isfinite(stat) and math.isfinite(extrap)):
        return max(int(r0), math.ceil(safety * r0 * (e0 / target) ** 2)), int(levels0)
    best = None
    for L in range(int(levels0), int(levels0) + more_levels + 1):
        x = abs(extrap) / 2.0 ** (L - levels0)
        if x >= target:
            continue
        R = max(int(r0), math.ceil(safety * r0 * stat ** 2 / (target ** 2 - x ** 2)))
        if best is None or R * (2 ** L - 1) < best[0] * (2 ** best[1] - 1):
            best = (R, L)
    if best is None:
        raise ValueError(f"an extrapolation error of {abs(extrap):.3g} stays above the target {target:g} "
                         f"even with {more_levels} more levels")
    return best


def largest_plan(map_csv, target=LARGEST_TARGET, *, seed=2024, gs=LARGEST_G, nmaxs=NMAX,
                 safety=LARGEST_SAFETY) -> list:
    """The largest-scale cells: (g, n_max) in gs × nmaxs with the map's run parameters, R realizations
    and L levels sized by `refine` from the |n|² = 1 error that the map `map_csv` (a dynamics_map.csv)
    measured with R0 realizations: from its total error e0 alone, R = ceil(safety · R0 (e0/target)²);
    where the map has the error's parts (columns ratio_stat, ratio_extrap, levels) the cheapest
    (R, L). A cell already at the target keeps its R0 and levels, so a page made from the cells of
    its own map regenerates from its cache. Seeded apart from the map's cells (seed + 1000 i + n_max
    + 500), cheapest first. ValueError when the map lacks a cell."""
    import csv

    if not (0 < target < 1):
        raise ValueError(f"target must be a fraction in (0, 1), got {target}")
    try:
        with open(map_csv, newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if int(r["n2"]) == 1]
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"cannot read the |n|^2 = 1 rows of {map_csv}: {e}") from None

    def num(r, k):
        return float(r[k]) if r.get(k) not in (None, "") else None

    cells = []
    for i, g in enumerate(float(x) for x in gs):
        for n in nmaxs:
            r = next((r for r in rows if float(r["g"]) == g and int(r["nmax"]) == int(n)), None)
            if r is None:
                raise ValueError(f"{map_csv} has no |n|^2 = 1 row at g = {g:g}, n_max = {n}")
            base = _cell(g, int(n), seed + 1000 * i + int(n) + 500, False, False)
            try:
                levels0 = int(r["levels"]) if r.get("levels") not in (None, "") else base.levels
                R, L = refine(int(r["realizations"]), levels0, float(r["ratio_err"]), target,
                              num(r, "ratio_stat"), num(r, "ratio_extrap"), safety=safety)
            except ValueError as e:
                raise ValueError(f"{map_csv}, g = {g:g}, n_max = {n}: {e}") from None
            cells.append(Cell(**dict(asdict(base), realizations=R, levels=L)))
    return sorted(cells, key=cell_cost)


def worst_class_plan(r0, levels0, rows, target, safety=LARGEST_SAFETY):
    """The cheapest (R, L) that brings every class row of `rows` (ratio_err, ratio_stat,
    ratio_extrap; measured at r0 realizations and levels0 levels) to `target`: `refine` per class,
    the most demanding kept. ValueError(n2, reason) naming the first class no plan reaches."""
    def num(r, k):
        return None if r.get(k) in (None, "") else float(r[k])

    plans = []
    for r in rows:
        try:
            plans.append(refine(r0, levels0, float(r["ratio_err"]), target, num(r, "ratio_stat"),
                                num(r, "ratio_extrap"), safety=safety))
        except ValueError as e:
            raise ValueError(int(r["n2"]), str(e)) from None
    return max(plans, key=lambda p: p[0] * (2 ** p[1] - 1))


def class_plan(map_csv, cells, target=0.02, *, safety=LARGEST_SAFETY) -> list:
    """The map's `cells` with R realizations and L levels sized by `refine` so that every class
    |n|² >= 2 of the map `map_csv` (a dynamics_map.csv made from these cells) reaches a total
    error `target`: per cell the cheapest (R, L) of its most demanding class, from that class's
    error parts (ratio_stat, ratio_extrap) at the CSV's realizations and levels. A cell whose
    classes all meet the target keeps the CSV's realizations and levels (so a page made from its
    own CSV regenerates from its cache); one the CSV lacks is kept as planned. ValueError when the
    CSV cannot be read or a class's
    extrapolation error stays above the target with two more levels."""
    import csv

    if not (0 < target < 1):
        raise ValueError(f"target must be a fraction in (0, 1), got {target}")
    try:
        with open(map_csv, newline="") as fh:
            rows = list(csv.DictReader(fh))
        by = {}
        for r in rows:
            if int(r["n2"]) >= 2 and r["ratio"] not in ("", "nan"):
                by.setdefault((float(r["g"]), int(r["nmax"])), []).append(r)
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"cannot read the class rows of {map_csv}: {e}") from None
    out = []
    for c in cells:
        mine = by.get((c.g, c.nmax), [])
        if not mine:
            out.append(c)
            continue
        # the cell that made these rows: the plan's with the CSV's realizations and levels
        R0, L0 = int(mine[0]["realizations"]), int(mine[0]["levels"])
        bad = [r for r in mine if not float(r["ratio_err"]) <= target]
        if not bad:
            out.append(Cell(**dict(asdict(c), realizations=R0, levels=L0)))
            continue
        try:
            R, L = worst_class_plan(R0, L0, bad, target, safety)
        except ValueError as e:
            n2, msg = e.args
            raise ValueError(f"{map_csv}, g = {c.g:g}, n_max = {c.nmax}, |n|^2 = {n2}: {msg}") from None
        out.append(Cell(**dict(asdict(c), realizations=max(R, c.realizations), levels=max(L, c.levels))))
    return out


def within_budget(cells, cache_dir, budget_s) -> set:
    """The cells to run under a budget of core-seconds: the uncached ones, cheapest first, while their
    projected costs (`cell_cost`) fit; every uncached cell when budget_s is None."""
    todo = sorted((c for c in cells if not cached(cache_dir, c)), key=cell_cost)
    return set(budget_prefix(todo, [cell_cost(c) for c in todo], budget_s))


def cell_key(cell: Cell) -> str:
    """The cache key of a cell: a hash of its resolved parameters."""
    return hashlib.sha256(json.dumps(cell.spec(), sort_keys=True).encode()).hexdigest()[:16]


def cell_cost(cell: Cell) -> float:
    """Projected core-seconds by the report's cost model (`validation.report.plan.MS_PER_UNIT`, grid
    area (4 n_max + 1)² relative to n_max = 20, floor 0.3): the levels' realization-steps
    R (T/dt)(2^L − 1), plus the HMC chains' trajectories × 8 forces."""
    area = max(((4 * cell.nmax + 1) / 81.0) ** 2, 0.3)
    steps = cell.realizations * math.ceil(cell.time / cell.dt) * (2 ** cell.levels - 1)
    forces = cell.realizations * (cell.trajectories + EQUILIBRIUM_BURN_IN) * 8
    return (steps * MS_PER_UNIT["langevin"] + forces * MS_PER_UNIT["hmc"]) * 1e-3 * area


def _paths(cache_dir, cell):
    k = cell_key(cell)
    return k, os.path.join(cache_dir, k + ".npz"), os.path.join(cache_dir, k + ".json")


def cached(cache_dir, cell) -> bool:
    """Whether the cell's result is in the cache, intact (`cache.cached_entry`: a damaged entry is
    reported in one line, removed and recomputed)."""
    return RR.cached_entry(cache_dir, cell_key(cell))


def cached_alternative(cache_dir, cell) -> Cell | None:
    """Another intact cached cell of the same (g, n_max) and seed as `cell` (e.g. the one a refinement
    plan replaces), the one with the most realizations; None if there is none. What ``--cached-only``
    shows while a planned cell is not yet run."""
    import glob

    names = {f.name for f in fields(Cell)}
    best = None
    for js in sorted(glob.glob(os.path.join(cache_dir, "*.json"))):
        try:
            d = json.loads(read_checked(js))
        except (OSError, ValueError):
            continue
        if d.get("kind") != "dynamics-map" or d.get("cache_version") != VERSION:
            continue
        try:
            c = Cell(**{k: d[k] for k in names if k in d})
        except (KeyError, TypeError):
            continue
        if (c.g, c.nmax, c.seed) != (cell.g, cell.nmax, cell.seed) or c == cell or cell_key(c) != d.get("key"):
            continue
        if cached(cache_dir, c) and (best is None or c.realizations > best.realizations):
            best = c
    return best


def run_cell(cell: Cell, cache_dir, executor=None, progress=False) -> str:
    """Run one cell (or find it cached): R HMC chains (SCSA masses, EQUILIBRIUM_BURN_IN tuned
    trajectories, then `trajectories` measured: the exact Γ_stat per class, and each chain's final
    state the initial state of one realization), then the coupled levels from those states with the
    control variate of |n|² = 1 or (control_all) of every class (companion rates
    `validation.api.control_rate_default`). Saves the per-realization level rows
    (`validation.multilevel.MultilevelResult.rows`) and the controlled classes. Returns the key."""
    key, npz, js = _paths(cache_dir, cell)
    if cached(cache_dir, cell):
        return key
    os.makedirs(cache_dir, exist_ok=True)
    t0 = _time.perf_counter()
    hmc = sampling.sample(cell.g, cell.nmax, chains=cell.realizations, trajectories=cell.trajectories,
                          burn_in=EQUILIBRIUM_BURN_IN, seed=cell.seed + 1, executor=executor,
                          checkpoint=os.path.join(cache_dir, key + ".hmc.ckpt"))
    t1 = _time.perf_counter()
    initial = dict(states=hmc.states, g=hmc.g, nmax=hmc.nmax, dealias=hmc.dealias, seed=hmc.seed)
    m = simulate_levels(cell.g, cell.nmax, levels=cell.levels, dt=cell.dt, time=cell.time, max_lag=cell.max_lag,
                        initial=initial, seed=cell.seed, **cell.control(), executor=executor, progress=progress,
                        checkpoint=os.path.join(cache_dir, key + ".levels.ckpt"))
    t2 = _time.perf_counter()
    save_arrays(npz, dict(Z=m.rows["levels"], Z_normalise=np.array(bool(m.rows["normalise"])), Zc=m.rows["control"], lags=m.lags, control_lags=m.rows["control_lags"],
                          control_classes=np.array(list(m.results[-1].control), np.int64),
                          dts=np.array(m.dts), labels=m.labels, hmc_gamma=hmc.n2class.gamma_static,
                          hmc_gamma_err=hmc.n2class.gamma_static_err, hmc_labels=hmc.n2class.labels,
                          hmc_seconds=t1 - t0, levels_seconds=t2 - t1))
    write_checked(js, json.dumps(dict(cell.spec(), key=key, hmc_seconds=t1 - t0, levels_seconds=t2 - t1,
                                      finished_utc=_time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime())),
                                 indent=1).encode())
    for ext in (".hmc.ckpt", ".levels.ckpt"):   # the finished cell no longer needs its checkpoints
        shutil.rmtree(os.path.join(cache_dir, key + ext), ignore_errors=True)
    return key


def load_cell(cache_dir, cell) -> dict | None:
    """The cached arrays of a cell (None when it is not cached)."""
    if not cached(cache_dir, cell):
        return None
    _, npz, _ = _paths(cache_dir, cell)
    a = load_arrays(npz)
    return {k: (v.item() if v.ndim == 0 else v) for k, v in a.items()}
