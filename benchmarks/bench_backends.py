"""Speed of the engine's step on every array backend present: microseconds per realization-step.

For each backend that resolves here (numpy; array_api_strict; cupy and torch when installed, on
their device), n_max and batch B (realizations stepped as one array), with exact dealiasing:
  step       one ETD step (FvK term by pruned FFTs + exponential update), noise block given;
             wall clock (the device synchronised), median of --repeats, per realization-step;
  cpu        the process CPU time of the same steps (on a loaded machine the wall clock also
             counts the waits for a core; for a GPU backend it is the host's share);
  noise      drawing a block of noise and assembling the increments, per realization-step
             (validation.engine.noise: numpy draws PCG64 normals on the host; every other
             backend the counter-based Philox4x32-10 on its device);
  measure    one sample into the online correlator (validation.engine.measure.MultiTau, on the
             backend's device: the measurements need no transfer), its block correlations
             included, per realization-step;
  to_host    moving the state to the host, per realization: what the end of a segment (a
             checkpoint) costs, and what a measurement would cost if it were made on the host;
  MB         the estimated working set of the batch (16 M^2 doubles per realization); a batch
             whose estimate exceeds a quarter of the free memory (host or device) is skipped.
usage: python benchmarks/bench_backends.py [--nmax 20 64 128 256] [--batch 1 64 1024] [--repeats 3]
"""
import argparse
import importlib
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from validation.engine.backend import resolve  # noqa: E402
from validation.engine.integrators import ETD  # noqa: E402
from validation.engine.measure import MultiTau  # noqa: E402
from validation.engine.model import FvKModel  # noqa: E402
from validation.engine.noise import noise_stream, unit_noise_batch  # noqa: E402

G, DT, BLOCK = 0.5, 1e-7, 8
BYTES_PER_M2 = 16 * 8  # the working set of one realization, in bytes per grid point


def present_backends():
    """The backends that resolve here, and whether a GPU was found."""
    out, gpu = [], False
    for name in ("numpy", "array_api_strict", "cupy", "torch"):
        try:
            b = resolve(name)
        except ValueError as e:
            print(f"# {name}: not available ({e})")
            continue
        gpu |= str(b.device) != "cpu" and name != "array_api_strict"
        out.append(b)
    return out, gpu


def free_bytes(backend) -> float:
    """Free memory where the backend's arrays live."""
    if backend.name == "cupy":
        return float(importlib.import_module("cupy").cuda.runtime.memGetInfo()[0])
    if backend.name == "torch" and backend.device.type == "cuda":
        return float(importlib.import_module("torch").cuda.mem_get_info(backend.device)[0])
    with open("/proc/meminfo") as f:
        info = dict(line.split(":", 1) for line in f)
    return float(info["MemAvailable"].split()[0]) * 1024


def timed(backend, fn, n):
    """(wall, cpu) seconds per call of fn, n calls, the device synchronised."""
    backend.synchronize()
    t, c = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    backend.synchronize()
    return (time.perf_counter() - t) / n, (time.process_time() - c) / n


def bench(backend, nmax, B, repeats):
    model = FvKModel(G, nmax, "exact")
    stepper = ETD(model, DT)
    lat = model.lattice
    rngs = [noise_stream(s, backend.name) for s in np.random.SeedSequence(1).spawn(B)]
    on = None if backend.name == "numpy" else backend
    # a smooth small state that stays bounded over the timed steps
    xi = backend.asarray(np.broadcast_to(1e-3 / (1.0 + lat.n4), (B,) + lat.shape).astype(complex))
    w = unit_noise_batch(rngs, lat, 1, on)[0, ...]

    def step():
        stepper.step(xi, w)

    def noise():
        unit_noise_batch(rngs, lat, BLOCK, on)

    def to_host():
        backend.to_host(xi)

    mt = MultiTau(4, 16, (B, lat.shape[0] * lat.shape[1]), backend=backend)

    def measure():
        mt.add(backend.xp.reshape(xi, (B, -1)))

    first, _ = timed(backend, step, 1)  # warm-up: plans, buffers, constants on the device
    n = max(2, int(0.2 / max(first, 1e-6)))
    res = {k: [] for k in ("step", "cpu", "noise", "measure", "to_host")}
    for _ in range(repeats):
        wall, cpu = timed(backend, step, n)
        res["step"].append(wall / B)
        res["cpu"].append(cpu / B)
        res["noise"].append(timed(backend, noise, max(1, n // BLOCK))[0] / (B * BLOCK))
        res["measure"].append(timed(backend, measure, max(64, n))[0] / B)
        res["to_host"].append(timed(backend, to_host, n)[0] / B)
    return model.M, {k: statistics.median(v) * 1e6 for k, v in res.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--nmax", type=int, nargs="+", default=[20, 64, 128, 256])
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    backends, gpu = present_backends()
    print(f"# {'GPU found' if gpu else 'no GPU found'}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores; us per realization-step (to_host: per realization), "
          f"medians of {a.repeats}; etd, exact dealiasing, float64")
    print(f"{'backend':>16} {'device':>10} {'nmax':>5} {'M':>5} {'B':>5} {'MB':>7} {'step':>10} {'cpu':>10} "
          f"{'noise':>8} {'measure':>8} {'to_host':>8}")
    for b in backends:
        for nmax in a.nmax:
            for B in a.batch:
                M = FvKModel(G, nmax).M
                mb = BYTES_PER_M2 * M * M * B / 1e6
                dev = "cpu" if b.name in ("numpy", "array_api_strict") else str(b.device)
                head = f"{b.name:>16} {dev:>10} {nmax:5d} {M:5d} {B:5d} {mb:7.0f}"
                if mb * 1e6 > 0.25 * free_bytes(b):
                    print(f"{head} {'skipped: memory':>10}", flush=True)
                    continue
                M, m = bench(b, nmax, B, a.repeats)
                print(f"{head} {m['step']:10.1f} {m['cpu']:10.1f} {m['noise']:8.2f} {m['measure']:8.2f} "
                      f"{m['to_host']:8.2f}",
                      flush=True)


if __name__ == "__main__":
    main()
