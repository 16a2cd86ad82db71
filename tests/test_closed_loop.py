"""Closed-loop flight (issue 16): the autopilot's design checked through the FMU system,
steps in the commanded speed, altitude and bank, and missions with their sizing.

Independent references: the design's own linear model with the outer loops closed
analytically (ftv.autopilot.design.outer_loop_model) against finite differences through
the FMUs; the open-loop trim's secondary flow (ftv trim) times the duration of a steady
segment; sums and maxima of the segments; the co-flow map's closed form at the
dead-zone edge.
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from ftv.core.autopilot import (
    CHANNELS,
    DEFAULT_SCHEDULE_FILE,
    AutopilotLaw,
    GainSchedule,
    Measurements,
    OuterLoops,
    References,
    ScheduleError,
)
from ftv.mission.spec import MissionError, parse_mission

#: stated closed-loop margin: every eigenvalue at least this far left of the imaginary
#: axis at every design point, altitude and heading holds engaged (1/s; the slowest mode,
#: the altitude capture at 36 m/s, is at -0.067 1/s: a 15 s time constant)
MARGIN_1_S = 0.05

SIZING_SEGMENT_KEYS = {"name", "duration_s", "secondary_air_kg", "peak_secondary_flow_kg_s",
                       "mean_supply_power_W", "peak_supply_power_W", "extra_fuel_kg",
                       "bleed_out_of_reach_s", "saturated_s"}  # fmt: skip
SIZING_TOTAL_KEYS = {"secondary_air_kg", "peak_secondary_flow_kg_s", "peak_supply_power_W",
                     "tank_air_mass_kg", "tank_volume_L", "tank_loaded_mass_kg",
                     "compressor_battery_mass_kg", "bleed_extra_fuel_kg",
                     "bleed_out_of_reach_s"}  # fmt: skip


@pytest.fixture(scope="module")
def ssp_cl(built_fmus, ssp_default, tmp_path_factory):
    """The test SSP with the closed-loop variants (the shipped gain schedule bound)."""
    from ftv.autopilot.ssp import write_autopilot_ssv, write_closed_loop_variants

    d = tmp_path_factory.mktemp("ssp_closed_loop") / "ssp"
    shutil.copytree(ssp_default, d)
    write_autopilot_ssv(
        d / "resources" / "CTAT_autopilot.ssv",
        DEFAULT_SCHEDULE_FILE.read_text().strip(),
        OuterLoops(),
    )
    write_closed_loop_variants(d, built_fmus)
    return d


@pytest.fixture(scope="module")
def schedule():
    return GainSchedule.from_json(DEFAULT_SCHEDULE_FILE.read_text())


# ------------------------------------------------------------------ the law, no FMI


def _meas(V=80.0, alpha=0.0038, **kw):
    base = dict(u=V * math.cos(alpha), v=0.0, w=V * math.sin(alpha), p=0.0, q=0.0, r=0.0,
                phi=0.0, theta=alpha, psi=0.0, h=0.0, V=V, gamma=0.0, spool_L=0.93,
                spool_R=0.93)  # fmt: skip
    base.update(kw)
    return Measurements(**base)


def test_dead_zone_inverse_makes_the_vector_angle_continuous(schedule):
    """ms = sign(s)(r_dead + |s|): the quadratic map's angle (zero at the dead-zone edge,
    seed Fig. 11) is then continuous in s, with the map's edge gain on both sides."""
    from ftv.core.propulsion.coflow import QuadraticCoflowMap
    from ftv.core.vehicle import load_vehicle

    cmap = QuadraticCoflowMap.from_vehicle(load_vehicle())
    assert schedule.r_dead == pytest.approx(cmap.r_dead, rel=1e-12)
    s_vals = np.linspace(-0.01, 0.01, 41)
    ang = [cmap.deflection(math.copysign(cmap.r_dead + abs(s), s)) if s else 0.0
           for s in s_vals]  # fmt: skip
    jumps = np.abs(np.diff(ang))
    assert np.max(jumps) < 2.0 * cmap.slope(cmap.r_dead + 1e-4) * (s_vals[1] - s_vals[0])


def test_law_saturates_and_holds_its_integrators(schedule):
    """A 30 m/s speed error drives controls to their limits: saturated, the commands at
    the limits, the integrators frozen (conditional integration)."""
    law = AutopilotLaw(schedule)
    ref = References(V_ref=100.0, vertical_mode=0)
    cmd = law.advance(_meas(V=70.0), ref, 0.05)
    assert cmd.saturated and cmd.clipped
    for c in cmd.clipped:
        lim = schedule.throttle_max if c.startswith("throttle") else schedule.r_max
        assert abs(cmd.controls[c]) in (pytest.approx(lim), pytest.approx(schedule.throttle_min))
    assert np.all(law.xi == 0.0)
    # unsaturated: the integrators integrate the errors (V - V_c etc.) times dt
    law2 = AutopilotLaw(schedule)
    cmd2 = law2.advance(_meas(V=80.2), References(V_ref=80.0, vertical_mode=0), 0.05)
    assert not cmd2.saturated
    assert law2.xi[0] == pytest.approx(0.2 * 0.05, rel=1e-9)


def test_law_at_a_design_point_returns_the_trim(schedule):
    """On the trim state of a design point with zero integrators, the law's command is
    that point's trim (the secondary flows through the dead-zone inverse)."""
    k = 3
    V, a = schedule.V[k], schedule.alpha[k]
    m = _meas(V=V, alpha=a, spool_L=schedule.spool[k], spool_R=schedule.spool[k])
    cmd = AutopilotLaw(schedule).command(m, References(V_ref=V, vertical_mode=0))
    for i, c in enumerate(CHANNELS):
        s = schedule.c_trim[k, i]
        want = (
            s
            if c.startswith("throttle")
            else (math.copysign(schedule.r_dead + abs(s), s) if abs(s) >= schedule.s_idle else 0.0)
        )
        assert cmd.controls[c] == pytest.approx(want, abs=1e-9), c


def test_schedule_errors_name_the_fix():
    with pytest.raises(ScheduleError, match="ftv autopilot design"):
        GainSchedule.from_json("")
    with pytest.raises(ScheduleError, match="version"):
        GainSchedule({"version": 99})


def test_mission_file_errors():
    with pytest.raises(MissionError, match=r"thrust/weight is 0\.84 < 1"):
        parse_mission({"segment": [{"kind": "cruise", "speed": 80, "duration": 1}]})
    with pytest.raises(MissionError, match="vertical take-off"):
        parse_mission({"launch": {"speed": "0 m/s"}, "segment": []})
    with pytest.raises(MissionError, match="duration"):
        parse_mission({"launch": {"speed": 80}, "segment": [{"kind": "cruise", "speed": 80}]})
    with pytest.raises(MissionError, match="other way"):
        parse_mission(
            {
                "launch": {"speed": 80},
                "segment": [
                    {"kind": "turn", "speed": 80, "bank": "20 deg", "heading_change": "-30 deg"}
                ],
            }
        )


# ------------------------------------------------------- through the FMU system


def test_closed_loop_eigenvalues_at_every_design_point(ssp_cl, schedule):
    """Finite differences through the closed-loop FMU system (altitude and heading hold
    engaged, spools and integrators as states): every eigenvalue left of -MARGIN_1_S at
    every design speed; and the slowest root agrees with the design's linear model with
    the outer loops closed analytically (a second method) within 3 %."""
    from ftv.autopilot.closed_loop import closed_loop_model
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    with CoSimSystem(ssp_cl) as s:
        trims = [api.trim_phase(s, "cruise", V=float(V)) for V in schedule.V]
    design_margin = [p["margin_1_s"] for p in schedule.data["points"]]
    with CoSimSystem(ssp_cl, "closed-loop") as s:
        for V, tr, dm in zip(schedule.V, trims, design_margin, strict=True):
            m = closed_loop_model(s, float(V), open_loop_trim=tr)
            assert m.residual < 1e-8, f"no equilibrium at {V} m/s"
            assert m.margin > MARGIN_1_S, (V, np.sort_complex(m.eigenvalues))
            assert m.margin == pytest.approx(dm, rel=0.03), V
            s.reset()


def _fly(mission: dict, out, **kw):
    from ftv.mission.fly import fly

    return fly(parse_mission(mission), out, progress=False, **kw)


def _traj(out):
    import pandas as pd

    d = pd.read_csv(out / "trajectory.csv")
    d.columns = [c.split(" [")[0] for c in d.columns]
    return d


@pytest.fixture(scope="module")
def step_flight(ssp_cl, tmp_path_factory):
    """Level 80 m/s at sea level; hold 5 s; step to 85 m/s and 20 m; bank 20 deg."""
    out = tmp_path_factory.mktemp("step") / "out"
    mission = {
        "mission": {"name": "steps", "min_altitude": "-20 m"},
        "system": {"ssp": str(ssp_cl), "variant": "closed-loop", "step": "0.05 s"},
        "launch": {"speed": "80 m/s", "gamma": "0 deg", "altitude": "0 m"},
        "segment": [
            {"name": "hold", "kind": "cruise", "speed": "80 m/s", "altitude": "0 m",
             "duration": "5 s"},
            {"name": "step", "kind": "cruise", "speed": "85 m/s", "altitude": "20 m",
             "duration": "15 s"},
            {"name": "bank", "kind": "turn", "speed": "85 m/s", "bank": "20 deg",
             "heading_change": "30 deg"},
        ],
    }  # fmt: skip
    res = _fly(mission, out)
    return res, out


def test_steps_in_speed_altitude_and_bank_are_followed(step_flight):
    """Stated: speed within 0.5 m/s and altitude within 2 m of the new commands 15 s after
    the step (the speed command ramps at 1 m/s2: 5 s); bank within 5 deg of 20 deg
    from 4 s after the turn begins (the bank command ramps at 10 deg/s: 2 s; measured
    overshoot 4.2 deg, 21 %, with the gross-thrust nozzle and the consistent bleed of
    issue 11; 3.0 deg before) and within 0.5 deg at the end of the 30 deg heading change."""
    res, out = step_flight
    assert res.complete, res.stopped
    d = _traj(out)
    end_step = d[d.segment == "step"].iloc[-1]
    assert abs(end_step["airframe.V"] - 85.0) < 0.5
    assert abs(end_step["airframe.h"] - 20.0) < 2.0
    bank = d[d.segment == "bank"]
    t0 = bank["time"].iloc[0]
    late = bank[bank["time"] >= t0 + 4.0]
    assert len(late) > 10
    assert np.max(np.abs(np.degrees(late["airframe.phi"]) - 20.0)) < 5.0
    assert abs(math.degrees(bank["airframe.phi"].iloc[-1]) - 20.0) < 0.5
    # heading change reached, in the turn direction (right bank: psi grows)
    assert math.degrees(bank["airframe.psi"].iloc[-1]) >= 30.0 - 0.5


def test_steady_segment_air_is_the_trim_flow_times_its_duration(step_flight, ssp_cl):
    """Secondary air of the 5 s level hold at 80 m/s = the open-loop trim's secondary flow
    (ftv trim cruise --speed 80) x 5 s, within 2 %."""
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    res, out = step_flight
    with CoSimSystem(ssp_cl) as s:
        tr = api.trim_phase(s, "cruise", V=80.0)
    flow = tr.outputs["mdot_s_L_kg_s"] + tr.outputs["mdot_s_R_kg_s"]
    seg = res.sizing["segments"][0]
    assert seg["name"] == "hold" and seg["duration_s"] == pytest.approx(5.0)
    assert seg["secondary_air_kg"] == pytest.approx(flow * 5.0, rel=0.02)


def test_sizing_json_keys_and_totals(step_flight):
    """sizing.json has the issue's keys; the total is the sum (maximum) of the segments."""
    res, out = step_flight
    doc = json.loads((out / "sizing.json").read_text())
    assert doc["variant"] == "closed-loop" and doc["complete"] is True
    for seg in doc["segments"]:
        assert set(seg) == SIZING_SEGMENT_KEYS
    tot = doc["total"]
    assert set(tot) == SIZING_TOTAL_KEYS
    segs = doc["segments"]
    assert tot["secondary_air_kg"] == pytest.approx(sum(s["secondary_air_kg"] for s in segs))
    assert tot["bleed_extra_fuel_kg"] == pytest.approx(sum(s["extra_fuel_kg"] for s in segs))
    assert tot["peak_secondary_flow_kg_s"] == max(s["peak_secondary_flow_kg_s"] for s in segs)
    assert tot["peak_supply_power_W"] == max(s["peak_supply_power_W"] for s in segs)
    # the tank holds the mission's air plus what stays below the regulator's pressure;
    # ideal gas at the stated charge pressure and temperature (an independent hand check)
    a = doc["assumptions"]
    assert tot["tank_air_mass_kg"] > tot["secondary_air_kg"]
    R = 287.05
    m_full = (
        a["tank_pressure_Pa"]["value"]
        * tot["tank_volume_L"]
        / 1000.0
        / (R * a["tank_temperature_K"]["value"])
    )
    assert m_full == pytest.approx(tot["tank_air_mass_kg"], rel=2e-3)
    assert tot["bleed_extra_fuel_kg"] > 0.0  # bleeding costs fuel for the thrust flown
    for f in (
        "trajectory.csv",
        "trajectory.parquet",
        "mission_time.png",
        "mission_time.svg",
        "ground_track.png",
        "ground_track.svg",
    ):
        assert (out / f).is_file(), f


def test_trajectory_units_are_read_by_a_plain_pint_registry(step_flight):
    """Every unit of the trajectory (CSV header and Parquet metadata) parses in pint's
    default registry, as the README promises of every result file (m/s**2, not the
    FMUs' m/s2); each is the connector's unit (an acceleration is m/s**2)."""
    import pint
    import pyarrow.parquet as pq

    ureg = pint.UnitRegistry()
    _, out = step_flight
    with open(out / "trajectory.csv", encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    units = {h.split(" [")[0]: h[h.index("[") + 1 : -1] for h in header if "[" in h}
    meta = pq.read_schema(out / "trajectory.parquet").metadata
    for k, v in meta.items():
        if k.startswith(b"unit:"):
            assert units[k[5:].decode()] == v.decode()
    for unit in units.values():
        ureg.Unit(unit)  # raises UndefinedUnitError for m/s2
    acc = ureg.Quantity(1.0, units["airframe.der_u"])
    assert acc.check("[length] / [time] ** 2"), units["airframe.der_u"]


@pytest.mark.parametrize("case", ["tabulated-map", "external-air"])
def test_same_mission_with_the_tabulated_map_and_an_external_supply(case, ssp_cl, tmp_path):
    """A short mission with the tabulated co-flow map (closed-loop-tabulated-map) and with
    an external air supply (closed-loop-external-air): they fly (or stop, naming why)."""
    variant = {
        "tabulated-map": "closed-loop-tabulated-map",
        "external-air": "closed-loop-external-air",
    }[case]
    mission = {
        "mission": {"name": case, "min_altitude": "-20 m"},
        "system": {"ssp": str(ssp_cl), "variant": variant, "step": "0.05 s"},
        "launch": {"speed": "80 m/s", "gamma": "0 deg", "altitude": "0 m"},
        "segment": [
            {"name": "hold", "kind": "cruise", "speed": "80 m/s", "altitude": "0 m",
             "duration": "3 s"},
            {"name": "bank", "kind": "turn", "speed": "80 m/s", "bank": "20 deg",
             "heading_change": "8 deg"},
        ],
    }  # fmt: skip
    res = _fly(mission, tmp_path / "out")
    doc = json.loads((tmp_path / "out" / "sizing.json").read_text())
    assert doc["variant"] == variant
    if not res.complete:  # allowed, but then with the segment, time and reason
        assert doc["stopped"]["reason"] and doc["stopped"]["segment"]
        return
    assert [s["name"] for s in doc["segments"]] == ["hold", "bank"]
    if case == "external-air":
        # the sizing's compressor power (the Python model) is what the FMU reported
        d = _traj(tmp_path / "out")
        fmu_peak = d["bleed_penalty.supply_power"].iloc[:-1].max()
        assert doc["total"]["peak_supply_power_W"] == pytest.approx(fmu_peak, rel=1e-9)
        assert d["bleed_penalty.thrust_factor_L"].eq(1.0).all()


def test_the_supply_comparison_agrees_with_flying_the_other_supply(ssp_cl, tmp_path):
    """The same 12 s level hold flown with engine bleed and with an external supply: what
    the engine-bleed flight's sizing says an external supply would take (compressor peak
    power, battery) and what its bleed cost in fuel agree with the other flight's own
    numbers - its FMU-reported compressor power, and the difference of the fuel the two
    flights burnt (a second method: two closed-loop flights through the FMUs). (The
    earlier estimate at constant TSFC gave 2.6x the fuel difference on the example.)"""
    docs, fuel = {}, {}
    for variant in ("closed-loop", "closed-loop-external-air"):
        mission = {
            "mission": {"name": variant, "min_altitude": "-20 m"},
            "system": {"ssp": str(ssp_cl), "variant": variant, "step": "0.05 s"},
            "launch": {"speed": "80 m/s", "gamma": "0 deg", "altitude": "0 m"},
            "segment": [{"name": "hold", "kind": "cruise", "speed": "80 m/s",
                         "altitude": "0 m", "duration": "12 s"}],
        }  # fmt: skip
        out = tmp_path / variant
        assert _fly(mission, out).complete
        docs[variant] = json.loads((out / "sizing.json").read_text())["total"]
        d = _traj(out)
        fuel[variant] = d["engine.fuel_flow"].iloc[:-1].sum() * 0.05  # kg, as the sizing sums
        if variant.endswith("external-air"):
            fmu_peak = d["bleed_penalty.supply_power"].iloc[:-1].max()
    bled, ext = docs["closed-loop"], docs["closed-loop-external-air"]
    burnt_more = fuel["closed-loop"] - fuel["closed-loop-external-air"]
    assert burnt_more > 0.0
    assert bled["bleed_extra_fuel_kg"] == pytest.approx(burnt_more, rel=0.05)
    assert ext["bleed_extra_fuel_kg"] == pytest.approx(burnt_more, rel=0.05)
    # (measured: fuel 0.2 % and 1.5 % apart; power and battery 4.7 %: the two flights'
    # launch transients differ, the comparison holds the engine-bleed flight's path)
    assert bled["peak_supply_power_W"] == pytest.approx(fmu_peak, rel=0.08)
    assert bled["compressor_battery_mass_kg"] == pytest.approx(
        ext["compressor_battery_mass_kg"], rel=0.08
    )
    assert bled["bleed_out_of_reach_s"] == 0.0 and ext["bleed_out_of_reach_s"] == 0.0


def test_a_segment_that_cannot_be_flown_stops_the_mission(ssp_cl, tmp_path):
    """A 35 deg climb at 45 m/s needs more than the engines give (thrust/weight 0.84):
    the throttles saturate, the mission stops in that segment saying so, and keeps what
    it flew, marked incomplete."""
    mission = {
        "mission": {"name": "too-steep", "saturation_limit": "1 s"},
        "system": {"ssp": str(ssp_cl), "variant": "closed-loop", "step": "0.05 s"},
        "launch": {"speed": "50 m/s", "gamma": "5 deg", "altitude": "50 m"},
        "segment": [
            {"name": "hold", "kind": "cruise", "speed": "50 m/s", "duration": "1 s"},
            {"name": "steep", "kind": "climb", "speed": "45 m/s", "gamma": "35 deg",
             "altitude": "2000 m", "max_time": "30 s"},
        ],
    }  # fmt: skip
    res = _fly(mission, tmp_path / "out")
    assert not res.complete
    doc = json.loads((tmp_path / "out" / "sizing.json").read_text())
    assert doc["complete"] is False and doc["stopped"]["segment"] == "steep"
    assert doc["stopped"]["time_s"] > 1.0
    assert any(w in doc["stopped"]["reason"] for w in ("saturated", "envelope", "design speeds"))
    assert [s["name"] for s in doc["segments"]] == ["hold", "steep"]
    assert (tmp_path / "out" / "trajectory.csv").is_file()
    with pytest.raises(MissionError, match="not empty"):
        _fly(mission, tmp_path / "out")  # never overwrites results


def test_autopilot_fmu_alone_returns_the_trim_at_a_design_point(built_fmus, schedule):
    """The FMU on its own (fmpy, its start values: the shipped schedule) fed the trim state
    of the 80 m/s design point commands that trim, unsaturated."""
    from fmpy import simulate_fmu

    k = int(np.argmin(np.abs(schedule.V - 80.0)))
    V, a, N = float(schedule.V[k]), float(schedule.alpha[k]), float(schedule.spool[k])
    sv = {"u": V * math.cos(a), "w": V * math.sin(a), "theta": a, "V": V, "V_ref": V,
          "spool_L": N, "spool_R": N, "vertical_mode": 0}  # fmt: skip
    r = simulate_fmu(
        str(built_fmus / "Autopilot.fmu"),
        start_values=sv,
        stop_time=0.1,
        output_interval=0.05,
        output=["throttle_L", "ms_pitch_L", "saturated"],
    )
    thr, s = schedule.c_trim[k, 0], schedule.c_trim[k, 2]
    assert r["throttle_L"][-1] == pytest.approx(thr, abs=1e-9)
    assert r["ms_pitch_L"][-1] == pytest.approx(
        math.copysign(schedule.r_dead + abs(s), s), abs=1e-9
    )
    assert r["saturated"][-1] == 0.0


def test_the_closed_loop_flies_as_the_plain_gauss_seidel_did(ssp_cl):
    """The closed-loop variant (at initialization one loop of four: engine, autopilot,
    co-flow map, bleed penalty) from its start point: the rows of the plain Gauss-Seidel
    (index order, every member that stepped read first) to 1e-10. Not bit for bit: this
    loop stops at its tolerance (1e-12 relative), not at an exact fixed point, so the two
    orders stop at different iterates (measured: 2.2e-12 relative over the second)."""
    from ftv.master.system import CoSimSystem
    from tests.ssp_fixtures.plain_gauss_seidel import PlainGaussSeidel

    runs = []
    for cls in (CoSimSystem, PlainGaussSeidel):
        with cls(ssp_cl, "closed-loop") as s:
            assert any(len(g) == 4 for g in s._orders["init"][1])
            runs.append(s.simulate(1.0, 0.01, progress=False)["rows"])
    a, b = (np.array(r) for r in runs)
    assert a.shape == b.shape == (101, a.shape[1])
    assert np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)) < 1e-10
