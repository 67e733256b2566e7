"""Physical units: g and n_max from a material, dimensional structure factors and decay rates.

Everything here is SI. The paper's dimensional model is eq:langevin equ dimen,

    α ∂ξ̃_n/∂t = −(2π)⁴κ/L⁴ |n|⁴ ξ̃_n − (2π)⁴Eh/(2L⁴) Σ V ξ̃ξ̃ξ̃ + η̃_n,

so the friction α is a pressure per velocity: [α] = Pa·s/m = N·s/m³.  The bending rigidity κ
(eq:bending rigidity) is in N·m (= J), E in Pa, h, L and a in m, T in K.

Conversions (all from the paper):

* g = (2π)² κ / √(2 k_B T E h L²)                                  (eq:g definition)
  = (2π)²/(12(1−ν²)) √(E h⁵/(2 k_B T L²))  when κ = E h³/(12(1−ν²))  (eq:g definition 2)
* ξ̄_n = ξ̃_n / ℓ_ξ with ℓ_ξ = [2 k_B T L² / ((2π)⁴ E h)]^{1/4}  [m]   (eq:xi scaling)
  so ⟨ξ̃_n ξ̃_−n⟩ = ℓ_ξ² ⟨ξ̄_n ξ̄_−n⟩ = ℓ_ξ² / (2Γ_n)  [m²]       (eq:nonlin static 2 pt zeroth order)
* t̄ = t / τ̄ with τ̄ = α L³ / ((2π)² √(2 k_B T E h))  [s]              (eq:t scaling)
  so a decay rate Γ_n in bar units is Γ_n / τ̄ in 1/s                 (eq:nonlin dyn two pt function)
* the linear-regime closed forms eq:lin stat 2 pt dimensional and eq:lin dyn 2 pt dimensional
  are the same conversions applied to Γ_n = g n⁴ (1 + 3π/(8 g² n²)) (eq:pade linear).

n_max rule: n_max = L/(2a) (paper, end of sec:linear static structure factor), rounded DOWN to
an integer (the lattice |n_x|, |n_y| <= n_max must fit in the sheet: a mode with wavelength
shorter than 2a does not exist), after snapping ratios within 1e-9 relative of an integer to that
integer so that e.g. L = 10 µm, a = 5 nm gives exactly 1000 despite floating point.  n_max < 1
is refused.

Presets carry the paper's sentence they come from.  Where the paper gives no lattice spacing
(aluminium, lipid bilayer) the preset uses a = h: the Föppl–von Kármán plate equations are a
thin-plate reduction that holds only on scales longer than the thickness, which is exactly the
paper's "minimum length scale a beneath which the Föppl-von Kármán equations no longer apply".
This choice is the package's, not the paper's, and is recorded as such in every output.
Explicit parameters (no --material) must include --a or --nmax: no cutoff is guessed for them.

Regime thresholds (abstract, sec:nonlinear static structure factor): ``linear`` g >= 1,
``nonlinear`` g <= 2/n_max, ``intermediate`` between; when both hold (only possible for
n_max <= 2) linear wins — the rule of :func:`sce.analysis.regime`, used here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .analysis import regime
from .checks import check_nmax

#: Boltzmann constant, J/K (exact since the 2019 SI redefinition).
K_B = 1.380649e-23

#: Options that make a solve "physical"; g conflicts with all of them (they determine it).
PHYSICAL_OPTIONS = ("material", "E", "h", "nu", "kappa", "T", "L", "a", "alpha")

#: name -> (unit, description); the order is the order of outputs.
QUANTITIES = {
    "E": ("Pa", "Young's modulus"),
    "h": ("m", "thickness"),
    "nu": ("1", "Poisson ratio"),
    "kappa": ("N m", "bending rigidity"),
    "T": ("K", "temperature"),
    "L": ("m", "side length"),
    "a": ("m", "lattice spacing / cutoff length"),
    "alpha": ("Pa s/m", "friction coefficient (= N s/m^3)"),
}

_TWO_PI_SQ = (2.0 * math.pi) ** 2


# ----------------------------------------------------------------------------------------------
# Presets
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """A preset: SI values, the paper's sentence they come from, and the package's own choices."""

    name: str
    values: Mapping[str, float]
    quote: str
    choices: Mapping[str, str] = field(default_factory=dict)  # quantity -> why (not from paper)
    paper_g: str = ""  # the paper's stated estimate, as text
    where: str = ""  # where in the paper the quote is (section label); citations omitted in quote


MATERIALS: dict[str, Material] = {
    "aluminium": Material(
        name="aluminium",
        values={"L": 0.20, "h": 0.02e-3, "E": 70e9, "nu": 0.35, "T": 300.0, "a": 0.02e-3},
        quote=(
            "For instance, a sheet of aluminium with length L~20 cm to a side, would have a "
            "typical thickness around h~0.02 mm, a Young's modulus around E~70 GPa, a Poisson "
            "ratio of nu~0.35 and thus a bending rigidity kappa~5x10^-5 N m. Accordingly, at "
            "temperatures of say T~300 K, we would have g~10^5 which is indeed much much larger "
            "than unity."
        ),
        choices={"a": "a = h (not in the paper): plate theory holds only on scales longer than "
                      "the thickness"},
        paper_g="g ~ 1e5, kappa ~ 5e-5 N m",
        where="sec:linear theory, after eq:g definition 2",
    ),
    "graphene": Material(
        name="graphene",
        values={"h": 1e-10, "L": 250e-9, "E": 2e12, "kappa": 2e-19, "T": 300.0, "a": 0.15e-9},
        quote=(
            "Indeed, single layer graphene will have the thickness of a single atom, i.e. "
            "h~1 A, and thus a sheet of size L~250 nm with Young's modulus E~2 TPa and bending "
            "rigidity kappa~2x10^-19 N m at temperatures of say T~300 K will have g~0.02 which "
            "is indeed much smaller than unity. | For graphene, for instance, with a measured "
            "and theoretical bond-length of a~0.15 nm, the left-hand side of this expression is "
            "actually roughly 8 and thus even graphene does not fall into this most extreme "
            "regime."
        ),
        paper_g="g ~ 0.02; (2pi)^2 kappa / sqrt(2 kB T E h (4a)^2) roughly 8",
        where="sec:nonlinear theory, first paragraph | after eq:A heuristic",
    ),
    "lipid-bilayer": Material(
        name="lipid-bilayer",
        values={"h": 5e-9, "E": 20e6, "nu": 0.5, "L": 10e-6, "T": 300.0, "a": 5e-9},
        quote=(
            "Similarly, polymerised lipid bilayers surrounding cells or organelles "
            "(L~1 um-100 um) with thickness h~5 nm and Young's modulus E~20 MPa will have "
            "values of g ranging from ~0.003 to ~0.3."
        ),
        choices={
            "nu": "nu = 0.5 (not in the paper): a bilayer is volume-incompressible",
            "L": "L = 10 um (not in the paper): the geometric middle of the paper's 1-100 um; "
                 "set --L for others",
            "T": "T = 300 K (the paper's 'say T~300 K' of the graphene sentence)",
            "a": "a = h (not in the paper): plate theory holds only on scales longer than "
                 "the thickness",
        },
        paper_g="g from ~0.003 to ~0.3 over L = 1-100 um",
        where="sec:nonlinear theory, first paragraph",
    ),
}
_ALIASES = {"aluminum": "aluminium", "al": "aluminium", "lipid": "lipid-bilayer",
            "lipid_bilayer": "lipid-bilayer"}


def get_material(name: str) -> Material:
    """The preset called ``name`` (case-insensitive; 'aluminum' is accepted); ValueError if unknown."""
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    if key not in MATERIALS:
        raise ValueError(f"unknown material {name!r} (known: {', '.join(MATERIALS)}; "
                         f"--material list shows them)")
    return MATERIALS[key]


def list_materials() -> str:
    """Text for ``--material list``: one block per preset with its SI values, g, n_max, regime."""
    lines = []
    for m in MATERIALS.values():
        s = make_sheet(material=m.name)
        vals = ", ".join(f"{k}={v:g}" + ("" if QUANTITIES[k][0] == "1" else f" {QUANTITIES[k][0]}")
                         for k, v in m.values.items())
        lines.append(f"{m.name}: {vals}")
        lines.append(f"    -> g={s.g:.6g}, nmax={s.nmax}, regime={s.regime}   (paper: {m.paper_g})")
        for k, why in m.choices.items():
            lines.append(f"    choice: {why}")
        lines.append(f"    paper ({m.where}): \"{m.quote}\"")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Scalar / vectorised conversions
# ----------------------------------------------------------------------------------------------
def bending_rigidity(E, h, nu):
    """κ = E h³ / (12 (1 − ν²)) in N·m (eq:bending rigidity). Vectorised."""
    E, h, nu = (np.asarray(x, dtype=np.float64) for x in (E, h, nu))
    return E * h**3 / (12.0 * (1.0 - nu**2))


def g_from_kappa(kappa, E, h, T, L):
    """g = (2π)² κ / √(2 k_B T E h L²) (eq:g definition); dimensionless. Vectorised."""
    kappa, E, h, T, L = (np.asarray(x, dtype=np.float64) for x in (kappa, E, h, T, L))
    return _TWO_PI_SQ * kappa / np.sqrt(2.0 * K_B * T * E * h * L**2)


def g_from_plate(E, h, nu, T, L):
    """g = (2π)²/(12(1−ν²)) √(E h⁵/(2 k_B T L²)) (eq:g definition 2); dimensionless. Vectorised."""
    E, h, nu, T, L = (np.asarray(x, dtype=np.float64) for x in (E, h, nu, T, L))
    return _TWO_PI_SQ / (12.0 * (1.0 - nu**2)) * np.sqrt(E * h**5 / (2.0 * K_B * T * L**2))


def nmax_from_lattice(L: float, a: float) -> int:
    """n_max = L/(2a), rounded down (see module docstring), refusing n_max < 1."""
    ratio = float(L) / (2.0 * float(a))
    if not math.isfinite(ratio):
        raise ValueError(f"L/(2a) = {ratio} is not finite")
    near = round(ratio)
    n = int(near) if abs(ratio - near) <= 1e-9 * max(ratio, 1.0) else math.floor(ratio)
    if n < 1:
        raise ValueError(f"nmax = floor(L/(2a)) = floor({ratio:.6g}) < 1: the sheet (L={L:g} m) "
                         f"is shorter than two lattice spacings (a={a:g} m)")
    return n


# ----------------------------------------------------------------------------------------------
# The sheet
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sheet:
    """A physical sheet: SI inputs, the derived g and n_max, and the dimensional conversions.

    Attributes (SI): E [Pa], h [m], nu [1] or None, kappa [N m], T [K], L [m], a [m] or None,
    alpha [Pa s/m] or None; nmax (int, or math.inf), g. ``sources`` maps each quantity to where
    it came from ('paper: <material>', 'choice: <why>', '--X', 'eq:bending rigidity', ...).
    """

    E: float
    h: float
    nu: float | None
    kappa: float
    T: float
    L: float
    a: float | None
    alpha: float | None
    nmax: int | float
    g: float
    material: str | None = None
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    # --- regime and scales ------------------------------------------------------------------
    @property
    def regime(self) -> str:
        """'linear', 'intermediate' or 'nonlinear' by the paper's thresholds (see :func:`regime`)."""
        return regime(self.g, self.nmax)

    @property
    def xi_length(self) -> float:
        """ℓ_ξ = [2 k_B T L²/((2π)⁴ E h)]^{1/4} in m: ξ̃ = ℓ_ξ ξ̄ (eq:xi scaling)."""
        return (2.0 * K_B * self.T * self.L**2 / (_TWO_PI_SQ**2 * self.E * self.h)) ** 0.25

    @property
    def time_bar(self) -> float | None:
        """τ̄ = α L³ / ((2π)² √(2 k_B T E h)) in s: t = τ̄ t̄ (eq:t scaling); None without α."""
        if self.alpha is None:
            return None
        return self.alpha * self.L**3 / (_TWO_PI_SQ * math.sqrt(2.0 * K_B * self.T * self.E * self.h))

    @property
    def time_hat(self) -> float | None:
        """τ̂ = α L⁴ / ((2π)⁴ κ) in s: t = τ̂ t̂ (the linear-regime time of sec:linear theory)."""
        if self.alpha is None:
            return None
        return self.alpha * self.L**4 / (_TWO_PI_SQ**2 * self.kappa)

    @property
    def extreme_criterion(self) -> float:
        """(2π)² κ / √(2 k_B T E h (4a)²) = g L/(4a): the paper's test for g <~ 2/n_max with the
        unrounded n_max = L/(2a) (it is "roughly 8" for graphene in the paper). Uses a = L/(2 n_max)
        when n_max was given directly."""
        a = self.a if self.a is not None else self.L / (2.0 * self.nmax)
        return _TWO_PI_SQ * self.kappa / math.sqrt(2.0 * K_B * self.T * self.E * self.h * (4.0 * a) ** 2)

    # --- dimensional results ----------------------------------------------------------------
    def wavenumber(self, n):
        """q_n = 2π|n|/L in 1/m (the Fourier convention of sec:model derivation)."""
        return 2.0 * math.pi * np.asarray(n, dtype=np.float64) / self.L

    def wavelength(self, n):
        """λ_n = L/|n| in m, the wavelength of mode n: 2π/q_n (`wavenumber`)."""
        return self.L / np.asarray(n, dtype=np.float64)

    def xi2(self, gamma):
        """⟨ξ̃_n ξ̃_−n⟩ in m² from the bar-unit Γ_n: ℓ_ξ²/(2Γ_n) (eq:xi scaling,
        eq:nonlin static 2 pt zeroth order). Vectorised over Γ."""
        return self.xi_length**2 / (2.0 * np.asarray(gamma, dtype=np.float64))

    def decay_rate(self, gamma):
        """Decay rate of ⟨ξ̃_n(0) ξ̃_−n(t)⟩ in 1/s from the bar-unit Γ_n: Γ_n/τ̄
        (eq:t scaling, eq:nonlin dyn two pt function). ValueError without α."""
        if self.alpha is None:
            raise ValueError("decay rates need the friction --alpha (Pa s/m)")
        return np.asarray(gamma, dtype=np.float64) / self.time_bar

    def gamma_linear(self, n):
        """Bar-unit Γ of the linear regime: g n⁴ (1 + 3π/(8g²n²)) (eq:pade linear, rescaled by g)."""
        n = np.asarray(n, dtype=np.float64)
        return self.g * n**4 + 3.0 * math.pi / (8.0 * self.g) * n**2

    def gamma_heuristic(self, n, C: float = math.sqrt(math.pi / 2.0), A: float | None = None):
        """Bar-unit Γ ≈ C n³ + A n⁴ (eq:Gamma n final) with A = g − 3C/(4 n_max) (eq:A heuristic)
        unless A is given."""
        n = np.asarray(n, dtype=np.float64)
        if A is None:
            A = self.g - 3.0 * C / (4.0 * self.nmax)
        return C * n**3 + A * n**4

    def xi2_linear(self, n):
        """eq:lin stat 2 pt dimensional, in m²:
        k_B T L² / ((2π)⁴ κ n⁴ (1 + 3π/(8(2π)⁴) · 2 k_B T E h L²/κ² · 1/n²))."""
        n = np.asarray(n, dtype=np.float64)
        kT = K_B * self.T
        corr = 3.0 * math.pi / (8.0 * _TWO_PI_SQ**2) * 2.0 * kT * self.E * self.h * self.L**2 / self.kappa**2
        return kT * self.L**2 / (_TWO_PI_SQ**2 * self.kappa * n**4 * (1.0 + corr / n**2))

    def decay_rate_linear(self, n):
        """The exponent of eq:lin dyn 2 pt dimensional, in 1/s:
        (2π)⁴ κ n⁴/(α L⁴) (1 + 3π/(8 g² n²))."""
        if self.alpha is None:
            raise ValueError("decay rates need the friction --alpha (Pa s/m)")
        n = np.asarray(n, dtype=np.float64)
        return _TWO_PI_SQ**2 * self.kappa * n**4 / (self.alpha * self.L**4) * (
            1.0 + 3.0 * math.pi / (8.0 * self.g**2 * n**2))

    def columns(self, n, gamma, label=None) -> dict[str, np.ndarray]:
        """Dimensional table columns for modes |n| with solved bar-unit Γ, headers carrying SI units:
        'q [1/m]', '<xi xi> [m^2]' and, when α is given, 'rate [1/s]'; with a theory's ``label`` the
        last two are '<xi xi>_LABEL [m^2]' and 'rate_LABEL [1/s]'. Vectorised."""
        n = np.asarray(n, dtype=np.float64)
        gamma = np.broadcast_to(np.asarray(gamma, dtype=np.float64), n.shape)
        sub = "" if label is None else f"_{label}"
        cols = {"q [1/m]": self.wavenumber(n), f"<xi xi>{sub} [m^2]": self.xi2(gamma)}
        if self.alpha is not None:
            cols[f"rate{sub} [1/s]"] = self.decay_rate(gamma)
        return cols

    def summary(self) -> list[str]:
        """Human-readable lines (inputs with units, g, n_max, regime, scales) for the CLI header."""
        head = f"material: {self.material}" if self.material else "material: (explicit parameters)"
        out = [head]
        for k, (unit, desc) in QUANTITIES.items():
            v = getattr(self, k)
            if v is not None:
                u = "" if unit == "1" else f" {unit}"
                out.append(f"  {k} = {v:.6g}{u}   [{desc}; {self.sources.get(k, '')}]")
        out.append(f"  g = {self.g:.6g}   [eq:g definition]")
        out.append(f"  nmax = {self.nmax}   [{self.sources.get('nmax', '')}]")
        out.append(f"  regime = {self.regime}   [linear g>=1, nonlinear g<=2/nmax]")
        out.append(f"  xi length scale = {self.xi_length:.6g} m   [eq:xi scaling]")
        if self.alpha is not None:
            out.append(f"  time scale tau_bar = {self.time_bar:.6g} s   [eq:t scaling]")
        return out

    def to_json(self, n=None, gamma=None) -> dict[str, Any]:
        """The ``"physical"`` JSON block: inputs with units and sources, g, n_max, regime, scales,
        and (if n and Γ are given) the dimensional outputs with units. Plain Python types only."""
        inputs = {}
        for k, (unit, desc) in QUANTITIES.items():
            v = getattr(self, k)
            inputs[k] = {"value": None if v is None else float(v), "unit": unit,
                         "description": desc, "source": self.sources.get(k)}
        out: dict[str, Any] = {
            "material": self.material,
            "paper_quote": MATERIALS[self.material].quote if self.material else None,
            "paper_where": MATERIALS[self.material].where if self.material else None,
            "inputs": inputs,
            "k_B": {"value": K_B, "unit": "J/K"},
            "g": float(self.g),
            "nmax": self.nmax if self.nmax != math.inf else "inf",
            "nmax_rule": self.sources.get("nmax"),
            "regime": self.regime,
            "regime_rule": "linear if g >= 1; else nonlinear if g <= 2/nmax; else intermediate",
            "scales": {
                "xi_length": {"value": float(self.xi_length), "unit": "m",
                              "meaning": "<xi~ xi~> = xi_length^2/(2 Gamma) (eq:xi scaling)"},
                "time_bar": {"value": None if self.time_bar is None else float(self.time_bar),
                             "unit": "s", "meaning": "rate = Gamma/time_bar (eq:t scaling)"},
                "time_hat": {"value": None if self.time_hat is None else float(self.time_hat),
                             "unit": "s", "meaning": "alpha L^4/((2 pi)^4 kappa)"},
            },
        }
        if n is not None and gamma is not None:
            n_arr = np.asarray(n, dtype=np.float64)
            cols = self.columns(n_arr, gamma)
            out["outputs"] = {
                "n": n_arr.tolist(),
                "q": {"unit": "1/m", "values": cols["q [1/m]"].tolist()},
                "xi2": {"unit": "m^2", "meaning": "<xi~_n xi~_-n>",
                        "values": cols["<xi xi> [m^2]"].tolist()},
                "decay_rate": (None if self.alpha is None else
                               {"unit": "1/s", "values": cols["rate [1/s]"].tolist()}),
            }
        return out


# ----------------------------------------------------------------------------------------------
# Construction and validation
# ----------------------------------------------------------------------------------------------
def _check_positive(name: str, value) -> float:
    unit = QUANTITIES[name][0]
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"--{name} must be a number ({unit}), got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"--{name} must be a positive finite number ({unit}), got {value!r}")
    return v


def _check_nu(value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"--nu must be a number, got {value!r}") from None
    if not (-1.0 < v <= 0.5):  # also rejects NaN
        raise ValueError(f"--nu (Poisson ratio) must lie in (-1, 0.5], got {value!r}")
    return v


def _check_nmax(value) -> int | float:
    """n_max given as a number or as text (``"inf"`` included), by ``sce.checks.check_nmax``."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            pass
    return check_nmax(value)


def make_sheet(material: str | None = None, *, E=None, h=None, nu=None, kappa=None, T=None,
               L=None, a=None, alpha=None, nmax=None) -> Sheet:
    """Build a :class:`Sheet` from a preset and/or explicit SI values (explicit ones override).

    Rules: E, h, T, L are required; κ or ν (κ given wins over a preset's ν and vice versa, both
    given explicitly is an error); a or nmax (nmax overrides floor(L/(2a)) of a preset, both given
    explicitly is an error); α optional (without it no decay rates). ValueError, one line, else.
    """
    explicit = {k: v for k, v in dict(E=E, h=h, nu=nu, kappa=kappa, T=T, L=L, a=a,
                                      alpha=alpha).items() if v is not None}
    if "kappa" in explicit and "nu" in explicit:
        raise ValueError("give --kappa or --nu, not both (nu only enters through "
                         "eq:bending rigidity, which --kappa replaces)")
    if "a" in explicit and nmax is not None:
        raise ValueError("give --a or --nmax, not both (nmax = floor(L/(2a)))")

    vals: dict[str, Any] = {}
    sources: dict[str, str] = {}
    mat = None
    if material is not None:
        mat = get_material(material)
        for k, v in mat.values.items():
            vals[k] = v
            sources[k] = f"choice: {mat.choices[k]}" if k in mat.choices else f"paper: {mat.name}"
        # an explicit kappa makes the preset's nu irrelevant and vice versa
        if "kappa" in explicit:
            vals.pop("nu", None)
            sources.pop("nu", None)
        if "nu" in explicit:
            vals.pop("kappa", None)
            sources.pop("kappa", None)
        if nmax is not None:  # --nmax overrides the preset's cutoff length
            vals.pop("a", None)
            sources.pop("a", None)
    for k, v in explicit.items():
        vals[k] = v
        sources[k] = f"--{k}"

    for k in ("E", "h", "T", "L"):
        if k not in vals:
            unit, desc = QUANTITIES[k]
            raise ValueError(f"missing --{k} ({desc}, {unit}): a physical sheet needs E, h, T, L, "
                             f"kappa or nu, and a or nmax")
    for k in ("E", "h", "T", "L", "kappa", "a", "alpha"):
        if k in vals:
            vals[k] = _check_positive(k, vals[k])
    if "nu" in vals:
        vals["nu"] = _check_nu(vals["nu"])
    if "kappa" not in vals:
        if "nu" not in vals:
            raise ValueError("missing --kappa (bending rigidity, N m) or --nu (Poisson ratio, for "
                             "eq:bending rigidity)")
        vals["kappa"] = float(bending_rigidity(vals["E"], vals["h"], vals["nu"]))
        sources["kappa"] = "eq:bending rigidity from E, h, nu"

    if nmax is not None:
        n = _check_nmax(nmax)
        sources["nmax"] = "--nmax (overrides floor(L/(2a)))"
    elif "a" in vals:
        n = nmax_from_lattice(vals["L"], vals["a"])
        sources["nmax"] = "floor(L/(2a))"
    else:
        raise ValueError("missing --a (lattice spacing, m) or --nmax: n_max = floor(L/(2a)) needs one")

    try:
        with np.errstate(all="ignore"):  # an extreme value is reported below, not warned about
            g = float(g_from_kappa(vals["kappa"], vals["E"], vals["h"], vals["T"], vals["L"]))
            sheet = Sheet(E=vals["E"], h=vals["h"], nu=vals.get("nu"), kappa=vals["kappa"], T=vals["T"],
                          L=vals["L"], a=vals.get("a"), alpha=vals.get("alpha"), nmax=n, g=g,
                          material=mat.name if mat else None, sources=sources)
            scales = {"g": g, "the length scale l_xi": sheet.xi_length, "the time scale tau_bar": sheet.time_bar}
    except (OverflowError, ZeroDivisionError):
        scales = {"a scale": math.inf}
    for name, v in scales.items():  # the SI values multiply to these: each must be a normal positive float64
        if v is not None and not (math.isfinite(v) and v >= np.finfo(float).tiny):
            raise ValueError(f"these SI values give {name} = {v:g}, outside float64's normal range: "
                             f"check their magnitudes and units")
    return sheet


# ----------------------------------------------------------------------------------------------
# A sheet from the options of a solve
# ----------------------------------------------------------------------------------------------
def sheet_from_options(g=None, nmax=None, material=None, **values) -> Sheet | None:
    """The :class:`Sheet` that ``material`` and the SI ``values`` (E, h, nu, kappa, T, L, a, alpha;
    None = not given) describe, or None when none of them is given.

    ``g`` given with any physical option is an error (they determine g); ``nmax`` with a material
    overrides floor(L/(2a)); ``nmax`` with ``a`` is an error.  ``material="list"`` is not a sheet
    (the caller prints :func:`list_materials`).  Raises ValueError with a one-line message naming
    what is wrong.
    """
    unknown = set(values) - set(PHYSICAL_OPTIONS)
    if unknown:
        raise ValueError(f"unknown physical parameters: {', '.join(sorted(unknown))}")
    given = [k for k in PHYSICAL_OPTIONS if (material if k == "material" else values.get(k)) is not None]
    if not given:
        return None
    if g is not None:
        raise ValueError(f"--g cannot be combined with physical parameters "
                         f"({', '.join('--' + k for k in given)}): they determine g")
    if material is not None and str(material).strip().lower() == "list":
        raise ValueError("--material list is a listing, not a sheet: print list_materials()")
    return make_sheet(material, nmax=nmax, **{k: values.get(k) for k in PHYSICAL_OPTIONS if k != "material"})


__all__ = [
    "K_B", "MATERIALS", "Material", "Sheet", "QUANTITIES", "PHYSICAL_OPTIONS",
    "bending_rigidity", "g_from_kappa", "g_from_plate", "nmax_from_lattice", "regime",
    "get_material", "list_materials", "make_sheet", "sheet_from_options",
]
