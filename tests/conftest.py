import numpy as np
import pytest


@pytest.fixture
def rng():
    """A seeded generator: every stochastic test is reproducible."""
    return np.random.default_rng(20261213)


def process_umask() -> int:
    """This process's umask (read by setting it and restoring it)."""
    import os

    m = os.umask(0o022)
    os.umask(m)
    return m


def call_or_refused(fn, *args, **kw):
    """fn(*args, **kw) with warnings raised as errors; None if it refused its input with a one-line
    ValueError (the API's rule for bad input), any other exception propagates."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return fn(*args, **kw)
        except ValueError as e:
            assert "\n" not in str(e) and str(e)
            return None


def run_long_fuzz_profile(test_file, examples: str, selection: str):
    """Rerun the fuzzed properties of `test_file` (pytest -k `selection`) in a subprocess with
    SCE_FUZZ_EXAMPLES examples each (default `examples`); assert they pass."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=root, SCE_FUZZ_EXAMPLES=os.environ.get("SCE_FUZZ_EXAMPLES", examples))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider", str(test_file),
                        "-k", selection], cwd=root, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]


def registered_theory(theory):
    """A fixture body: `theory` registered in sce.theories for one test, removed after it."""
    from sce import theories

    with theories.registered(theory) as t:
        yield t
    assert theory.name not in theories.THEORIES
