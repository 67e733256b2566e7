"""The paper's equation numbers: every labelled equation, LaTeX label -> printed number.

The package cites the paper (Steinbock & Katzav, "Thermally driven elastic membranes are
quasi-linear across all scales") by LaTeX label, e.g. ``eq:disc integ eq``; readers of the printed
paper know the numbers. The table was computed from the paper's LaTeX source (iopart class, no
appendix, no ``\\numberwithin``: equations are numbered 1, 2, ... through the document, one number per
``equation``/``multline`` and per ``align`` row) by ``python docs/number_equations.py PAPER.tex``
and is committed, so nothing here needs the source. ``docs/equations.md`` is the same table for
people, with a line on what each equation says.

>>> from sce.equations import number, cite
>>> number("eq:disc integ eq")
'64'
>>> cite("eq:cont integ eq")
'eq. (68) [eq:cont integ eq]'
"""
from __future__ import annotations

__all__ = ["EQUATIONS", "MEANINGS", "number", "cite", "with_numbers"]

#: label -> printed number, in the order of the paper
EQUATIONS: dict[str, str] = {
    'eq:exponent definitions': '1',
    'eq:newton equ': '3',
    'eq:fvk xi': '4',
    'eq:fvk airy': '5',
    'eq:bending rigidity': '6',
    'eq:langevin equ dimen': '13',
    'eq:V': '14',
    'eq: zeroth mode equ': '16',
    'eq:FP equ dimen': '17',
    'eq:moment equ dimen': '18',
    'eq:g definition': '20',
    'eq:moment eq nondim': '23',
    'eq:g definition 2': '24',
    'eq:moment eq nondim linear': '25',
    'eq:linear stat 2pt zeroth order': '27',
    'eq:linear 2pt func derivation': '28',
    'eq:linear stat 4pt zeroth order': '29',
    'eq:V sum': '30',
    'eq:sum integ approx': '32',
    'eq:explicit integral': '33',
    'eq:angular integral': '34',
    'eq:evaluated integral': '35',
    'eq:pade linear': '37',
    'eq:lin stat 2 pt dimensional': '38',
    'eq:zeta definition': '39',
    'eq:lin stat 2 pt w cutoff': '40',
    'eq:linear dyn 2pt zeroth order': '42',
    'eq:linear dyn 2pt func derivation': '43',
    'eq:lin dyn 4 pt ODE zeroth order': '44',
    'eq:1st order linear dyn 2pt ODE': '48',
    'eq:linear dyn 2pt secular': '49',
    'eq:lin dyn 2 pt dimensional': '51',
    'eq:exponent relationship': '53',
    'eq:t scaling': '54',
    'eq:xi scaling': '55',
    'eq:moment eq nondim nonlinear': '56',
    'eq:SCE': '58',
    'eq:nonlin static 2 pt zeroth order': '59',
    'eq:isserlis 2': '60',
    'eq:disc integ eq': '64',
    'eq:cont integ eq': '68',
    'eq:large q ansatz': '69',
    'eq:integ eq large q': '70',
    'eq:large q asymptotic': '72',
    'eq:A>': '74',
    'eq:small q ansatz': '83',
    'eq:small q integ equ': '84',
    'eq:Gamma q final': '92',
    'eq:Gamma n final': '93',
    'eq:crossover def': '94',
    'eq:A heuristic': '99',
    'eq:nonlin dyn two pt function': '108',
    'eq:langevin equ nondim': '112',
    'eq: tau min': '115',
    'eq:static fit': '117',
    'eq:Gamma fit': '118',
    'eq:Gamma static': '119',
}

#: label -> what the equation says, in one line (the table of docs/equations.md)
MEANINGS: dict[str, str] = {
    'eq:exponent definitions': 'Family–Vicsek scaling of the height variance: L^{2ζ} f(t/L^z) defines ζ and z',
    'eq:newton equ': "Newton's law for the sheet: inertia = −P_elastic − P_damping + P_driving",
    'eq:fvk xi': 'Föppl–von Kármán elastic pressure κ∇⁴ξ − h L(ξ, χ)',
    'eq:fvk airy': 'Föppl–von Kármán compatibility equation for the Airy stress potential χ',
    'eq:bending rigidity': 'bending rigidity κ = E h³ / (12(1 − ν²))',
    'eq:langevin equ dimen': 'the overdamped Langevin equation of the Fourier modes, SI units',
    'eq:V': 'the quartic kernel V_{n,ℓ1,ℓ2,ℓ3} of the FvK nonlinearity',
    'eq: zeroth mode equ': 'the zero mode is a free random walk, decoupled from the others',
    'eq:FP equ dimen': 'the Fokker–Planck equation of the mode distribution',
    'eq:moment equ dimen': 'the moment (expectation-value) equation for any observable F',
    'eq:g definition': 'the single coupling g = (2π)²κ / √(2 k_B T E h L²)',
    'eq:moment eq nondim': 'the moment equation in hat units (t̂, ξ̂): only g remains',
    'eq:g definition 2': 'g in terms of E, h, ν: (2π)²/(12(1−ν²)) √(E h⁵/(2 k_B T L²))',
    'eq:moment eq nondim linear': 'the linear-regime perturbation hierarchy, order by order in 1/g²',
    'eq:linear stat 2pt zeroth order': 'zeroth-order static structure factor 1/(2|n|⁴)',
    'eq:linear 2pt func derivation': 'first-order equation for the static two-point function (linear regime)',
    'eq:linear stat 4pt zeroth order': 'zeroth-order four-point function (Isserlis / Wick)',
    'eq:V sum': 'the kernel contracted with the Wick pairs: the lattice sum Σ |n×ℓ|⁴/(|ℓ|⁴|n−ℓ|⁴)',
    'eq:sum integ approx': 'the lattice sum approximated by an integral over the plane',
    'eq:explicit integral': 'that integral in polar coordinates',
    'eq:angular integral': 'the angular integral: n⁻⁴ for ℓ <= n, ℓ⁻⁴ above',
    'eq:evaluated integral': 'the first-order sum = (3π/4) n²',
    'eq:pade linear': 'first-order (Padé-resummed) linear static structure factor 1/(2n⁴(1 + 3π/(8g²n²)))',
    'eq:lin stat 2 pt dimensional': 'the same in SI units',
    'eq:zeta definition': 'the roughness exponent ζ from ⟨ξ_n ξ_−n⟩ ~ n^{−(d+2ζ)}',
    'eq:lin stat 2 pt w cutoff': 'the linear static structure factor with the cut-off factor 1 − (n/n_max)²/2',
    'eq:linear dyn 2pt zeroth order': 'zeroth-order time correlation: e^{−|n|⁴ t̂}',
    'eq:linear dyn 2pt func derivation': 'first-order equation for the time correlation (linear regime)',
    'eq:lin dyn 4 pt ODE zeroth order': 'zeroth-order equation of the time-dependent four-point function',
    'eq:1st order linear dyn 2pt ODE': 'first-order ODE of the time correlation, with its resonant source',
    'eq:linear dyn 2pt secular': 'its solution with the secular term ∝ t̂',
    'eq:lin dyn 2 pt dimensional': 'the resummed linear time correlation in SI units: rate |n|⁴(1 + 3π/(8g²n²))',
    'eq:exponent relationship': 'the linear exponent relation z = 2ζ + d',
    'eq:t scaling': 'the bar time unit t̄ = t̂/g',
    'eq:xi scaling': 'the bar height unit ξ̄ = ξ̂/√g',
    'eq:moment eq nondim nonlinear': 'the moment equation in bar units (nonlinear regime)',
    'eq:SCE': 'the self-consistent expansion hierarchy around a linear theory with coupling Γ_n',
    'eq:nonlin static 2 pt zeroth order': 'zeroth-order SCE structure factor ⟨ξ̄_n ξ̄_−n⟩ = 1/(2Γ_n)',
    'eq:isserlis 2': 'zeroth-order SCE four-point function (Isserlis / Wick)',
    'eq:disc integ eq': 'the SCE equation on the lattice: Γ_n = g|n|⁴ + ½ Σ_ℓ |n×ℓ|⁴/(Γ_ℓ |n−ℓ|⁴)',
    'eq:cont integ eq': 'the SCE integral equation of the continuum limit, with cut-off q_max',
    'eq:large q ansatz': 'the large-q ansatz Γ ~ A_∞ q^{ν_∞}',
    'eq:integ eq large q': 'the integral equation rewritten for large q',
    'eq:large q asymptotic': 'the large-q balance of powers of q',
    'eq:A>': 'the quartic amplitude A_∞ = (Lg/2)[1 + √(1 − 3π/(4(Lg q_max)²))]',
    'eq:small q ansatz': 'the small-q ansatz Γ ~ A_0 q^{ν_0}',
    'eq:small q integ equ': 'the integral equation rewritten for small q (gives ν_0 = 3, A_0 = √(π/2))',
    'eq:Gamma q final': 'Γ(q) ≈ C q³ + A q⁴ (continuum)',
    'eq:Gamma n final': 'Γ_n ≈ C n³ + A(g, n_max) n⁴ (lattice)',
    'eq:crossover def': 'the crossover n_c ~ |C/A|',
    'eq:A heuristic': 'the heuristic A(g, n_max) ≈ g − 3C/(4 n_max)',
    'eq:nonlin dyn two pt function': 'the SCE time correlation ⟨ξ̄_n(0) ξ̄_−n(t̄)⟩ = e^{−Γ_n t̄}/(2Γ_n): quasi-linearity',
    'eq:langevin equ nondim': 'the Langevin equation in bar units: what the simulations integrate',
    'eq: tau min': 'the fastest time scale τ_min ~ 4/(n_max³(1 + 4g n_max))',
    'eq:static fit': 'the fit ⟨ξ̄ξ̄⟩ = 1/(2(Cn³ + An⁴)) of the simulated statics',
    'eq:Gamma fit': 'the fit Γ_dyn = Cn³ + An⁴ of the simulated decay rates',
    'eq:Gamma static': 'Γ_stat defined by ⟨ξ̄_n ξ̄_−n⟩ = 1/(2Γ_stat)',
}


def number(label: str) -> str:
    """The printed number of the paper's equation ``label`` (e.g. ``"eq:disc integ eq"`` -> ``"64"``).

    Raises ``KeyError`` (a ``LookupError``) with a one-line message for a label the paper does not have.
    """
    try:
        return EQUATIONS[label]
    except (KeyError, TypeError):
        raise KeyError(f"no equation labelled {label!r} in the paper (labels look like 'eq:disc integ eq'; "
                       f"see sce.equations.EQUATIONS)") from None


def cite(label: str) -> str:
    """A citation that gives both the printed number and the label: ``'eq. (64) [eq:disc integ eq]'``."""
    return f"eq. ({number(label)}) [{label}]"


_LABELS = None


def with_numbers(text: str) -> str:
    """text with every cited label followed by its printed number: "eq:disc integ eq" ->
    "eq:disc integ eq (eq. 64)" (the longest label first, so that a label that begins with another
    one is read whole); labels already numbered are left alone. Used by the command lines' --help."""
    import re  # noqa: PLC0415 -- only --help needs it

    global _LABELS
    if _LABELS is None:
        alternatives = "|".join(re.escape(k) for k in sorted(EQUATIONS, key=len, reverse=True))
        _LABELS = re.compile(rf"({alternatives})(?![\w ]*\(eq\. )(?!\w)")
    return _LABELS.sub(lambda m: f"{m.group(1)} (eq. {EQUATIONS[m.group(1)]})", text)
