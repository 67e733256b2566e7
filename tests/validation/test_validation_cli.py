"""The CLI python -m validation simulate: bad input -> exit 2 with one line, --json keys, --out, and
each option against an independent re-computation of the run it asks for."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sce
from validation.cli import main as cli_main
from validation.engine.lattice import CompactLattice
from validation.engine.model import FvKModel
from validation.engine.noise import gaussian_field, unit_noise

CMD = [sys.executable, "-m", "validation", "simulate"]
BASE = ["--g", "0.4", "--nmax", "3", "--steps", "256", "--realizations", "2", "--seed", "4"]


def run(args, **kw):
    return subprocess.run(CMD + args, capture_output=True, text=True, cwd=kw.get("cwd", "."), timeout=120)


@pytest.mark.parametrize("bad", [
    ["--g", "-1", "--nmax", "4"], ["--g", "1", "--nmax", "0"], ["--g", "1", "--nmax", "4", "--dt", "0"],
    ["--g", "1", "--nmax", "4", "--realizations", "0"], ["--g", "1", "--nmax", "4", "--integrator", "rk"],
    ["--g", "1", "--nmax", "4", "--dealias", "no"], ["--g", "x", "--nmax", "4"],
    ["--g", "1", "--nmax", "4", "--steps", "4", "--time", "1"], ["--g", "1", "--nmax", "2", "--time", "0.01"]])
def test_bad_input_exit_2(bad):
    p = run(bad)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def test_json_summary_keys():
    p = run(BASE + ["--json"])
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    for k in ("g", "nmax", "dt", "steps", "realizations", "wall_seconds", "shells", "classes"):
        assert k in s
    assert [sh["n"] for sh in s["shells"]] == [1, 2, 3]
    for k in ("n", "gamma_static", "gamma_static_err", "gamma_dynamic", "gamma_dynamic_err"):
        assert k in s["shells"][0]
    for k in ("n2", "gamma_static", "gamma_static_err", "gamma_dynamic", "gamma_dynamic_err", "gamma_initial"):
        assert k in s["classes"][0]
    assert s["g"] == 0.4 and s["steps"] == 256 and s["realizations"] == 2


def test_out_file_and_same_numbers_as_api(tmp_path):
    out = tmp_path / "run.npz"
    p = run(BASE + ["--out", str(out)])
    assert p.returncode == 0, p.stderr
    z = np.load(out)
    from validation import simulate
    assert str(z["version"]) == sce.__version__ and int(z["seed"]) == 4
    r = simulate(0.4, 3, steps=256, realizations=2, seed=4)
    assert np.array_equal(z["shell_gamma_static"], r.shell.gamma_static)
    assert z["mode_C"].shape == r.mode.C.shape and z["class_C"].shape == r.n2class.C.shape
    assert not (tmp_path / "run.ckpt").exists()  # checkpoint removed after success


def test_out_hdf5_holds_the_npz_fields(tmp_path):
    h5py = pytest.importorskip("h5py")
    p = run(BASE + ["--out", str(tmp_path / "run.h5")])
    q = run(BASE + ["--out", str(tmp_path / "run.npz")])
    assert p.returncode == 0 and q.returncode == 0, p.stderr + q.stderr
    z = np.load(tmp_path / "run.npz")
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert set(f.keys()) | {"summary_json"} == set(z.files)
        for k in z.files:
            if k == "summary_json":
                continue
            v = f[k][()]
            v = v.decode() if isinstance(v, bytes) else v
            a = z[k]
            if k in ("wall_seconds", "elapsed_seconds"):
                continue  # timing differs between the runs
            assert (np.array_equal(v, a, equal_nan=True) if a.dtype.kind in "fc"
                    else np.array_equal(v, a)), k
        s = json.loads(f.attrs["summary_json"])
    assert s["seed"] == 4 and [sh["n"] for sh in s["shells"]] == [1, 2, 3]
    assert not (tmp_path / "run.ckpt").exists()


def test_out_hdf5_without_h5py_is_a_one_line_error(tmp_path):
    # a directory named h5py on the path that is not a package makes `import h5py` fail
    fake = tmp_path / "fake"
    (fake / "h5py").mkdir(parents=True)
    (fake / "h5py" / "__init__.py").write_text("raise ImportError('no h5py here')\n")
    import os
    env = dict(os.environ, PYTHONPATH=f"{fake}{os.pathsep}{os.getcwd()}")
    p = subprocess.run(CMD + BASE + ["--out", str(tmp_path / "r.h5")], capture_output=True, text=True,
                       env=env, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "h5py" in p.stderr


def test_subcommands_and_bad_command():
    """python -m validation: one parser; a missing or unknown command is a one-line error, exit 2."""
    for bad in ([], ["nonsense"]):
        p = subprocess.run([sys.executable, "-m", "validation", *bad], capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    p = subprocess.run([sys.executable, "-m", "validation", "report", "--out", "unused", "--quick", "--dry-run"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "projected:" in p.stdout, p.stderr


# --------------------------------------------------------------------------- independent references
# A short run re-done here from its definition: the documented seeding (realization i owns
# SeedSequence(seed).spawn(R)[i], split into an initial-field and a noise stream, noise drawn 64
# steps at a time), the step formula written out below, and Γ_stat = 1/(2 <|ξ|²>) averaged over a
# shell round(|n|) = k with the full-plane weights 2 (n_y > 0), 1 (n_y = 0) -- not the package's
# integrators, shell matrices or statistics.

SMALL = dict(g=0.4, nmax=3, dt=2.0**-9, steps=96, seed=7, R=2)


def cli_json(args, capsys):
    """python -m validation simulate ARGS --json, in-process (the same main as the module)."""
    assert cli_main(["simulate", *args, "--json", "--no-progress"]) == 0
    return json.loads(capsys.readouterr().out)


def small_args(dealias="exact", integrator="etd", operator=None, **kw):
    p = dict(SMALL, **kw)
    a = ["--g", str(p["g"]), "--nmax", str(p["nmax"]), "--dt", repr(p["dt"]), "--steps", str(p["steps"]),
         "--realizations", str(p["R"]), "--seed", str(p["seed"]), "--dealias", dealias,
         "--integrator", integrator, "--burn-in", repr(p.get("burn_in", 0.0))]
    return a + (["--operator", operator] if operator else [])


def sce_rates(g, nmax):
    """Γ_n of eq:disc integ eq from the sce package's lattice solver, in the compact rfft layout."""
    lat = CompactLattice(nmax)
    sol = sce.solve_lattice(g, nmax, "box")
    return np.array([[sol.gamma(int(lat.kx[r, 0]), c) if (r, c) != (0, 0) else 0.0
                      for c in range(nmax + 1)] for r in range(2 * nmax + 1)])


def plain_grid_force(xi, nmax, M):
    """-1/2 FT[L(ξ, χ)], χ = ∇⁻⁴ L(ξ, ξ), with full complex FFTs on an M x M grid (numpy.fft), as a
    plain pseudo-spectral code does; M = 2 nmax + 1 is the aliased grid, M >= 4 nmax + 1 exact."""
    n = nmax
    lat = CompactLattice(n)
    kx_c, ky_c = lat.kx.astype(int), np.broadcast_to(np.arange(n + 1), lat.shape)
    full = np.zeros((M, M), complex)
    full[kx_c % M, ky_c % M] = xi
    full[(-kx_c) % M, (-ky_c) % M] = np.conj(xi)
    k = np.fft.fftfreq(M, 1.0 / M)
    kx, ky = k[:, None], k[None, :]

    def grid(c):
        return np.fft.ifft2(c, norm="forward").real

    def coef(f):
        return np.fft.fft2(f, norm="forward")

    def L(fc, hc):
        return (grid(-kx**2 * fc) * grid(-ky**2 * hc) + grid(-ky**2 * fc) * grid(-kx**2 * hc)
                - 2 * grid(-kx * ky * fc) * grid(-kx * ky * hc))

    k4 = (kx**2 + ky**2) ** 2
    chi = coef(L(full, full)) / np.where(k4 > 0, k4, 1.0) * (k4 > 0)
    N = -0.5 * coef(L(full, chi))
    out = N[kx_c % M, ky_c % M]
    out[0, 0] = 0.0
    return out


def euler_step(force, rate):
    def step(xi, w, dt):
        return xi + dt * (force(xi) - rate * xi) + math.sqrt(dt) * w
    return step


def etd_step(force, rate, lam):
    """ξ <- e^{-Λdt} ξ + (1 - e^{-Λdt})/Λ (N - (g|n|⁴ - Λ) ξ) + sqrt((1 - e^{-2Λdt})/(2Λ)) w."""
    def step(xi, w, dt):
        pos = lam > 0
        L = np.where(pos, lam, 1.0)
        e1 = np.exp(-lam * dt)
        phi = np.where(pos, (1 - e1) / L, dt)
        sig = np.sqrt(np.where(pos, (1 - np.exp(-2 * lam * dt)) / (2 * L), dt))
        return e1 * xi + phi * (force(xi) - (rate - lam) * xi) + sig * w
    return step


def reference_gamma_static(step, g, nmax, dt, steps, seed, R, burn_steps=0):
    """(Γ_stat per shell, its standard error) of R realizations of `step`, from scratch."""
    lat = CompactLattice(nmax)
    rates = sce_rates(g, nmax)
    v0 = np.where(rates > 0, 1 / (2 * np.where(rates > 0, rates, 1.0)), 0.0)
    kx = lat.kx.astype(float)
    ky = np.broadcast_to(np.arange(nmax + 1.0), lat.shape)
    weight = np.where(ky > 0, 2.0, 1.0) * ((kx != 0) | (ky != 0))
    k = np.rint(np.hypot(kx, ky))
    shell_var = []
    for sq in np.random.SeedSequence(seed).spawn(R):
        init_seq, noise_seq = sq.spawn(2)
        xi = gaussian_field(np.random.default_rng(init_seq), lat, v0)
        rng = np.random.default_rng(noise_seq)
        acc, total = np.zeros(lat.shape), burn_steps + steps
        for s in range(total):
            if s % 64 == 0:
                w = unit_noise(rng, lat, 64)
            xi = step(xi, w[s % 64], dt)
            if s + 1 > burn_steps:
                acc += np.abs(xi) ** 2
        var = acc / steps
        shell_var.append([np.sum(weight * var * (k == j)) / np.sum(weight * (k == j)) for j in range(1, nmax + 1)])
    v = np.array(shell_var)
    vm = v.mean(0)
    return 1 / (2 * vm), v.std(0, ddof=1) / math.sqrt(R) / (2 * vm**2)


def shells(d, key="gamma_static"):
    return np.array([np.nan if s[key] is None else s[key] for s in d["shells"]], float)


# --------------------------------------------------------------------------- the model behind the CLI
def test_plain_grid_reference_is_the_exact_and_the_aliased_force(rng):
    """The aliased force equals a plain (2n+1)² pseudo-spectral evaluation; on a >= (4n+1)² grid the
    same plain evaluation is the exact force; the two differ by the aliasing (not by rounding)."""
    nmax = 3
    lat = CompactLattice(nmax)
    xi = gaussian_field(rng, lat, 1.0 / (1.0 + lat.n4))
    al = FvKModel(0.3, nmax, "aliased").nonlinear(xi)
    ex = FvKModel(0.3, nmax, "exact").nonlinear(xi)
    scale = np.abs(ex).max()
    assert np.abs(al - plain_grid_force(xi, nmax, 2 * nmax + 1)).max() <= 1e-12 * scale
    assert np.abs(ex - plain_grid_force(xi, nmax, 4 * nmax + 1)).max() <= 1e-12 * scale
    assert np.abs(ex - al).max() > 1e-3 * scale


# --------------------------------------------------------------------------- each CLI option
def test_cli_dealias_aliased_is_the_plain_grid_simulation(capsys):
    """--dealias aliased runs the plain-grid force; --dealias exact the exact one; they differ."""
    g, n = SMALL["g"], SMALL["nmax"]
    lat = CompactLattice(n)
    rate, lam = g * lat.n4, sce_rates(g, n)
    p = dict(g=g, nmax=n, dt=SMALL["dt"], steps=SMALL["steps"], seed=SMALL["seed"], R=SMALL["R"])
    for dealias, M in (("aliased", 2 * n + 1), ("exact", 4 * n + 1)):
        d = cli_json(small_args(dealias), capsys)
        want, want_err = reference_gamma_static(
            etd_step(lambda x: plain_grid_force(x, n, M), rate, lam), **p)
        np.testing.assert_allclose(shells(d), want, rtol=1e-9)
        np.testing.assert_allclose(shells(d, "gamma_static_err"), want_err, rtol=1e-6)
        assert d["dealias"] == dealias
        if dealias == "aliased":
            aliased = shells(d)
    assert np.abs(aliased / shells(d) - 1).max() > 1e-6  # the aliasing shows in the statistics


def test_cli_integrator_euler_is_the_euler_update(capsys):
    """--integrator euler: ξ + dt (-g|n|⁴ ξ + N(ξ)) + √dt w, step by step."""
    g, n = SMALL["g"], SMALL["nmax"]
    model = FvKModel(g, n)
    d = cli_json(small_args(integrator="euler"), capsys)
    want, _ = reference_gamma_static(euler_step(model.nonlinear, model.rate),
                                     g, n, SMALL["dt"], SMALL["steps"], SMALL["seed"], SMALL["R"])
    np.testing.assert_allclose(shells(d), want, rtol=1e-9)
    assert d["integrator"] == "euler" and d["operator"] == "bare"


def test_cli_operator_sets_the_exactly_integrated_rates(capsys):
    """--operator sce integrates the discrete SCE rates Γ_n exactly, --operator bare g|n|⁴
    ("Time-step bias" in docs/numerics.md); with the same seed the two give different statistics."""
    g, n = SMALL["g"], SMALL["nmax"]
    model = FvKModel(g, n)
    got = {}
    for op, lam in (("sce", sce_rates(g, n)), ("bare", model.rate)):
        d = cli_json(small_args(operator=op), capsys)
        want, _ = reference_gamma_static(etd_step(model.nonlinear, model.rate, lam),
                                         g, n, SMALL["dt"], SMALL["steps"], SMALL["seed"], SMALL["R"])
        np.testing.assert_allclose(shells(d), want, rtol=1e-9)
        assert d["operator"] == op
        got[op] = shells(d)
    assert np.abs(got["sce"] / got["bare"] - 1).max() > 1e-6


@pytest.mark.slow
def test_cli_operator_sce_cuts_the_dt_bias(capsys):
    """As documented ("Time-step bias"): with the bare operator the whole nonlinear force is explicit
    and Γ_stat of the top shell carries a large O(dt) bias; the sce operator cuts it. Here
    (g = 0.5, n_max = 3) going from dt = 2^-7 to 2^-5 moves the top shell by about -12 % (bare) and
    under 1 % (sce)."""
    top = {}
    for op in ("bare", "sce"):
        run_ = [cli_json(["--g", "0.5", "--nmax", "3", "--time", "20", "--realizations", "8", "--seed", "3",
                          "--operator", op, "--dt", repr(dt)], capsys) for dt in (2.0**-7, 2.0**-5)]
        fine, coarse = (shells(d)[-1] for d in run_)
        err = math.hypot(*(shells(d, "gamma_static_err")[-1] for d in run_))
        top[op] = (coarse - fine, err)
    (b_bare, e_bare), (b_sce, _) = top["bare"], top["sce"]
    assert b_bare < -10 * e_bare and abs(b_bare) > 4 * abs(b_sce), top


def test_cli_richardson_is_two_x_fine_minus_coarse(capsys):
    """--richardson: Γ_stat = 2 X(dt/2) - X(dt), error sqrt(4 e(dt/2)² + e(dt)²), from two plain
    CLI runs of the same measured and burn-in time; the reported dt is dt/2."""
    dt, steps = SMALL["dt"], SMALL["steps"]
    base = small_args(burn_in=8 * dt)
    rich = cli_json(base + ["--richardson"], capsys)
    coarse = cli_json(base, capsys)
    fine_args = small_args(burn_in=8 * dt, dt=dt / 2, steps=2 * steps)
    fine = cli_json(fine_args, capsys)
    for key in ("shells", "classes"):
        for r, c, f in zip(rich[key], coarse[key], fine[key]):
            assert r["gamma_static"] == pytest.approx(2 * f["gamma_static"] - c["gamma_static"], rel=1e-13)
            assert r["gamma_static_err"] == pytest.approx(
                math.sqrt(4 * f["gamma_static_err"] ** 2 + c["gamma_static_err"] ** 2), rel=1e-13)
            assert r["gamma_dynamic"] == f["gamma_dynamic"]  # dynamics: the dt/2 run's
    assert rich["dt"] == dt / 2 and fine["steps"] == rich["steps"] == 2 * steps
    assert rich["burn_in_steps"] == fine["burn_in_steps"] == 16


def test_cli_burn_in_discards_the_first_steps(capsys):
    """--burn-in T: ceil(T/dt) steps run and not measured before the --steps measured ones."""
    dt = SMALL["dt"]
    d = cli_json(small_args(burn_in=5 * dt), capsys)
    assert d["burn_in_steps"] == 5 and d["steps"] == SMALL["steps"]
    g, n = SMALL["g"], SMALL["nmax"]
    model = FvKModel(g, n)
    want, _ = reference_gamma_static(etd_step(model.nonlinear, model.rate, sce_rates(g, n)),
                                     g, n, dt, SMALL["steps"], SMALL["seed"], SMALL["R"], burn_steps=5)
    np.testing.assert_allclose(shells(d), want, rtol=1e-9)
    d0 = cli_json(small_args(), capsys)
    assert d0["burn_in_steps"] == 0 and np.abs(shells(d0) / shells(d) - 1).max() > 1e-6


def test_cli_workers_do_not_change_the_numbers(capsys):
    args = small_args(R=4)
    one = cli_json(args + ["--workers", "1"], capsys)
    two = cli_json(args + ["--workers", "2"], capsys)
    for d in (one, two):
        d.pop("wall_seconds")
    assert one == two and one["realizations"] == 4


def test_cli_resumes_from_its_checkpoint(tmp_path, capsys):
    """--out FILE keeps FILE.ckpt/ while running; the same command after an interruption resumes
    from it (the checkpoint is read: a tampered one changes the result) and gives the numbers of an
    uninterrupted run."""
    from validation import simulate
    from validation.engine.runner import load_arrays, save_arrays
    g, n = SMALL["g"], SMALL["nmax"]
    kw = dict(dt=SMALL["dt"], steps=512, realizations=2, seed=SMALL["seed"], burn_in=0.0)
    args = small_args(steps=512)
    ref = cli_json(args, capsys)
    out = tmp_path / "run.npz"
    for tamper in (False, True):
        ckpt = tmp_path / "run.ckpt"
        assert simulate(g, n, checkpoint=str(ckpt), segment=128, stop_after_segments=1, **kw) is None
        (task,) = sorted(ckpt.glob("task*.ckpt"))
        saved = load_arrays(str(task))
        assert json.loads(str(saved["meta"]))["step"] == 128  # interrupted after one segment
        if tamper:
            saved["corr.acc"] = 2 * saved["corr.acc"]  # the correlator's sums (lag 0: the variance)
            save_arrays(str(task), saved)  # a valid (checksummed) file with other numbers
        d = cli_json(args + ["--out", str(out)], capsys)
        assert not ckpt.exists()
        ref.pop("wall_seconds", None)
        d.pop("wall_seconds")
        if tamper:
            assert shells(d)[0] != shells(ref)[0]
        else:
            assert d == ref
            assert np.array_equal(np.load(out)["shell_gamma_static"], shells(ref))


def test_json_is_strict_with_null_for_undefined_errors():
    """One realization has no standard error: the JSON says null (not NaN, which is not JSON)."""
    p = run(["--g", "0.4", "--nmax", "2", "--steps", "64", "--realizations", "1", "--json", "--no-progress"])
    assert p.returncode == 0, p.stderr

    def reject(c):
        raise AssertionError(f"non-strict JSON constant {c}")
    s = json.loads(p.stdout, parse_constant=reject)
    assert all(sh["gamma_static_err"] is None and sh["gamma_static"] > 0 for sh in s["shells"])


def test_control_all_measures_every_class_as_the_api_does(capsys):
    """--control all: the JSON's control block holds one entry per |n|^2 class, equal to the API's
    simulate(control_class="all"); --control alone is the --target-class only."""
    from validation import simulate

    argv = ["simulate", "--g", "0.5", "--nmax", "3", "--time", "0.2", "--realizations", "2", "--seed", "3",
            "--no-progress", "--json"]
    assert cli_main(argv + ["--control", "all"]) == 0
    got = json.loads(capsys.readouterr().out)["control"]
    want = simulate(0.5, 3, time=0.2, realizations=2, seed=3, control_class="all").control
    assert [c["n2"] for c in got] == [int(k) for k in CompactLattice(3).classes] == list(want)
    for c, k in zip(got, want):
        assert math.isclose(c["gamma_static"], want[k].gamma_static, rel_tol=1e-12)
    assert cli_main(argv + ["--control", "--target-class", "2"]) == 0
    one = json.loads(capsys.readouterr().out)["control"]
    assert one["n2"] == 2
