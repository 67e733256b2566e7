"""Every claim of `python -m derivations` as its own test case (issue 4).

A claim fails when its derivation disagrees with the expected result; the test then fails
with the claim's FAIL line.
"""
import pytest

from derivations import all_claims, run_claim

CLAIMS = all_claims()


def test_claims_registered():
    """The issue lists 17 claims; the extra ones (NOTES, ODE form, SCSA) come on top."""
    labels = [c.label for c in CLAIMS]
    assert len(labels) >= 17
    assert len(set(labels)) == len(labels), "claim labels must be unique"


@pytest.mark.parametrize("c", CLAIMS, ids=[c.id for c in CLAIMS])
def test_claim(c):
    out = run_claim(c)
    assert out.passed, out.line
    assert out.line.startswith(f"PASS {c.label}: ")


def test_runner_failure_path(monkeypatch):
    """A failing claim prints FAIL <label>: got vs expected and makes the exit status non-zero."""
    import derivations
    from derivations import ClaimFailed, __main__ as runner

    def bad():
        raise ClaimFailed("1", "2")

    fake = derivations.Claim("eq:fake", bad, "derivations.fake")
    monkeypatch.setattr(runner, "all_claims", lambda: [fake])
    assert runner.main([]) == 1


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


def test_rpa_detects_a_wrong_screening_prefactor(monkeypatch):
    """Doubling P (P = chi0 instead of chi0/2) must make the brute-force bubble comparison fail."""
    from derivations import scsa

    orig = scsa.screened_second_order
    monkeypatch.setattr(scsa, "screened_second_order", lambda lat, w, N, n: orig(lat, w, 2 * N, n))
    assert not _run("SCSA: RPA screening").passed
