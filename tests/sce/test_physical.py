"""Tests of sce.physical: the paper's material estimates, a hand computation of eq:g definition,
dimensional conversions against independent routes, the n_max rule, the regime, and bad input."""
import argparse
import json
import math

import mpmath
import numpy as np
import pytest

from sce import physical as ph
from sce.continuous import solve_continuous
from sce.physical import make_sheet


def one_sig_fig(x):
    """x rounded to one significant figure (how the paper's '~' estimates are written)."""
    e = math.floor(math.log10(abs(x)))
    return round(x / 10**e) * 10**e


# ---------------------------------------------------------------------------------------------
# eq:g definition by hand (independent constants, 50-digit arithmetic)
# ---------------------------------------------------------------------------------------------
def test_g_definition_hand_computation_aluminium():
    mpmath.mp.dps = 50
    kB = mpmath.mpf("1.380649e-23")  # J/K, exact (SI 2019)
    E, h, nu, T, L = (mpmath.mpf(s) for s in ("70e9", "2e-5", "0.35", "300", "0.2"))
    # kappa = E h^3 / (12 (1 - nu^2)) = 70e9 * 8e-15 / (12 * 0.8775) = 5.6e-4 / 10.53
    kappa = E * h**3 / (12 * (1 - nu**2))
    assert abs(kappa - mpmath.mpf("5.6e-4") / mpmath.mpf("10.53")) < mpmath.mpf("1e-45")
    # 2 kB T E h L^2 = 2 * 1.380649e-23 * 300 * 1.4e6 * 0.04 = 4.63898064e-16
    arg = 2 * kB * T * E * h * L**2
    assert abs(arg - mpmath.mpf("4.63898064e-16")) < mpmath.mpf("1e-60")
    # g = (2 pi)^2 kappa / sqrt(arg) = 39.4784176... * 5.31814e-5 / 2.15383e-8 = 97478.34
    g_hand = (2 * mpmath.pi) ** 2 * kappa / mpmath.sqrt(arg)
    s = make_sheet("aluminium")
    assert s.kappa == pytest.approx(float(kappa), rel=1e-14)
    assert s.g == pytest.approx(float(g_hand), rel=1e-14)
    assert float(g_hand) == pytest.approx(97478.34, abs=0.01)


def test_g_definition_2_agrees_with_g_definition(rng):
    """eq:g definition with kappa from eq:bending rigidity equals eq:g definition 2 (vectorised)."""
    m = 1000
    E = 10 ** rng.uniform(6, 13, m)
    h = 10 ** rng.uniform(-10, -3, m)
    nu = rng.uniform(-0.99, 0.5, m)
    T = rng.uniform(1, 1000, m)
    L = 10 ** rng.uniform(-7, 0, m)
    g1 = ph.g_from_kappa(ph.bending_rigidity(E, h, nu), E, h, T, L)
    g2 = ph.g_from_plate(E, h, nu, T, L)
    np.testing.assert_allclose(g1, g2, rtol=1e-13)


# ---------------------------------------------------------------------------------------------
# The paper's estimates
# ---------------------------------------------------------------------------------------------
def test_aluminium_estimates():
    s = make_sheet("aluminium")
    # paper: kappa ~ 5e-5 N m, g ~ 1e5 (both one significant figure); actual 5.318e-5, 9.748e4
    assert one_sig_fig(s.kappa) == pytest.approx(5e-5)
    assert one_sig_fig(s.g) == pytest.approx(1e5)
    assert s.regime == "linear"
    assert s.nmax == 5000  # L/(2a) with a = h: 0.2/(4e-5), snapped to the integer


def test_graphene_estimates():
    s = make_sheet("graphene")
    # independent arithmetic: sqrt(2*1.380649e-23*300 * 2e12*1e-10 * (250e-9)^2) = 3.21796e-16
    denom = math.sqrt(2 * 1.380649e-23 * 300 * 2e12 * 1e-10 * 250e-9**2)
    assert s.g == pytest.approx(4 * math.pi**2 * 2e-19 / denom, rel=1e-14)
    assert one_sig_fig(s.g) == pytest.approx(0.02)  # paper g ~ 0.02; actual 0.024537
    assert s.nmax == 833  # floor(250/0.3) = floor(833.33)
    # the paper: graphene lies in the intermediate regime, 2/nmax < g < 1
    assert s.regime == "intermediate"
    assert 2 / s.nmax < s.g < 1


def test_graphene_extreme_regime_criterion():
    """'(2π)²κ/√(2k_BTEh(4a)²) ... is actually roughly 8' (after eq:A heuristic).

    It is 10.22, not 8: the paper's 8 is what the rounded g ~ 0.02 gives, 0.02·L/(4a) = 8.33."""
    s = make_sheet("graphene")
    a = 0.15e-9
    crit = 4 * math.pi**2 * 2e-19 / math.sqrt(2 * 1.380649e-23 * 300 * 2e12 * 1e-10 * (4 * a) ** 2)
    assert s.extreme_criterion == pytest.approx(crit, rel=1e-14)
    assert s.extreme_criterion == pytest.approx(s.g * 250e-9 / (4 * a), rel=1e-14)  # = g·nmax/2
    assert s.extreme_criterion == pytest.approx(10.2237, abs=1e-4)
    assert one_sig_fig(s.extreme_criterion) == 10  # not 8 ...
    assert one_sig_fig(0.02 * 250e-9 / (4 * a)) == 8  # ... which the rounded g reproduces
    assert s.extreme_criterion > 1  # the paper's conclusion holds: not in the extreme regime


def test_lipid_bilayer_range():
    """Paper: g from ~0.003 to ~0.3 over L = 1–100 µm (h 5 nm, E 20 MPa, ν not stated)."""
    lo = make_sheet("lipid-bilayer", L=100e-6)
    hi = make_sheet("lipid-bilayer", L=1e-6)
    # preset nu = 0.5: g = 0.00381 and 0.381 — the paper's values to within a factor 1/(1-nu^2)=4/3
    # eq:g definition 2 by hand: (2π)²/(12·0.75) · √(2e7·(5e-9)⁵/(2·1.380649e-23·300·L²))
    for s, L in ((lo, 100e-6), (hi, 1e-6)):
        g_hand = 4 * math.pi**2 / 9 * math.sqrt(2e7 * 5e-9**5 / (2 * 1.380649e-23 * 300 * L**2))
        assert s.g == pytest.approx(g_hand, rel=1e-14)
    assert lo.g == pytest.approx(0.0038101, rel=1e-4)
    assert hi.g == pytest.approx(0.38101, rel=1e-4)
    assert 0.003 < lo.g < 0.003 * 1.5 and 0.3 < hi.g < 0.3 * 1.5
    assert hi.g / lo.g == pytest.approx(100.0, rel=1e-14)  # g ∝ 1/L
    # nu = 0 (kappa = E h^3/12) reproduces the paper's numbers to one significant figure
    lo0 = make_sheet("lipid-bilayer", L=100e-6, kappa=20e6 * 5e-9**3 / 12)
    hi0 = make_sheet("lipid-bilayer", L=1e-6, kappa=20e6 * 5e-9**3 / 12)
    assert one_sig_fig(lo0.g) == pytest.approx(0.003) and one_sig_fig(hi0.g) == pytest.approx(0.3)
    assert lo.g / lo0.g == pytest.approx(4 / 3, rel=1e-14)
    # with a = h, g·nmax = 3.810e-7/(2h) is L-independent: intermediate over the whole range
    for s in (lo, hi, make_sheet("lipid-bilayer")):
        assert s.regime == "intermediate"
        assert s.g * s.nmax == pytest.approx(38.101315, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# n_max and regime
# ---------------------------------------------------------------------------------------------
def test_nmax_rule():
    assert ph.nmax_from_lattice(250e-9, 0.15e-9) == 833  # floor
    assert ph.nmax_from_lattice(1e-5, 5e-9) == 1000  # 1000.0000000000001 snapped
    assert ph.nmax_from_lattice(0.3, 0.05) == 3  # 0.3/0.1 = 2.9999999999999996 snapped
    assert ph.nmax_from_lattice(2.0, 1.0) == 1
    assert ph.nmax_from_lattice(3.9, 1.0) == 1
    with pytest.raises(ValueError, match="< 1"):
        ph.nmax_from_lattice(1.9, 1.0)
    with pytest.raises(ValueError, match="nmax"):
        make_sheet("graphene", L=0.2e-9)


def test_regime_thresholds():
    r = ph.regime
    assert r(1.0, 20) == "linear" and r(0.999, 20) == "intermediate"
    assert r(0.1, 20) == "nonlinear" and r(0.1000001, 20) == "intermediate"
    assert r(1.0, 2) == "linear"  # both g >= 1 and g <= 2/nmax hold: linear wins
    assert r(1.5, 1) == "linear" and r(1.99, 1) == "linear"
    assert r(0.5, 1) == "nonlinear"
    assert r(1e-9, math.inf) == "intermediate"


# ---------------------------------------------------------------------------------------------
# Dimensional conversions against independent routes
# ---------------------------------------------------------------------------------------------
SHEETS = [("aluminium", 1e3), ("graphene", 1e3), ("lipid-bilayer", 0.1)]


@pytest.mark.parametrize("name,alpha", SHEETS)
def test_linear_closed_forms_vs_bar_route(name, alpha):
    """eq:lin stat / lin dyn 2 pt dimensional vs ℓ_ξ²/(2Γ) and Γ/τ̄ with Γ = g n⁴ + 3π n²/(8g)."""
    s = make_sheet(name, alpha=alpha)
    n = np.array([1.0, 1.5, 2.0, np.sqrt(5.0), 7.0, 20.0, s.nmax])
    gamma = s.g * n**4 + 3 * np.pi / (8 * s.g) * n**2
    np.testing.assert_allclose(s.xi2(gamma), s.xi2_linear(n), rtol=1e-13)
    np.testing.assert_allclose(s.decay_rate(gamma), s.decay_rate_linear(n), rtol=1e-13)
    np.testing.assert_allclose(s.gamma_linear(n), gamma, rtol=1e-15)


@pytest.mark.parametrize("name,alpha", SHEETS)
def test_zeroth_order_is_ornstein_uhlenbeck(name, alpha):
    """Without the nonlinear term eq:langevin equ dimen is an OU process per mode:
    relaxation λ = (2π)⁴κn⁴/(αL⁴), noise intensity 2αk_BT/L² per α², so
    ⟨ξ̃ξ̃⟩ = (2αk_BT/L²)/α² / (2λ) and the decay rate is λ. The bar route with Γ = g n⁴ must agree."""
    s = make_sheet(name, alpha=alpha)
    n = np.linspace(1.0, 50.0, 99)
    lam = (2 * np.pi) ** 4 * s.kappa * n**4 / (alpha * s.L**4)
    var = (2 * alpha * ph.K_B * s.T / s.L**2) / alpha**2 / (2 * lam)
    np.testing.assert_allclose(s.xi2(s.g * n**4), var, rtol=1e-13)
    np.testing.assert_allclose(s.decay_rate(s.g * n**4), lam, rtol=1e-13)
    # the two time scales of the paper: t̄ = t̂/g (eq:t scaling), so τ̄ = g τ̂
    assert s.time_bar == pytest.approx(s.g * s.time_hat, rel=1e-14)


@pytest.mark.parametrize("name,alpha", SHEETS)
def test_nonlinear_dimensional_forms(name, alpha):
    """The paper's dimensional nonlinear forms (after eq:A heuristic and eq:nonlin dyn two pt
    function), written out here, vs the bar route with Γ = C n³ + A n⁴."""
    s = make_sheet(name, alpha=alpha)
    kT, E, h, L = ph.K_B * s.T, s.E, s.h, s.L
    n = np.geomspace(1.0, s.nmax, 40)
    C = math.sqrt(math.pi / 2)
    A = s.g - 3 * C / (4 * s.nmax)  # eq:A heuristic
    xi2_paper = np.sqrt(2 * kT * L**2 / ((2 * np.pi) ** 4 * E * h)) / (2 * n**3 * (C + A * n))
    rate_paper = (2 * np.pi) ** 2 * np.sqrt(2 * kT * E * h) / (alpha * L**3) * n**3 * (C + A * n)
    gam = s.gamma_heuristic(n)
    np.testing.assert_allclose(s.xi2(gam), xi2_paper, rtol=1e-13)
    np.testing.assert_allclose(s.decay_rate(gam), rate_paper, rtol=1e-13)


def test_sce_solution_vs_linear_closed_forms():
    """End to end at g = 41: the solved continuous Γ (sce.continuous), converted to m² and 1/s,
    against the paper's dimensional linear forms. Their first-order correction 3π/(8g²n²) is
    7e-4 at n = 1; what remains is the O(1/g⁴) term and the cutoff term of eq:lin stat 2 pt w
    cutoff, both < 1e-5 here, so a wrong correction term (by > 1.5%) or conversion fails."""
    s = make_sheet(E=1e9, h=1e-6, kappa=3e-12, T=300, L=1e-3, a=1e-5, alpha=2.0)
    assert s.nmax == 50 and s.g == pytest.approx(41.149, rel=1e-4)
    n = np.array([1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0])
    gamma = solve_continuous(s.g, s.nmax).gamma(n)
    first_order = 3 * np.pi / (8 * s.g**2 * n**2)
    assert first_order[0] > 6e-4
    np.testing.assert_allclose(s.xi2(gamma), s.xi2_linear(n), rtol=1e-5)
    np.testing.assert_allclose(s.decay_rate(gamma), s.decay_rate_linear(n), rtol=1e-5)


def test_dimensional_units_by_scaling():
    """Units check: under L → λL with g and the bar Γ held fixed, ⟨ξ̃ξ̃⟩ (m²) must scale as
    ℓ_ξ² ∝ L·√(k_BT/(Eh)) and the rate as 1/τ̄ ∝ 1/L³; κ must scale as L to keep g fixed."""
    lam = 3.7
    s1 = make_sheet(E=1e9, h=1e-6, kappa=1e-10, T=300, L=1e-3, a=1e-6, alpha=2.0)
    s2 = make_sheet(E=1e9, h=1e-6, kappa=1e-10 * lam, T=300, L=1e-3 * lam, a=1e-6 * lam, alpha=2.0)
    assert s2.g == pytest.approx(s1.g, rel=1e-14) and s2.nmax == s1.nmax
    gam = np.array([0.3, 2.0, 40.0])
    np.testing.assert_allclose(s2.xi2(gam) / s1.xi2(gam), lam, rtol=1e-13)
    np.testing.assert_allclose(s2.decay_rate(gam) / s1.decay_rate(gam), lam**-3, rtol=1e-13)


def test_columns_and_json():
    s = make_sheet("graphene", alpha=1e3)
    n = np.arange(1, 6, dtype=float)
    gamma = s.gamma_heuristic(n)
    cols = s.columns(n, gamma)
    assert list(cols) == ["q [1/m]", "<xi xi> [m^2]", "rate [1/s]"]
    np.testing.assert_allclose(cols["q [1/m]"], 2 * np.pi * n / 250e-9, rtol=1e-15)
    d = json.loads(json.dumps(s.to_json(n, gamma), allow_nan=False))
    assert d["g"] == s.g and d["nmax"] == 833 and d["regime"] == "intermediate"
    assert d["inputs"]["kappa"] == {"value": 2e-19, "unit": "N m", "description": "bending rigidity",
                                    "source": "paper: graphene"}
    assert d["inputs"]["alpha"]["source"] == "--alpha" and d["inputs"]["nu"]["value"] is None
    assert d["outputs"]["xi2"]["unit"] == "m^2" and d["outputs"]["decay_rate"]["unit"] == "1/s"
    np.testing.assert_allclose(d["outputs"]["xi2"]["values"], s.xi2(gamma), rtol=1e-15)
    assert d["scales"]["xi_length"]["unit"] == "m" and d["scales"]["time_bar"]["unit"] == "s"
    # without alpha: no rate column, null decay_rate, and asking for rates is a clear error
    s0 = make_sheet("graphene")
    assert "rate [1/s]" not in s0.columns(n, gamma)
    assert s0.to_json(n, gamma)["outputs"]["decay_rate"] is None
    with pytest.raises(ValueError, match="--alpha"):
        s0.decay_rate(gamma)


def test_list_materials():
    text = ph.list_materials()
    for name, m in ph.MATERIALS.items():
        assert name in text and m.quote in text
    assert ph.get_material("Aluminum").name == "aluminium"


# ---------------------------------------------------------------------------------------------
# CLI helpers and bad input
# ---------------------------------------------------------------------------------------------
def parser():
    """--g and --nmax as the CLI's, but unparsed (so the sheet's own rules are tested), and the
    physical options of the CLI."""
    p = argparse.ArgumentParser()
    p.add_argument("--g", type=float, default=None)
    p.add_argument("--nmax", default=None)
    p.add_argument("--material", default=None)
    for k in ph.QUANTITIES:
        p.add_argument(f"--{k}", default=None)
    return p


def args(*argv):
    a = parser().parse_args(list(argv))
    return ph.sheet_from_options(a.g, a.nmax, a.material, **{k: getattr(a, k) for k in ph.QUANTITIES})


def test_cli_helpers():
    assert args() is None
    assert args("--g", "0.5", "--nmax", "20") is None
    s = args("--material", "graphene")
    assert s.g == make_sheet("graphene").g and s.nmax == 833
    # explicit parameters reproduce the preset
    e = args("--E", "2e12", "--h", "1e-10", "--kappa", "2e-19", "--T", "300", "--L", "250e-9",
             "--a", "0.15e-9")
    assert e.g == s.g and e.nmax == s.nmax and e.material is None
    # --nmax with a material overrides floor(L/(2a)) and leaves g alone
    o = args("--material", "graphene", "--nmax", "20")
    assert o.nmax == 20 and o.a is None and o.g == s.g and "overrides" in o.sources["nmax"]
    # a user --nu on graphene replaces the preset kappa by eq:bending rigidity
    nu = args("--material", "graphene", "--nu", "0.2")
    assert nu.kappa == pytest.approx(2e12 * 1e-30 / (12 * 0.96), rel=1e-14)
    # a user --kappa on aluminium drops the preset nu
    k = args("--material", "aluminium", "--kappa", "1e-4")
    assert k.kappa == 1e-4 and k.nu is None
    assert args("--material", "aluminium", "--nu", "0.5").nu == 0.5  # upper bound is allowed


BAD = [
    (("--material", "unobtainium"), "unknown material"),
    (("--material", "graphene", "--g", "0.1"), "--g cannot be combined"),
    (("--g", "0.1", "--alpha", "1"), "--g cannot be combined"),
    (("--material", "graphene", "--E", "0"), "--E must be a positive"),
    (("--material", "graphene", "--h=-1e-10"), "--h must be a positive"),
    (("--material", "graphene", "--T", "nan"), "--T must be a positive"),
    (("--material", "graphene", "--L", "inf"), "--L must be a positive"),
    (("--material", "graphene", "--alpha", "abc"), "--alpha must be a number"),
    (("--material", "graphene", "--kappa=-2e-19"), "--kappa must be a positive"),
    (("--material", "graphene", "--a", "0"), "--a must be a positive"),
    (("--material", "aluminium", "--nu", "0.6"), r"--nu .* \(-1, 0.5\]"),
    (("--material", "aluminium", "--nu", "-1"), r"--nu .* \(-1, 0.5\]"),
    (("--material", "aluminium", "--nu", "nan"), r"--nu .* \(-1, 0.5\]"),
    (("--material", "graphene", "--nmax", "0"), "nmax must be a finite integer"),
    (("--material", "graphene", "--nmax", "2.5"), "nmax must be a finite integer"),
    (("--material", "graphene", "--a", "1e-10", "--nmax", "5"), "--a or --nmax, not both"),
    (("--E", "1e9", "--h", "1e-6", "--kappa", "1e-10", "--nu", "0.3", "--T", "300", "--L", "1",
      "--a", "1e-6"), "--kappa or --nu, not both"),
    (("--E", "1e9", "--h", "1e-6", "--nu", "0.3", "--L", "1", "--a", "1e-6"), "missing --T"),
    (("--E", "1e9", "--h", "1e-6", "--nu", "0.3", "--T", "300", "--L", "1"), "missing --a"),
    (("--E", "1e9", "--h", "1e-6", "--T", "300", "--L", "1", "--a", "1e-6"), "missing --kappa"),
    (("--alpha", "1"), "missing --E"),
    (("--material", "list"), "listing"),
]


@pytest.mark.parametrize("argv,msg", BAD)
def test_bad_input(argv, msg):
    with pytest.raises(ValueError, match=msg) as err:
        args(*argv)
    assert "\n" not in str(err.value)
