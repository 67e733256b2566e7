r"""Command line: solve the SCE for Γ(n) and print it (``python -m sce.solve`` or ``sce-solve``).

Example::

    python -m sce.solve --g 0.1 --nmax 20
    python -m sce.solve --g 0.02 --nmax inf --n 1,10,100 --json
    python -m sce.solve --g 0.5 --nmax 20 --plot gamma.png

Bad input ends with a one-line message on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from . import __version__
from .analysis import fit_cubic_quartic, heuristic_A, regime
from .continuous import GAMMA_C, solve_continuous
from .errors import ConvergenceError
from .physical import add_physical_arguments, list_materials, sheet_from_args

PROG = "sce-solve"
#: the discrete solve runs by default up to this n_max (n_max = 256 takes tens of seconds)
DISCRETE_DEFAULT_MAX = 256


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 — never a usage dump or traceback
        self.exit(2, f"{self.prog}: error: {message}\n")


def _nmax_arg(text):
    t = text.strip().lower()
    if t in ("inf", "infinity", "∞"):
        return math.inf
    try:
        v = int(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"n_max must be a positive integer or 'inf', got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"n_max must be >= 1, got {v}")
    return v


def _g_arg(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"g must be a number, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"g must be finite and >= 0, got {text!r}")
    return v


def _n_list(text):
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--n takes comma-separated positive numbers, got {part!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"every n in --n must be positive and finite, got {part!r}")
        out.append(v)
    if not out:
        raise argparse.ArgumentTypeError("--n is empty")
    return out


def build_parser():
    p = _Parser(
        prog=PROG,
        description=(
            "Solve the self-consistent expansion (SCE) of a thermally driven elastic sheet for the effective "
            "coupling Γ(n) (Steinbock & Katzav, eq:cont integ eq), in the paper's bar units: the static "
            "structure factor is <ξ_n ξ_-n> = 1/(2Γ_n) and the time correlation decays as exp(-Γ_n t)."),
        epilog="Bad input ends with a one-line message and exit status 2.",
    )
    p.add_argument("--g", type=_g_arg, help="the dimensionless coupling g of eq:g definition (>= 0); "
                   "g >> 1 is the linear regime, g << 2/n_max the extreme nonlinear one")
    p.add_argument("--nmax", type=_nmax_arg, default=None,
                   help="the cut-off n_max (integer >= 1, or 'inf' for no cut-off); the sheet's lattice "
                        "has |n_x|,|n_y| <= n_max, i.e. n_max = L/(2a) (default 20: the paper's 41x41 simulations; "
                        "with --material, floor(L/(2a)))")
    p.add_argument("--n", type=_n_list, metavar="LIST",
                   help="comma-separated positive mode numbers n at which to print Γ (default 1..n_max for "
                        "n_max <= 64, else ~40 log-spaced integers up to n_max; for n_max = inf a 1-2-5 series "
                        "from 1 to 1000)")
    p.add_argument("--lattice", choices=("box", "disk"), default="box",
                   help="lattice of the discrete SCE (eq:disc integ eq): 'box' |n_x|,|n_y| <= n_max (default; the "
                        "(2n_max+1)^2 lattice the paper simulates) or 'disk' |n| <= n_max")
    d = p.add_mutually_exclusive_group()
    d.add_argument("--discrete", dest="discrete", action="store_true", default=None,
                   help=f"solve the discrete lattice SCE even for n_max > {DISCRETE_DEFAULT_MAX} "
                        f"(it runs by default for n_max <= {DISCRETE_DEFAULT_MAX})")
    d.add_argument("--no-discrete", dest="discrete", action="store_false", help="skip the discrete lattice solve")
    p.add_argument("--theory", choices=("sce", "scsa", "both"), default="sce",
                   help="'sce' (default): the paper's first-order self-consistent expansion; 'scsa': the screened "
                        "theory, where the bare vertex 1/|m|^4 becomes 1/(|m|^4 + P(m)) with the bubble P (beyond the "
                        "paper; see sce.screened); 'both': side by side. The SCSA continuum solve takes ~10 s")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw Γ/n³ and the structure factor 1/(2Γ) on log axes with n^-3 and n^-4 guides")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    add_physical_arguments(p)
    return p


def _check_plot_path(path):
    if not path.lower().endswith(".png"):
        raise ValueError(f"--plot needs a .png file name, got {path!r}")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ValueError(f"cannot write --plot {path!r}: directory {d!r} does not exist")
    if not os.access(d, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ValueError(f"cannot write --plot {path!r}: permission denied")


def _default_n(nmax):
    if math.isfinite(nmax):
        if nmax <= 64:
            return [float(k) for k in range(1, int(nmax) + 1)]
        return sorted({float(k) for k in np.unique(np.rint(np.geomspace(1, nmax, 40)))})
    return [float(m * 10**e) for e in range(3) for m in (1, 2, 5)] + [1000.0]


def compute(args):
    """Everything the CLI prints, as the JSON-ready dict (keys are stable; new ones are only added)."""
    sheet = sheet_from_args(args)
    if sheet is not None:
        g, nmax = sheet.g, sheet.nmax
    else:
        if args.g is None:
            raise ValueError("--g is required (the coupling g >= 0), or give a --material / physical parameters")
        g, nmax = args.g, (20 if args.nmax is None else args.nmax)
    n = args.n or _default_n(nmax)
    if math.isfinite(nmax) and max(n) > nmax:
        raise ValueError(f"--n values must not exceed n_max = {nmax}, got {max(n):g}")
    sol = solve_continuous(g, nmax)
    n_arr = np.asarray(n, dtype=float)
    gam = sol.gamma(n_arr)
    if math.isfinite(nmax):
        n_fit = np.arange(1, int(nmax) + 1, dtype=float)
        fit_note = f"integer n = 1..{int(nmax)}"
    else:
        n_fit = n_arr
        fit_note = "the printed n"
    if n_fit.size >= 2:
        fit = fit_cubic_quartic(n_fit, sol.gamma(n_fit))
        fit_d = fit.as_dict()
        hA, hnc = heuristic_A(g, nmax, fit.C)
    else:  # n_max = 1: a two-parameter fit to one point is not defined
        fit_d = {"C": None, "A": None, "n_c": None}
        hA, hnc = None, None
    out = {
        "g": g,
        "nmax": int(nmax) if math.isfinite(nmax) else "inf",
        "g_nmax": g * nmax if math.isfinite(nmax) else ("inf" if g > 0 else 0.0),
        "regime": regime(g, nmax),
        "branch": sol.branch,
        "fit": fit_d,
        "fit_points": fit_note,
        "heuristic": {"A": hA, "n_c": hnc},
        "continuous": {"residual": sol.residual, "iterations": sol.iterations, "converged": sol.converged},
        "version": __version__,
        "modes": [
            {"n": float(nn), "gamma_continuous": float(gg), "structure_factor": float(0.5 / gg),
             "local_exponent": float(le)}
            for nn, gg, le in zip(n_arr, np.atleast_1d(gam), np.atleast_1d(sol.local_exponent(n_arr)))
        ],
    }
    disc = _discrete(args, g, nmax, sol)
    out["lattice"] = disc["lattice"]
    out["discrete_note"] = disc["note"]
    out["fit_discrete"] = disc["fit"]
    if disc["solution"] is not None:
        ls = disc["solution"]
        out["discrete"] = {"residual": ls.residual, "iterations": ls.iterations, "converged": ls.converged}
    for m in out["modes"]:
        k = m["n"]
        on = disc["solution"] is not None and float(k).is_integer() and 1 <= k <= nmax
        m["gamma_discrete_axis"] = float(disc["solution"].axis[int(k) - 1]) if on else None
        m["gamma_discrete_shell"] = float(disc["solution"].shell[int(k) - 1]) if on else None
        # like for like: the harmonic mean of the continuous Γ(|n|) over the same shell modes
        m["shell_discrete_over_continuous"] = float(disc["solution"].ratio_continuous[int(k) - 1]) if on else None
    out["theory"] = args.theory
    if args.theory != "sce":
        _add_scsa(out, args, g, nmax, n_arr, disc["solution"] is not None)
    if sheet is not None:
        out["physical"] = sheet.to_json(n_arr, np.atleast_1d(gam))
        out["_sheet"] = sheet
    return out, sol


def _discrete(args, g, nmax, sol):
    """The discrete lattice solve, if it runs: by default for n_max <= DISCRETE_DEFAULT_MAX."""
    if not math.isfinite(nmax):
        return {"lattice": None, "note": "n_max = inf: no lattice, no discrete solve", "fit": None, "solution": None}
    run = args.discrete if args.discrete is not None else nmax <= DISCRETE_DEFAULT_MAX
    if not run:
        note = ("discrete solve skipped (--no-discrete)" if args.discrete is False else
                f"discrete solve skipped: n_max > {DISCRETE_DEFAULT_MAX}; --discrete runs it")
        return {"lattice": args.lattice, "note": note, "fit": None, "solution": None}
    from .lattice import solve_lattice

    ls = solve_lattice(g, int(nmax), args.lattice, continuous=sol)
    k = np.arange(1, int(nmax) + 1, dtype=float)
    fit = fit_cubic_quartic(k, ls.shell).as_dict() if nmax >= 2 else {"C": None, "A": None, "n_c": None}
    note = (f"discrete SCE (eq:disc integ eq) on the {args.lattice} lattice: residual {ls.residual:.1e}, "
            f"{ls.iterations} Newton iterations, {ls.elapsed:.2f} s")
    return {"lattice": args.lattice, "note": note, "fit": fit, "solution": ls}


def _add_scsa(out, args, g, nmax, n_arr, with_lattice):
    """The screened theory's values beside the SCE's keys (``gamma_scsa_*``)."""
    from .screened import solve_screened_continuous, solve_screened_lattice

    if not math.isfinite(nmax) and g == 0:
        raise ValueError("the screened theory has no solution for g = 0 without a cut-off (the bubble diverges)")
    lo, hi = float(n_arr.min()), float(n_arr.max())
    if hi <= lo:
        lo, hi = lo / 2, hi * 2
    cont = solve_screened_continuous(g, float(nmax), n_range=(lo, hi))
    gc = np.atleast_1d(cont.gamma(n_arr))
    lat = solve_screened_lattice(g, int(nmax), args.lattice) if with_lattice else None
    out["scsa"] = {"continuous_residual": float(cont.residual),
                   "discrete_residual": None if lat is None else float(lat.residual)}
    for m, v in zip(out["modes"], gc):
        m["gamma_scsa_continuous"] = float(v)
        k = m["n"]
        on = lat is not None and float(k).is_integer() and 1 <= k <= nmax
        m["gamma_scsa_discrete_axis"] = float(lat.axis[int(k) - 1]) if on else None
        m["gamma_scsa_discrete_shell"] = float(lat.shell[int(k) - 1]) if on else None


def _fmt(v, spec=".6g"):
    return "n/a" if v is None else (f"{v:{spec}}" if isinstance(v, float) and math.isfinite(v) else str(v))


def format_table(out):
    nm = out["nmax"]
    lines = [
        f"# sce {out['version']}: continuous SCE (eq:cont integ eq), bar units; <ξ_n ξ_-n> = 1/(2Γ)",
        f"# g = {out['g']:g}   n_max = {nm}   γ = g·n_max = {_fmt(out['g_nmax'])}   (γ_c = 3√(2π)/8 = {GAMMA_C:.6f})"
        f"   regime: {out['regime']}",
        f"# fit Γ_n ≈ C n³ + A n⁴ over {out['fit_points']} (relative least squares): "
        f"C = {_fmt(out['fit']['C'])}, A = {_fmt(out['fit']['A'])}, n_c = |C/A| = {_fmt(out['fit']['n_c'])}",
        f"# heuristic eq:A heuristic: A ≈ g − 3C/(4 n_max) = {_fmt(out['heuristic']['A'])}, "
        f"n_c = {_fmt(out['heuristic']['n_c'])}",
        f"# solve: residual {out['continuous']['residual']:.1e}, {out['continuous']['iterations']} Newton iterations",
        f"# {out['discrete_note']}",
    ]
    disc = out.get("discrete") is not None
    if disc:
        fd = out["fit_discrete"]
        lines.append(f"# fit to the discrete shell values: C = {_fmt(fd['C'])}, A = {_fmt(fd['A'])}, "
                     f"n_c = {_fmt(fd['n_c'])};  Gamma_shell = harmonic mean over round(|n|) = n "
                     f"(what a simulation's shell average measures), Gamma_axis = Γ at mode (n, 0), shell/cont = Gamma_shell over "
                     f"the harmonic mean of the continuous Γ(|n|) over the same modes")
    theory = out.get("theory", "sce")
    if theory != "sce":
        lines.append("# SCSA (screened theory, beyond the paper): Γ_n = g|n|⁴ + ½ Σ |n×ℓ|⁴/(Γ_ℓ[|n−ℓ|⁴ + P(n−ℓ)]), "
                     "P(m) = ¼ Σ |a×m|⁴/(Γ_a Γ_{m−a})")
    if theory == "scsa":
        lines.append(f"{'n':>10} {'SCSA_cont':>16} {'1/(2Gamma)':>14}"
                     + (f" {'SCSA_shell':>16} {'SCSA_axis':>16}" if disc else ""))
        for m in out["modes"]:
            row = f"{m['n']:>10g} {m['gamma_scsa_continuous']:>16.10g} {0.5 / m['gamma_scsa_continuous']:>14.6e}"
            if disc:
                sh, ax = m["gamma_scsa_discrete_shell"], m["gamma_scsa_discrete_axis"]
                row += f" {sh:>16.10g} {ax:>16.10g}" if sh is not None else f" {'-':>16} {'-':>16}"
            lines.append(row)
        return "\n".join(lines)
    if theory == "both":
        lines.append(f"{'n':>10} {'SCE_cont':>16} {'SCSA_cont':>16}"
                     + (f" {'SCE_shell':>16} {'SCSA_shell':>16} {'SCSA/SCE':>9}" if disc else ""))
        for m in out["modes"]:
            row = f"{m['n']:>10g} {m['gamma_continuous']:>16.10g} {m['gamma_scsa_continuous']:>16.10g}"
            if disc:
                sh, ss = m["gamma_discrete_shell"], m["gamma_scsa_discrete_shell"]
                row += (f" {sh:>16.10g} {ss:>16.10g} {ss / sh:>9.5f}" if sh is not None
                        else f" {'-':>16} {'-':>16} {'-':>9}")
            lines.append(row)
        return "\n".join(lines)
    lines.append(f"{'n':>10} {'Gamma_cont':>16} {'1/(2Gamma)':>14} {'dlnG/dlnn':>10}"
                 + (f" {'Gamma_shell':>16} {'Gamma_axis':>16} {'shell/cont':>10}" if disc else ""))
    sheet = out.get("_sheet")
    if sheet is not None:
        lines[1:1] = ["# " + line for line in sheet.summary()]
        n = np.array([m["n"] for m in out["modes"]])
        cols = sheet.columns(n, np.array([m["gamma_continuous"] for m in out["modes"]]))
        lines[-1] += "".join(f" {k:>16}" for k in cols)
    for i, m in enumerate(out["modes"]):
        row = (f"{m['n']:>10g} {m['gamma_continuous']:>16.10g} {m['structure_factor']:>14.6e} "
               f"{m['local_exponent']:>10.4f}")
        if disc:
            sh, ax = m["gamma_discrete_shell"], m["gamma_discrete_axis"]
            row += (f" {sh:>16.10g} {ax:>16.10g} {m['shell_discrete_over_continuous']:>10.5f}" if sh is not None
                    else f" {'-':>16} {'-':>16} {'-':>10}")
        if sheet is not None:
            row += "".join(f" {v[i]:>16.6e}" for v in cols.values())
        lines.append(row)
    return "\n".join(lines)


def plot(out, sol, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nm = out["nmax"]
    top = float(nm) if nm != "inf" else max(m["n"] for m in out["modes"])
    ng = np.geomspace(min(1.0, min(m["n"] for m in out["modes"])), top, 400)
    gg = sol.gamma(ng)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].loglog(ng, gg / ng**3, label="SCE continuous")
    ax[0].axhline(math.sqrt(math.pi / 2), ls=":", c="k", label="√(π/2)")
    ax[0].set_xlabel("n")
    ax[0].set_ylabel("Γ / n³")
    ax[1].loglog(ng, 0.5 / gg, label="1/(2Γ)")
    s0 = 0.5 / gg[0]
    ax[1].loglog(ng, s0 * (ng / ng[0]) ** -3, "--", c="gray", label="∝ n⁻³")
    ax[1].loglog(ng, 0.5 / gg[-1] * (ng / ng[-1]) ** -4, ":", c="gray", label="∝ n⁻⁴")
    ax[1].set_xlabel("n")
    ax[1].set_ylabel("⟨ξ_n ξ_−n⟩")
    for a in ax:
        a.legend()
    fig.suptitle(f"g = {out['g']:g}, n_max = {nm}, regime {out['regime']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _emit(text):
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `| head`: the reader left, which is not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.material is not None and args.material.strip().lower() == "list":
        _emit(list_materials())
        return 0
    try:
        if args.plot:
            _check_plot_path(args.plot)
        out, sol = compute(args)
        if args.plot:
            plot(out, sol, args.plot)
    except (ValueError, OSError) as e:
        parser.exit(2, f"{PROG}: error: {e}\n")
    except ConvergenceError as e:
        parser.exit(1, f"{PROG}: solver did not converge: {e}\n")
    text = (json.dumps({k: v for k, v in out.items() if not k.startswith("_")}, indent=1, allow_nan=False)
            if args.json else format_table(out))
    _emit(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
