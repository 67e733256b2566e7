"""The README against the data and the commands it describes, so that neither can drift.

* The headline accuracy of the theories is recomputed from the committed report tables
  (validation/reports/table_statics.csv, report.md): the percentages, their rounding and the
  regime boundaries the README quotes.
* The sample output of `python -m sce.solve` is what the command prints.
* Every JSON key the README names is in the actual `--json` output; every option of its option
  table and of its validation section is in the command's `--help`.
"""
import contextlib
import csv
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import sce

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
REPORTS = ROOT / "validation" / "reports"
NMAX_REPORT = 20  # the full report's lattice (README: "n_max = 20, nine g")


def _flat(text):
    return re.sub(r"\s+", " ", text)


def _run(*args):
    p = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout


def _strict(text):
    """json.loads that rejects NaN/Infinity (the README promises strict JSON)."""
    def bad(c):
        raise ValueError(f"non-strict JSON constant {c}")
    return json.loads(text, parse_constant=bad)


def _decimals(s):
    return len(s.split(".")[1]) if "." in s else 0


# --------------------------------------------------------------------------- the report's numbers
@pytest.fixture(scope="module")
def shell1():
    """g -> (SCE error, SCSA error) at shell 1 in percent, Γ_theory/Γ_sim − 1 = 1/ratio − 1."""
    with open(REPORTS / "table_statics.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if int(r["n"]) == 1]
    assert len(rows) == 9  # nine g
    return {float(r["g"]): (100 * (1 / float(r["ratio_SCE"]) - 1), 100 * (1 / float(r["ratio_SCSA"]) - 1))
            for r in rows}


HEADLINE = re.compile(
    r"at shell 1 the first-order SCE overestimates Γ_stat by (?P<nl_lo>[\d.]+)–(?P<nl_hi>[\d.]+)% in the "
    r"nonlinear regime \(g <= (?P<g_nl>[\d.]+)\), (?P<im_lo>[\d.]+)–(?P<im_hi>[\d.]+)% in the intermediate "
    r"one and <= (?P<lin>[\d.]+)% for g >= (?P<g_lin>[\d.]+); the screened theory is within "
    r"(?P<s_lo>[\d.]+)–(?P<s_hi>[\d.]+)% for g <= (?P<g_s>[\d.]+) and within (?P<s_above>[\d.]+)% above")


def test_headline_percentages_are_the_committed_tables(shell1):
    m = HEADLINE.search(_flat(README))
    assert m, "the README's headline sentence about the report changed: update this test with it"
    q = m.groupdict()
    regime = {g: sce.regime(g, NMAX_REPORT) for g in shell1}
    nonlinear = [g for g in shell1 if regime[g] == "nonlinear"]
    intermediate = [g for g in shell1 if regime[g] == "intermediate"]
    linear = [g for g in shell1 if regime[g] == "linear"]
    assert max(nonlinear) == float(q["g_nl"]) and min(linear) == float(q["g_lin"])
    assert max(nonlinear) < min(intermediate) and max(intermediate) < min(linear)

    def span(gs, i):
        return min(shell1[g][i] for g in gs), max(shell1[g][i] for g in gs)

    def same(quoted, value):  # the quoted number is the value rounded as quoted
        assert round(value, _decimals(quoted)) == float(quoted), (quoted, value)

    lo, hi = span(nonlinear, 0)
    same(q["nl_lo"], lo), same(q["nl_hi"], hi)
    lo, hi = span(intermediate, 0)
    same(q["im_lo"], lo), same(q["im_hi"], hi)
    assert max(abs(shell1[g][0]) for g in linear) <= float(q["lin"])
    # the screened theory: at most s_hi everywhere; s_lo..s_hi over the g where the SCE's error
    # is a range (g <= the linear boundary); at larger g it is below s_lo
    assert round(max(abs(e[1]) for e in shell1.values()), _decimals(q["s_hi"])) <= float(q["s_hi"])
    assert float(q["g_s"]) == float(q["g_lin"])
    lo, hi = span([g for g in shell1 if g <= float(q["g_s"])], 1)
    same(q["s_lo"], lo), same(q["s_hi"], hi)
    assert max(abs(shell1[g][1]) for g in shell1 if g > float(q["g_s"])) <= float(q["s_above"])


def test_report_md_states_the_table_numbers(shell1):
    """report.md's per-g summary lines carry the same shell-1 errors and the same regimes."""
    md = (REPORTS / "report.md").read_text()
    line = re.compile(r"^- \*\*g = (?P<g>[\d.]+)\*\* \((?P<regime>\w+)\): (?P<rest>.*)$", re.M)
    found = {float(m["g"]): m for m in line.finditer(md)}
    assert set(found) == set(shell1)
    for g, m in found.items():
        assert m["regime"] == sce.regime(g, NMAX_REPORT), g
        for i, theory in enumerate(("SCE", "SCSA")):
            s = re.search(rf"the {theory} (overestimates Γ_stat at shell 1 by (?P<p>-?[\d.]+) ± [\d.]+ %"
                          rf"|underestimates Γ_stat at shell 1 by (?P<u>-?[\d.]+) ± [\d.]+ %"
                          rf"|agrees with the simulated Γ_stat at shell 1)", m["rest"])
            assert s, (g, theory)
            if s["p"]:
                p = s["p"]
                digits = len(p.replace(".", "").replace("-", "").lstrip("0"))
                assert float(f"{shell1[g][i]:.{digits}g}") == float(p), (g, theory, p, shell1[g][i])


# the sample output block is compared line by line in tests/sce/test_cli.py


# --------------------------------------------------------------------------- JSON keys and options
def _json_row_keys():
    row = next(x for x in README.splitlines() if x.startswith("| `--json`"))
    inner = re.search(r"modes\[\{(.*?)\}\]", row).group(1)
    top = [k for k in re.findall(r"`(\w+)`", row.replace(inner, "")) if k != "modes"]
    return top, [k.strip() for k in inner.split(",")]


def test_sce_solve_json_has_every_key_the_readme_names():
    top, mode_keys = _json_row_keys()
    assert {"g", "nmax", "regime", "fit"} <= set(top) and "gamma_continuous" in mode_keys
    d = _strict(_run("-m", "sce.solve", "--g", "0.1", "--nmax", "20", "--json"))
    assert set(top) <= set(d), set(top) - set(d)
    assert all(set(mode_keys) <= set(m) for m in d["modes"])
    # `--material` adds a "physical" block; n_max = ∞ is "inf"
    assert "physical" in _strict(_run("-m", "sce.solve", "--material", "graphene", "--json"))
    assert '"nmax": "inf"' in README
    assert _strict(_run("-m", "sce.solve", "--g", "0.1", "--nmax", "inf", "--json"))["nmax"] == "inf"


@pytest.mark.slow
def test_theory_both_json_has_gamma_scsa_keys():
    """`--theory both` adds `gamma_scsa_*` keys (the continuum SCSA solve takes about a minute)."""
    assert "`gamma_scsa_*` JSON keys" in README
    both = _strict(_run("-m", "sce.solve", "--g", "0.5", "--nmax", "4", "--theory", "both", "--json"))
    assert {"gamma_scsa_continuous", "gamma_scsa_discrete_axis", "gamma_scsa_discrete_shell"} <= set(both["modes"][0])


def test_simulate_json_has_the_statistics_the_readme_names():
    """The README's simulate command: strict JSON with, per shell and per |n|² class, Γ_stat, Γ_dyn
    with its fit window and the initial decay rate, and null (not NaN) for undefined errors."""
    cmd = "python -m validation simulate --g 0.5 --nmax 4 --time 0.05 --realizations 2 --json"
    assert cmd in README
    d = _strict(_run(*cmd.split()[1:], "--no-progress"))
    assert {"fit_window", "shells", "classes", "dt", "steps", "realizations"} <= set(d)
    for key in ("shells", "classes"):
        for row in d[key]:
            assert {"gamma_static", "gamma_static_err", "gamma_dynamic", "gamma_dynamic_err",
                    "gamma_initial"} <= set(row)
    one = _strict(_run("-m", "validation", "simulate", "--g", "0.5", "--nmax", "2", "--steps", "64",
                       "--realizations", "1", "--json", "--no-progress"))
    assert one["shells"][0]["gamma_static_err"] is None  # one realization: no standard error


def _options(text):
    return set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", text))


def _help(main, argv):
    """The --help text of a CLI entry point, in-process (the same parsers as the commands)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as e:
        main([*argv, "--help"])
    assert e.value.code == 0
    return buf.getvalue()


@pytest.fixture(scope="module")
def helps():
    from derivations.__main__ import main as derivations_main
    from sce.solve import main as solve_main
    from validation.cli import main as validation_main
    return {"solve": _help(solve_main, []), "derivations": _help(derivations_main, []),
            **{cmd: _help(validation_main, [cmd]) for cmd in ("simulate", "verdict", "report")}}


def test_option_table_options_exist(helps):
    section = README.split("Options (`--help`")[1].split("\n\n")[1]
    opts = _options("\n".join(x for x in section.splitlines() if x.startswith("|")))
    assert {"--g", "--nmax", "--json", "--theory", "--material", "--plot"} <= opts
    assert opts <= _options(helps["solve"]), opts - _options(helps["solve"])


def test_validation_and_derivation_options_exist(helps):
    """Options the README gives a command exist in that command's --help."""
    flat = _flat(README)
    items = {name: re.search(rf"- `python -m validation {name}.*?(?= - `python -m validation |`python -m validation\.verdict`)",
                             flat).group(0) for name in ("simulate", "verdict", "report")}
    for name, text in items.items():
        opts = _options(text) - {"--help"}
        assert opts <= _options(helps[name]), (name, opts - _options(helps[name]))
    assert {"--dealias", "--integrator", "--out", "--workers"} <= _options(items["simulate"])
    assert {"--quick", "--scheduler"} <= _options(items["report"])
    # bash lines: python -m validation CMD ... / python -m sce.solve ... / python -m derivations ...
    for line in re.findall(r"^python -m (\S+)(?: (simulate|verdict|report))?(.*?)(?:#|$)", README, re.M):
        mod, cmd, rest = line
        name = cmd or {"sce.solve": "solve", "derivations": "derivations"}.get(mod)
        if name:
            assert _options(rest) - {"--help"} <= _options(helps[name]), line
    assert {"--list", "--times"} <= _options(helps["derivations"])
