"""Observables as trackers: what a run measures while it steps, one object per observable.

A tracker (as py-pde's trackers or pyqg's diagnostics) owns its part of a chunk's state and
implements

    active(spec) -> bool                        whether the run measures it
    init(spec, chunk, xi) -> state entries      its initial state (host numpy; checkpointed)
    resume(spec, chunk, state, xi) -> live      its working copy for one segment, on chunk.backend
    draw(live, w) -> increments or None         once per noise block, before the steps use w
    update(live, xi, step, inc)                 after every step (inc: this step's increments)
    suspend(live, state) -> state entries       its state at the end of the segment (host numpy)
    finalize(spec, chunk, state) -> arrays      its per-realization arrays of a finished chunk
    reduce(spec, data, fit_window) -> stats     its statistics from the arrays of all realizations

and declares how its arrays combine over chunks and independent runs: ``per_realization`` keys
are concatenated in realization order, ``summed`` keys added, ``shared`` keys (equal in every
chunk) kept once. `TRACKERS` registers them by name; `active` lists a spec's, in registry order.
advance(a) then advance(b) must equal advance(a + b) (checkpoints, `validation.engine.runner`), so
everything a tracker needs between segments is in the entries it returns from `suspend`.

* "correlator": the multiple-tau correlator of every mode (`validation.engine.measure.MultiTau`)
  and the variances (its lag 0); state key ``corr``; arrays var, C_class, C_shell (per
  realization), C_mode_sum (summed), lag_samples (shared); statistics per shell, class and mode.
* "control": the control variate's companions of one class or several (`validation.engine.control`);
  state keys ctl_y, ctl_y0, ctl_h, ctl_ys (several classes: ctl_h, ctl_ys hold one series per
  spacing, keyed "e<spacing>"); arrays ctl_Ph, ctl_Py, ctl_Ey (per realization), ctl_npairs
  (shared); statistics a `ControlStatistics` (one class) or a `ControlSet` (several).

The HMC sampler's variance sums fit the same protocol with a trajectory in place of a step:
init -> var_sum = 0, nsamp = 0 (and the shell series); update after each measured trajectory
adds |q|² (its draw is the momentum refresh and returns None); finalize -> the chain's mean
|ξ_n|² (`validation.engine.sampler.chain_variances`), per realization = per chain; reduce ->
`validation.engine.measure.static_statistics` per shell and class.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from . import control as CV
from .backend import Backend
from .lattice import CompactLattice
from .measure import MultiTau, summarize

__all__ = ["Chunk", "Tracker", "Correlator", "Control", "TRACKERS", "active", "combine"]


@dataclass(frozen=True)
class Chunk:
    """What a tracker knows of its chunk besides its state: the lattice, the stepper (its noise
    amplitude), the number of realizations and the backend of the segment (None: numpy)."""

    lattice: CompactLattice
    stepper: object
    count: int
    backend: Backend | None = None


class Tracker:
    """The protocol (module docstring), with the defaults of an observable that draws nothing."""

    name = ""
    per_realization: tuple = ()
    summed: tuple = ()
    shared: tuple = ()

    def active(self, spec) -> bool:
        return True

    def draw(self, live, w):
        return None

    @property
    def keys(self) -> tuple:
        """Every data key of the tracker."""
        return self.per_realization + self.summed + self.shared


# ------------------------------------------------------------------------------------------------
class _CorrelatorLive:
    __slots__ = ("mt", "flat", "burn", "every", "xp")


class Correlator(Tracker):
    """Every mode's multiple-tau correlator, sampled every spec.sample_every steps after the burn-in;
    its lag-0 mean is the variance ⟨|ξ_n|²⟩ (the zero mode excluded: 0)."""

    name = "correlator"
    # P_class: the unnormalised class-mean pair means, so that C(t) is a ratio of realization means
    # (per-realization normalisation biases Γ_dyn by ≈ +0.8/(Γ T): docs/numerics.md, "C(t): ratio of means")
    per_realization = ("var", "C_class", "C_shell", "P_class")
    summed = ("C_mode_sum",)
    shared = ("lag_samples",)

    def init(self, spec, chunk, xi):
        return dict(corr=MultiTau(spec.levels, spec.p, (chunk.count, xi.shape[1] * xi.shape[2])).state())

    def resume(self, spec, chunk, state, xi):
        lv = _CorrelatorLive()
        xp = chunk.backend.xp
        B = xi.shape[0]
        lv.mt = MultiTau(spec.levels, spec.p, (B, xi.shape[1] * xi.shape[2]),
                         {k: v.copy() for k, v in state["corr"].items()}, backend=chunk.backend)
        # the sample the correlator sees: on the host a view of xi, which the steps update in place
        lv.flat = xp.reshape(xi, (B, -1)) if chunk.backend.name == "numpy" else None
        lv.burn, lv.every, lv.xp = spec.burn_in_steps, spec.sample_every, xp
        return lv

    def update(self, lv, xi, step, inc):
        if step > lv.burn and (step - lv.burn) % lv.every == 0:
            lv.mt.add(lv.flat if lv.flat is not None else lv.xp.reshape(xi, (xi.shape[0], -1)))

    def suspend(self, lv, state):
        return dict(corr=lv.mt.state())

    def finalize(self, spec, chunk, state):
        """Per-realization mode variances and normalised class/shell correlations of a chunk."""
        lat, B = chunk.lattice, chunk.count
        nm = state["xi"].shape[1] * state["xi"].shape[2]
        mt = MultiTau(spec.levels, spec.p, (B, nm), state["corr"])
        acc, cnt = mt.sums()
        ok = cnt > 0
        acc = acc[ok] / cnt[ok][:, None, None]  # (nlags, B, nm)
        c0 = acc[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            cn = np.where(c0 > 0, acc / np.where(c0 > 0, c0, 1.0), 0.0)  # each mode by its own variance
        cn = np.moveaxis(cn, 1, 0)  # (B, nlags, nm)
        var = c0.copy()
        var[:, 0] = 0.0
        return dict(var=var, C_class=cn @ lat.class_matrix.T, C_shell=cn @ lat.shell_matrix.T,
                    P_class=np.moveaxis(acc, 1, 0) @ lat.class_matrix.T, C_mode_sum=cn.sum(0), lag_samples=mt.lags()[ok])

    def reduce(self, spec, data, fit_window):
        """dict(lags, shell, n2class (`validation.engine.measure.Statistics`), mode_variance,
        mode_variance_err, mode_C (compact layout))."""
        lat = CompactLattice(spec.nmax)
        var = data["var"]
        dts = spec.dt * spec.sample_every
        lags = data["lag_samples"] * dts
        st = summarize(lat, var, data["C_class"], data["C_shell"], lags, dts, tuple(fit_window), P_class_real=data.get("P_class"))
        R = var.shape[0]
        mv = var.mean(0).reshape(lat.shape)
        mve = (var.std(0, ddof=1) / np.sqrt(R)).reshape(lat.shape) if R > 1 else np.full(lat.shape, np.nan)
        mode_C = (data["C_mode_sum"] / R).reshape((len(lags),) + lat.shape)
        return dict(lags=lags, shell=st["shell"], n2class=st["class"], mode_variance=mv, mode_variance_err=mve,
                    mode_C=mode_C)


# ------------------------------------------------------------------------------------------------
class _ControlLive:
    __slots__ = ("xp", "backend", "burn", "idx", "amp", "a", "y", "groups", "keys")


_LAYOUTS: dict = {}
_LAYOUT_LOCK = threading.Lock()


def _several(spec) -> bool:
    return not isinstance(spec.control_class, (int, np.integer))


def _as_tuple(x) -> tuple:
    return tuple(x) if isinstance(x, (tuple, list, np.ndarray)) else (x,)


class Control(Tracker):
    """The control variate (`validation.engine.control`) of spec.control_class: one class |n|² = K
    (an int) or several (a tuple), each with its companion's rate, series spacing and lags
    (spec.control_rate, control_every, control_lags: one value, or one per class)."""

    name = "control"
    per_realization = ("ctl_Ph", "ctl_Py", "ctl_Ey")
    shared = ("ctl_npairs",)

    def active(self, spec) -> bool:
        return bool(getattr(spec, "control_class", 0))

    @staticmethod
    def layout(spec, chunk) -> CV.ClassLayout:
        """The `ClassLayout` of spec (cached: it depends on the spec only)."""
        hit = _LAYOUTS.get(spec)
        if hit is not None:
            return hit
        amp = np.asarray(chunk.stepper.noise_amplitude, float).ravel()
        hit = CV.ClassLayout.build(chunk.lattice, _as_tuple(spec.control_class), _as_tuple(spec.control_rate),
                                   _as_tuple(spec.control_every), _as_tuple(spec.control_lags), amp, spec.dt)
        with _LAYOUT_LOCK:
            while len(_LAYOUTS) >= 8:
                _LAYOUTS.pop(next(iter(_LAYOUTS)))
            _LAYOUTS[spec] = hit
        return hit

    @staticmethod
    def _group_key(every) -> str:
        return f"e{int(every)}"

    def _series(self, spec, lay, state, key) -> list:
        """The recorded series of every group (one array for one class, a dict for several)."""
        v = state[key]
        return [v] if not _several(spec) else [v[self._group_key(g[0])] for g in lay.groups]

    def _pack(self, spec, lay, arrays):
        return arrays[0] if not _several(spec) else {self._group_key(g[0]): x for g, x in zip(lay.groups, arrays)}

    def init(self, spec, chunk, xi):
        """The companions start at the field's values; each series at step burn-in."""
        lay = self.layout(spec, chunk)
        y0 = xi.reshape(chunk.count, -1)[:, lay.idx].copy()
        first = [y0[:, g0:g1][:, None, :] if spec.burn_in_steps == 0 else np.empty((chunk.count, 0, g1 - g0), complex)
                 for _, g0, g1, _ in lay.groups]
        return dict(ctl_y=y0.copy(), ctl_y0=y0, ctl_h=self._pack(spec, lay, [f.copy() for f in first]),
                    ctl_ys=self._pack(spec, lay, [f.copy() for f in first]))

    def resume(self, spec, chunk, state, xi):
        lay = self.layout(spec, chunk)
        b = chunk.backend
        lv = _ControlLive()
        lv.xp, lv.backend, lv.burn = b.xp, b, spec.burn_in_steps
        lv.idx, lv.amp = b.asarray(lay.idx), b.asarray(lay.amp.astype(complex))
        # one class: its factor as a number, exactly as the one-class companion always did
        lv.a = float(lay.a[0]) if np.all(lay.a == lay.a[0]) else b.asarray(lay.a)
        lv.y = b.asarray(state["ctl_y"].copy())
        whole = len(lay.groups) == 1
        lv.groups = [(int(e), None if whole else (g0, g1), lv.idx if whole else b.asarray(lay.idx[g0:g1]), [], [])
                     for e, g0, g1, _ in lay.groups]
        lv.keys = [self._group_key(g[0]) for g in lay.groups] if _several(spec) else None
        return lv

    def draw(self, lv, w):
        """The increments s w of the classes' entries for a block of unit noise w (block, B, ...):
        (block, B, entries); taken once per block, before the steps scale w in place."""
        return lv.xp.take(lv.xp.reshape(w, (w.shape[0], w.shape[1], -1)), lv.idx, axis=2) * lv.amp

    def update(self, lv, xi, step, inc):
        lv.y = lv.a * lv.y + inc
        if step < lv.burn:
            return
        xp = lv.xp
        for every, sl, idx, hs, ys in lv.groups:
            if (step - lv.burn) % every == 0:
                hs.append(xp.take(xp.reshape(xi, (xi.shape[0], -1)), idx, axis=1))
                ys.append(lv.y if sl is None else lv.y[:, sl[0]:sl[1]])

    def suspend(self, lv, state):
        to = lv.backend.to_host
        out = dict(ctl_y=to(lv.y), ctl_y0=state["ctl_y0"])
        for key, slot in (("ctl_h", 3), ("ctl_ys", 4)):
            old = [state[key]] if lv.keys is None else [state[key][k] for k in lv.keys]
            new = [np.concatenate([o, np.stack([to(x) for x in g[slot]], axis=1)], axis=1) if g[slot] else o
                   for o, g in zip(old, lv.groups)]
            out[key] = new[0] if lv.keys is None else dict(zip(lv.keys, new))
        return out

    def finalize(self, spec, chunk, state):
        """Per-realization class-weighted pair sums P_ξ, P_y, E_y and the pair counts (one class:
        (B, L+1) and (L+1,); several: (B, L_max+1, classes) and (L_max+1, classes), NaN-padded)."""
        lay = self.layout(spec, chunk)
        d = lay.finalize(state["ctl_y0"], self._series(spec, lay, state, "ctl_h"),
                         self._series(spec, lay, state, "ctl_ys"), spec.burn_in_steps, spec.dt)
        if not _several(spec):
            d = {k: v[..., 0] for k, v in d.items()}
        return {f"ctl_{k}": v for k, v in d.items()}

    def reduce(self, spec, data, fit_window):
        """`ControlStatistics` (one class) or `ControlSet` (several)."""
        args = [data[k] for k in ("ctl_Ph", "ctl_Py", "ctl_Ey", "ctl_npairs")]
        if not _several(spec):
            return CV.estimate(spec.control_class, spec.control_rate, *args, spec.dt * spec.control_every,
                               tuple(fit_window))
        return CV.estimate_classes(spec.control_class, spec.control_rate, spec.control_every, *args, spec.dt,
                                   tuple(fit_window))


#: the registry of trackers, by name (the order in which a step updates them)
TRACKERS = {t.name: t for t in (Correlator(), Control())}


def active(spec) -> list:
    """The trackers spec measures, in registry order."""
    return [t for t in TRACKERS.values() if t.active(spec)]


def combine(trackers, parts: list) -> dict:
    """The trackers' data of independent parts (chunks or runs, in realization order): per-realization
    arrays concatenated, summed ones added (in order), shared ones taken from the first part."""
    out = {}
    for t in trackers:
        if t.per_realization[0] not in parts[0]:
            continue
        out.update({k: np.concatenate([p[k] for p in parts]) for k in t.per_realization})
        out.update({k: sum(p[k] for p in parts) for k in t.summed})
        out.update({k: parts[0][k] for k in t.shared})
    return out
