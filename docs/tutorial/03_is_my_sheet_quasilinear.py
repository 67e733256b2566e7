"""Is a sheet quasi-linear? A small simulation (seconds), then what the committed report found.

Quasi-linearity (eq:nonlin dyn two pt function): the time correlation of mode n decays as
e^{−Γ_n t} with the same Γ_n that sets its variance, 1/(2Γ_n) — as if the sheet were linear. The
simulation integrates eq:langevin equ nondim on the (2 n_max + 1)² lattice (validation.simulate)
and measures, per class of modes with the same |n|², Γ_stat = 1/(2⟨|ξ|²⟩) (eq:Gamma static) and
Γ_dyn, the fitted decay rate of C(t) (eq:Gamma fit); quasi-linear means Γ_dyn/Γ_stat = 1.

    python docs/tutorial/03_is_my_sheet_quasilinear.py [--g G --nmax N --time T --realizations R]
"""
import math
import re
from pathlib import Path

from sce.cli_util import ArgumentParser
from validation import simulate

parser = ArgumentParser(prog="03_is_my_sheet_quasilinear.py", description=__doc__.splitlines()[0])
parser.add_argument("--g", type=float, default=0.5, help="the coupling (eq:g definition)")
parser.add_argument("--nmax", type=int, default=4, help="the cut-off: a (2 nmax + 1)^2 lattice")
parser.add_argument("--time", type=float, default=16.0, help="measured time, bar units")
parser.add_argument("--realizations", type=int, default=4)
parser.add_argument("--seed", type=int, default=1)
args = parser.parse_args()
try:
    run = simulate(args.g, args.nmax, time=args.time, realizations=args.realizations, seed=args.seed)
except ValueError as exc:
    parser.error(str(exc))

print(f"simulation: g = {args.g}, n_max = {args.nmax}, {args.realizations} realizations × "
      f"t = {args.time:g}, dt = {run.dt:g} (seed {args.seed})")
print(f"{'|n|²':>5} {'Γ_stat':>15} {'Γ_dyn':>15} {'Γ_dyn/Γ_stat':>14}  verdict")
c = run.n2class
for k, s, se, d, de in zip(c.labels, c.gamma_static, c.gamma_static_err, c.gamma_dynamic, c.gamma_dynamic_err):
    if not math.isfinite(d):
        print(f"{int(k):5d} {s:8.3f} ± {se:<5.2g} {'not resolved (Γ dt too large for the fit window)':>30}")
        continue
    ratio = d / s
    # errors of independent estimates added in quadrature (both come from the same runs, so
    # this is a rough error: the report measures the largest scale properly, below)
    err = ratio * math.hypot(se / s, de / d)
    verdict = "consistent with 1" if abs(ratio - 1) <= 2 * err else f"{abs(ratio - 1) / err:.1f} s.e. from 1"
    print(f"{int(k):5d} {s:8.3f} ± {se:<5.2g} {d:8.3f} ± {de:<5.2g} {ratio:6.3f} ± {err:<5.2g}  {verdict}")

# what the package's committed report (n_max = 20, exact equilibrium starts) found, in its words
report = Path(__file__).resolve().parents[2] / "validation" / "reports" / "report.md"
if not report.is_file():
    print("the committed report is in the source checkout (validation/reports/report.md), not installed")
else:
    text = report.read_text(encoding="utf-8")
    largest = text[text.index("## 4b."):]
    per_g = re.search(r"^Per g: (.*)$", largest, re.M).group(1)
    print("the committed report, § 4b (|n|² = 1, n_max = 20):")
    for verdict in re.split(r"; (?=g = )", per_g.rstrip(".")):
        print("  " + verdict)
    small = re.search(r"At the large-\|n\| classes[^:]*?\) Γ_dyn/Γ_stat is significantly below 1 at (.*?): ", text)
    if small:
        print("the committed report, § 4 (large |n|): Γ_dyn/Γ_stat significantly below 1 at " + small.group(1))
