"""Every benchmark script starts: its imports resolve against the package as it is now and its
``--help`` exits 0 (a refactor that moves a name a benchmark uses fails here, not in a user's run).
Timings themselves are not tested (shared, noisy machines): the scripts print them."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py"))


def test_there_are_benchmarks():
    assert len(SCRIPTS) >= 10


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_benchmark_help_runs(script):
    pytest.importorskip("threadpoolctl") if script.name == "bench_gmres.py" else None
    r = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage" in r.stdout.lower()
