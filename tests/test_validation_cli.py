"""The CLI python -m validation simulate: bad input -> exit 2 with one line, --json keys, --out."""
import json
import subprocess
import sys

import numpy as np
import pytest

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
    import sce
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
