"""The SCE against the screened theory (SCSA) at g = 0.01, per shell, beside exact sampling.

Both theories are solved on the same (2 n_max + 1)² box lattice: the SCE (eq:disc integ eq) and
the SCSA, whose bare vertex 1/|m|⁴ becomes 1/(|m|⁴ + P(m)) (beyond the paper). A shell n is the
modes with round|n| = n and its Γ the harmonic mean over them (what a simulation's shell average
measures). The exact Γ_stat (eq:Gamma static) comes from the package's shipped data
(sce.accuracy: exact, Metropolis-corrected Hybrid Monte Carlo of the same lattice model), as
ratio × theory; X = theory/exact − 1.
"""
import sce
from sce.accuracy import measured_accuracy
from sce.screened import solve_screened_lattice

g, nmax = 0.01, 16
gamma_sce = sce.solve_lattice(g, nmax, "box").shell
gamma_scsa = solve_screened_lattice(g, nmax).shell
measured = measured_accuracy(g, nmax)["theories"]
print(f"g = {g}, n_max = {nmax} (regime {sce.regime(g, nmax)}); exact data: "
      f"{measured['SCE']['shells'][0]['how'] if measured['SCE']['measured'] else 'not measured'}")
print(f"{'shell':>5} {'Γ_SCE':>10} {'Γ_SCSA':>10} {'SCE/SCSA':>9} {'Γ_exact':>17} {'X_SCE %':>8} {'X_SCSA %':>9}")
rows = zip(range(1, nmax + 1), gamma_sce, gamma_scsa, measured["SCE"]["shells"], measured["SCSA"]["shells"])
for n, a, b, m_sce, m_scsa in rows:
    exact = "not measured"
    if m_sce["ratio"] is not None:
        exact = f"{m_sce['ratio'] * a:.4g} ± {m_sce['ratio_err'] * a:.2g}"
    x = [f"{100 * m['overestimate']:.1f}" if m["overestimate"] is not None else "-" for m in (m_sce, m_scsa)]
    print(f"{n:5d} {a:10.4g} {b:10.4g} {a / b:9.3f} {exact:>17} {x[0]:>8} {x[1]:>9}")
# one set of exact runs behind both ratios: ratio × theory must give the same Γ_exact from either
spread = max(abs(m1["ratio"] * a / (m2["ratio"] * b) - 1) for a, b, m1, m2 in
             zip(gamma_sce, gamma_scsa, measured["SCE"]["shells"], measured["SCSA"]["shells"]))
print(f"Γ_exact from the SCE's and from the SCSA's ratio agree within 1e-9 (relative): {spread < 1e-9}")
for theory in ("SCE", "SCSA"):
    x = [100 * m["overestimate"] for m in measured[theory]["shells"]]
    print(f"{theory} overestimates Γ_exact by {min(x):.1f} to {max(x):.1f} % over shells 1..{nmax}")
