"""Graphene at room temperature: at what wavelength does Γ cross over from nonlinear to linear,
and how wrong is each theory there?

Γ_n ≈ C n³ + A n⁴ (eq:Gamma n final): the n³ (nonlinear) part wins at small n, the n⁴ (linear)
part above the crossover n_c = |C/A| (eq:crossover def). A mode n has wavelength L/n, so the
crossover wavelength is L/n_c. The accuracy is the package's measured one (sce.accuracy): the
ratio of exact equilibrium sampling to each theory, shipped with the package; "not measured" where
the data do not reach.
"""
from sce.accuracy import measured_accuracy
from sce.physical import make_sheet
from sce.solve import run

sheet = make_sheet("graphene")
print(f"graphene preset: L = {sheet.L:.3g} m, h = {sheet.h:.3g} m, E = {sheet.E:.3g} Pa, "
      f"kappa = {sheet.kappa:.3g} N m, T = {sheet.T:g} K, a = {sheet.a:.3g} m")
print(f"g = {sheet.g:.4f}, n_max = L/(2a) = {sheet.nmax}, g n_max = {sheet.g * sheet.nmax:.2f}, "
      f"regime: {sheet.regime}")

# n_max = 833 is above the default lattice size: the continuous SCE (eq:cont integ eq) is solved
result = run(material="graphene", discrete=False, n=[1.0])
fit, heuristic = result.data["fit"], result.data["heuristic"]
n_c = float(fit["n_c"])
print(f"SCE fit over n = 1..{sheet.nmax}: C = {fit['C']:.4f}, A = {fit['A']:.5f}, n_c = |C/A| = {n_c:.1f} "
      f"(eq:A heuristic gives n_c = {heuristic['n_c']:.1f})")
print(f"crossover wavelength L/n_c = {sheet.L / n_c:.3g} m = {sheet.L / n_c * 1e9:.2f} nm "
      f"({sheet.L / n_c / sheet.a:.0f} lattice spacings a)")
for n in (1.0, n_c, float(sheet.nmax)):
    print(f"  n = {n:6.1f}: wavelength {sheet.L / n * 1e9:7.2f} nm, d ln Γ/d ln n = "
          f"{float(result.continuous.local_exponent(n)):.3f} (3: nonlinear, 4: linear)")

print("measured accuracy at graphene's g and n_max:")
for theory, acc in result.data["measured_accuracy"]["theories"].items():
    print(f"  {theory}: {'measured' if acc['measured'] else 'not measured: ' + acc['reason']}")

# the nearest the shipped data come: their largest n_max, at the same g and at the same g n_max
# (the continuum SCE depends on n/n_max and g n_max only); the shell nearest the crossover
top = 128
for label, g in (("same g", sheet.g), ("same g n_max", sheet.g * sheet.nmax / top)):
    shell = round(n_c if label == "same g" else n_c * top / sheet.nmax)
    print(f"nearest measured, n_max = {top}, {label} (g = {g:.4f}), shell {shell}:")
    for theory, acc in measured_accuracy(g, top, shells=[shell])["theories"].items():
        print("  " + (acc["shells"][0]["text"] if acc["measured"] else f"{theory}: not measured: {acc['reason']}"))
