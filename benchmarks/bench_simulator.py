"""Speed of the simulator step: microseconds per realization-step.

Columns, all timed in the same run, interleaved, medians of `--repeats`:
  floor      the bare transforms one step needs: 4 rfft2 + 4 irfft2 of the full M x M grid
             (scipy.fft workers=1, workers=2, and axis-by-axis on 2-D views: floor(v));
             the ratio uses the smallest of the three;
  floor_pr   the pruned transforms the simulator actually calls, alone;
  step       validation's ETD step (nonlinear term + exponential update + lattice noise,
             noise drawn in blocks from per-realization generators, amortised);
  step+meas  run_segment over 4 noise blocks: the step plus the online measurements (the
             multiple-tau correlator, whose lag 0 is the variance), at the correlator depth
             (levels) of a run of the default duration;
  meas       the measurements alone: the correlator fed the same number of samples;
  numpy      a straightforward numpy version of the same step: numpy.fft rfft2/irfft2 on full
             grids, derivatives on the full padded spectrum, real-space white noise and a 9th
             transform for it (docs/numerics.md, "Noise"), new temporaries everywhere.
  (2p)       the same on both cores the way the simulator uses them (`--workers 2`: one process
             per core, each stepping its own batch of B realizations; throughput = total
             realization-steps / wall time of the slower process). scipy.fft's own threads
             (workers=2) do not pay at these sizes, see step(w2).
Ratios: meas/step = the measurements' share of a step (both columns of the same run);
best/floor = the simulator step over the floor at equal resources (1 core: step(w1) /
floor; 2 cores: step(2p) / floor(2p)); numpy/step(2p) = the straightforward numpy step (one
process; numpy.fft has no threads) over the simulator as run with --workers 2; numpy/step(w1)
at equal resources (one core each).
usage: python benchmarks/bench_simulator.py [--nmax 10 20 40 80] [--batch B] [--repeats 7] [--no-parallel]
"""
import argparse
import multiprocessing as mp
import statistics
import sys
import time

import numpy as np
import scipy.fft as sfft

sys.path.insert(0, ".")
from validation import build_spec  # noqa: E402
from validation.engine.ensemble import init_chunk, run_segment, NOISE_BLOCK, _setup  # noqa: E402
from validation.engine.integrators import tau_max  # noqa: E402
from validation.engine.measure import MultiTau  # noqa: E402
from validation.engine.noise import unit_noise_batch, gaussian_field  # noqa: E402


def numpy_step_factory(g, nmax, dt, B, rng):
    """Straightforward version: full padded grids, numpy.fft, real-space noise."""
    M = sfft.next_fast_len(4 * nmax + 1, real=True)
    kx = np.fft.fftfreq(M, 1.0 / M)[:, None]
    ky = np.fft.rfftfreq(M, 1.0 / M)[None, :]
    k2 = kx**2 + ky**2
    k4 = k2**2
    mask = (np.abs(kx) <= nmax) & (ky <= nmax)
    inv4 = np.where(k4 > 0, 1.0 / np.where(k4 > 0, k4, 1), 0.0)
    lam = g * k4
    E1 = np.exp(-lam * dt)
    phi1 = np.where(lam > 0, -np.expm1(-lam * dt) / np.where(lam > 0, lam, 1), dt)
    sig = np.sqrt(np.where(lam > 0, -np.expm1(-2 * lam * dt) / (2 * np.where(lam > 0, lam, 1)), dt))
    xi = np.zeros((B, M, M // 2 + 1), complex)

    def L(a, b):
        return a[0] * b[1] + a[1] * b[0] - 2 * a[2] * b[2]

    def derivs(c):
        return [np.fft.irfft2(-kx**2 * c, s=(M, M), norm="forward"),
                np.fft.irfft2(-ky**2 * c, s=(M, M), norm="forward"),
                np.fft.irfft2(-kx * ky * c, s=(M, M), norm="forward")]

    def step():
        nonlocal xi
        f = derivs(xi)
        S = np.fft.rfft2(L(f, f) / 2 * 2, norm="forward")
        p = derivs(S * inv4)
        N = -0.5 * np.fft.rfft2(L(f, p), norm="forward") * mask
        noise = np.fft.rfft2(rng.standard_normal((B, M, M)) * M, norm="forward") * mask
        xi = E1 * xi + phi1 * N + sig * noise
        xi[:, 0, 0] = xi[:, 0, 0].real
    return step, M


def timeit(fn, n):
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n


def timeit_parallel(make, n, procs=2):
    """Wall seconds per call of fn = make() run n times in each of `procs` forked processes at once
    (each builds its own state; a barrier aligns the starts; the slower process sets the time)."""
    ctx = mp.get_context("fork")
    bar, q = ctx.Barrier(procs), ctx.Queue()

    def child():
        fn = make()
        fn()
        bar.wait()
        t = time.perf_counter()
        for _ in range(n):
            fn()
        q.put(time.perf_counter() - t)

    ps = [ctx.Process(target=child) for _ in range(procs)]
    for p in ps:
        p.start()
    out = max(q.get() for _ in ps)
    for p in ps:
        p.join()
    return out / n


def bench(nmax, B, repeats, g=0.5, parallel=True):
    # a short run with the correlator depth of one of the default duration (max_lag 4 tau_max)
    spec = build_spec(g, nmax, steps=10 * NOISE_BLOCK, realizations=B, seed=1, batch=B, burn_in=0,
                      max_lag=4 * tau_max(g))
    lat, model, stepper, v0 = _setup(spec)
    M = model.M
    rng = np.random.default_rng(0)
    rngs = [np.random.default_rng(i) for i in range(B)]
    xi = np.stack([gaussian_field(rng, lat, v0) for _ in range(B)])
    nsteps = NOISE_BLOCK if nmax <= 40 else NOISE_BLOCK // 4
    x_real = rng.standard_normal((B, M, M))
    x2 = x_real.reshape(-1, M)
    Mh = M // 2 + 1
    c_full = sfft.rfft2(x_real)
    res = {k: [] for k in ("floor1", "floor2", "floorv", "floor_pr", "step", "stepmeas", "meas", "numpy", "step2",
                           "floor_2p", "step_2p", "numpy_2p")}

    def floor(w):
        def f():
            for _ in range(4):
                sfft.rfft2(x_real, norm="forward", workers=w)
                sfft.irfft2(c_full, s=(M, M), norm="forward", workers=w)
        return f

    n1, Mh, cS = nmax + 1, M // 2 + 1, model.cS
    a_xi = np.zeros((3 * B, M, n1), complex)
    a_phi = np.zeros((3 * B, M, cS), complex)
    pad = np.zeros((3 * B, M, Mh), complex)
    x2 = x_real.reshape(-1, M)

    cf = np.ascontiguousarray(c_full)

    def floor_views():  # 8 full transforms done axis by axis on 2-D/3-D views (often faster)
        for _ in range(4):
            r = sfft.rfft(x2, axis=-1, norm="forward").reshape(B, M, Mh)
            sfft.fft(r, axis=-2, norm="forward")
            a = sfft.ifft(cf, axis=-2, norm="forward")
            sfft.irfft(a.reshape(-1, Mh), n=M, axis=-1, norm="forward")

    def pruned():  # exactly the transform calls of model.nonlinear, alone (no products)
        sfft.ifft(a_xi, axis=-2, norm="forward")
        sfft.irfft(pad.reshape(-1, Mh), n=M, axis=-1, norm="forward")
        r = sfft.rfft(x2, axis=-1, norm="forward").reshape(B, M, Mh)[..., :cS]
        sfft.fft(r, axis=-2, norm="forward")
        sfft.ifft(a_phi, axis=-2, norm="forward")
        sfft.irfft(pad.reshape(-1, Mh), n=M, axis=-1, norm="forward")
        r = sfft.rfft(x2, axis=-1, norm="forward").reshape(B, M, Mh)[..., :n1]
        sfft.fft(r, axis=-2, norm="forward")

    def step_block(w):
        def f():
            model.workers = w
            nz = unit_noise_batch(rngs, lat, nsteps)
            for k in range(nsteps):
                stepper.step(xi, nz[k])
            model.workers = 1
        return f

    state = init_chunk(spec, 0, B)
    nmeas = 4 * NOISE_BLOCK

    def step_meas():
        run_segment(spec, state, nmeas)

    def meas():
        mt = MultiTau(spec.levels, spec.p, (B, xi.shape[1] * xi.shape[2]))
        flat = xi.reshape(B, -1)
        for _ in range(nmeas):
            mt.add(flat)

    npstep, _ = numpy_step_factory(g, nmax, spec.dt, B, np.random.default_rng(1))

    n_inner = max(1, int(2e6 / (B * M * M)))
    for _ in range(repeats):
        res["floor1"].append(timeit(floor(1), n_inner) / B)
        res["floor2"].append(timeit(floor(2), n_inner) / B)
        res["floorv"].append(timeit(floor_views, n_inner) / B)
        res["floor_pr"].append(timeit(pruned, n_inner) / B)
        res["step"].append(timeit(step_block(1), 1) / (B * nsteps))
        res["step2"].append(timeit(step_block(2), 1) / (B * nsteps))
        if nmax <= 40:
            res["stepmeas"].append(timeit(step_meas, 1) / (B * nmeas))
            res["meas"].append(timeit(meas, 1) / (B * nmeas))
        res["numpy"].append(timeit(npstep, max(1, n_inner // 2)) / B)
        if parallel:  # per realization-step over both processes: divide by 2 B
            fl_fn = floor_views if res["floorv"][-1] < res["floor1"][-1] else floor(1)
            res["floor_2p"].append(timeit_parallel(lambda: fl_fn, n_inner) / (2 * B))
            res["step_2p"].append(timeit_parallel(lambda: step_block(1), 1) / (2 * B * nsteps))
            res["numpy_2p"].append(timeit_parallel(
                lambda: numpy_step_factory(g, nmax, spec.dt, B, np.random.default_rng(1))[0],
                max(1, n_inner // 2)) / (2 * B))
    med = {k: (statistics.median(v) * 1e6 if v else float("nan")) for k, v in res.items()}
    return M, med


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--nmax", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--batch", type=int, default=None, help="realizations per batch (default: the simulator's)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--no-parallel", action="store_true", help="skip the two-process columns")
    a = ap.parse_args(argv)
    print(f"# us per realization-step, batch B per process ({a.batch or 'the simulator default'}), medians of "
          f"{a.repeats}; exact dealiasing, etd")
    print(f"{'nmax':>5} {'M':>4} {'B':>2} {'floor(w1)':>10} {'floor(w2)':>10} {'floor(v)':>9} {'floor_pr':>9} {'step(w1)':>9} "
          f"{'step(w2)':>9} {'step+meas':>10} {'meas':>7} {'meas/step':>9} {'numpy':>9} {'floor(2p)':>10} {'step(2p)':>9} {'numpy(2p)':>10} "
          f"{'w1/floor':>9} {'2p/floor2p':>10} {'numpy/w1':>9} {'numpy/2p':>9}")
    for n in a.nmax:
        B = a.batch or build_spec(0.5, n, realizations=8).batch
        M, m = bench(n, B, a.repeats, parallel=not a.no_parallel)
        fl = min(m["floor1"], m["floor2"], m["floorv"])
        print(f"{n:5d} {M:4d} {B:2d} {m['floor1']:10.1f} {m['floor2']:10.1f} {m['floorv']:9.1f} {m['floor_pr']:9.1f} "
              f"{m['step']:9.1f} {m['step2']:9.1f} {m['stepmeas']:10.1f} {m['meas']:7.1f} {m['meas'] / m['step']:9.3f} {m['numpy']:9.1f} {m['floor_2p']:10.1f} "
              f"{m['step_2p']:9.1f} {m['numpy_2p']:10.1f} {m['step'] / fl:9.2f} {m['step_2p'] / m['floor_2p']:10.2f} "
              f"{m['numpy'] / m['step']:9.2f} {m['numpy'] / m['step_2p']:9.2f}", flush=True)


if __name__ == "__main__":
    main()
