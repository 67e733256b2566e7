"""Every claim of `python -m derivations` as its own test case, and the runner's contract.

A claim fails when its derivation disagrees with the expected result; the test then fails
with the claim's FAIL line.
"""

import pytest

import derivations
from derivations import ClaimFailed, all_claims, run_claim
from derivations import __main__ as runner

CLAIMS = all_claims()

#: The claims the package makes, written out here (not read from the registry), in the paper's
#: order: removing, renaming or adding a claim module must change this list.
EXPECTED_LABELS = [
    "eq:V",
    "eq:V (gradient form)",
    "eq:moment eq nondim",
    "eq:angular integral",
    "eq:evaluated integral",
    "eq:linear stat 2pt zeroth order / eq:linear stat 4pt zeroth order",
    "eq:V sum",
    "eq:pade linear / eq:lin stat 2 pt w cutoff",
    "eq:linear dyn 2pt secular",
    "eq:nonlin static 2 pt zeroth order / eq:disc integ eq",
    "eq:cont integ eq",
    "eq:large q asymptotic / eq:A>",
    "eq:small q integ equ (nu_0 = 3, A_0 = sqrt(pi/2))",
    "eq:cont integ eq (exact solutions)",
    "eq:A heuristic / eq:crossover def (derivative identity)",
    "eq:cont integ eq (ODE form)",
    "eq:zeta definition / eq:exponent relationship",
    "eq: tau min / tau_max",
    "eq:g definition (physical estimates)",
    "initial decay identity",
    "SCSA: Hartree-Fock step",
    "SCSA: RPA screening",
    "SCSA: P->0 limit",
]


def test_claims_registered():
    """Exactly the expected claims, once each, in order."""
    assert [c.label for c in CLAIMS] == EXPECTED_LABELS


@pytest.mark.slow
@pytest.mark.parametrize("c", CLAIMS, ids=[c.id for c in CLAIMS])
def test_claim(c):
    """Each claim in-process, one test per claim (the slow set). The default suite runs every claim
    once, as the README's `python -m derivations` on the fresh install (tests/test_install.py:
    one PASS line per claim of `--list`, in order, and `N passed, 0 failed`)."""
    out = run_claim(c)
    assert out.passed, out.line
    assert out.line.startswith(f"PASS {c.label}: ")


def _fast_claims(monkeypatch, funcs):
    """Make the runner see `funcs` (label -> zero-argument function) as the registry."""
    fake = [derivations.Claim(label, f, "derivations.fake") for label, f in funcs.items()]
    monkeypatch.setattr(runner, "all_claims", lambda: fake)


def _raise_failed():
    raise ClaimFailed("1", "2")


def _crash():
    raise ZeroDivisionError("division by zero")


def test_runner_prints_one_line_per_claim_and_the_count(monkeypatch, capsys):
    """PASS/FAIL lines in order, then `N passed, M failed` alone on the last line; exit 1 on a failure."""
    _fast_claims(monkeypatch, {"eq:a": lambda: "derived a", "eq:b": _raise_failed, "eq:c": _crash,
                               "eq:d": lambda: "derived d"})
    assert runner.main([]) == 1
    assert capsys.readouterr().out.splitlines() == [
        "PASS eq:a: derived a",
        "FAIL eq:b: 1 vs 2",
        "FAIL eq:c: ZeroDivisionError: division by zero vs a completed derivation",
        "PASS eq:d: derived d",
        "2 passed, 2 failed",
    ]


def test_runner_exit_zero_when_all_pass(monkeypatch, capsys):
    _fast_claims(monkeypatch, {"eq:a": lambda: "derived a"})
    assert runner.main([]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "1 passed, 0 failed"


def _run(label):
    (c,) = [c for c in CLAIMS if c.label == label]
    return run_claim(c)


def test_eq_V_detects_a_wrong_kernel(monkeypatch):
    """The eq:V derivation fails if the kernel it is compared with is off by a factor."""
    from derivations import kernel

    orig = kernel.V
    monkeypatch.setattr(kernel, "V", lambda *a: 2 * orig(*a))
    out = _run("eq:V")
    assert not out.passed and out.line.startswith("FAIL eq:V: ")


def test_gradient_form_detects_a_wrong_kernel(monkeypatch):
    """The gradient-form identity fails if the drift's kernel is off by a factor."""
    from derivations import kernel

    orig = kernel.V
    monkeypatch.setattr(kernel, "V", lambda *a: 2 * orig(*a))
    out = _run("eq:V (gradient form)")
    assert not out.passed and out.line.startswith("FAIL eq:V (gradient form): ")


def test_rpa_detects_a_wrong_screening_prefactor(monkeypatch):
    """Doubling P (P = chi0 instead of chi0/2) must make the brute-force bubble comparison fail."""
    from derivations import scsa

    orig = scsa.screened_second_order
    monkeypatch.setattr(scsa, "screened_second_order", lambda lat, w, N, n: orig(lat, w, 2 * N, n))
    assert not _run("SCSA: RPA screening").passed



def test_list_prints_the_labels_and_runs_nothing(monkeypatch, capsys):
    _fast_claims(monkeypatch, {"eq:a": _crash, "eq:b": _crash})
    assert runner.main(["--list"]) == 0
    assert capsys.readouterr().out.splitlines() == ["eq:a", "eq:b"]


def test_bad_option_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        runner.main(["--no-such-option"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unrecognized arguments: --no-such-option" in err
