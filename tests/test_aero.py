"""Aerodynamic model of the CTAT: DATCOM estimate against hand arithmetic, stability
signs, regime continuity, envelope errors, affinity in the rates, geometry sensitivity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftv.core.aero import AeroEnvelopeError, AeroModel, derive
from ftv.core.aero.datcom import Geometry, vortex_lattice
from ftv.core.vehicle import load_vehicle

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def model(vehicle):
    return AeroModel.from_vehicle(vehicle)


def cla_model(model, mach, V):
    """dCL/dalpha at alpha = 0 of the model, by central difference (1/rad)."""
    h = 1e-4
    up = model.coefficients(h, 0, mach, V, 0, 0, 0, 0, 0)[0]
    dn = model.coefficients(-h, 0, mach, V, 0, 0, 0, 0, 0)[0]
    return (up - dn) / (2 * h)


def hand_helmbold_default(mach):
    """DATCOM/Helmbold lift slope of the default planform, by hand from the numbers of
    aero.toml/airframe.toml (cr 1.455, ct 0.364, b 2.2, straight TE, kappa = 1)."""
    cr, ct, b = 1.455, 0.364, 2.2
    S_wing = (cr + ct) / 2 * b  # 2.0009 m2
    A = b * b / S_wing  # 2.4189
    tan_le = (cr - ct) / (b / 2)  # straight trailing edge
    tan_half = tan_le - 0.5 * (cr - ct) / (b / 2)
    beta2 = 1 - mach * mach
    cla_w = 2 * math.pi * A / (2 + math.sqrt(4 + A * A * beta2 * (1 + tan_half**2 / beta2)))
    return cla_w * S_wing / 2.0  # on the reference area S = 2 m2


# ----------------------------------------------------------------- longitudinal


@pytest.mark.parametrize("mach", [0.0925, 0.2425, 0.5])
def test_lift_slope_matches_helmbold_by_hand(model, mach):
    hand = hand_helmbold_default(mach)
    assert 2.7 < hand < 3.1  # A = 2.42: the formula gives ~2.84 /rad at low Mach
    got = cla_model(model, mach, mach * 340.0)
    assert got == pytest.approx(hand, rel=0.10)
    assert got == pytest.approx(hand, rel=0.01)  # in fact the same formula


def test_lattice_agrees_with_helmbold_and_classical_limits():
    """Second method: the vortex lattice gives the Helmbold slope, and the 25 % MAC a.c.
    of a high-aspect-ratio straight wing."""
    g = Geometry.from_vehicle(load_vehicle())
    lat = vortex_lattice(g, 0.0)
    assert lat.CLa == pytest.approx(hand_helmbold_default(0.0) * 2.0 / 2.0009, rel=0.03)
    # rectangular A = 8 wing: a.c. at 25 % chord, CLa by Helmbold (kappa = 1)
    rect = load_vehicle().set("planform.root_chord", 0.55).set("planform.tip_chord", 0.55)
    rect = rect.set("geometry.b", 4.4).set("geometry.x_cg_from_te", 0.3)
    gr = Geometry.from_vehicle(rect)
    lr = vortex_lattice(gr, 0.0)
    A = 4.4 / 0.55
    helm = 2 * math.pi * A / (2 + math.sqrt(4 + A * A))
    # Helmbold's closed form runs ~5 % above lifting-surface theory for a rectangular
    # A = 8 plate (its span efficiency ~0.9 is not in the formula)
    assert lr.CLa == pytest.approx(helm, rel=0.07)
    assert (lr.x_ac / 0.55) == pytest.approx(0.25, abs=0.01)


def test_wing_aerodynamic_centre_between_lifting_line_and_slender_wing(model):
    """The a.c. of an A = 2.4 swept wing lies aft of 25 % MAC (lifting-line limit) and
    ahead of the slender-wing limit (centroid of d(s^2)/dx = 2/3 of the tip LE station)."""
    cr, ct, b = 1.455, 0.364, 2.2
    lam = ct / cr
    mac = 2 / 3 * cr * (1 + lam + lam * lam) / (1 + lam)  # 1.0186 m
    tan_le = (cr - ct) / (b / 2)
    x_le_mac = b / 6 * (1 + 2 * lam) / (1 + lam) * tan_le
    x_25 = x_le_mac + 0.25 * mac  # 0.691 m
    x_slender = 2 / 3 * (b / 2) * tan_le  # 0.727 m
    for x_ac in model.data.info["x_ac_wing"]:
        assert x_25 < x_ac < x_slender


@pytest.mark.parametrize("k,mach", [(0, 0.0925), (1, 0.2425), (2, 0.5)])
def test_cm_alpha_by_hand_and_static_margin(model, k, mach):
    x_cg = 1.455 - 0.78  # C.G. 0.78 m ahead of the straight trailing edge
    cbar = 1.02
    x_np = model.data.info["x_np"][k]
    hand = -hand_helmbold_default(mach) * (x_np - x_cg) / cbar
    h = 1e-4
    cm = [model.coefficients(s * h, 0, mach, mach * 340, 0, 0, 0, 0, 0)[4] for s in (1, -1)]
    got = (cm[0] - cm[1]) / (2 * h)
    assert got == pytest.approx(hand, rel=0.10)
    assert got < 0.0
    sm = model.data.info["static_margin"][k]
    assert sm > 0.0
    # bounds by hand: a.c. between 25 % MAC (SM 1.6 %) and the slender limit (SM 5.1 %)
    assert (0.691 - x_cg) / cbar - 0.01 < sm < (0.7273 - x_cg) / cbar


def test_drag_polar_and_sanity(model):
    rho = 1.2
    for mach, V in ((0.0925, 31.5), (0.235, 80.0), (0.353, 120.0)):
        c0 = model.coefficients(0.0, 0, mach, V, 0, 0, 0, 0, 0)
        c5 = model.coefficients(5 * DEG, 0, mach, V, 0, 0, 0, 0, 0)
        CD0 = c0[1] - 0.0  # CL(0) ~ 0.05: its induced part is ~4e-4
        assert 0.008 < CD0 < 0.035
        # induced drag factor: e between 0.7 and 1 in CD = CD0' + CL^2/(pi A e)
        k = (c5[1] - c0[1]) / (c5[0] ** 2 - c0[0] ** 2)
        e = 1.0 / (math.pi * 2.42 * k)
        assert 0.7 < e < 1.0
    # cruise at 288 km/h: CL ~ 0.059, small alpha, drag well below the 2 x 190 N
    W, S, V = 46 * 9.80665, 2.0, 80.0
    CLreq = W / (0.5 * rho * V * V * S)
    assert CLreq == pytest.approx(0.0587, abs=0.001)
    c = model.coefficients(0.0, 0, 0.235, V, 0, 0, 0, 0, 0)
    alpha = (CLreq - c[0]) / cla_model(model, 0.235, V)
    assert abs(alpha) < 2 * DEG
    D = 0.5 * rho * V * V * S * model.coefficients(alpha, 0, 0.235, V, 0, 0, 0, 0, 0)[1]
    assert D < 380.0


def test_speed_derivative_bounded_by_2d_prandtl_glauert(model):
    """CLu = Ma dCL/dMa > 0, and below the 2-D value CL Ma^2/(1 - Ma^2): a finite
    swept wing is less Mach-sensitive than its section."""
    t3 = model.table3(alpha=5 * DEG)
    for k, mach in enumerate(model.data.mach_rep):
        CL = model.data.value("CL", k, 5 * DEG)
        assert 0.0 < t3["CLu"][k] < CL * mach**2 / (1 - mach**2)


def test_cm0_offset_is_additive(vehicle, model):
    base = vehicle.si("aero.calibration.Cm0_offset")
    shifted = AeroModel.from_vehicle(vehicle.set("aero.calibration.Cm0_offset", base + 0.004))
    for a in (-5 * DEG, 0.0, 12 * DEG):
        c1 = model.coefficients(a, 0, 0.235, 80, 0, 0.1, 0, 0, 0)
        c2 = shifted.coefficients(a, 0, 0.235, 80, 0, 0.1, 0, 0, 0)
        assert c2[4] - c1[4] == pytest.approx(0.004, abs=1e-12)
        assert np.allclose(np.delete(c2, 4), np.delete(c1, 4), atol=1e-14)


# ----------------------------------------------------------------- stability signs


@pytest.mark.parametrize("alpha_deg", [0.0, 5.0, 12.0, 20.0])
def test_stability_signs(model, alpha_deg):
    t3 = model.table3(alpha=alpha_deg * DEG)
    for k in range(3):
        assert t3["Cnb"][k] > 0.0  # directionally stable (fin beats body)
        assert t3["Clb"][k] < 0.0  # dihedral effect from sweep and fin
        assert t3["Cmq"][k] < 0.0
        assert t3["Clp"][k] < 0.0
        assert t3["Cnr"][k] < 0.0
        assert t3["Cma"][k] < 0.0
        assert t3["CYb"][k] < 0.0


def test_table3_complete(model):
    t3 = model.table3()
    assert len(t3) == 36
    for name, vals in t3.items():
        assert len(vals) == 3 and all(math.isfinite(v) for v in vals), name
    for name in ("CLd", "CDd", "Cmd", "Cld", "Cnd", "CYd", "Cl0", "Cn0", "CY0"):
        assert t3[name] == (0.0, 0.0, 0.0)
    # derivatives differ between regimes, as in the seed
    assert len(set(t3["CLa"])) == 3 and len(set(t3["CD0"])) == 3
    tab = model.table()
    assert set(tab["CL"]) == {"low", "mid", "high"}
    assert tab["CL"]["low"][0] == pytest.approx(t3["CL0"][0])


def test_control_derivatives_settable(vehicle):
    m = AeroModel.from_vehicle(vehicle.set("aero.control.Cmd", -0.5))
    c0 = m.coefficients(2 * DEG, 0, 0.2, 68, 0, 0, 0, 0, 0, 0.0)
    c1 = m.coefficients(2 * DEG, 0, 0.2, 68, 0, 0, 0, 0, 0, 0.1)
    assert c1[4] - c0[4] == pytest.approx(-0.05, rel=1e-12)


# ----------------------------------------------------------------- continuity


#: stated in ftv/core/aero/model.py: coefficients at Ma_b -+ 1e-7 differ by < 1e-6
CONTINUITY_TOL = 1e-6


@pytest.mark.parametrize("mach_b", [0.185, 0.3])
@pytest.mark.parametrize("alpha_deg", [-10.0, 0.0, 8.0, 20.0])
def test_continuity_across_regime_boundaries(model, mach_b, alpha_deg):
    a = alpha_deg * DEG
    rates = (0.2, 0.3, -0.1, 0.05, -0.02)
    eps = 1e-7
    lo = model.coefficients(a, 3 * DEG, mach_b - eps, (mach_b - eps) * 340, *rates)
    hi = model.coefficients(a, 3 * DEG, mach_b + eps, (mach_b + eps) * 340, *rates)
    assert np.max(np.abs(hi - lo)) < CONTINUITY_TOL
    # and no steep ramp: over the blend zone the change stays of the inter-regime size
    lo2 = model.coefficients(a, 3 * DEG, mach_b - 0.03, (mach_b - 0.03) * 340, *rates)
    hi2 = model.coefficients(a, 3 * DEG, mach_b + 0.03, (mach_b + 0.03) * 340, *rates)
    # floor 2e-3: with the lattice rate derivatives (aero.method) the rolling moment of
    # this state nearly cancels at alpha = -10 deg (|Cl| ~ 7e-4), where a relative change
    # says nothing
    scale = np.maximum(np.abs(lo2), 2e-3)
    assert np.all(np.abs(hi2 - lo2) / scale < 0.25)


def test_regimes_exact_at_representative_mach(model):
    """At a regime's own Mach the model returns that regime's polynomials."""
    for k, mach in enumerate(model.data.mach_rep):
        c = model.coefficients(7 * DEG, 0, mach, mach * 340, 0, 0, 0, 0, 0)
        assert c[0] == pytest.approx(model.data.value("CL", k, 7 * DEG), rel=1e-12)
        assert c[1] == pytest.approx(model.data.value("CD", k, 7 * DEG), rel=1e-12)


# ----------------------------------------------------------------- envelope


def test_envelope_errors_name_value_and_limit(model):
    # the data end with the post-stall shape at aero.stall.alpha_max_post = 35 deg
    with pytest.raises(AeroEnvelopeError, match=r"alpha = 36\.4 deg.*\[-10, 35\] deg.*aero\.toml"):
        model.coefficients(36.4 * DEG, 0, 0.2, 68, 0, 0, 0, 0, 0)
    with pytest.raises(AeroEnvelopeError, match=r"alpha = -12 deg"):
        model.coefficients(-12 * DEG, 0, 0.2, 68, 0, 0, 0, 0, 0)
    with pytest.raises(AeroEnvelopeError, match=r"mach = 0\.75.*0\.7"):
        model.coefficients(0.0, 0, 0.75, 255, 0, 0, 0, 0, 0)
    with pytest.raises(AeroEnvelopeError, match=r"beta = 25 deg.*20 deg"):
        model.coefficients(0.0, 25 * DEG, 0.2, 68, 0, 0, 0, 0, 0)
    for i, name in enumerate(("alpha", "beta", "mach", "V", "p", "q", "r", "alpha_dot")):
        args = [0.0, 0.0, 0.2, 68.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        args[i] = float("nan")
        with pytest.raises(AeroEnvelopeError, match=rf"{name} = nan"):
            model.coefficients(*args)
    with pytest.raises(ValueError):  # AeroEnvelopeError is a ValueError
        model.coefficients(0.0, 0, -0.1, 0, 0, 0, 0, 0, 0)
    # edges of the envelope are inside
    model.coefficients(35 * DEG, 20 * DEG, 0.7, 238, 0, 0, 0, 0, 0)
    model.coefficients(-10 * DEG, -20 * DEG, 0.0, 0.0, 0, 0, 0, 0, 0)


# ----------------------------------------------------------------- rates


def test_affine_in_rates(model):
    rng = np.random.default_rng(1)
    for mach in (0.1, 0.185, 0.2425, 0.31, 0.6):
        V = mach * 340
        a, b = 6 * DEG, -4 * DEG
        base = model.coefficients(a, b, mach, V, 0, 0, 0, 0, 0)
        r1 = rng.normal(size=5)
        r2 = rng.normal(size=5)
        f1 = model.coefficients(a, b, mach, V, *r1) - base
        f2 = model.coefficients(a, b, mach, V, *r2) - base
        f12 = model.coefficients(a, b, mach, V, *(2.5 * r1 - 0.7 * r2)) - base
        assert np.allclose(f12, 2.5 * f1 - 0.7 * f2, atol=1e-13)
        assert np.max(np.abs(f1)) > 1e-4  # the rates do act


def test_rate_terms_vanish_at_zero_airspeed(model):
    c = model.coefficients(2 * DEG, 0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    c0 = model.coefficients(2 * DEG, 0, 0.0, 0.0, 0, 0, 0, 0, 0)
    assert np.all(np.isfinite(c)) and np.array_equal(c, c0)
    c = model.coefficients(2 * DEG, 0, 1e-6, 5e-4, 3.0, 3.0, 3.0, 3.0, 3.0)
    assert np.all(np.isfinite(c))


def test_rate_nondimensionalisation(model):
    """q enters as q cbar/2V: doubling V halves the effect of q (same Mach regime data)."""
    a, mach = 4 * DEG, 0.2425
    base = model.coefficients(a, 0, mach, 80.0, 0, 0, 0, 0, 0)
    d1 = model.coefficients(a, 0, mach, 80.0, 0, 0.2, 0, 0, 0) - base
    d2 = model.coefficients(a, 0, mach, 160.0, 0, 0.2, 0, 0, 0) - base
    assert np.allclose(d2, 0.5 * d1, atol=1e-14)
    Cmq = model.table3(alpha=a)["Cmq"][1]
    assert d1[4] == pytest.approx(Cmq * 0.2 * 1.02 / (2 * 80.0), rel=1e-9)


# ----------------------------------------------------------------- geometry


def test_span_change_moves_lift_slope_as_the_formula_says(vehicle, model):
    """b 2.2 -> 2.6 m at constant wing area (chords scaled): A 2.42 -> 3.38, and CLa
    must grow by the Helmbold ratio computed by hand."""
    f = 2.2 / 2.6
    v2 = (
        vehicle.set("geometry.b", 2.6)
        .set("planform.root_chord", 1.455 * f)
        .set("planform.tip_chord", 0.364 * f)
        .set("geometry.x_cg_from_te", 0.78 * f)
    )
    m2 = AeroModel(derive(v2))

    def helm(b, cr, ct, mach=0.0925):
        S = (cr + ct) / 2 * b
        A = b * b / S
        th = (cr - ct) / (b / 2) * 0.5
        be2 = 1 - mach * mach
        return 2 * math.pi * A / (2 + math.sqrt(4 + A * A * be2 * (1 + th * th / be2)))

    ratio_hand = helm(2.6, 1.455 * f, 0.364 * f) / helm(2.2, 1.455, 0.364)
    ratio = cla_model(m2, 0.0925, 31.5) / cla_model(model, 0.0925, 31.5)
    assert ratio > 1.0
    assert ratio == pytest.approx(ratio_hand, rel=0.02)


def test_sweep_lowers_lift_slope(vehicle, model):
    swept = AeroModel.from_vehicle(vehicle.set("planform.te_sweep", 15.0))
    assert cla_model(swept, 0.0925, 31.5) < cla_model(model, 0.0925, 31.5)


def test_smaller_fin_less_directional_stability(vehicle, model):
    small = AeroModel.from_vehicle(vehicle.set("fin.area", 0.15))
    assert small.table3()["Cnb"][1] < model.table3()["Cnb"][1]
    none = AeroModel.from_vehicle(vehicle.set("fin.area", 1e-6))
    assert none.table3()["Cnb"][1] < 0.0  # the body alone is directionally unstable


def test_bad_geometry_is_named(vehicle):
    from ftv.core.vehicle import VehicleDataError

    with pytest.raises(VehicleDataError, match="tip_chord"):
        derive(vehicle.set("planform.tip_chord", 2.0))
    with pytest.raises(VehicleDataError, match="blend_half_width"):
        derive(vehicle.set("aero.regimes.blend_half_width", 0.1))
