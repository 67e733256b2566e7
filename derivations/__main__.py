"""``python -m derivations``: run every derivation check (see ``derivations/__init__.py``).

Prints one line per claim, ``PASS <eq label>: ...`` or ``FAIL <eq label>: <got> vs <expected>``,
then ``N passed, M failed`` alone on the last line; exit status 1 if any claim failed.
``--times`` adds the run time of each claim to stderr.
"""
import sys

from . import all_claims, run_claim


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    show_times = "--times" in argv
    passed = failed = 0
    for c in all_claims():
        out = run_claim(c)
        print(out.line, flush=True)
        if show_times:
            print(f"  [{out.seconds:.2f} s] {c.id}", file=sys.stderr)
        passed += out.passed
        failed += not out.passed
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
