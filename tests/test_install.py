"""The package installs and its documented commands work from outside the checkout.

A fresh virtual environment gets `pip install --no-deps --no-build-isolation --no-index` of a copy
of the checkout (offline: the build backend, setuptools and wheel, and the run-time dependencies
come from the environment running the tests, whose site directories the new environment sees
through a ``.pth`` file; ``venv --system-site-packages`` would expose the base interpreter's
site-packages instead, not this environment's). Then, from an empty directory outside the
checkout, every command of the README's ``bash`` blocks that belongs to the package (a line, or a
part of a ``&&`` chain, starting ``python -m sce``, ``python -m validation``, ``python -m
derivations`` or ``sce-``) is run, so README and test cannot drift; long runs belong in ``text``
blocks. Each must exit 0 without a traceback; the ones the package promises something about are
checked further. Nothing may be written to the working directory or into the installed packages.

Also here: the cross-references of docs/numerics.md (the section names code cites must exist).
"""
from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sce", "validation", "derivations")
README = (ROOT / "README.md").read_text(encoding="utf-8")
VERSION = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(encoding="utf-8"), re.M).group(1)

#: The commands the README must document (and so this test runs).
REQUIRED = (
    "python -m sce.solve --g 0.1 --nmax 20",
    "sce-solve --version",
    "python -m derivations",
    "sce-derivations --list",
    "python -m validation simulate --help",
    "python -m validation simulate --g 0.5 --nmax 4 --time 0.05 --realizations 2 --json",
    "python -m validation report --help",
    "sce-validate --help",
)

_PACKAGE_COMMAND = re.compile(r"^(python -m (sce|validation|derivations)\b|sce-)")


def readme_commands(text: str = README) -> list[str]:
    """The package's commands in the ``bash`` blocks of `text`, in order, each once, comments removed."""
    cmds = []
    for block in re.findall(r"^```bash\n(.*?)^```", text, flags=re.S | re.M):
        for line in block.splitlines():
            for part in line.split("&&"):
                cmd = re.sub(r"\s+#.*$", "", part).strip()
                if _PACKAGE_COMMAND.match(cmd) and cmd not in cmds:
                    cmds.append(cmd)
    return cmds


COMMANDS = readme_commands()


def _snapshot(dirs) -> dict:
    """{path: (size, mtime_ns)} of every file under `dirs`."""
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns)
            for d in dirs for p in sorted(Path(d).rglob("*")) if p.is_file()}


def _mask_times(text: str) -> str:
    """The wall-clock times the solver prints (", 0.02 s") are the only run-to-run differences."""
    return re.sub(r"\b\d+(\.\d+)? s\b", "<t> s", text)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(run, site_packages, work): a fresh install of the checkout and a runner of shell commands
    in the empty directory `work` outside the checkout, each command run once (cached)."""
    base = tmp_path_factory.mktemp("install")
    src = base / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", "__pycache__", "build", "dist", "*.egg-info", ".pytest_cache", ".venv*"))
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
    (Path(purelib) / "test-environment.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv))
    pip = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                          "--disable-pip-version-check", "-q", str(src)],
                         capture_output=True, text=True, env=env, cwd=base)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    work = base / "work"
    work.mkdir()
    cache = {}

    def run(cmd: str) -> subprocess.CompletedProcess:
        if cmd not in cache:
            cache[cmd] = subprocess.run(["bash", "-c", cmd], cwd=work, env=env, capture_output=True,
                                        text=True, timeout=600)
        return cache[cmd]

    return run, Path(purelib), work


def test_readme_documents_the_required_commands():
    missing = [c for c in REQUIRED if c not in COMMANDS]
    assert not missing, f"README.md bash blocks lack {missing}"


def test_readme_command_extraction():
    text = ("```bash\npip install . && python -m sce.solve --g 1   # comment\nsce-solve --help\n```\n"
            "```text\npython -m derivations\n```\n```bash\npython -m pytest\npython -m sce.solve --g 1\n```\n")
    assert readme_commands(text) == ["python -m sce.solve --g 1", "sce-solve --help"]


def test_installed_packages(installed):
    """Every module of the checkout's packages is installed (no sub-package left out), the
    committed report is not, and the imports resolve to the fresh install."""
    run, purelib, _ = installed
    for pkg in PACKAGES:
        want = {p.relative_to(ROOT).as_posix() for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts}
        got = {p.relative_to(purelib).as_posix() for p in (purelib / pkg).rglob("*.py") if "__pycache__" not in p.parts}
        assert got == want, f"{pkg}: missing {sorted(want - got)}, extra {sorted(got - want)}"
    assert not (purelib / "validation" / "reports").exists()
    out = run("python -c 'import sce, validation, derivations; print(sce.__file__, validation.__file__, derivations.__file__)'")
    assert out.returncode == 0, out.stderr
    assert all(Path(f).is_relative_to(purelib) for f in out.stdout.split()), out.stdout


def _check_solve(out):
    intree = subprocess.run([sys.executable, "-m", "sce.solve", "--g", "0.1", "--nmax", "20"], cwd=ROOT,
                            capture_output=True, text=True, timeout=600)
    assert intree.returncode == 0, intree.stderr
    assert _mask_times(out.stdout) == _mask_times(intree.stdout)


def _check_version(out):
    assert out.stdout == f"sce-solve {VERSION}\n"


def _check_derivations(out, run):
    lines = out.stdout.splitlines()
    labels = run("sce-derivations --list").stdout.splitlines()
    assert len(labels) > 0
    assert lines[-1] == f"{len(labels)} passed, 0 failed"
    assert len(lines) == len(labels) + 1
    for line, label in zip(lines, labels):
        assert line.startswith(f"PASS {label}: "), line


def _check_list(out):
    labels = out.stdout.splitlines()
    assert labels and len(set(labels)) == len(labels)


def _check_usage(*words):
    def check(out):
        assert out.stdout.startswith("usage:")
        for w in words:
            assert w in out.stdout
    return check


def _strict_json(text):
    def no_constant(name):
        raise ValueError(f"non-strict JSON constant {name}")
    return json.loads(text, parse_constant=no_constant)


def _check_simulate_json(out):
    res = _strict_json(out.stdout)
    assert res["g"] == 0.5 and res["nmax"] == 4 and res["realizations"] == 2
    assert [s["n"] for s in res["shells"]] == [1, 2, 3, 4]


CHECKS = {
    "python -m sce.solve --g 0.1 --nmax 20": _check_solve,
    "sce-solve --version": _check_version,
    "python -m derivations": _check_derivations,
    "sce-derivations --list": _check_list,
    "python -m validation simulate --help": _check_usage("--g", "--nmax", "--realizations", "--json"),
    "python -m validation simulate --g 0.5 --nmax 4 --time 0.05 --realizations 2 --json": _check_simulate_json,
    "python -m validation report --help": _check_usage("--out", "--quick"),
    "sce-validate --help": _check_usage("simulate", "verdict", "report"),
}


# the target-error runs take ~30 s each: in the slow set
@pytest.mark.parametrize("cmd", [pytest.param(c, marks=pytest.mark.slow) if "--target-error" in c else c
                                 for c in COMMANDS])
def test_readme_command(installed, cmd):
    """The README's command, run from an empty directory outside the checkout on the fresh install."""
    run = installed[0]
    out = run(cmd)
    assert out.returncode == 0, f"{cmd}: exit {out.returncode}\n{out.stderr}"
    assert "Traceback" not in out.stderr, out.stderr
    check = CHECKS.get(cmd)
    if check is _check_derivations:
        check(out, run)
    elif check is not None:
        check(out)


def test_bad_input_is_one_line_exit_2(installed):
    """A user's mistake, through each console script: one line on stderr, exit status 2."""
    run = installed[0]
    cmds = ["sce-solve --g -1", "sce-derivations --no-such-option",
            "sce-validate simulate --g 0.5", "sce-validate no-such-command"]
    for cmd in cmds:
        out = run(cmd)
        assert out.returncode == 2, f"{cmd}: exit {out.returncode}\n{out.stderr}"
        assert out.stderr.count("\n") == 1 and "error" in out.stderr, f"{cmd}: {out.stderr!r}"


@pytest.mark.parametrize("long", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_commands_write_nothing(installed, long):
    """After every command above (and a rerun of the ones that print, for the cache): the working
    directory is still empty and the installed packages are unchanged. The target-error runs (~30 s
    each) in the slow set."""
    run, purelib, work = installed
    before = _snapshot(purelib / p for p in PACKAGES)
    for cmd in COMMANDS + ["sce-solve --g 0.1 --nmax 20 --json"]:
        if long or "--target-error" not in cmd:
            run(cmd)
    assert list(work.iterdir()) == []
    assert _snapshot(purelib / p for p in PACKAGES) == before


# -- docs/numerics.md -------------------------------------------------------------------------

NUMERICS_SECTIONS = [
    "FFT normalisation", "Exact dealiasing", "Noise", "rfft layout weights", "Shells and classes",
    "Lattice sums", "Screened solve tolerance", "Time-step bias", "Coupled time-step levels", "Control variate for the slowest modes",
    "C(t): ratio of means",
    "Gradient flow and equilibrium", "Continuous equation", "Memory", "Measured costs and variances",
]


def test_numerics_sections():
    """docs/numerics.md has exactly the sections the code cites, in this order."""
    text = (ROOT / "docs" / "numerics.md").read_text(encoding="utf-8")
    assert re.findall(r"^## (.+)$", text, flags=re.M) == NUMERICS_SECTIONS


def test_numerics_citations_name_existing_sections():
    """Every `docs/numerics.md, "Section"` citation in the repository names one of its sections."""
    cited = re.compile(r'numerics\.md`?(?:[,:]\s*|\s+)(?:section\s+)?["“]([^"”]+)["”]', re.I)
    bad = []
    for p in ROOT.rglob("*"):
        if p.suffix not in (".py", ".md") or ".git" in p.parts or not p.is_file() or p == Path(__file__):
            continue
        for name in cited.findall(p.read_text(encoding="utf-8", errors="replace")):
            if " ".join(name.split()) not in NUMERICS_SECTIONS:
                bad.append(f"{p.relative_to(ROOT)}: {name!r}")
    assert not bad, bad
