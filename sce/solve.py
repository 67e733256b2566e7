r"""Command line: solve the SCE for Γ(n) and print it (``python -m sce.solve`` or ``sce-solve``).

Example::

    python -m sce.solve --g 0.1 --nmax 20
    python -m sce.solve --g 0.02 --nmax inf --n 1,10,100 --json
    python -m sce.solve --g 0.5 --nmax 20 --plot gamma.png

Bad input ends with a one-line message on stderr and exit status 2.

The same from Python: ``run(g=0.1, nmax=20)`` returns a ``SolveResult`` whose ``data`` is the JSON
object, ``json()`` and ``table()`` the two printed forms; ``main(argv)`` is the argparse layer.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass

import numpy as np

from . import __version__
from .accuracy import THEORIES as MEASURED_THEORIES, accuracy_lines, measured_accuracy
from .analysis import EXACT_FIT_MAX, fit_cubic_quartic, fit_integers, heuristic_A, regime
from .checks import check_g, check_lattice_kind, check_nmax, check_scale
from .cli_util import ArgumentParser, dumps
from .continuous import GAMMA_C, ContinuousSolution, solve_continuous
from .errors import ConvergenceError
from .lattice import solve_lattice
from .physical import MATERIALS, QUANTITIES, Sheet, list_materials, sheet_from_options
from .screened import solve_screened_continuous, solve_screened_lattice

__all__ = ["SolveResult", "run", "plot", "PLOT_LINES", "main", "build_parser", "default_n", "DISCRETE_DEFAULT_MAX",
           "MIN_N", "THEORIES"]

PROG = "sce-solve"
#: the discrete solve runs by default up to this n_max (n_max = 256 takes tens of seconds)
DISCRETE_DEFAULT_MAX = 256
#: the smallest n printed: Γ(n) ≈ √(π/2) n³ and 1/(2Γ) stay normal float64 numbers
MIN_N = 1e-100
#: --theory: the paper's SCE, the screened theory (SCSA), or both side by side
THEORIES = ("sce", "scsa", "both")


def _checked(check, text):
    """An argparse type from a rule of ``sce.checks``: the text as a number, then the rule."""
    try:
        value = float(text)
    except ValueError:
        value = text
    try:
        return check(value)
    except ValueError as e:  # the rule's message, naming the text as typed
        raise argparse.ArgumentTypeError(f"{str(e).rsplit(', got ', 1)[0]}, got {text!r}") from None


def _nmax_arg(text):
    t = text.strip().lower()
    return _checked(check_nmax, "inf" if t in ("inf", "infinity", "∞") else t)


def _g_arg(text):
    return _checked(check_g, text)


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
    p = ArgumentParser(
        prog=PROG,
        description=(
            "Solve the self-consistent expansion (SCE) of a thermally driven elastic sheet for the effective "
            "coupling Γ(n) (Steinbock & Katzav, eq:cont integ eq), in the paper's bar units: the static "
            "structure factor is <ξ_n ξ_-n> = 1/(2Γ_n) and the time correlation decays as exp(-Γ_n t)."),
        epilog=(f"The C n³ + A n⁴ fit runs over every integer n = 1..n_max: summed exactly for n_max <= {EXACT_FIT_MAX:.0e}, "
                "beyond that its least-squares sums above n = 1000 by Euler–Maclaurin with Gauss–Legendre "
                "quadrature (a cost independent of n_max). Bad input ends with a one-line message and exit status 2."),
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
    p.add_argument("--theory", choices=THEORIES, default="sce",
                   help="'sce' (default): the paper's first-order self-consistent expansion; 'scsa': the screened "
                        "theory, where the bare vertex 1/|m|^4 becomes 1/(|m|^4 + P(m)) with the bubble P (beyond the "
                        "paper; see sce.screened); 'both': side by side. The SCSA continuum solve takes ~10 s")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw Γ/n³ and the structure factor 1/(2Γ) on log axes: the continuous SCE, the "
                        "discrete shell values when the discrete solve runs, the SCSA with --theory scsa|both; "
                        "n^-3 and n^-4 guides")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    grp = p.add_argument_group("physical units (SI; set g and nmax from a material)")
    grp.add_argument("--material", metavar="NAME", default=None,
                     help=f"preset: {', '.join(MATERIALS)}; 'list' lists them with the paper's sentences")
    # values stay strings (default None): sce.physical parses them, with its one-line messages
    for k, (unit, desc) in QUANTITIES.items():
        grp.add_argument(f"--{k}", metavar=unit.replace(" ", "") if unit != "1" else "X",
                         default=None, help=f"{desc} [{unit}]")
    return p


def _check_plot_path(path):
    if not path.lower().endswith(".png"):
        raise ValueError(f"--plot needs a .png file name, got {path!r}")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ValueError(f"cannot write --plot {path!r}: directory {d!r} does not exist")
    if not os.access(d, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ValueError(f"cannot write --plot {path!r}: permission denied")


def default_n(nmax):
    """The n printed by default (``--n`` help)."""
    if math.isfinite(nmax):
        if nmax <= 64:
            return [float(k) for k in range(1, int(nmax) + 1)]
        return sorted({float(k) for k in np.unique(np.rint(np.geomspace(1, nmax, 40)))})
    return [float(m * 10**e) for e in range(3) for m in (1, 2, 5)] + [1000.0]


@dataclass(frozen=True)
class SolveResult:
    """What a solve prints: ``data`` is the JSON object (keys are stable; new ones are only added),
    ``continuous`` the continuous solution, ``sheet`` the physical sheet (or None)."""

    data: dict
    continuous: ContinuousSolution
    sheet: Sheet | None = None

    def json(self) -> str:
        """The ``--json`` output (strict JSON)."""
        return dumps(self.data, indent=1)

    def table(self) -> str:
        """The text table."""
        return format_table(self.data, self.sheet)


def run(g=None, nmax=None, *, n=None, lattice="box", discrete=None, theory="sce", material=None, **physical):
    """Solve the SCE (and, with ``theory``, the SCSA) as ``python -m sce.solve`` does; returns a
    ``SolveResult``.

    g, nmax : the coupling and cut-off (``sce.checks``; nmax default 20, ``math.inf`` allowed), or
        None when ``material`` / the SI ``physical`` values (E, h, nu, kappa, T, L, a, alpha, as in
        ``sce.physical.make_sheet``) give them.
    n : the mode numbers printed (positive reals <= n_max; default ``default_n(nmax)``).
    lattice : "box" or "disk", the lattice of the discrete solve (eq:disc integ eq).
    discrete : run the discrete solve (default: for n_max <= DISCRETE_DEFAULT_MAX).
    theory : "sce", "scsa" or "both".
    ValueError for bad input, ``sce.ConvergenceError`` if a solver misses its tolerance.
    """
    sheet = sheet_from_options(g, nmax, material, **physical)
    if sheet is not None:
        g, nmax = sheet.g, sheet.nmax
    else:
        if g is None:
            raise ValueError("--g is required (the coupling g >= 0), or give a --material / physical parameters")
        g, nmax = check_g(g), (20 if nmax is None else check_nmax(nmax))
    check_lattice_kind(lattice)
    if theory not in THEORIES:
        raise ValueError(f"theory must be one of {THEORIES}, got {theory!r}")
    if n is None:
        n = default_n(nmax)
    else:
        n = [float(v) for v in np.atleast_1d(np.asarray(n, dtype=float))]
        if not n or not all(math.isfinite(v) and v > 0 for v in n):
            raise ValueError("every n must be positive and finite")
    if min(n) < MIN_N:
        raise ValueError(f"every n must be >= {MIN_N:g} (below it Γ ≈ √(π/2) n³ is not a normal float64), "
                         f"got {min(n):g}")
    if math.isfinite(nmax) and max(n) > nmax:
        raise ValueError(f"--n values must not exceed n_max = {nmax}, got {max(n):g}")
    if not math.isfinite(nmax):
        check_scale(g, max(n), "n")
    sol = solve_continuous(g, nmax)
    n_arr = np.asarray(n, dtype=float)
    gam = sol.gamma(n_arr)
    if math.isfinite(nmax):
        fit_note = f"integer n = 1..{int(nmax)}" + (
            "" if nmax <= EXACT_FIT_MAX else " (sums beyond n = 1000 by Euler–Maclaurin)")
    else:
        fit_note = "the printed n"
    if (nmax if math.isfinite(nmax) else n_arr.size) >= 2:
        fit = fit_integers(sol.gamma, nmax) if math.isfinite(nmax) else fit_cubic_quartic(n_arr, sol.gamma(n_arr))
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
        "continuous": {"residual": sol.residual, "iterations": sol.iterations, "converged": True},
        "version": __version__,
        "modes": [
            {"n": float(nn), "gamma_continuous": float(gg), "structure_factor": float(0.5 / gg),
             "local_exponent": float(le)}
            for nn, gg, le in zip(n_arr, np.atleast_1d(gam), np.atleast_1d(sol.local_exponent(n_arr)))
        ],
    }
    ls = _discrete(out, g, nmax, lattice, discrete, sol)
    # like for like: shell/cont is the harmonic mean of the continuous Γ(|n|) over the same shell modes
    _lattice_columns(out["modes"], ls, nmax, {"gamma_discrete_axis": "axis", "gamma_discrete_shell": "shell",
                                              "shell_discrete_over_continuous": "ratio_continuous"})
    out["theory"] = theory
    if theory != "sce":
        _add_scsa(out, g, nmax, lattice, n_arr, ls is not None)
    if sheet is not None:
        out["physical"] = sheet.to_json(n_arr, np.atleast_1d(gam))
    out["measured_accuracy"] = _measured(g, nmax, n, theory, lattice if ls is not None else None)
    return SolveResult(out, sol, sheet)


def _measured(g, nmax, n, theory, lattice):
    """``sce.accuracy.measured_accuracy`` at the printed shells (the integer n <= n_max), the shown
    theory first and the other beside it (the data tell which theory to trust); ``lattice`` None
    for a continuous-only solve."""
    shown = {"sce": ("SCE",), "scsa": ("SCSA",), "both": ("SCE", "SCSA")}[theory]
    theories = shown + tuple(t for t in MEASURED_THEORIES if t not in shown)
    shells = sorted({int(k) for k in n if float(k).is_integer() and k <= nmax})
    return measured_accuracy(g, nmax, theories, shells=shells, lattice=lattice)


def _lattice_columns(modes, lat, nmax, columns):
    """Per mode, the lattice solution's per-shell values at integer n <= n_max (None elsewhere or
    without ``lat``): ``columns`` maps a JSON key to the solution's attribute."""
    for m in modes:
        k = m["n"]
        on = lat is not None and float(k).is_integer() and 1 <= k <= nmax
        for key, attr in columns.items():
            m[key] = float(getattr(lat, attr)[int(k) - 1]) if on else None


def _discrete(out, g, nmax, lattice, discrete, sol):
    """The discrete lattice solve, if it runs (by default for n_max <= DISCRETE_DEFAULT_MAX): adds
    ``lattice``, ``discrete_note``, ``fit_discrete`` (and ``discrete``) to ``out``; returns the
    solution or None."""
    ls = None
    if not math.isfinite(nmax):
        kind, note, fit = None, "n_max = inf: no lattice, no discrete solve", None
    elif not (discrete if discrete is not None else nmax <= DISCRETE_DEFAULT_MAX):
        kind, fit = lattice, None
        note = ("discrete solve skipped (--no-discrete)" if discrete is False else
                f"discrete solve skipped: n_max > {DISCRETE_DEFAULT_MAX}; --discrete runs it")
    else:
        ls = solve_lattice(g, int(nmax), lattice, continuous=sol)
        k = np.arange(1, int(nmax) + 1, dtype=float)
        kind = lattice
        fit = fit_cubic_quartic(k, ls.shell).as_dict() if nmax >= 2 else {"C": None, "A": None, "n_c": None}
        note = (f"discrete SCE (eq:disc integ eq) on the {lattice} lattice: residual {ls.residual:.1e}, "
                f"{ls.iterations} Newton iterations, {ls.elapsed:.2f} s")
    out["lattice"], out["discrete_note"], out["fit_discrete"] = kind, note, fit
    if ls is not None:
        out["discrete"] = {"residual": ls.residual, "iterations": ls.iterations, "converged": True}
    return ls


def _add_scsa(out, g, nmax, lattice, n_arr, with_lattice):
    """The screened theory's values beside the SCE's keys (``gamma_scsa_*``)."""
    if not math.isfinite(nmax) and g == 0:
        raise ValueError("the screened theory has no solution for g = 0 without a cut-off (the bubble diverges)")
    lo, hi = float(n_arr.min()), float(n_arr.max())
    if hi <= lo:
        lo, hi = lo / 2, hi * 2
    cont = solve_screened_continuous(g, nmax, n_range=(lo, hi))
    lat = solve_screened_lattice(g, int(nmax), lattice) if with_lattice else None
    out["scsa"] = {"continuous_residual": float(cont.residual),
                   "discrete_residual": None if lat is None else float(lat.residual)}
    for m, v in zip(out["modes"], np.atleast_1d(cont.gamma(n_arr))):
        m["gamma_scsa_continuous"] = float(v)
    _lattice_columns(out["modes"], lat, nmax, {"gamma_scsa_discrete_axis": "axis", "gamma_scsa_discrete_shell": "shell"})


def _fmt(v, spec=".6g"):
    """A number of the header; "n/a" for None or a non-finite float (e.g. n_c = |C/A| when A = 0)."""
    if isinstance(v, float):
        return f"{v:{spec}}" if math.isfinite(v) else "n/a"
    return "n/a" if v is None else str(v)


def format_table(out, sheet=None):
    """The text table of a ``run`` result's JSON object (``sheet``: its physical sheet, or None)."""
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
    if "measured_accuracy" in out:
        lines += ["# " + line for line in accuracy_lines(out["measured_accuracy"])]
    if sheet is not None and theory == "sce":
        lines[1:1] = ["# " + line for line in sheet.summary()]
    g = "16.10g"
    if theory == "scsa":
        cols = [("SCSA_cont", g, lambda i, m: m["gamma_scsa_continuous"]),
                ("1/(2Gamma)", "14.6e", lambda i, m: 0.5 / m["gamma_scsa_continuous"])]
        disc_cols = [("SCSA_shell", g, lambda i, m: m["gamma_scsa_discrete_shell"]),
                     ("SCSA_axis", g, lambda i, m: m["gamma_scsa_discrete_axis"])]
    elif theory == "both":
        cols = [("SCE_cont", g, lambda i, m: m["gamma_continuous"]),
                ("SCSA_cont", g, lambda i, m: m["gamma_scsa_continuous"])]
        disc_cols = [("SCE_shell", g, lambda i, m: m["gamma_discrete_shell"]),
                     ("SCSA_shell", g, lambda i, m: m["gamma_scsa_discrete_shell"]),
                     ("SCSA/SCE", "9.5f", lambda i, m: m["gamma_scsa_discrete_shell"] / m["gamma_discrete_shell"])]
    else:
        cols = [("Gamma_cont", g, lambda i, m: m["gamma_continuous"]),
                ("1/(2Gamma)", "14.6e", lambda i, m: m["structure_factor"]),
                ("dlnG/dlnn", "10.4f", lambda i, m: m["local_exponent"])]
        disc_cols = [("Gamma_shell", g, lambda i, m: m["gamma_discrete_shell"]),
                     ("Gamma_axis", g, lambda i, m: m["gamma_discrete_axis"]),
                     ("shell/cont", "10.5f", lambda i, m: m["shell_discrete_over_continuous"])]
    extra = []
    if sheet is not None and theory == "sce":
        n = np.array([m["n"] for m in out["modes"]])
        si = sheet.columns(n, np.array([m["gamma_continuous"] for m in out["modes"]]))
        extra = [(k, "16.6e", lambda i, m, v=v: v[i]) for k, v in si.items()]
    return "\n".join(lines + _table(out["modes"], cols, disc_cols if disc else [], extra))


def _table(modes, cols, disc_cols, extra):
    """Header and rows of the mode table after the n column; a column is (title, format spec,
    value(i, m) of mode m, the i-th).  ``disc_cols`` print '-' for a mode without discrete values
    (its first value is None)."""
    spec = [(t, f) for t, f, _ in cols + disc_cols + extra]
    rows = [f"{'n':>10}" + "".join(f" {t:>{f.split('.')[0]}}" for t, f in spec)]
    for i, m in enumerate(modes):
        row = f"{m['n']:>10g}" + "".join(f" {v(i, m):>{f}}" for _, f, v in cols)
        if disc_cols and disc_cols[0][2](i, m) is None:
            row += "".join(f" {'-':>{f.split('.')[0]}}" for _, f, _ in disc_cols)
        else:
            row += "".join(f" {v(i, m):>{f}}" for _, f, v in disc_cols)
        rows.append(row + "".join(f" {v(i, m):>{f}}" for _, f, v in extra))
    return rows


#: labels of the --plot lines (``plot``): one per drawn quantity, the same in both panels
PLOT_LINES = {"sce": "SCE continuous", "sce_shell": "SCE discrete shell", "scsa": "SCSA continuous",
              "scsa_shell": "SCSA discrete shell"}


def plot(result, path=None):
    """Draw what the table of a ``run`` result shows: Γ/n³ (left) and 1/(2Γ) (right) on log axes — the
    continuous SCE as a curve, the discrete shell values as markers when the discrete solve ran, the
    SCSA beside them when ``theory`` is "scsa" or "both" (its values at the printed n) — with the
    √(π/2) line and n⁻³, n⁻⁴ guides.  Line labels are ``PLOT_LINES``.  Saves a PNG to ``path``
    (if given) and returns the ``matplotlib.figure.Figure``."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, NullFormatter

    out, sol = result.data, result.continuous
    modes = out["modes"]
    n_tab = np.array([m["n"] for m in modes])
    nm = out["nmax"]
    top = float(nm) if nm != "inf" else float(n_tab.max())
    ng = np.geomspace(min(1.0, float(n_tab.min())), top, 400)
    gg = sol.gamma(ng)
    series = [(PLOT_LINES["sce"], ng, gg, dict(c="C0"))]
    shell = [m.get("gamma_discrete_shell") for m in modes]
    on = np.array([v is not None for v in shell])
    if out.get("discrete") is not None and on.any():
        series.append((PLOT_LINES["sce_shell"], n_tab[on], np.array([v for v in shell if v is not None]),
                       dict(c="C0", ls="none", marker="o", ms=4)))
    if out.get("theory", "sce") != "sce":
        series.append((PLOT_LINES["scsa"], n_tab, np.array([m["gamma_scsa_continuous"] for m in modes]),
                       dict(c="C3", marker=".", ms=4)))
        sshell = [m.get("gamma_scsa_discrete_shell") for m in modes]
        son = np.array([v is not None for v in sshell])
        if son.any():
            series.append((PLOT_LINES["scsa_shell"], n_tab[son], np.array([v for v in sshell if v is not None]),
                           dict(c="C3", ls="none", marker="s", ms=4, mfc="none")))
    fig = Figure(figsize=(11, 4.5))
    ax = fig.subplots(1, 2)
    for label, x, y, style in series:
        ax[0].loglog(x, y / x**3, label=label, **style)
        ax[1].loglog(x, 0.5 / y, label=label, **style)
    ax[0].axhline(math.sqrt(math.pi / 2), ls=":", c="k", label="√(π/2)")
    ax[0].set_ylabel("Γ / n³")
    ax[1].loglog(ng, 0.5 / gg[0] * (ng / ng[0]) ** -3, "--", c="gray", label="∝ n⁻³")
    ax[1].loglog(ng, 0.5 / gg[-1] * (ng / ng[-1]) ** -4, ":", c="gray", label="∝ n⁻⁴")
    ax[1].set_ylabel("⟨ξ_n ξ_−n⟩ = 1/(2Γ)")
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for a in ax:
        a.set_xlabel("n")
        for axis, lim in ((a.xaxis, a.get_xlim()), (a.yaxis, a.get_ylim())):
            # plain numbers; minor ticks labelled only on a range of under ~1.5 decades, where they do not crowd
            axis.set_major_formatter(plain)
            axis.set_minor_formatter(plain if math.log10(lim[1] / lim[0]) < 1.5 else NullFormatter())
        a.tick_params(labelsize=8, which="both")
        a.legend(fontsize=8)
    fig.suptitle(f"g = {out['g']:g}, n_max = {nm}, regime {out['regime']}")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def _emit(text):
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `| head`: the reader left, which is not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def main(argv=None):
    """``python -m sce.solve`` / ``sce-solve``: parse ``argv``, ``run``, print; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.material is not None and args.material.strip().lower() == "list":
        _emit(list_materials())
        return 0
    try:
        if args.plot:
            _check_plot_path(args.plot)
        result = run(args.g, args.nmax, n=args.n, lattice=args.lattice, discrete=args.discrete, theory=args.theory,
                     material=args.material, **{k: getattr(args, k) for k in QUANTITIES})
        if args.plot:
            plot(result, args.plot)
    except (ValueError, OSError) as e:
        parser.exit(2, f"{PROG}: error: {e}\n")
    except ConvergenceError as e:
        parser.exit(1, f"{PROG}: solver did not converge: {e}\n")
    _emit(result.json() if args.json else result.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
