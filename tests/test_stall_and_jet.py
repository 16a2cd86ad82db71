"""Issue 27: the stall of the current Mach (continuous across the regimes) bounds the trims,
and the secondary jet's own momentum, left out by convention, is printed with every trim.

References: the stall angle against a fine scan of the model's own blended CL curve (numpy
argmax over alpha); the jet against a hand calculation - the primary nozzle's total
pressure from the trim's own thrust, flows and EGT (unchoked convergent nozzle), the
slot's isentropic expansion from it, constants read from the TOML data files."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from ftv.core.aero.model import AeroModel
from ftv.core.models.ctat import CTATModel
from ftv.core.vehicle import CTAT_DIR
from ftv.master.system import CoSimSystem
from ftv.trim import api, phases
from ftv.trim.reference import CTATPlant
from ftv.trim.solver import TrimSolver

DEG = math.pi / 180
A0 = math.sqrt(1.4 * 287.05287 * 288.15)  # ISA sea-level speed of sound, m/s
P0 = 101325.0  # ISA sea-level pressure, Pa


@pytest.fixture(scope="module")
def aero():
    return AeroModel.from_vehicle()


def cl_argmax(aero, mach, V, lo=15.0, hi=30.0, n=30001):
    """(alpha rad, CL) of the largest CL of the model at (mach, V), beta = rates = 0, on a
    0.0005 deg grid."""
    a = np.radians(np.linspace(lo, hi, n))
    cl = np.array([aero.coefficients(x, 0.0, mach, V, 0.0, 0.0, 0.0, 0.0, 0.0)[0] for x in a])
    j = int(np.argmax(cl))
    return float(a[j]), float(cl[j])


def test_stall_at_12_m_s_is_the_models_own_cl_max_angle(aero):
    a_max, cl_max = cl_argmax(aero, 12.0 / A0, 12.0)
    assert aero.stall_angle(12.0 / A0) == pytest.approx(a_max, abs=0.001 * DEG)
    assert math.degrees(a_max) == pytest.approx(20.33, abs=0.01)  # the figure
    assert cl_max == pytest.approx(1.0, abs=0.002)
    # the one bound of before (the lowest over the regimes) is 0.9 deg lower
    assert aero.alpha_stall < a_max - 0.8 * DEG


@pytest.mark.parametrize("V", [30.0, 63.0, 80.0, 100.0, 150.0])
def test_stall_is_the_cl_max_angle_at_other_speeds_and_in_a_blend_zone(aero, V):
    # 63 m/s (Ma 0.185) and 100 m/s (Ma 0.294) lie in the blend zones of the boundaries
    a_max, _ = cl_argmax(aero, V / A0, V)
    assert aero.stall_angle(V / A0) == pytest.approx(a_max, abs=0.001 * DEG)


def test_stall_at_mach_0_5_is_the_old_one_bound(aero):
    assert aero.stall_angle(0.5) == aero.alpha_stall
    assert math.degrees(aero.stall_angle(0.5)) == pytest.approx(19.42, abs=0.005)
    assert cl_argmax(aero, 0.5, 0.5 * A0)[0] == pytest.approx(aero.alpha_stall, abs=0.001 * DEG)


def test_stall_is_continuous_in_mach(aero):
    """No jump: over a 1e-5 grid in Mach the stall angle moves by at most the blend's
    slope times the step, |a_k - a_k+1| dMa / (2 blend_half_width), 2.3e-4 deg for the
    CTAT; at each boundary +- 1e-9 it differs by less than 1e-6 deg."""
    s = aero._stall
    dm = 1e-5
    tol = max(abs(s[0] - s[1]), abs(s[1] - s[2])) * dm / (2 * aero.blend) * (1 + 1e-9)
    mach = np.arange(0.0, aero.mach_max, dm)
    a = np.array([aero.stall_angle(m) for m in mach])
    assert np.max(np.abs(np.diff(a))) <= tol
    assert math.degrees(tol) < 3e-4
    for mb in (aero.mach_1, aero.mach_2):
        jump = aero.stall_angle(mb + 1e-9) - aero.stall_angle(mb - 1e-9)
        assert abs(math.degrees(jump)) < 1e-6
    # and it does change: from the low-speed regime's angle to the high-speed one
    assert aero.stall_angle(0.0) - aero.stall_angle(aero.mach_max) > 0.8 * DEG


def test_stall_outside_the_mach_envelope_is_refused(aero):
    with pytest.raises(ValueError, match="mach_max"):
        aero.stall_angle(aero.mach_max + 0.01)
    with pytest.raises(ValueError, match="mach"):
        aero.stall_angle(math.nan)


def test_trim_at_12_m_s_stops_at_the_stall_of_its_mach(aero):
    """The monolithic model: the 12 m/s climb stalls (it needs more lift than CLmax),
    and stops at the model's own CL-max angle of that Mach, not at 19.42 deg."""
    res = TrimSolver(CTATPlant(CTATModel(bleed="external"))).solve(
        phases.transition(12.0, 20 * DEG)
    )
    assert not res.feasible and res.limiting == "stall"
    a_max, cl_max = cl_argmax(aero, 12.0 / A0, 12.0)
    assert res.condition.alpha == pytest.approx(a_max, abs=0.001 * DEG)


def test_fmu_trim_at_12_m_s_stops_at_the_stall_of_its_mach(ssp_default, aero):
    """The same on the FMU system: the airframe's ``alpha_stall`` output at the trim's
    state bounds alpha (components/airframe_fmu.py, issue 27)."""
    with CoSimSystem(ssp_default, "external-air") as s:
        res = api.trim_phase(s, "transition", V=12.0, gamma=20 * DEG)
        rep = api.report(res)
    assert not rep["feasible"] and rep["limiting"] == "stall"
    a_max, _ = cl_argmax(aero, 12.0 / A0, 12.0)
    assert rep["alpha_deg"] == pytest.approx(math.degrees(a_max), abs=0.001)


def _toml(name: str) -> dict:
    return tomllib.loads((CTAT_DIR / name).read_text(encoding="utf-8"))


def test_secondary_jet_of_the_case_study_against_a_hand_calculation(ssp_default):
    """288 km/h cruise of the seed's variant (external air, no bleed): pt5 from the trim's
    own jet - net thrust + ram drag = mdot_p Ve (unchoked: pe = p0), Ve^2 = 2 cp_g (Tt5 -
    T5), Tt5 = EGT - then the slot fed at supply_pressure_factor x pt5 with tank air
    expands isentropically to p0: F_s = ms sqrt(2 cp_a T_tank (1 - (p0/pt_s)^k_a))."""
    V = 80.0
    with CoSimSystem(ssp_default, "external-air-net-thrust") as s:
        res = api.trim_phase(s, "cruise", V=V)
        rep = api.report(res)
        egt = s.get("engine.EGT_L")
    assert rep["feasible"]
    cyc = _toml("engine.toml")["cycle"]
    sup = _toml("coflow.toml")["secondary_supply"]
    cpg, gg = cyc["cp_gas"]["value"], cyc["gamma_gas"]["value"]
    cpa, ga = cyc["cp_air"]["value"], cyc["gamma_air"]["value"]
    factor, T_tank = sup["supply_pressure_factor"]["value"], sup["tank_temperature"]["value"]
    assert sup["tank_temperature"]["unit"] == "K" and cyc["cp_gas"]["unit"] == "J/(kg.K)"
    T, mp, mc = rep["thrust_N"][0], rep["primary_flow_kg_s"][0], rep["compressor_flow_kg_s"][0]
    Ve = (T + mc * V) / mp
    pt5 = P0 / (1.0 - Ve**2 / (2.0 * cpg * egt)) ** (gg / (gg - 1.0))
    assert pt5 / P0 < ((gg + 1.0) / 2.0) ** (gg / (gg - 1.0))  # unchoked, as assumed
    ps = factor * pt5
    ms = rep["secondary_flow_kg_s"][0]
    v_exit = math.sqrt(2.0 * cpa * T_tank * (1.0 - (P0 / ps) ** ((ga - 1.0) / ga)))
    F = ms * v_exit
    assert rep["secondary_jet_thrust_N"] == pytest.approx([F, F], rel=1e-6)
    assert rep["secondary_jet_pct_of_thrust"][0] == pytest.approx(100 * F / T, rel=1e-6)
    # the review's figure: 5-8 N per engine, 9-15 % of the net thrust
    assert 5.0 < F < 8.0 and 9.0 < 100 * F / T < 15.0
    assert "secondary jet momentum, left out" in api.format_report(rep)


def test_secondary_jet_of_bled_air_is_hot_compressor_air(ssp_default):
    """Default variant (air bled from the engines): the same pt5 route; the air leaves
    the compressor at Tt3, hotter than the free stream's Tt2 and colder than the turbine
    exit's EGT, so the momentum lies strictly between the values at those two."""
    V = 80.0
    # (the bleed on its Newton path: the hand calculation takes the bleed fraction the
    # report gives to the cycle exactly; the table's is within TABLE_TOLERANCE of it)
    par = {"bleed_penalty.tabulated": False}
    with CoSimSystem(ssp_default, "default", parameters=par) as s:
        res = api.trim_phase(s, "cruise", V=V)
        rep = api.report(res)
        egt, spool = s.get("engine.EGT_L"), s.get("engine.spool_L")
    assert rep["feasible"] and rep["bleed_fraction_pct"][0] > 0
    cyc = _toml("engine.toml")["cycle"]
    cpg, gg = cyc["cp_gas"]["value"], cyc["gamma_gas"]["value"]
    cpa, ga = cyc["cp_air"]["value"], cyc["gamma_air"]["value"]
    T, mp, mc = rep["thrust_N"][0], rep["primary_flow_kg_s"][0], rep["compressor_flow_kg_s"][0]
    Ve = (T + mc * V) / mp
    pt5 = P0 / (1.0 - Ve**2 / (2.0 * cpg * egt)) ** (gg / (gg - 1.0))
    ms = rep["secondary_flow_kg_s"][0]

    def F(Tt):
        return ms * math.sqrt(2.0 * cpa * Tt * (1.0 - (P0 / pt5) ** ((ga - 1.0) / ga)))

    Tt2 = 288.15 + V**2 / (2 * cpa)
    assert F(Tt2) < rep["secondary_jet_thrust_N"][0] < F(egt)
    # the slot's supply pressure is the bled engine's own pt5 (not the unbled one's)
    from ftv.trim.secondary_jet import secondary_jet

    jet = secondary_jet(res.jet_data, ms, spool, rep["bleed_fraction_pct"][0] / 100, V, 0.0)
    assert jet["supply_pressure_Pa"] == pytest.approx(pt5, rel=1e-6)
    assert jet["thrust_N"] == pytest.approx(rep["secondary_jet_thrust_N"][0], rel=1e-12)
