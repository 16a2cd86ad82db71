"""Micro-jet cycle and engine: the design point by a hand-written cycle, the seed Table 1
calibration targets (regression checks), conservation, hand formulas, monotonicity, spool
dynamics (closed form), inverse map, errors."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ftv.core.environment.atmosphere import isa
from ftv.core.propulsion.cycle import (
    CycleOperatingError,
    CycleRangeError,
    TurbojetCycle,
)
from ftv.core.propulsion.engine import EngineInputError, MicroJet, ThrustRangeError


@pytest.fixture(scope="module")
def cycle(vehicle):
    return TurbojetCycle.from_vehicle(vehicle)


@pytest.fixture(scope="module")
def engine(vehicle):
    return MicroJet.from_vehicle(vehicle)


# --- design point -------------------------------------------------------------------------
def test_design_point_is_the_hand_cycle(cycle, hand_cycle_sls):
    """Given the two numbers the calibration solves for (intake air flow, combustion
    efficiency) and the seed's fuel flow, the hand-written cycle gives the code's TIT, EGT,
    turbine-exit pressure and thrust."""
    r = cycle.design_point()
    ma, mf = r.mdot_air_kg_s, r.mdot_fuel_kg_s
    TIT, EGT, pt5, Ve, F = hand_cycle_sls(ma, mf, cycle.cal.eta_b)
    assert r.TIT_K == pytest.approx(TIT, rel=1e-12)
    assert r.EGT_K == pytest.approx(EGT, rel=1e-12)
    assert r.pt5_Pa == pytest.approx(pt5, rel=1e-10)
    assert r.Ve_m_s == pytest.approx(Ve, rel=1e-10)
    assert r.thrust_N == pytest.approx(F, rel=1e-10)
    assert pt5 / 101325.0 < ((7.0 / 3.0) / 2.0) ** 4.0  # below the critical ratio: unchoked
    assert not r.nozzle_choked
    # a physical combustor (eta_b <= 1; 0.72 here, low as micro-jet combustors are) and a
    # TIT a small uncooled turbine survives
    assert 0.5 < cycle.cal.eta_b <= 1.0 and EGT < TIT < 1300.0
    assert abs(r.match_residual) < 1e-12


@pytest.mark.regression
def test_regression_design_point_hits_seed_table_1(cycle):
    """Regression, not validation: the calibration solves intake flow and combustion
    efficiency so that max RPM SLS gives the seed Table 1 thrust and EGT at its fuel flow."""
    r = cycle.design_point()
    assert r.thrust_N == pytest.approx(190.0, rel=1e-9)
    assert r.mdot_fuel_kg_s * 6.0e4 == pytest.approx(640.0, rel=1e-12)  # g/min
    assert r.EGT_K == pytest.approx(973.0, rel=1e-9)


def test_fast_path_equals_exact_at_design(cycle, engine, sls):
    a = engine.steady(1.0, *sls, 0.0)
    b = cycle.design_point()
    assert a.thrust_N == pytest.approx(b.thrust_N, rel=1e-9)
    assert a.mdot_fuel_kg_s == pytest.approx(b.mdot_fuel_kg_s, rel=1e-9)


@pytest.mark.regression
def test_regression_idle_point_is_the_data_sheet_idle(cycle, vehicle, sls):
    """Regression: the running-line flow exponent is solved so that idle (36,000 rpm) gives
    the data sheet's idle thrust."""
    d = cycle.design
    r = cycle.point(d.idle_fraction, *sls, 0.0, exact=True)
    assert r.thrust_N == pytest.approx(vehicle.si("engine.thrust_idle"), rel=1e-9)
    assert r.EGT_K < 973.0
    assert 1.0 < cycle.cal.flow_exponent < 2.0


# --- conservation -------------------------------------------------------------------------
POINTS = [
    (1.0, 288.15, 101325.0, 0.0, 0.0),
    (0.6, 288.15, 101325.0, 80.0, 0.0),
    (0.9, 278.4, 84560.0, 120.0, 0.0),
    (1.0, 288.15, 101325.0, 0.0, 0.1386),
    (0.85, 270.0, 95000.0, 100.0, 0.2),
    (1.06, 263.15, 90000.0, 0.55 * math.sqrt(1.4 * 287.0 * 263.15), 0.0),  # choked nozzle
]


@pytest.mark.parametrize("N, T0, p0, V, b", POINTS)
@pytest.mark.parametrize("exact", [False, True])
def test_mass_and_energy_balances_close(cycle, vehicle, N, T0, p0, V, b, exact):
    r = cycle.point(N, T0, p0, V, b, exact=exact)
    cpa, cpg = vehicle.si("cycle.cp_air"), vehicle.si("cycle.cp_gas")
    TL, LHV = vehicle.si("cycle.T_LHV"), vehicle.si("cycle.LHV")
    eta_m = vehicle.si("cycle.eta_m")
    eta_b = cycle.cal.eta_b
    ma, mb, mf, mp = r.mdot_air_kg_s, r.mdot_bleed_kg_s, r.mdot_fuel_kg_s, r.mdot_primary_kg_s
    # mass: compressor flow = bleed + core; turbine and nozzle flow = core + fuel
    st = r.stations
    assert abs(st["3"]["mdot_kg_s"] - st["bleed"]["mdot_kg_s"] - st["31"]["mdot_kg_s"]) <= 1e-12
    assert abs(st["e"]["mdot_kg_s"] - (st["31"]["mdot_kg_s"] + mf)) <= 1e-9 * mp
    assert st["e"]["mdot_kg_s"] == pytest.approx(
        r.Ae_m2 * r.pe_Pa / (287.0 * r.Te_K) * r.Ve_m_s, rel=2e-3
    )  # continuity at the exit (R_gas = cp_g (g-1)/g = 287.0 J/(kg K))
    assert mb == pytest.approx(b * ma, rel=1e-12, abs=0.0)
    # energy: free stream + heat released = bleed + jet + mechanical loss (h = cp (T - T_LHV))
    e_in = ma * (cpa * (T0 - TL) + 0.5 * V * V) + eta_b * mf * LHV
    e_out = (
        mb * cpa * (r.Tt3_K - TL)
        + mp * (cpg * (r.Te_K - TL) + 0.5 * r.Ve_m_s**2)
        + (r.turbine_power_W - r.compressor_power_W)
    )
    scale = ma * cpa * r.Tt2_K + eta_b * mf * LHV
    assert abs(e_in - e_out) <= 1e-9 * scale
    # shaft: compressor power = eta_m * turbine power, each from its own stations
    assert r.compressor_power_W == pytest.approx(ma * cpa * (r.Tt3_K - r.Tt2_K), rel=1e-12)
    assert r.turbine_power_W == pytest.approx(mp * cpg * (r.TIT_K - r.EGT_K), rel=1e-12)
    assert abs(eta_m * r.turbine_power_W - r.compressor_power_W) <= 1e-9 * r.compressor_power_W
    # turbine entry temperature held with bleed (seed: constant TIT)
    if b:
        r0 = cycle.point(N, T0, p0, V, 0.0, exact=exact)
        assert r.TIT_K == pytest.approx(r0.TIT_K, rel=1e-12)
        assert r.N_frac < N
    # the tabulated operating point sits on the matched nozzle area
    assert abs(r.match_residual) < (3e-4 if not exact else 1e-9)


def test_choked_point_is_choked(cycle):
    r = cycle.point(*POINTS[-1])
    assert r.nozzle_choked
    crit = (2.0 / (1.0 + 4.0 / 3.0)) ** 4.0  # (2/(g+1))^(g/(g-1)), g = 4/3
    assert r.pe_Pa == pytest.approx(r.pt5_Pa * crit, rel=1e-12)


# --- hand formulas ------------------------------------------------------------------------
@pytest.mark.parametrize("N, TIT, V", [(1.0, 1148.0, 0.0), (1.0, 1400.0, 150.0)])
def test_ideal_jet_velocity_by_hand(cycle, vehicle, sls, N, TIT, V):
    r = cycle.chain(N, TIT, *sls, V)
    cpg, g = vehicle.si("cycle.cp_gas"), vehicle.si("cycle.gamma_gas")
    Rg = cpg * (g - 1.0) / g
    Te = r.EGT_K * (r.pe_Pa / r.pt5_Pa) ** ((g - 1.0) / g)
    assert r.Te_K == pytest.approx(Te, rel=1e-12)
    assert r.Ve_m_s == pytest.approx(math.sqrt(2.0 * cpg * (r.EGT_K - r.Te_K)), rel=1e-12)
    if r.nozzle_choked:  # sonic exit: Ve = sqrt(g R Te)
        assert r.Ve_m_s == pytest.approx(math.sqrt(g * Rg * r.Te_K), rel=1e-12)
    else:
        assert r.pe_Pa == r.p0_Pa
    # net thrust by hand
    F = r.mdot_primary_kg_s * r.Ve_m_s - r.mdot_air_kg_s * r.V0_m_s + (r.pe_Pa - r.p0_Pa) * r.Ae_m2
    assert r.thrust_N == pytest.approx(F, rel=1e-12)


def test_compressor_by_hand(cycle, vehicle):
    r = cycle.design_point()
    k = 0.4 / 1.4
    eta_c = vehicle.si("cycle.eta_c")
    assert r.Tt3_K == pytest.approx(288.15 * (1.0 + (4.0**k - 1.0) / eta_c), rel=1e-12)
    assert r.pt2_Pa == pytest.approx(101325.0 * (1.0 - vehicle.si("cycle.dp_intake")), rel=1e-12)
    assert r.pt3_Pa == pytest.approx(4.0 * r.pt2_Pa, rel=1e-12)


# --- tabulated vs exact -------------------------------------------------------------------
def test_tables_reproduce_exact_matching(cycle):
    rng = np.random.default_rng(7)
    n_ok = 0
    for _ in range(60):
        N = rng.uniform(0.34, 1.0)
        T0 = rng.uniform(263.0, 313.0)
        p0 = rng.uniform(84000.0, 101325.0)
        V = rng.uniform(0.0, 0.5) * math.sqrt(1.4 * 287.0 * T0)
        b = rng.choice([0.0, rng.uniform(0.0, 0.2)])
        try:
            a = cycle.point(N, T0, p0, V, b)
        except CycleOperatingError:
            continue
        e = cycle.point(N, T0, p0, V, b, exact=True)
        n_ok += 1
        assert abs(a.match_residual) < 5e-4
        assert a.thrust_N == pytest.approx(e.thrust_N, abs=2e-4 * 190.0)
        assert a.mdot_fuel_kg_s == pytest.approx(e.mdot_fuel_kg_s, rel=2e-4)
        assert a.EGT_K == pytest.approx(e.EGT_K, rel=1e-4)
    assert n_ok > 40


# --- monotonicity -------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.0, 1500.0])
@pytest.mark.parametrize("mach", [0.0, 0.1, 0.235, 0.35, 0.4])
def test_thrust_strictly_increasing_in_throttle(engine, h, mach):
    at = isa(h)
    V = mach * at.a_m_s
    F = [engine.steady(t, at.T_K, at.p_Pa, V).thrust_N for t in np.linspace(0.0, 1.0, 401)]
    assert np.all(np.diff(F) > 0.0)


@pytest.mark.parametrize("V", [0.0, 80.0, 120.0])
@pytest.mark.parametrize("throttle", [0.3, 0.7, 1.0])
def test_thrust_decreases_with_altitude(engine, V, throttle):
    F = []
    for h in np.linspace(0.0, 1500.0, 7):
        at = isa(h)
        F.append(engine.steady(throttle, at.T_K, at.p_Pa, V).thrust_N)
    assert np.all(np.diff(F) < 0.0)


def test_thrust_smooth_in_throttle(engine, sls):
    # C2 spline: second differences are small and vary smoothly (no kinks)
    t = np.linspace(0.05, 0.95, 181)
    F = np.array([engine.steady(x, *sls, 80.0).thrust_N for x in t])
    d2 = np.diff(F, 2)
    assert np.max(np.abs(np.diff(d2))) < 1e-2 * np.max(np.abs(d2))


# --- spool dynamics -----------------------------------------------------------------------
def test_spool_dynamics_first_order_closed_form(engine, vehicle):
    """dN/dt = (N_cmd - N)/tau integrated numerically is the first-order step response
    N(t) = Nc + (N0 - Nc) exp(-t/tau), with tau and the linear idle..max schedule
    N_cmd = N_idle/N_max + throttle (1 - N_idle/N_max) taken from engine.toml."""
    tau = vehicle.si("engine.tau_spool")
    idle = vehicle.value("engine.N_idle") / vehicle.value("engine.N_max")
    N0, thr = idle, 0.8
    Nc = idle + thr * (1.0 - idle)
    sol = solve_ivp(lambda t, y: [engine.spool_derivative(y[0], thr)], (0.0, 5.0), [N0],
                    rtol=1e-11, atol=1e-13, dense_output=True)  # fmt: skip
    for t in (0.1, tau, 2.0, 5.0):
        exact = Nc + (N0 - Nc) * math.exp(-t / tau)
        assert sol.sol(t)[0] == pytest.approx(exact, abs=1e-9)
        assert engine.spool_response(N0, thr, t) == pytest.approx(exact, rel=1e-15)
    # one time constant covers 1 - 1/e of the step
    frac = (sol.sol(tau)[0] - N0) / (Nc - N0)
    assert frac == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    assert engine.spool_derivative(Nc, thr) == 0.0


def test_throttle_schedule(engine):
    """Throttle 0 is idle (36,000 of 108,000 rpm, engine.toml), 1 is max RPM, linear between."""
    for t in (0.0, 0.25, 0.37, 1.0):
        assert engine.N_cmd(t) == pytest.approx(1.0 / 3.0 + t * 2.0 / 3.0, rel=1e-14)
        assert engine.throttle_for_N(1.0 / 3.0 + t * 2.0 / 3.0) == pytest.approx(t, abs=1e-14)


def test_outputs_follow_the_spool_state_not_the_throttle(engine, cycle):
    """The engine's outputs at a spool speed are the cycle at that speed: at the throttle's
    steady speed they are the steady point, in a transient (spool lagging) the cycle's
    point at the lagging speed, lower in thrust and fuel."""
    thr, amb = 0.6, (278.4, 84560.0, 90.0)
    s = engine.steady(thr, *amb)
    o = engine.outputs(engine.N_cmd(thr), *amb)
    assert (o.thrust_N, o.mdot_p_kg_s, o.mdot_fuel_kg_s, o.EGT_K) == (
        s.thrust_N, s.mdot_primary_kg_s, s.mdot_fuel_kg_s, s.EGT_K)  # fmt: skip
    lag = engine.outputs(0.7, *amb)
    c = cycle.point(0.7, *amb, exact=True)
    assert lag.thrust_N == pytest.approx(c.thrust_N, abs=2e-4 * 190.0)
    assert lag.mdot_fuel_kg_s == pytest.approx(c.mdot_fuel_kg_s, rel=2e-4)
    assert lag.thrust_N < o.thrust_N and lag.mdot_fuel_kg_s < o.mdot_fuel_kg_s


# --- inverse map --------------------------------------------------------------------------
@pytest.mark.parametrize("V", [0.0, 80.0, 120.0])
def test_throttle_for_thrust_is_exact_inverse(engine, V, sls):
    F_lo, F_hi = engine.thrust_range(*sls, V)
    for F in np.linspace(F_lo, F_hi, 9):
        t = engine.throttle_for_thrust(float(F), *sls, V)
        assert 0.0 <= t <= 1.0
        assert engine.steady(t, *sls, V).thrust_N == pytest.approx(F, abs=1e-9)
    for t in (0.0, 0.2, 0.55, 0.9, 1.0):
        F = engine.steady(t, *sls, V).thrust_N
        assert engine.throttle_for_thrust(F, *sls, V) == pytest.approx(t, abs=1e-10)


def test_throttle_for_thrust_beyond_max_raises(engine, sls):
    with pytest.raises(ThrustRangeError, match=r"above the engine's max-RPM thrust"):
        engine.throttle_for_thrust(200.0, *sls, 0.0)
    with pytest.raises(ThrustRangeError, match=r"below the lowest thrust"):
        engine.throttle_for_thrust(1.0, *sls, 0.0)
    assert issubclass(ThrustRangeError, ValueError)


# --- errors -------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [float("nan"), -0.01, 1.01, float("inf"), None])
def test_bad_throttle_raises_naming_value_and_range(engine, bad, sls):
    with pytest.raises(EngineInputError) as exc:
        engine.steady(bad, *sls, 0.0)
    msg = str(exc.value)
    assert repr(bad) in msg and "[0, 1]" in msg
    assert isinstance(exc.value, ValueError)
    with pytest.raises(EngineInputError):
        engine.spool_derivative(0.5, bad)


def test_cycle_range_errors(cycle):
    with pytest.raises(CycleRangeError, match="Mach"):
        cycle.point(1.0, 288.15, 101325.0, 250.0)
    with pytest.raises(CycleRangeError, match="negative"):
        cycle.point(1.0, 288.15, 101325.0, -1.0)
    with pytest.raises(CycleRangeError, match="bleed fraction"):
        cycle.point(1.0, 288.15, 101325.0, 0.0, 13.86)
    with pytest.raises(CycleRangeError, match="corrected speed"):
        cycle.point(0.1, 288.15, 101325.0, 0.0)
    with pytest.raises(CycleRangeError, match="finite"):
        cycle.point(float("nan"), 288.15, 101325.0, 0.0)


def test_windmilling_and_unsustainable_bleed_raise(cycle):
    with pytest.raises(CycleOperatingError, match="windmills"):
        cycle.point(1.0 / 3.0, 288.15, 101325.0, 0.58 * 340.3)
    with pytest.raises(CycleOperatingError, match="not sustainable"):
        cycle.point(0.4, 288.15, 101325.0, 0.0, 0.3)
