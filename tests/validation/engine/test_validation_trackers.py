"""The trackers of validation.engine.trackers: the protocol seen from a tracker of its own (every
step after the burn-in reaches it, with the noise the step used), how their arrays combine over
chunks and runs, segments cut anywhere, and the phases of the step loop."""
import numpy as np
import pytest

from validation.api import build_spec
from validation.drivers import LANGEVIN, execute
from validation.engine import ensemble
from validation.engine import trackers as TR
from validation.engine.integrators import BlowUpError


class MeanSquare(TR.Tracker):
    """|ξ_n|² averaged over every step after the burn-in (an independent measurement of the
    correlator's lag 0), the sum of the unit noise each step used (drawn before the steps scale it)
    and the sum of the field before each step."""

    name = "mean_square"
    per_realization = ("ms", "ms_steps")
    summed = ("ms_total",)
    shared = ("ms_burn",)

    def init(self, spec, chunk, xi):
        return dict(ms_sum=np.zeros(xi.shape), ms_n=np.zeros(chunk.count), ms_w=np.zeros(xi.shape, complex),
                    ms_pre=np.zeros(xi.shape, complex))

    def resume(self, spec, chunk, state, xi):
        return dict(burn=spec.burn_in_steps, s=state["ms_sum"].copy(), n=state["ms_n"].copy(),
                    w=state["ms_w"].copy(), pre=state["ms_pre"].copy(), prev=xi.copy())

    def draw(self, lv, w):
        return w.copy()

    def update(self, lv, xi, step, inc):
        lv["w"] += inc
        lv["pre"] += lv["prev"]
        lv["prev"] = xi.copy()
        if step > lv["burn"]:
            lv["s"] += np.abs(xi) ** 2
            lv["n"] += 1

    def suspend(self, lv, state):
        return dict(ms_sum=lv["s"], ms_n=lv["n"], ms_w=lv["w"], ms_pre=lv["pre"])

    def finalize(self, spec, chunk, state):
        ms = (state["ms_sum"] / state["ms_n"][:, None, None]).reshape(chunk.count, -1)
        return dict(ms=ms, ms_steps=state["ms_n"], ms_total=ms.sum(0), ms_burn=np.array(spec.burn_in_steps),
)

    def reduce(self, spec, data, fit_window):
        return data["ms"].mean(0)


@pytest.fixture
def with_mean_square(monkeypatch):
    monkeypatch.setitem(TR.TRACKERS, "mean_square", MeanSquare())


def test_a_tracker_of_its_own_sees_every_step_after_the_burn_in(with_mean_square):
    """sample_every = 1: the correlator's lag-0 mean is the same average of |ξ_n|² over the same
    steps, summed in another order; the step count is the spec's; the sums over chunks are those of
    the per-realization arrays; and the noise a step used is the noise of the realization's own stream."""
    spec = build_spec(0.4, 3, steps=300, burn_in=0.05, realizations=5, batch=2, seed=4)
    d = execute(LANGEVIN, spec)
    assert np.all(d["ms_steps"] == spec.steps)
    ms = d["ms"].copy()
    ms[:, 0] = 0.0  # the correlator's variance excludes the zero mode
    np.testing.assert_allclose(d["var"], ms, rtol=1e-11)
    np.testing.assert_allclose(d["ms_total"], d["ms"].sum(0), rtol=1e-13)
    assert int(d["ms_burn"]) == spec.burn_in_steps


def test_the_noise_a_tracker_draws_is_the_noise_the_step_used(with_mean_square):
    """Linear model, euler: ξ_{k+1} = ξ_k − g|n|^4 dt ξ_k + √dt w_k exactly, so over the run
    ξ_end − ξ_0 + g|n|^4 dt Σ_k ξ_k = √dt Σ_k w_k, with the w the tracker took from each block
    (over two segments: its state is carried)."""
    spec = build_spec(0.5, 3, steps=256, burn_in=0, realizations=2, batch=2, seed=1, linear=True,
                      integrator="euler", dt=2.0**-10)
    st = ensemble.init_chunk(spec, 0, 2)
    xi0 = st["xi"].copy()
    st = ensemble.run_segment(spec, ensemble.run_segment(spec, st, 128), 128)
    lat = ensemble._setup(spec)[0]
    lhs = (st["xi"] - xi0 + spec.g * lat.n4 * spec.dt * st["ms_pre"]) * lat.nonzero
    rhs = np.sqrt(spec.dt) * st["ms_w"] * lat.nonzero
    assert np.abs(rhs).min(initial=np.inf, where=lat.nonzero[None] > 0) > 1e-3
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12 * np.abs(xi0).max())


def test_segments_cut_anywhere_give_the_same_tracker_states():
    """advance(a) then advance(b) == advance(a + b) for every tracker's state (the correlator and the
    companions of every class, whose series have different spacings)."""
    spec = build_spec(0.5, 3, steps=640, burn_in=0.01, realizations=2, seed=7, control_class="all")
    one = ensemble.run_segment(spec, ensemble.init_chunk(spec, 0, 2), spec.total_steps)
    st = ensemble.init_chunk(spec, 0, 2)
    done = 0
    for n in (64, 192, 128):
        st = ensemble.run_segment(spec, st, n)
        done += n
    st = ensemble.run_segment(spec, st, spec.total_steps - done)
    for k in ("xi", "ctl_y", "ctl_y0"):
        assert np.array_equal(st[k], one[k]), k
    for k in ("corr", "ctl_h", "ctl_ys"):
        assert st[k].keys() == one[k].keys()
        for kk in st[k]:
            assert np.array_equal(st[k][kk], one[k][kk]), (k, kk)


def test_combine_concatenates_sums_and_shares():
    t = TR.TRACKERS["correlator"]
    parts = [dict(var=np.full((2, 3), float(i)), C_class=np.full((2, 4, 1), float(i)), C_shell=np.zeros((2, 4, 1)),
                  P_class=np.full((2, 4, 1), 2.0 * i), C_mode_sum=np.full(3, i + 0.5), lag_samples=np.arange(4) + 10 * i) for i in range(3)]
    out = TR.combine([t, TR.TRACKERS["control"]], parts)
    assert set(out) == set(t.keys)  # the control variate's arrays are absent: not combined
    np.testing.assert_array_equal(out["var"][:, 0], [0, 0, 1, 1, 2, 2])
    assert np.all(out["C_mode_sum"] == 0.5 + 1.5 + 2.5)
    np.testing.assert_array_equal(out["lag_samples"], np.arange(4))


@pytest.mark.parametrize("control", [0, 1, "all"])
def test_chunks_combine_in_realization_order(control):
    """The data of chunks of 2 and of 3 realizations agree (each realization its own noise stream);
    a wrong order of the concatenation would swap realizations."""
    kw = dict(g=0.5, nmax=3, steps=256, burn_in=0.02, realizations=5, seed=8, control_class=control)
    a = execute(LANGEVIN, build_spec(**kw, batch=2))
    b = execute(LANGEVIN, build_spec(**kw, batch=3))
    keys = [k for t in TR.active(build_spec(**kw)) for k in t.keys]
    assert ("ctl_Ph" in keys) == bool(control)
    for k in keys:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-10, atol=1e-14, err_msg=k)


def test_check_blowup_is_the_last_phase_of_a_block():
    spec = build_spec(0.5, 3, steps=128, burn_in=0, realizations=1, seed=0)
    _, _, stepper, v0 = ensemble._setup(spec)
    backend = ensemble.spec_backend(spec)
    xi = np.zeros((1,) + v0.shape, complex)
    bound = np.full(v0.shape, np.inf)
    ensemble.check_blowup(spec, stepper, xi, bound, 64, backend)  # finite: nothing raised
    xi[0, 1, 1] = np.inf
    with pytest.raises(BlowUpError, match="blew up at step 64"):
        ensemble.check_blowup(spec, stepper, xi, bound, 64, backend)
    xi[0, 1, 1] = 10.0
    with pytest.raises(BlowUpError):
        ensemble.check_blowup(spec, stepper, xi, np.full(v0.shape, 99.0), 64, backend)
