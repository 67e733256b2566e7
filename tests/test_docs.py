"""The documentation cannot rot: equation labels, the tutorial's printed output, the API reference.

* every ``eq:`` label cited in the package and its docs is one of the paper's (sce.equations),
  and docs/equations.md is that table;
* the equation counter (docs/number_equations.py) follows LaTeX's numbering rules;
* each tutorial script prints now what docs/tutorial.md shows;
* every public name of every module is in the built API reference, with a docstring.
"""
from __future__ import annotations

import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sce.equations import EQUATIONS, MEANINGS, cite, number

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: where the package cites the paper (tests/ holds made-up labels on purpose)
CITING = ["sce", "validation", "derivations", "benchmarks", "docs", "README.md"]
SUFFIXES = {".py", ".md", ".json", ".toml", ".txt", ".csv"}


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _files():
    for entry in CITING:
        path = ROOT / entry
        yield from ([path] if path.is_file() else
                    sorted(p for p in path.rglob("*") if p.suffix in SUFFIXES and p.is_file()))


def _joined(text: str) -> str:
    # a label may be wrapped: "...eq:langevin equ "\n    "nondim" (string literals), a comment or
    # docstring line break; join those so the label reads whole
    text = re.sub(r"[\"']\s*\n\s*[rbfu]?[\"']", "", text)
    text = re.sub(r"\s*\n\s*(#+\s*)?", " ", text)
    return re.sub(r"[ \t]+", " ", text)


def cited_labels(text: str, known=EQUATIONS) -> tuple[set[str], list[str]]:
    """(labels found, unknown citations) in ``text``: each ``eq:`` must begin with a known label
    that ends there (no letter, digit or '>' right after it); ``eq:...`` is a placeholder."""
    by_length = sorted(known, key=len, reverse=True)
    found, unknown = set(), []
    text = _joined(text)
    start = 0
    while (at := text.find("eq:", start)) >= 0:
        rest = text[at:]
        hit = next((lab for lab in by_length if rest.startswith(lab)
                    and not re.match(r"[\w>]", rest[len(lab):len(lab) + 1])), None)
        if hit is not None:
            found.add(hit)
        elif not rest.startswith("eq:..."):
            unknown.append(rest[:40])
        # past the label: "eq:cont integ eq: float64" has one citation, not two
        start = at + (len(hit) if hit else 3)
    return found, unknown


def test_every_cited_label_is_a_paper_equation():
    cited, bad = set(), []
    for path in _files():
        found, unknown = cited_labels(path.read_text(encoding="utf-8", errors="replace"))
        cited |= found
        bad += [f"{path.relative_to(ROOT)}: {u!r}" for u in unknown]
    assert not bad, "labels the paper does not have (see docs/equations.md):\n" + "\n".join(bad)
    # the scan saw the package's main citations at all (a scan that finds nothing passes vacuously)
    assert {"eq:disc integ eq", "eq:cont integ eq", "eq:langevin equ nondim", "eq: zeroth mode equ"} <= cited


def test_label_scan_rejects_unknown_and_reads_wrapped_labels():
    known = {"eq:V": "14", "eq:V sum": "30", "eq:langevin equ nondim": "112"}
    assert cited_labels("see eq:V sum, and eq:V.", known) == ({"eq:V", "eq:V sum"}, [])
    assert [u[:6] for u in cited_labels("(eq:Vx) and eq:langevin equ dimen", known)[1]] == ["eq:Vx)", "eq:lan"]
    wrapped = '"... so eq:langevin equ "\n            "nondim is a gradient flow"'
    assert cited_labels(wrapped, known) == ({"eq:langevin equ nondim"}, [])
    assert cited_labels("# rate of eq:langevin equ\n# nondim here", known)[0] == {"eq:langevin equ nondim"}
    assert cited_labels("labels eq:... are the paper's", known) == (set(), [])
    assert cited_labels("of eq:V sum: eq:V.", known) == ({"eq:V sum", "eq:V"}, [])


def test_equation_table_page_matches_the_module():
    rows = re.findall(r"^\| `([^`]+)` \| \(([^)]+)\) \| (.*) \|$",
                      (DOCS / "equations.md").read_text(encoding="utf-8"), re.M)
    assert [(label, num) for label, num, _ in rows] == list(EQUATIONS.items())
    assert [text.replace("\\|", "|") for _, _, text in rows] == [MEANINGS[label] for label in EQUATIONS]


def test_equation_numbers_increase_through_the_paper():
    values = [int(v) for v in EQUATIONS.values()]     # no appendix: every number is an integer
    assert values == sorted(set(values)) and values[0] >= 1
    assert number("eq:disc integ eq") == "64" and cite("eq:A>") == "eq. (74) [eq:A>]"
    with pytest.raises(KeyError, match="no equation labelled 'eq:nope'"):
        number("eq:nope")


NUMBERING = _load(DOCS / "number_equations.py", "number_equations")

SAMPLE = r"""\documentclass{iopart}
\begin{document}
\section{One}
\begin{equation} a \label{eq:a} \end{equation}      % (1)
\begin{equation*} b \end{equation*}                  % unnumbered
\begin{align}
x &= 1 \label{eq:x} \\                              % (2)
y &= \begin{cases} 1 \\ 2 \end{cases} \nonumber \\  % the \\ of cases is no row; unnumbered
z &= 3 \label{eq:z}                                 % (3)
\end{align}
% \begin{equation} commented \label{eq:commented} \end{equation}
\begin{subequations} \label{eq:parent}
\begin{equation} s \label{eq:s1} \end{equation}
\begin{equation} t \label{eq:s2} \end{equation}
\end{subequations}
\begin{multline} m \\ n \label{eq:m} \end{multline}   % one number: (5)
\begin{equation} u \tag{*} \label{eq:tagged} \end{equation}
\begin{eqnarray} p \label{eq:p} \\ q \label{eq:q} \end{eqnarray}
\appendix
\section{Extra}
\begin{equation} w \label{eq:w} \end{equation}
\end{document}
"""


def test_equation_counter_follows_latex():
    assert NUMBERING.number_equations(SAMPLE) == {
        "eq:a": "1", "eq:x": "2", "eq:z": "3", "eq:parent": "4", "eq:s1": "4a", "eq:s2": "4b",
        "eq:m": "5", "eq:tagged": "*", "eq:p": "6", "eq:q": "7", "eq:w": "A.1"}
    revtex = SAMPLE.replace("{iopart}", "{revtex4-2}")
    assert NUMBERING.number_equations(revtex)["eq:w"] == "A1"
    by_section = SAMPLE.replace(r"\begin{document}", r"\numberwithin{equation}{section}\begin{document}")
    assert NUMBERING.number_equations(by_section)["eq:q"] == "1.7"
    with pytest.raises(ValueError, match="closes"):
        NUMBERING.number_equations(r"\begin{equation} a \end{align}")


def test_equation_counter_command_line(tmp_path):
    tex = tmp_path / "p.tex"
    tex.write_text(SAMPLE)
    run = subprocess.run([sys.executable, str(DOCS / "number_equations.py"), str(tex)],
                         capture_output=True, text=True, timeout=30)
    assert run.returncode == 0 and run.stdout.splitlines()[:2] == ["eq:a\t1", "eq:x\t2"]
    bad = subprocess.run([sys.executable, str(DOCS / "number_equations.py"), str(tmp_path / "none.tex")],
                         capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1 and "Traceback" not in bad.stderr


RENDER = _load(DOCS / "tutorial" / "render.py", "tutorial_render")


@pytest.mark.parametrize("script", RENDER.SCRIPTS)
def test_tutorial_page_shows_what_the_script_prints(script):
    shown = RENDER.blocks((DOCS / "tutorial.md").read_text(encoding="utf-8"))
    assert script in shown, f"docs/tutorial.md has no output block for {script}"
    printed = RENDER.run_script(script, timeout=40)
    assert printed == shown[script], f"docs/tutorial.md is stale for {script}: python docs/tutorial/render.py"


def test_tutorial_render_replaces_only_the_named_blocks():
    page = "a\n<!-- output: x.py -->\n```text\nold\n```\nb\n<!-- output: y.py -->\n```text\nkeep\n```\n"
    new = RENDER.render(page, {"x.py": "new\n"})
    assert RENDER.blocks(new) == {"x.py": "new\n", "y.py": "keep\n"}
    assert new.replace("new\n", "old\n") == page


API = _load(DOCS / "api" / "build.py", "api_build")

#: public functions and classes without a docstring when the reference was introduced; the test
#: fails for any other one, and for one of these once it has a docstring (then delete it here)
UNDOCUMENTED = {
    "sce.solve.build_parser",
    "validation.accuracy_data.main",
    "validation.cli.main",
    "validation.engine.integrators.Euler",
    "validation.engine.integrators.ETD",
    "validation.report.main",
    "validation.report.cache.Run",
    "validation.report.cache.hmc_run",
    "validation.report.cache.sample_run",
    "validation.report.cache.run_key",
    "validation.report.scaling.load_points",
    "validation.report.scaling_text.draw",
    "validation.report.scaling_text.report_text",
    "validation.report.tables.write_csv",
    "derivations.angular.branches",
    "derivations.angular.angular_integral",
    "derivations.angular.evaluated",
    "derivations.asymptotics.large_q",
    "derivations.asymptotics.small_q",
    "derivations.asymptotics.exact_solutions",
    "derivations.asymptotics.derivative_identity",
    "derivations.asymptotics.ode_form",
    "derivations.equilibrium.wirtinger_conj",
    "derivations.equilibrium.initial_decay",
    "derivations.estimates.within",
    "derivations.estimates.estimates",
    "derivations.exponents.exponents",
    "derivations.kernel.biharm",
    "derivations.kernel.wave",
    "derivations.kernel.fvk_kernel",
    "derivations.kernel.gradient_form",
    "derivations.linear_dynamics.secular",
    "derivations.linear_statics.isserlis",
    "derivations.linear_statics.zeroth_order_moments",
    "derivations.linear_statics.v_sum",
    "derivations.linear_statics.pade_linear",
    "derivations.scalings.is_zero",
    "derivations.scalings.ratio_one",
    "derivations.scalings.moment_eq_nondim",
    "derivations.sce_equations.disc_integ_eq",
    "derivations.sce_equations.cont_integ_eq",
    "derivations.scsa.hartree_fock",
    "derivations.scsa.rpa_screening",
    "derivations.scsa.p_to_zero",
    "derivations.timescales.tau_min",
}


def test_every_public_function_and_class_has_a_docstring():
    missing = API.undocumented()
    new = [name for name in missing if name not in UNDOCUMENTED]
    assert not new, "public and undocumented (add a docstring): " + ", ".join(new)
    fixed = sorted(UNDOCUMENTED - set(missing))
    assert not fixed, "documented now, delete from UNDOCUMENTED in tests/test_docs.py: " + ", ".join(fixed)


def test_undocumented_finds_a_missing_docstring(tmp_path, monkeypatch):
    (tmp_path / "docless_pkg").mkdir()
    (tmp_path / "docless_pkg" / "__init__.py").write_text(
        '"""A package."""\nfrom dataclasses import dataclass\n__all__ = ["f", "g", "C", "D", "K"]\nK = 3\n'
        'def f():\n    """Documented."""\ndef g():\n    pass\n'
        '@dataclass\nclass C:\n    x: int\n@dataclass\nclass D:\n    """Documented."""\n    x: int\n')
    (tmp_path / "docless_pkg" / "mod.py").write_text("def h():\n    pass\ndef _private():\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    names = API.module_names(["docless_pkg"])
    assert names == ["docless_pkg", "docless_pkg.mod"]
    assert API.undocumented(names) == ["docless_pkg.g", "docless_pkg.C", "docless_pkg.mod", "docless_pkg.mod.h"]


def test_api_index_is_current():
    assert (DOCS / "api" / "index.md").read_text(encoding="utf-8") == API.index_markdown(), \
        "docs/api/index.md is stale: python docs/api/build.py --index"


@pytest.mark.slow
def test_api_reference_builds_with_every_public_name(tmp_path):
    pytest.importorskip("pdoc")
    names = API.module_names()
    pages = API.build_html(tmp_path / "api", names)
    absent = []
    for modname, page in zip(names, pages):
        assert page.is_file(), f"no page for {modname}"
        html = page.read_text(encoding="utf-8")
        module = importlib.import_module(modname)
        absent += [f"{modname}.{name}" for name in API.public_names(module) if f'id="{name}"' not in html]
    assert not absent, "public names missing from the reference: " + ", ".join(absent)
    assert len(pages) >= 60      # all of sce, validation and derivations, not a few top-level pages


def test_help_gives_the_equation_numbers_beside_the_labels(capsys):
    """Every command's --help follows a cited label with its printed number (sce.equations), the
    longest label first and a numbered one never twice."""
    import sce.solve
    from sce.equations import number, with_numbers

    assert with_numbers("eq:A heuristic; eq:disc integ eq") == \
        f"eq:A heuristic (eq. {number('eq:A heuristic')}); eq:disc integ eq (eq. {number('eq:disc integ eq')})"
    assert with_numbers(with_numbers("eq:g definition")) == with_numbers("eq:g definition")
    with pytest.raises(SystemExit):
        sce.solve.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())  # help lines are wrapped
    for label in ("eq:cont integ eq", "eq:g definition", "eq:disc integ eq"):
        assert f"{label} (eq. {number(label)})" in text, label
