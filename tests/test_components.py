"""The eight component FMUs as users get them: each validates with fmpy, simulates alone
with fmpy.simulate_fmu to an independent calculation written out here (thrust components
resolved by hand, the seed's co-flow quadratic, the cycle's mass and energy balances, the
rigid-body equations, the ISA), rolls back with fmi2GetFMUstate/fmi2SetFMUstate, and runs
where only numpy, scipy and fmpy are installed."""

from __future__ import annotations

import math
import os
import subprocess
import textwrap

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from ftv.core.propulsion.cycle import TurbojetCycle

MODELS = ["Controls", "CoflowMapQuadratic", "CoflowMapTabulated", "BleedPenaltyEngine",
          "BleedPenaltyExternal", "TwinEngine", "FTVNozzle", "Airframe"]  # fmt: skip
G0 = 9.80665  # m/s2, ISO 80000-3 standard gravity
R_AIR = 287.05287  # J/(kg K), ISA (ISO 2533)


def _last(res, names):
    return [float(res[n][-1]) for n in names]


def isa_by_hand(h):
    """ISO 2533 troposphere: (T K, p Pa, rho kg/m3, a m/s)."""
    T = 288.15 - 0.0065 * h
    p = 101325.0 * (T / 288.15) ** (G0 / (0.0065 * R_AIR))
    return T, p, p / (R_AIR * T), math.sqrt(1.4 * R_AIR * T)


@pytest.mark.parametrize("model", MODELS)
def test_validates_with_units_and_descriptions(built_fmus, model):
    fmu = built_fmus / f"{model}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, (model, v.name)


def _hand_nozzle(tp, sv, turned):
    """Body force and moment of both nozzles resolved by hand (seed eqs. 2, 5): each jet of
    magnitude tr T (net) or tr (T + D) (gross; the ram drag D then acts against the
    velocity, along (alpha, beta)) turned by alpha_T in pitch and beta_T in yaw,
    F = jet (cos bT cos aT, sin bT, -cos bT sin aT), applied at r = (-XT, -+YT, ZT); M = r x F."""
    XT, YT, ZT = tp
    a, b = sv["alpha"], sv["beta"]
    wind = (math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b))
    bT = sv["beta_T"]
    F, M = np.zeros(3), np.zeros(3)
    for side, y in (("L", -YT), ("R", YT)):
        T, tr, D = sv[f"thrust_{side}"], sv[f"thrust_ratio_{side}"], sv[f"ram_drag_{side}"]
        aT = sv[f"alpha_T_{side}"]
        jet = tr * (T + D) if turned == "gross" else tr * T
        f = jet * np.array([math.cos(bT) * math.cos(aT), math.sin(bT),
                            -math.cos(bT) * math.sin(aT)])  # fmt: skip
        if turned == "gross":
            f = f - D * np.array(wind)
        F += f
        M += np.cross([-XT, y, ZT], f)
    return F, M


@pytest.mark.parametrize("turned", [1, 2])  # 1 = gross (the jet), 2 = net (seed eq. 5)
def test_nozzle_is_the_thrust_resolved_by_hand(built_fmus, vehicle, turned):
    sv = {"thrust_L": 120.0, "thrust_R": 90.0, "alpha_T_L": -0.2, "alpha_T_R": 0.1,
          "beta_T": 0.05, "thrust_ratio_L": 0.98, "thrust_ratio_R": 0.99, "mdot_p_L": 0.4,
          "mdot_p_R": 0.38, "ms_total_L": 0.1, "ms_total_R": 0.05, "ram_drag_L": 30.0,
          "ram_drag_R": 28.0, "alpha": 0.07, "beta": -0.03}  # fmt: skip
    tp = (vehicle.si("thrust_point.XT"), vehicle.si("thrust_point.YT"), 0.04)
    r = simulate_fmu(
        str(built_fmus / "FTVNozzle.fmu"),
        stop_time=0.02,
        start_values={**sv, "ZT": tp[2], "thrust_turned": turned},
        output=["F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "mdot_s_L", "mdot_s_R"],
    )
    F, M = _hand_nozzle(tp, sv, "gross" if turned == 1 else "net")
    assert _last(r, ["F_x", "F_y", "F_z"]) == pytest.approx(list(F), rel=1e-12, abs=1e-12)
    assert _last(r, ["M_x", "M_y", "M_z"]) == pytest.approx(list(M), rel=1e-12, abs=1e-12)
    # a pitch-up deflection (alpha_T < 0) of the jets aft of the C.G. pitches the nose up
    sv_up = {**sv, "alpha_T_L": -0.2, "alpha_T_R": -0.2, "beta_T": 0.0}
    up = simulate_fmu(str(built_fmus / "FTVNozzle.fmu"), stop_time=0.02,
                      start_values={**sv_up, "thrust_turned": turned}, output=["M_y"])  # fmt: skip
    assert float(up["M_y"][-1]) > 0.0
    # secondary mass flow = ratio x primary flow
    assert _last(r, ["mdot_s_L", "mdot_s_R"]) == pytest.approx([0.04, 0.019], rel=1e-12)


@pytest.mark.parametrize("model", ["CoflowMapQuadratic", "CoflowMapTabulated"])
def test_coflow_maps_are_the_seed_quadratic(built_fmus, vehicle, seed_quadratic, model):
    """Both maps against the seed's quadratic written out in conftest: the quadratic FMU to
    round-off, with no thrust loss; the tabulated FMU (PCHIP through samples of it) to
    0.05 deg, with the table's thrust loss 1 - loss (delta/delta_max)^2 of each slot.
    Slots superpose: ms_total = |pitch| + |yaw|, thrust ratios multiply."""
    delta, _ = seed_quadratic
    names = ["alpha_T_L", "alpha_T_R", "beta_T", "thrust_ratio_L", "thrust_ratio_R",
             "ms_total_L", "ms_total_R"]  # fmt: skip
    loss = vehicle.si("coflow.turned_thrust_loss") if model == "CoflowMapTabulated" else 0.0
    dmax = vehicle.si("coflow.delta_max")

    def tr(d):
        return 1.0 - loss * (d / dmax) ** 2

    for pL, pR, y in ((-0.1386, 0.05, 0.02), (0.2, -0.008, -0.12), (0.3, 0.0, 0.0112)):
        r = simulate_fmu(
            str(built_fmus / f"{model}.fmu"),
            stop_time=0.02,
            output=names,
            start_values={"ms_pitch_L": pL, "ms_pitch_R": pR, "ms_yaw": y},
        )
        dL, dR, dy = delta(pL), delta(pR), delta(y)
        tol = 1e-12 if loss == 0.0 else 0.05 * math.pi / 180
        got = _last(r, names)
        assert got[:3] == pytest.approx([dL, dR, dy], rel=1e-12, abs=tol)
        assert got[3:5] == pytest.approx([tr(dL) * tr(dy), tr(dR) * tr(dy)], abs=1e-12 + loss / 100)
        assert got[5:] == pytest.approx([abs(pL) + abs(y), abs(pR) + abs(y)], rel=1e-15)


def _bleed_inputs(h=300.0, V=70.0):
    return {"ms_total_L": 0.12, "ms_total_R": 0.05, "h": h, "V": V, "spool_L": 0.9,
            "spool_R": 0.85, "mdot_p_L": 0.4, "mdot_p_R": 0.38}  # fmt: skip


def test_external_air_costs_no_thrust_and_its_compressor_power_is_the_hand_formula(
    built_fmus, vehicle
):
    """External supply: no engine penalty; the electric compressor lifts ms = r mp from the
    intake total state (Tt0, pt0) to the primary nozzle's total pressure pt5 at eta:
    P = ms cp Tt0 ((pt5/pt0)^((g-1)/g) - 1) / eta, summed over both engines (pt5 from the
    exact cycle solve, the only engine number it needs)."""
    sv = _bleed_inputs()
    names = ["thrust_factor_L", "fuel_factor_L", "bleed_fraction_L", "thrust_factor_R",
             "bleed_fraction_R", "supply_power"]  # fmt: skip
    r = simulate_fmu(str(built_fmus / "BleedPenaltyExternal.fmu"), start_values=sv,
                     stop_time=0.02, output=names)  # fmt: skip
    got = dict(zip(names, _last(r, names), strict=True))
    assert [got[n] for n in names[:5]] == [1.0, 1.0, 0.0, 1.0, 0.0]
    T0, p0, _, _ = isa_by_hand(sv["h"])
    V, cp, eta = sv["V"], 1004.5, vehicle.si("secondary_supply.eta_compressor")
    Tt0 = T0 + V * V / (2.0 * cp)
    pt0 = p0 * (Tt0 / T0) ** 3.5
    cyc = TurbojetCycle.from_vehicle(vehicle)
    P = 0.0
    for s in "LR":
        pt5 = cyc.point(sv[f"spool_{s}"], T0, p0, V, exact=True).pt5_Pa
        ms = sv[f"ms_total_{s}"] * sv[f"mdot_p_{s}"]
        P += ms * cp * Tt0 * ((pt5 / pt0) ** (0.4 / 1.4) - 1.0) / eta
    assert got["supply_power"] == pytest.approx(P, rel=1e-3)


def test_engine_bleed_conserves_the_air_and_is_the_bled_cycle(built_fmus, vehicle):
    """Engine bleed: the bled air b x compressor flow is ms_total x the bled engine's own
    primary jet flow (mass conservation through the engine, checked on the exact cycle
    solve, not the tables the FMU reads), and the thrust and fuel factors are the bled
    engine over the unbled one at the same spool command and turbine entry temperature."""
    sv = _bleed_inputs()
    names = ["thrust_factor_L", "fuel_factor_L", "bleed_fraction_L", "thrust_factor_R",
             "fuel_factor_R", "bleed_fraction_R", "supply_power"]  # fmt: skip
    r = simulate_fmu(str(built_fmus / "BleedPenaltyEngine.fmu"), start_values=sv,
                     stop_time=0.02, output=names)  # fmt: skip
    got = dict(zip(names, _last(r, names), strict=True))
    assert got["supply_power"] == 0.0
    T0, p0, _, _ = isa_by_hand(sv["h"])
    cyc = TurbojetCycle.from_vehicle(vehicle)
    for s in "LR":
        N, b = sv[f"spool_{s}"], got[f"bleed_fraction_{s}"]
        bled = cyc.point(N, T0, p0, sv["V"], b, exact=True)
        clean = cyc.point(N, T0, p0, sv["V"], exact=True)
        # mass: compressor = primary jet - fuel + bled; bled = r x primary jet
        assert bled.mdot_air_kg_s == pytest.approx(
            bled.mdot_primary_kg_s - bled.mdot_fuel_kg_s + bled.mdot_bleed_kg_s, rel=1e-12
        )
        assert b * bled.mdot_air_kg_s == pytest.approx(
            sv[f"ms_total_{s}"] * bled.mdot_primary_kg_s, rel=1e-3
        )
        assert bled.TIT_K == pytest.approx(clean.TIT_K, rel=1e-12)  # constant TIT
        assert got[f"thrust_factor_{s}"] == pytest.approx(bled.thrust_N / clean.thrust_N, rel=1e-3)
        assert got[f"fuel_factor_{s}"] == pytest.approx(
            bled.mdot_fuel_kg_s / clean.mdot_fuel_kg_s, rel=1e-3
        )
    assert got["thrust_factor_L"] < 0.8  # bleeding 12 % of the primary flow costs real thrust


def test_twin_engine_spool_is_the_first_order_lag_in_closed_form(built_fmus, vehicle):
    """N(t) = Nc + (N0 - Nc) exp(-t/tau), Nc = idle + throttle (1 - idle), with tau and the
    idle speed from engine.toml (not MicroJet.spool_response)."""
    sv = {"throttle_L": 1.0, "throttle_R": 0.3, "start_steady": False, "spool_L_0": 0.5,
          "spool_R_0": 0.8, "h": 0.0, "V": 50.0}  # fmt: skip
    r = simulate_fmu(str(built_fmus / "TwinEngine.fmu"), start_values=sv, stop_time=2.0,
                     output_interval=0.01, output=["spool_L", "spool_R"])  # fmt: skip
    tau = vehicle.si("engine.tau_spool")
    idle = vehicle.value("engine.N_idle") / vehicle.value("engine.N_max")
    t = np.asarray(r["time"])
    for s, N0, thr in (("L", 0.5, 1.0), ("R", 0.8, 0.3)):
        Nc = idle + thr * (1.0 - idle)
        assert np.asarray(r[f"spool_{s}"]) == pytest.approx(
            Nc + (N0 - Nc) * np.exp(-t / tau), abs=1e-12
        )


def test_twin_engine_closes_the_cycle_balances(built_fmus, vehicle, hand_cycle_sls):
    """Max RPM at sea-level static: the FMU's thrust and EGT are the hand-written cycle at
    the FMU's own air and fuel flows (energy: combustor, shaft, nozzle). In flight with
    bleed: the air is conserved (primary jet = compressor - bled + fuel, bled = b x
    compressor) and the ram drag is the intake flow times V."""
    out = ["thrust_L", "EGT_L", "mdot_c_L", "mdot_p_L", "fuel_flow_L", "mdot_bleed_L",
           "ram_drag_L", "thrust_R", "mdot_c_R", "mdot_p_R", "fuel_flow_R", "mdot_bleed_R",
           "ram_drag_R", "fuel_flow"]  # fmt: skip
    # the spools steady at the throttle (start_steady; the FMU's start is the trim's spools)
    sv = {"throttle_L": 1.0, "throttle_R": 1.0, "h": 0.0, "V": 0.0, "start_steady": True}
    r = simulate_fmu(str(built_fmus / "TwinEngine.fmu"), start_values=sv, stop_time=0.02,
                     output=out)  # fmt: skip
    g = dict(zip(out, _last(r, out), strict=True))
    eta_b = TurbojetCycle.from_vehicle(vehicle).cal.eta_b  # the calibrated combustor
    TIT, EGT, pt5, Ve, F = hand_cycle_sls(g["mdot_c_L"], g["fuel_flow_L"], eta_b)
    assert g["thrust_L"] == pytest.approx(F, rel=1e-6)
    assert g["EGT_L"] == pytest.approx(EGT, rel=1e-6)
    assert g["mdot_p_L"] == pytest.approx(g["mdot_c_L"] + g["fuel_flow_L"], rel=1e-12)
    # in flight, 10 % bled from the left engine, with the factors of the bled engine from the
    # exact cycle solve (the bleed penalty's job; the FMU takes them as inputs)
    T0, p0, _, _ = isa_by_hand(800.0)
    N_L = 1.0 / 3.0 + 0.8 * 2.0 / 3.0
    cyc = TurbojetCycle.from_vehicle(vehicle)
    bled = cyc.point(N_L, T0, p0, 60.0, 0.1, exact=True)
    clean = cyc.point(N_L, T0, p0, 60.0, exact=True)
    sv = {"throttle_L": 0.8, "throttle_R": 0.9, "h": 800.0, "V": 60.0, "start_steady": True,
          "bleed_fraction_L": 0.1, "bleed_fraction_R": 0.0,
          "thrust_factor_L": bled.thrust_N / clean.thrust_N,
          "fuel_factor_L": bled.mdot_fuel_kg_s / clean.mdot_fuel_kg_s}  # fmt: skip
    r = simulate_fmu(str(built_fmus / "TwinEngine.fmu"), start_values=sv, stop_time=0.02,
                     output=out)  # fmt: skip
    g = dict(zip(out, _last(r, out), strict=True))
    for s in "LR":
        mc, mb, mf = g[f"mdot_c_{s}"], g[f"mdot_bleed_{s}"], g[f"fuel_flow_{s}"]
        assert mb == pytest.approx(sv[f"bleed_fraction_{s}"] * mc, rel=1e-12, abs=0.0)
        assert g[f"mdot_p_{s}"] == pytest.approx(mc - mb + mf, rel=5e-4)
        assert g[f"ram_drag_{s}"] == pytest.approx(mc * 60.0, rel=1e-15)
    assert g["mdot_c_L"] == pytest.approx(bled.mdot_air_kg_s, rel=5e-4)
    assert g["thrust_L"] == pytest.approx(bled.thrust_N, abs=2e-4 * 190.0)
    assert g["fuel_flow"] == pytest.approx(g["fuel_flow_L"] + g["fuel_flow_R"], rel=1e-15)


_STATE = ["u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "p_N", "p_E", "h"]


def _airframe(built_fmus, x0, loads, stop=0.0, **kw):
    sv = {f"{n}_0": x for n, x in zip(_STATE, x0, strict=True)}
    sv.update(loads)
    out = _STATE + [f"der_{n}" for n in _STATE] + ["n_x", "n_y", "n_z", "alpha", "beta", "V",
                                                   "Mach", "qbar", "gamma"]  # fmt: skip
    r = simulate_fmu(str(built_fmus / "Airframe.fmu"), start_values=sv, stop_time=max(stop, 0.01),
                     step_size=0.01, output_interval=0.01, output=out, **kw)  # fmt: skip
    return r


X0 = [75.0, 1.0, 3.0, 0.02, 0.05, -0.01, 0.05, 0.08, 0.2, 0.0, 0.0, 400.0]


def test_airframe_is_the_rigid_body_in_closed_form(built_fmus, vehicle):
    """At one state (t = 0): the air data from the state and the ISA by hand; the force
    equations of seed eq. 4 with the FMU's own load factor n = (aero + propulsive force)/(m g)
    (u' = r v - q w - g sin(theta) + g n_x, ...); the Euler-angle and navigation kinematics
    (seed eqs. 6, 7) written out; and a propulsive moment step changes p', q', r' by exactly
    I^-1 dM (the inertia of airframe.toml; aero forces do not depend on the moments)."""
    loads = {"F_x": 110.0, "F_z": -25.0, "M_y": 18.0, "M_z": 0.5}
    r = _airframe(built_fmus, X0, loads)
    y = {k: float(np.asarray(r[k])[0]) for k in r.dtype.names}
    u, v, w, p, q, rr, phi, th, psi, _, _, h = X0
    T, _, rho, a = isa_by_hand(h)
    V = math.sqrt(u * u + v * v + w * w)
    assert (y["V"], y["alpha"], y["beta"]) == pytest.approx(
        (V, math.atan2(w, u), math.asin(v / V)), rel=1e-12)  # fmt: skip
    assert (y["Mach"], y["qbar"]) == pytest.approx((V / a, 0.5 * rho * V * V), rel=1e-9)
    g = vehicle.si("mass.g0")
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    assert y["der_u"] == pytest.approx(rr * v - q * w - g * st + g * y["n_x"], rel=1e-12)
    assert y["der_v"] == pytest.approx(p * w - rr * u + g * sf * ct + g * y["n_y"], rel=1e-12)
    assert y["der_w"] == pytest.approx(q * u - p * v + g * cf * ct - g * y["n_z"], rel=1e-12)
    assert y["der_phi"] == pytest.approx(p + (q * sf + rr * cf) * st / ct, rel=1e-12)
    assert y["der_theta"] == pytest.approx(q * cf - rr * sf, rel=1e-12)
    assert y["der_psi"] == pytest.approx((q * sf + rr * cf) / ct, rel=1e-12)
    # navigation: the body velocity rotated to north-east-up by the Euler angles
    c = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    c = c @ np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    c = c @ np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    ned = c @ np.array([u, v, w])
    assert [y["der_p_N"], y["der_p_E"], y["der_h"]] == pytest.approx(
        [ned[0], ned[1], -ned[2]], rel=1e-12)  # fmt: skip
    assert math.sin(y["gamma"]) == pytest.approx(y["der_h"] / V, rel=1e-12)
    # a moment step: I [dp', dq', dr'] = dM, I with the product of inertia Ixz (seed eq. 1)
    dM = np.array([3.0, -5.0, 2.0])
    r2 = _airframe(built_fmus, X0, {**loads, "M_x": dM[0], "M_y": 18.0 + dM[1], "M_z": 0.5 + dM[2]})
    y2 = {k: float(np.asarray(r2[k])[0]) for k in r2.dtype.names}
    Ixx, Iyy, Izz, Ixz = (vehicle.si(f"inertia.{k}") for k in ("Ixx", "Iyy", "Izz", "Ixz"))
    inertia = np.array([[Ixx, 0.0, -Ixz], [0.0, Iyy, 0.0], [-Ixz, 0.0, Izz]])
    d_rates = [y2[f"der_{n}"] - y[f"der_{n}"] for n in "pqr"]
    assert d_rates == pytest.approx(list(np.linalg.solve(inertia, dM)), rel=1e-9, abs=1e-13)
    for n in ("u", "v", "w", "phi", "theta", "psi", "h"):
        assert y2[f"der_{n}"] == y[f"der_{n}"]


def test_airframe_integrates_its_own_derivatives(built_fmus):
    """Over 1 s the state moves by the integral of the derivatives the FMU reports
    (Simpson's rule over the 10 ms outputs, a second integrator): RK4 inside the FMU and
    the quadrature agree to O(h^4), here 2e-7 of max|x'| x 1 s (halving the step divides
    the gap by about 16)."""
    r = _airframe(built_fmus, X0, {"F_x": 110.0, "F_z": -25.0, "M_y": 18.0, "M_z": 0.5},
                  stop=1.0)  # fmt: skip
    t = np.asarray(r["time"])
    assert len(t) == 101
    from scipy.integrate import simpson

    for n in _STATE:
        x, dx = np.asarray(r[n]), np.asarray(r[f"der_{n}"])
        gap = x[-1] - x[0] - simpson(dx, x=t)
        assert abs(gap) <= 5e-7 * np.max(np.abs(dx)), (n, gap)


def test_airframe_step_is_rk4_of_its_derivatives_whether_or_not_the_host_reads_them(
    built_fmus, tmp_path, vehicle
):
    """The FMU's step takes RK4's first stage from the derivatives it computed for the
    host's read at the communication point: a host that reads every output before each
    step and one that reads nothing get bit-identical states, and both are RK4 of the
    airframe model written out here (a second integrator loop over the same model)."""
    from ftv.core.models.airframe import Airframe

    loads = {"F_x": 110.0, "F_z": -25.0, "M_y": 18.0, "M_z": 0.5}
    fmu = built_fmus / "Airframe.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    runs = []
    for k, reads in enumerate((True, False)):
        d = extract(str(fmu), unzipdir=str(tmp_path / f"a{k}"))
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName=f"a{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)  # fmt: skip
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.setReal([vr[f"{n}_0"] for n in _STATE], X0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.setReal([vr[n] for n in loads], list(loads.values()))
        for i in range(20):
            if reads:
                s.getReal(outs)
            s.doStep(0.01 * i, 0.01)
        runs.append(s.getReal([vr[n] for n in _STATE]))
        s.terminate()
        s.freeInstance()
    assert runs[0] == runs[1]
    # RK4 written out here over the reference right-hand side (Airframe.evaluate); the FMU
    # steps on the plain-float one (airframe_fast.FastAirframe), equal to it within
    # round-off (1e-13 of the summed terms, tests/test_airframe_fast.py): after 20 steps
    # the states agree to 1e-12 relative (1e-12 absolute for those near 0)
    core = Airframe.from_vehicle(vehicle)
    f, m = (loads["F_x"], 0.0, loads["F_z"]), (0.0, loads["M_y"], loads["M_z"])
    x, h = list(X0), 0.01
    for _ in range(20):
        k1 = core.evaluate(x, f, m).xdot
        k2 = core.evaluate([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], f, m).xdot
        k3 = core.evaluate([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], f, m).xdot
        k4 = core.evaluate([a + h * b for a, b in zip(x, k3, strict=True)], f, m).xdot
        x = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
             for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]  # fmt: skip
    assert runs[0] == pytest.approx(x, rel=1e-12, abs=1e-12)
    assert runs[0] != X0  # the flight moved


def test_controls_time_table(built_fmus):
    r = simulate_fmu(str(built_fmus / "Controls.fmu"), stop_time=2.0, output_interval=0.5,
                     start_values={"throttle_L_cmd": 0.7,
                                   "schedule": "1.0 0.5 0.6 -0.1 -0.1 0.02"})  # fmt: skip
    assert list(r["throttle_L"]) == [0.7, 0.7, 0.5, 0.5, 0.5]
    assert list(r["ms_yaw"]) == [0.0, 0.0, 0.02, 0.02, 0.02]


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_rolls_back_exactly(built_fmus, model, tmp_path):
    fmu = built_fmus / f"{model}.fmu"
    md = read_model_description(str(fmu))
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]  # fmt: skip
    d = extract(str(fmu), unzipdir=str(tmp_path / model))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="x")  # fmt: skip
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    t = 0.0
    for _ in range(3):
        s.doStep(t, 0.01)
        t += 0.01
    state = s.getFMUstate()
    a = []
    for k in range(5):
        s.doStep(t + k * 0.01, 0.01)
        a.append(s.getReal(outs))
    s.setFMUstate(state)
    b = []
    for k in range(5):
        s.doStep(t + k * 0.01, 0.01)
        b.append(s.getReal(outs))
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    assert np.array_equal(np.array(a), np.array(b))


def test_real_fmus_run_in_a_venv_with_only_numpy_scipy_fmpy(built_fmus, tmp_path, clean_venv):
    py = clean_venv
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent("""
        import importlib.util, sys
        from fmpy import simulate_fmu
        assert importlib.util.find_spec("pythonfmu") is None
        assert importlib.util.find_spec("ftv") is None
        a = simulate_fmu(sys.argv[1], stop_time=0.5, start_values={"F_x": 100.0})
        e = simulate_fmu(sys.argv[2], stop_time=0.5, start_values={"throttle_L": 1.0})
        print(repr(float(a["u"][-1])), repr(float(e["thrust_L"][-1])))
    """))  # fmt: skip
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["FTV_FMU_CACHE"] = str(tmp_path / "cache")
    run = subprocess.run([py, "-I", script, built_fmus / "Airframe.fmu",
                          built_fmus / "TwinEngine.fmu"], capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr
    u, thrust = (float(x) for x in run.stdout.split())
    assert math.isfinite(u) and 70.0 < u < 90.0
    assert thrust > 100.0  # spooling up to max RPM
