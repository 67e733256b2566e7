"""Rewrite the output blocks of docs/tutorial.md with what the tutorial's scripts print now.

    python docs/tutorial/render.py            # run each script, rewrite its block
    python docs/tutorial/render.py --check    # exit 1 (naming the scripts) if a block is stale

A block is the fenced ``text`` block right after the line ``<!-- output: NAME.py -->``.
tests/test_docs.py runs the scripts the same way and compares, so the page cannot go stale.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

__all__ = ["HERE", "PAGE", "SCRIPTS", "run_script", "blocks", "render", "main"]

HERE = Path(__file__).resolve().parent
PAGE = HERE.parent / "tutorial.md"
#: the scripts, in the order of the page
SCRIPTS = ("01_graphene_crossover.py", "02_sce_vs_scsa.py", "03_is_my_sheet_quasilinear.py")
_BLOCK = re.compile(r"(<!-- output: (?P<name>[\w.]+) -->\n```text\n)(?P<body>.*?)(```)", re.S)


def run_script(name: str, timeout: float = 60.0) -> str:
    """What the script ``name`` prints, run from the repository root with its default arguments.

    Raises ``RuntimeError`` if it fails (its stderr), ``subprocess.TimeoutExpired`` past ``timeout`` s.
    """
    root = HERE.parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])))
    done = subprocess.run([sys.executable, str(HERE / name)], cwd=root, env=env, capture_output=True,
                          text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{name} exited {done.returncode}: {done.stderr.strip()}")
    return done.stdout


def blocks(page: str) -> dict[str, str]:
    """Script name -> the output shown for it on the page."""
    return {m["name"]: m["body"] for m in _BLOCK.finditer(page)}


def render(page: str, outputs: dict[str, str]) -> str:
    """The page with each named script's block replaced by ``outputs[name]``."""
    return _BLOCK.sub(lambda m: m.group(1) + outputs.get(m["name"], m["body"]) + m.group(4), page)


def main(argv=None) -> int:
    """Regenerate (or with --check, verify) the page's output blocks."""
    argv = sys.argv[1:] if argv is None else argv
    if argv not in ([], ["--check"]):
        print("usage: python docs/tutorial/render.py [--check]", file=sys.stderr)
        return 2
    page = PAGE.read_text(encoding="utf-8")
    outputs = {name: run_script(name) for name in SCRIPTS}
    stale = [name for name in SCRIPTS if blocks(page).get(name) != outputs[name]]
    if argv == ["--check"]:
        if stale:
            print("stale output in docs/tutorial.md: " + ", ".join(stale), file=sys.stderr)
        return 1 if stale else 0
    PAGE.write_text(render(page, outputs), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
