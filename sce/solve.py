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
from .accuracy import accuracy_lines, measured_accuracy
from .analysis import EXACT_FIT_MAX, crossover_note, fit_cubic_quartic, fit_integers, heuristic_A, regime
from .checks import check_g, check_lattice_kind, check_nmax, check_scale
from .cli_util import ArgumentParser, dumps
from .continuous import GAMMA_C, ContinuousSolution, solve_continuous
from .errors import ConvergenceError
from .lattice import solve_lattice
from .physical import MATERIALS, QUANTITIES, Sheet, list_materials, sheet_from_options
from . import theories as _theories
from .plotting import PLOT_LINES, plot
from .result_keys import BOTH, column as _column, fits as _fits, gamma_key as _key, shown as _shown

__all__ = ["SolveResult", "run", "plot", "PLOT_LINES", "main", "build_parser", "default_n", "DISCRETE_DEFAULT_MAX",
           "MIN_N", "THEORIES"]

PROG = "sce-solve"
#: the discrete solve runs by default up to this n_max (n_max = 256 takes tens of seconds)
DISCRETE_DEFAULT_MAX = 256
#: the smallest n printed: Γ(n) ≈ √(π/2) n³ and 1/(2Γ) stay normal float64 numbers
MIN_N = 1e-100
#: --theory "both": every registered theory side by side


def theory_choices():
    """The ``--theory`` values: every name in ``sce.theories.THEORIES``, then "both" (all of them)."""
    return (*_theories.names(), BOTH)


def __getattr__(name):
    if name == "THEORIES":  # the --theory values, read from the registry when asked
        return theory_choices()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    p.add_argument("--theory", choices=theory_choices(), default="sce",
                   help="; ".join(f"'{t.name}'" + (" (default)" if t.name == "sce" else "") + f": {t.description}"
                                  for t in _theories.THEORIES.values())
                        + "; 'both': all of them side by side (sce.theories lists them). The SCSA continuum solve "
                          "takes ~10 s")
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
    """Refuse a --plot path that cannot be written, before any solving: the suffix, the directory, and
    a real open for writing (``os.access`` says yes to root even where the file system says no, e.g.
    /proc); a file the probe created is removed again."""
    if not path.lower().endswith(".png"):
        raise ValueError(f"--plot needs a .png file name, got {path!r}")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ValueError(f"cannot write --plot {path!r}: directory {d!r} does not exist")
    if os.path.isdir(path):
        raise ValueError(f"cannot write --plot {path!r}: it is a directory")
    existed = os.path.exists(path)
    try:
        with open(path, "ab"):
            pass
    except OSError as e:
        raise ValueError(f"cannot write --plot {path!r}: {e.strerror or e}") from None
    if not existed:
        os.remove(path)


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
    theory : a name of ``sce.theories.THEORIES`` ("sce", "scsa", ...) or "both" (all of them).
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
    if theory not in theory_choices():
        raise ValueError(f"theory must be one of {theory_choices()}, got {theory!r}")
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
    fit = _fit(sol.gamma, nmax, n_arr)
    fit_d = _fit_entry(fit, nmax, sheet)
    hA, hnc = (None, None) if fit is None else heuristic_A(g, nmax, fit.C)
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
    ls = _discrete(out, g, nmax, lattice, discrete, sol, sheet)
    # like for like: shell/cont is the harmonic mean of the continuous Γ(|n|) over the same shell modes
    _lattice_columns(out["modes"], ls, nmax, {"gamma_discrete_axis": "axis", "gamma_discrete_shell": "shell",
                                              "shell_discrete_over_continuous": "ratio_continuous"})
    out["theory"] = theory
    for name in _shown(theory):
        if name != "sce":
            _add_theory(out, _theories.get(name), g, nmax, lattice, n_arr, ls is not None, sheet)
    if sheet is not None:
        out["physical"] = sheet.to_json(n_arr, np.atleast_1d(gam))
        out["physical"]["outputs_by_theory"] = {
            name: {k: v for k, v in sheet.to_json(n_arr, _column(out["modes"], name, "continuous"))["outputs"].items()
                   if k in ("xi2", "decay_rate")} for name in _shown(theory)}
    out["measured_accuracy"] = _measured(g, nmax, n, theory, lattice if ls is not None else None)
    return SolveResult(out, sol, sheet)


def _measured(g, nmax, n, theory, lattice):
    """``sce.accuracy.measured_accuracy`` at the printed shells (the integer n <= n_max), the shown
    theory first and the other beside it (the data tell which theory to trust); ``lattice`` None
    for a continuous-only solve."""
    shown = tuple(_theories.get(name).label for name in _shown(theory))
    theories = shown + tuple(t for t in _theories.labels() if t not in shown)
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


def _fit(gamma, nmax, n_arr):
    """The C n³ + A n⁴ fit of a vectorised Γ(n): over every integer 1..n_max, or over the printed n
    for n_max = ∞; None where a two-parameter fit is not defined (one point)."""
    if (nmax if math.isfinite(nmax) else n_arr.size) < 2:
        return None
    return fit_integers(gamma, nmax) if math.isfinite(nmax) else fit_cubic_quartic(n_arr, gamma(n_arr))


def _fit_entry(fit, nmax, sheet):
    """A fit's JSON object: ``C``, ``A``, ``n_c`` (None without a crossover, ``sce.analysis.crossover_note``),
    ``crossover`` (the words) and, for a physical sheet, ``crossover_si``: n_c as the wavelength L/n_c [m]
    and the wavenumber 2π n_c/L [1/m] (None without a crossover)."""
    C, A = (None, None) if fit is None else (fit.C, fit.A)
    n_c, text = crossover_note(C, A, nmax)
    d = {"C": C, "A": A, "n_c": n_c, "crossover": text}
    if sheet is not None:
        d["crossover_si"] = None if n_c is None else {"wavelength_m": float(sheet.wavelength(n_c)),
                                                      "wavenumber_per_m": float(sheet.wavenumber(n_c))}
    return d


def _discrete(out, g, nmax, lattice, discrete, sol, sheet=None):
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
        fit = _fit_entry(fit_cubic_quartic(k, ls.shell) if nmax >= 2 else None, nmax, sheet)
        note = (f"discrete SCE (eq:disc integ eq) on the {lattice} lattice: residual {ls.residual:.1e}, "
                f"{ls.iterations} Newton iterations, {ls.elapsed:.2f} s")
    out["lattice"], out["discrete_note"], out["fit_discrete"] = kind, note, fit
    if ls is not None:
        out["discrete"] = {"residual": ls.residual, "iterations": ls.iterations, "converged": True}
    return ls


def _add_theory(out, theory, g, nmax, lattice, n_arr, with_lattice, sheet):
    """A registered theory's values beside the SCE's keys: ``gamma_NAME_*`` per mode and ``out[NAME]``
    (its residuals and its own fits, as the SCE's ``fit`` and ``fit_discrete``)."""
    lo, hi = float(n_arr.min()), float(n_arr.max())
    if math.isfinite(nmax):  # its fit reads Γ at every integer 1..n_max
        lo, hi = min(lo, 1.0), max(hi, float(nmax))
    if hi <= lo:
        lo, hi = lo / 2, hi * 2
    cont = theory.solve_continuous(g, nmax, n_range=(lo, hi))
    lat = theory.solve_lattice(g, int(nmax), lattice) if with_lattice else None
    fd = None
    if lat is not None:
        k = np.arange(1, int(nmax) + 1, dtype=float)
        fd = _fit_entry(fit_cubic_quartic(k, lat.shell) if nmax >= 2 else None, nmax, sheet)
    out[theory.name] = {"continuous_residual": float(cont.residual),
                        "discrete_residual": None if lat is None else float(lat.residual),
                        "fit": _fit_entry(_fit(cont.gamma, nmax, n_arr), nmax, sheet), "fit_discrete": fd}
    for m, v in zip(out["modes"], np.atleast_1d(cont.gamma(n_arr))):
        m[_key(theory.name, "continuous")] = float(v)
    _lattice_columns(out["modes"], lat, nmax, {_key(theory.name, "discrete_axis"): "axis",
                                               _key(theory.name, "discrete_shell"): "shell"})


def _fmt(v, spec=".6g"):
    """A number of the header; "n/a" for None or a non-finite float (e.g. n_c = |C/A| when A = 0)."""
    if isinstance(v, float):
        return f"{v:{spec}}" if math.isfinite(v) else "n/a"
    return "n/a" if v is None else str(v)


def _fit_text(fd):
    """A fit's numbers in a header line: C, A, the crossover in words and, for a sheet, in SI units."""
    text = f"C = {_fmt(fd['C'])}, A = {_fmt(fd['A'])}, {fd['crossover']}"
    si = fd.get("crossover_si")
    if si is not None:
        text += (f" (wavelength L/n_c = {si['wavelength_m']:.6g} m, "
                 f"wavenumber 2π n_c/L = {si['wavenumber_per_m']:.6g} 1/m)")
    return text


def format_table(out, sheet=None):
    """The text table of a ``run`` result's JSON object (``sheet``: its physical sheet, or None)."""
    nm = out["nmax"]
    shown = _shown(out.get("theory", "sce"))
    label = {name: _theories.get(name).label for name in shown}
    lines = [
        f"# sce {out['version']}: continuous SCE (eq:cont integ eq), bar units; <ξ_n ξ_-n> = 1/(2Γ)",
        f"# g = {out['g']:g}   n_max = {nm}   γ = g·n_max = {_fmt(out['g_nmax'])}   (γ_c = 3√(2π)/8 = {GAMMA_C:.6f})"
        f"   regime: {out['regime']}",
    ]
    lines += [f"# {label[name]} fit Γ_n ≈ C n³ + A n⁴ over {out['fit_points']} (relative least squares): "
              f"{_fit_text(_fits(out, name)[0])}" for name in shown]
    if "sce" in shown:  # eq:A heuristic is the SCE's
        hA = out["heuristic"]["A"]
        hc = (crossover_note(1.0, hA, nm if nm != "inf" else math.inf)[1] if hA is not None and hA < 0
              else f"n_c = {_fmt(out['heuristic']['n_c'])}")
        lines.append(f"# heuristic eq:A heuristic: A ≈ g − 3C/(4 n_max) = {_fmt(hA)}, {hc}")
    lines += [f"# solve: residual {out['continuous']['residual']:.1e}, {out['continuous']['iterations']} Newton iterations",
              f"# {out['discrete_note']}"]
    disc = out.get("discrete") is not None
    if disc:
        for i, name in enumerate(shown):
            lines.append(f"# {label[name]} fit to the discrete shell values: {_fit_text(_fits(out, name)[1])}" + (
                "" if i else ";  Gamma_shell = harmonic mean over round(|n|) = n (what a simulation's shell average "
                "measures), Gamma_axis = Γ at mode (n, 0), shell/cont = Gamma_shell over the harmonic mean of the "
                "continuous Γ(|n|) over the same modes"))
    lines += [f"# {_theories.get(name).summary}" for name in shown if name != "sce" and _theories.get(name).summary]
    if "measured_accuracy" in out:
        lines += ["# " + line for line in accuracy_lines(out["measured_accuracy"])]
    if sheet is not None:
        lines[1:1] = ["# " + line for line in sheet.summary()]
    g = "16.10g"
    col = lambda name, what: (lambda i, m: m[_key(name, what)])
    if shown == ("sce",):
        cols = [("Gamma_cont", g, col("sce", "continuous")),
                ("1/(2Gamma)", "14.6e", lambda i, m: m["structure_factor"]),
                ("dlnG/dlnn", "10.4f", lambda i, m: m["local_exponent"])]
        disc_cols = [("Gamma_shell", g, col("sce", "discrete_shell")),
                     ("Gamma_axis", g, col("sce", "discrete_axis")),
                     ("shell/cont", "10.5f", lambda i, m: m["shell_discrete_over_continuous"])]
    elif len(shown) == 1:
        (name,) = shown
        cols = [(f"{label[name]}_cont", g, col(name, "continuous")),
                ("1/(2Gamma)", "14.6e", lambda i, m: 0.5 / m[_key(name, "continuous")])]
        disc_cols = [(f"{label[name]}_shell", g, col(name, "discrete_shell")),
                     (f"{label[name]}_axis", g, col(name, "discrete_axis"))]
    else:
        cols = [(f"{label[name]}_cont", g, col(name, "continuous")) for name in shown]
        disc_cols = [(f"{label[name]}_shell", g, col(name, "discrete_shell")) for name in shown] + [
            (f"{label[name]}/SCE", "9.5f",
             lambda i, m, k=_key(name, "discrete_shell"): m[k] / m["gamma_discrete_shell"])
            for name in shown if name != "sce"]
    extra = []
    if sheet is not None:
        n = np.array([m["n"] for m in out["modes"]])
        for j, name in enumerate(shown):
            si = sheet.columns(n, _column(out["modes"], name, "continuous"),
                               label=None if len(shown) == 1 else label[name])
            wide = "16.6e" if len(shown) == 1 else "20.6e"
            extra += [(k, "16.6e" if k.startswith("q ") else wide, lambda i, m, v=v: v[i])
                      for k, v in si.items() if j == 0 or not k.startswith("q ")]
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
            print(f"wrote {args.plot}", file=sys.stderr)
    except (ValueError, OSError) as e:
        parser.exit(2, f"{PROG}: error: {e}\n")
    except ConvergenceError as e:
        parser.exit(1, f"{PROG}: solver did not converge: {e}\n")
    _emit(result.json() if args.json else result.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
