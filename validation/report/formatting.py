"""Numbers in words for the report's prose and tables: values with errors, over/under-estimates,
markdown tables (an undefined value prints "–", never "nan")."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["pm", "over_under", "markdown_table", "cell", "fmt", "g_list"]


def pm(x, e, digits=2, pct=False):
    """'x ± e' (percent if pct) with e rounded to `digits` significant figures."""
    if x is None or not np.isfinite(x):  # undefined: a dash, never "nan"
        return "–"
    if pct:
        x, e = 100 * x, 100 * e
    if not np.isfinite(e) or e <= 0:
        return f"{x:.3g}" + (" %" if pct else "")
    dec = max(0, digits - 1 - int(math.floor(math.log10(e))))
    dec = min(dec, 6)
    return f"{x:.{dec}f} ± {e:.{dec}f}" + (" %" if pct else "")


def over_under(ratio, err, what, theory="SCE", where="", nsig=2.0):
    """Sentence: does `theory` over/underestimate `what` (ratio = sim/theory)?"""
    dev = ratio - 1.0
    if not np.isfinite(dev):
        return f"the {theory} comparison for {what}{where} is not available"
    if np.isfinite(err) and abs(dev) <= nsig * err:
        return (f"the {theory} agrees with the simulated {what}{where} within the statistical error "
                f"(sim/{theory} = {pm(ratio, err, 2)})")
    # sim/theory < 1: the theory's Γ is larger -> it overestimates Γ
    verb = "overestimates" if dev < 0 else "underestimates"
    off = abs(1.0 / ratio - 1.0)
    off_e = err / ratio**2
    return (f"the {theory} {verb} {what}{where} by {pm(off, off_e, 2, pct=True)} "
            f"(sim/{theory} = {pm(ratio, err, 2)})")


def cell(x) -> str:
    """A table cell: an undefined value (None, a non-finite number) is "–"."""
    if x is None or (isinstance(x, (float, np.floating)) and not np.isfinite(x)):
        return "–"
    return str(x)


def markdown_table(header, rows):
    """A markdown table; undefined cells print "–"."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(out)


def fmt(x, p=4):
    """x to p significant figures, "–" if undefined."""
    return "–" if x is None or not np.isfinite(x) else f"{x:.{p}g}"


def g_list(gs):
    """The couplings as a comma-separated list."""
    return ", ".join(f"{g:g}" for g in gs)
