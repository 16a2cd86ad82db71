"""The eight component FMUs as users get them: each validates with fmpy, simulates alone
with fmpy.simulate_fmu to the physics core's numbers (1e-12), rolls back with
fmi2GetFMUstate/fmi2SetFMUstate, and runs where only numpy, scipy and fmpy are installed."""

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

from ftv.core.environment.atmosphere import isa
from ftv.core.models.airframe import Airframe
from ftv.core.models.ctat import bleed_outputs, coflow_outputs
from ftv.core.models.integrators import rk4_step
from ftv.core.propulsion.bleed import EngineBleedPenalty, ExternalAirSupply
from ftv.core.propulsion.coflow import QuadraticCoflowMap, TabulatedCoflowMap
from ftv.core.propulsion.engine import MicroJet
from ftv.core.propulsion.nozzle import ThrustVectorPoints, twin_nozzle_loads
from ftv.core.vehicle import load_vehicle

MODELS = ["Controls", "CoflowMapQuadratic", "CoflowMapTabulated", "BleedPenaltyEngine",
          "BleedPenaltyExternal", "TwinEngine", "FTVNozzle", "Airframe"]  # fmt: skip
V = load_vehicle()


def _last(res, names):
    return [float(res[n][-1]) for n in names]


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


def test_nozzle_equals_core(built_fmus):
    sv = {"thrust_L": 120.0, "thrust_R": 90.0, "alpha_T_L": -0.2, "alpha_T_R": 0.1,
          "beta_T": 0.05, "thrust_ratio_L": 0.98, "thrust_ratio_R": 0.99, "mdot_p_L": 0.4,
          "mdot_p_R": 0.38, "ms_total_L": 0.1, "ms_total_R": 0.05}  # fmt: skip
    r = simulate_fmu(str(built_fmus / "FTVNozzle.fmu"), start_values=sv, stop_time=0.02,
                     output=["F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "mdot_s_L"])  # fmt: skip
    f, m = twin_nozzle_loads(ThrustVectorPoints.from_vehicle(V), 120 * 0.98, 90 * 0.99,
                             -0.2, 0.1, 0.05)  # fmt: skip
    got = _last(r, ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z"])
    assert got == pytest.approx([*f, *m], rel=1e-12, abs=1e-12)
    assert float(r["mdot_s_L"][-1]) == pytest.approx(0.04, rel=1e-12)


@pytest.mark.parametrize(
    "model, cmap",
    [("CoflowMapQuadratic", QuadraticCoflowMap), ("CoflowMapTabulated", TabulatedCoflowMap)],
)
def test_coflow_maps_equal_core(built_fmus, model, cmap):
    names = ["alpha_T_L", "alpha_T_R", "beta_T", "thrust_ratio_L", "thrust_ratio_R",
             "ms_total_L", "ms_total_R"]  # fmt: skip
    sv = {"ms_pitch_L": -0.1386, "ms_pitch_R": 0.05, "ms_yaw": 0.02}
    r = simulate_fmu(str(built_fmus / f"{model}.fmu"), start_values=sv, stop_time=0.02,
                     output=names)  # fmt: skip
    ref = coflow_outputs(cmap.from_vehicle(V), -0.1386, 0.05, 0.02)
    assert _last(r, names) == pytest.approx(list(ref), rel=1e-12, abs=1e-14)


@pytest.mark.parametrize(
    "model, pen",
    [("BleedPenaltyEngine", EngineBleedPenalty), ("BleedPenaltyExternal", ExternalAirSupply)],
)
def test_bleed_penalties_equal_core(built_fmus, model, pen):
    sv = {"ms_total_L": 0.12, "ms_total_R": 0.05, "h": 300.0, "V": 70.0, "spool_L": 0.9,
          "spool_R": 0.85, "mdot_p_L": 0.4, "mdot_p_R": 0.38}  # fmt: skip
    names = ["thrust_factor_L", "fuel_factor_L", "bleed_fraction_L", "thrust_factor_R"]
    r = simulate_fmu(str(built_fmus / f"{model}.fmu"), start_values=sv, stop_time=0.02,
                     output=names + ["supply_power"])  # fmt: skip
    atm = isa(300.0)
    p = pen.from_vehicle(V)
    L = bleed_outputs(p, 0.12, 0.4, atm.T_K, atm.p_Pa, 70.0, 0.9)
    R = bleed_outputs(p, 0.05, 0.38, atm.T_K, atm.p_Pa, 70.0, 0.85)
    assert _last(r, names) == pytest.approx([L[0], L[1], L[2], R[0]], rel=1e-12)
    assert float(r["supply_power"][-1]) == pytest.approx(L[3] + R[3], rel=1e-12, abs=1e-12)
    if model == "BleedPenaltyEngine":
        assert L[0] < 0.8  # bleeding 12 % of the primary flow costs real thrust


def test_twin_engine_spool_response_equals_closed_form(built_fmus):
    sv = {"throttle_L": 1.0, "throttle_R": 0.3, "start_steady": False, "spool_L_0": 0.5,
          "spool_R_0": 0.8, "h": 0.0, "V": 50.0}  # fmt: skip
    r = simulate_fmu(str(built_fmus / "TwinEngine.fmu"), start_values=sv, stop_time=2.0,
                     output_interval=0.01, output=["spool_L", "spool_R", "thrust_L"])  # fmt: skip
    jet = MicroJet.from_vehicle(V)
    t = r["time"]
    assert r["spool_L"] == pytest.approx([jet.spool_response(0.5, 1.0, x) for x in t], abs=1e-12)
    assert r["spool_R"] == pytest.approx([jet.spool_response(0.8, 0.3, x) for x in t], abs=1e-12)
    atm = isa(0.0)
    thrust = jet.outputs(float(r["spool_L"][-1]), atm.T_K, atm.p_Pa, 50.0).thrust_N
    assert float(r["thrust_L"][-1]) == pytest.approx(thrust, rel=1e-12)


def test_airframe_equals_core_rk4(built_fmus):
    x0 = [75.0, 1.0, 3.0, 0.02, 0.05, -0.01, 0.05, 0.08, 0.2, 0.0, 0.0, 400.0]
    names = ["u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "p_N", "p_E", "h"]
    sv = {f"{n}_0": x for n, x in zip(names, x0, strict=True)}
    sv.update({"F_x": 110.0, "F_z": -25.0, "M_y": 18.0, "M_z": 0.5})
    r = simulate_fmu(str(built_fmus / "Airframe.fmu"), start_values=sv, stop_time=1.0,
                     step_size=0.01, output_interval=0.01, output=names)  # fmt: skip
    af = Airframe.from_vehicle(V)
    x = list(x0)
    for _ in range(100):
        x = rk4_step(lambda z: af.evaluate(z, (110.0, 0.0, -25.0), (0.0, 18.0, 0.5)).xdot,
                     x, 0.01)  # fmt: skip
    assert _last(r, names) == pytest.approx(x, rel=1e-12, abs=1e-12)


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
