"""``python -m derivations`` (console script ``sce-derivations``): run every derivation check
(see ``derivations/__init__.py``).

Prints one line per claim, ``PASS <eq label>: ...`` or ``FAIL <eq label>: <got> vs <expected>``,
then ``N passed, M failed`` alone on the last line; exit status 1 if any claim failed.
``--times`` adds the run time of each claim to stderr; ``--list`` prints the claim labels only.
"""
import sys

from sce.cli_util import ArgumentParser

from . import all_claims, run_claim


def _parser():
    p = ArgumentParser(prog="python -m derivations",
                       description="Derive every analytic step of the paper (sympy, mpmath) and print "
                                   "PASS/FAIL <eq label> per claim, then 'N passed, M failed'.")
    p.add_argument("--times", action="store_true", help="the run time of each claim, on stderr")
    p.add_argument("--list", action="store_true", help="print the claim labels, run nothing")
    return p


def main(argv=None):
    a = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    if a.list:
        for c in all_claims():
            print(c.label)
        return 0
    passed = failed = 0
    for c in all_claims():
        out = run_claim(c)
        print(out.line, flush=True)
        if a.times:
            print(f"  [{out.seconds:.2f} s] {c.id}", file=sys.stderr)
        passed += out.passed
        failed += not out.passed
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
