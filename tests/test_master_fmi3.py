"""The master runs FMI 3.0 co-simulation FMUs, side by side with FMI 2.0 ones (issue 29).

References, none sharing the master's code:

* the stiff loop of ``master_cases/systems.py`` with its lag an FMI 3.0 FMU
  (``master_cases/lag3_slave.py``, pythonfmu3) and its source the FMI 2.0 FtvLinear:
  the plain-Python recursion of a zero-order-hold master
  (``systems.stiff_zoh_recursion``), and the same system with the FMI 2.0 lag (the two
  lags apply the same formula: every recorded output within 1e-12, in fact bit for bit);
* the lag's Boolean ``frozen`` (the output holds its start: a closed form) and Int32
  ``n_hold`` (n exact sub-steps: the recursion again, to rounding);
* a step that asks to end the run (``terminateSimulation``) is an error naming the FMU;
* the default system with the FMI 3.0 editions (``ssp/CTAT-fmi3.ssp``, written by the
  build next to ``CTAT.ssp``) against the FMI 2.0 system of the same build: 15 s flights
  from the trimmed cruise and kicked in pitch rate, every recorded output within 1e-12
  (the editions run the same physics code: measured bit for bit), with every FMU an FMI
  3.0 one and with only the airframe one (the rest FMI 2.0); the cruise trim on it; its
  variants valid against the SSP 1.0 schemas and the FMUs.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from master_cases import systems as S
from master_cases.fmi3_case import build_lag3

from ftv.master.errors import MasterError
from ftv.master.system import CoSimSystem

STOP, STEP = 0.2, 0.001
#: every recorded output of the mixed system against the FMI 2.0 system's (the issue's
#: figure; measured: 0, the same floating-point operations)
SAME = 1e-12
#: the mixed system against the plain-Python recursion (rounding of 200 steps; measured
#: below 1e-15)
RECURSION = 1e-13


@pytest.fixture(scope="module")
def stiff(tmp_path_factory) -> dict:
    """The stiff loop twice: every FMU FMI 2.0 (``"fmi2"``), the lag FMI 3.0 (``"mixed"``)."""
    fmus = S.build_case_fmus(tmp_path_factory.mktemp("case_fmus"))
    lag3 = build_lag3(tmp_path_factory.mktemp("fmi3_fmus"))
    return {
        "fmi2": S.write_stiff_system(tmp_path_factory.mktemp("stiff2"), fmus, STOP),
        "mixed": S.write_stiff_system(
            tmp_path_factory.mktemp("stiff3"), {**fmus, "FtvStiffLag": lag3}, STOP
        ),  # fmt: skip
    }


def _run(ssp, parameters=None, **kw) -> tuple[np.ndarray, dict]:
    with CoSimSystem(ssp, parameters=parameters or {}) as s:
        r = s.simulate(STOP, step=STEP, record=["lag.y", "source.y"], progress=False, **kw)
        return np.array(r["rows"]), {**r, "provenance": s.provenance()}


def test_the_mixed_system_loads_fmi3_and_fmi2_side_by_side(stiff):
    _, r = _run(stiff["mixed"])
    fmus = {f["component"]: f for f in r["provenance"]["fmus"]}
    assert fmus["lag"]["fmi_version"] == "3.0" and fmus["source"]["fmi_version"] == "2.0"
    assert fmus["lag"]["python_backed"]
    # the FMI 3.0 parameters as the FMU holds them, typed (Int32 an int, Boolean a bool)
    par = r["provenance"]["parameters"]
    assert par["lag.n_hold"] == 0 and par["lag.frozen"] is False
    assert par["lag.tau"] == pytest.approx(S.STIFF["tau"], rel=0, abs=0)


@pytest.mark.parametrize("estimate", [True, False])
def test_mixed_stiff_loop_against_the_recursion_and_the_fmi2_system(stiff, estimate):
    """Fixed steps, with and without the error estimate (its re-take saves and restores
    the FMI 3.0 lag's state every step: fmi3GetFMUState/SetFMUState)."""
    mixed, r3 = _run(stiff["mixed"], estimate=estimate)
    fmi2, r2 = _run(stiff["fmi2"], estimate=estimate)
    n = round(STOP / STEP)
    ref = S.stiff_zoh_recursion(STEP, n)
    assert mixed.shape == (n + 1, 3)
    assert np.max(np.abs(mixed[:, 1] - ref)) < RECURSION
    assert np.max(np.abs(mixed - fmi2)) <= SAME
    if estimate:  # the estimate saw the same coupling error in both
        assert r3["max_error_estimate"] == pytest.approx(r2["max_error_estimate"], rel=1e-12)


def test_mixed_stiff_loop_under_step_size_control(stiff):
    """Rejected steps roll the FMI 3.0 lag back (fmi3SetFMUState): the same accepted
    steps and numbers as the FMI 2.0 system."""
    mixed, r3 = _run(stiff["mixed"], tolerance=1e-1)
    fmi2, r2 = _run(stiff["fmi2"], tolerance=1e-1)
    assert r3["steps_rejected"] == r2["steps_rejected"] > 0
    assert mixed.shape == fmi2.shape
    assert np.max(np.abs(mixed - fmi2)) <= SAME


def test_fmi3_boolean_and_int32_parameters(stiff):
    frozen, _ = _run(stiff["mixed"], {"lag.frozen": "true", "lag.y0": 0.25})
    assert np.all(frozen[:, 1] == 0.25)  # the state holds its start
    sub, _ = _run(stiff["mixed"], {"lag.n_hold": 4})
    ref = S.stiff_zoh_recursion(STEP, round(STOP / STEP))
    assert np.max(np.abs(sub[:, 1] - ref)) < RECURSION  # exp(-h/tau) = exp(-h/4tau)^4
    with pytest.raises(MasterError, match=r"lag\.n_hold = 2\.5: not an integer"):
        _run(stiff["mixed"], {"lag.n_hold": 2.5})
    with pytest.raises(MasterError, match=r"lag\.frozen = 'maybe': not a Boolean"):
        _run(stiff["mixed"], {"lag.frozen": "maybe"})


def test_a_requested_termination_is_an_error_naming_the_fmu(stiff):
    with pytest.raises(MasterError) as exc:
        _run(stiff["mixed"], {"lag.stop_at": 0.0505}, estimate=False)
    msg = str(exc.value)
    assert "component 'lag' (FtvStiffLag.fmu)" in msg and "terminateSimulation = true" in msg
    assert "t = 0.05 s" in msg and "lastSuccessfulTime" in msg


def test_reset_runs_the_fmi3_fmu_again(stiff):
    """fmi3Reset, then the parameter sets again: the second run repeats the first."""
    with CoSimSystem(stiff["mixed"]) as s:
        a = s.simulate(STOP, step=STEP, record=["lag.y"], progress=False)["rows"]
        s.reset()  # (back in initialization mode, parameter sets applied)
        b = s.simulate(STOP, step=STEP, record=["lag.y"], progress=False, initialized=True)
    b = b["rows"]
    assert np.max(np.abs(np.array(a) - np.array(b))) == 0.0


# ------------------------------------------------------------------ the default system
FLIGHT_T = 15.0
KICK = {"airframe.q_0": 0.0349}  # rad/s, the disturbed flight of the issue


@pytest.fixture(scope="module")
def ctat3(tmp_path_factory) -> dict:
    """The FMI 3.0 system and the FMI 2.0 one of the same build (its sibling archive),
    and the FMI 3.0 Airframe.fmu out of it."""
    from ftv.builder.default_system import SSP_NAME, fmi3_ssp
    from ftv.ssp.archive import extract_ssp

    ssp3 = fmi3_ssp()
    d = extract_ssp(ssp3, tmp_path_factory.mktemp("ctat3"))
    return {"fmi3": ssp3, "fmi2": ssp3.with_name(SSP_NAME), "dir": d,
            "airframe3": d / "resources" / "Airframe.fmu"}  # fmt: skip


def _flight(ssp, parameters, swaps=None, variant=None) -> tuple[np.ndarray, list, list]:
    """A 15 s flight at 10 ms, every output recorded: (rows, names, FMI versions)."""
    with CoSimSystem(ssp, variant, parameters=parameters, swaps=swaps or {}) as s:
        r = s.simulate(FLIGHT_T, step=0.01, progress=False)
        versions = [f["fmi_version"] for f in s.provenance()["fmus"]]
    return np.array(r["rows"]), r["names"], versions


def _scaled(a: np.ndarray, b: np.ndarray) -> float:
    """The largest |a - b| / max(|a|, 1) (the master's scaled error)."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1.0)))


def test_ctat_fmi3_variants_are_valid_ssp(ctat3):
    """Every variant's .ssd of CTAT-fmi3.ssp against the SSP 1.0 schemas, its sources
    and the FMI 3.0 FMUs' modelDescriptions (connector types and units)."""
    from ftv.ssp.validate import validate_ssd

    ssds = sorted(ctat3["dir"].glob("*.ssd"))
    assert len(ssds) >= 6
    for ssd in ssds:
        validate_ssd(ssd)
    with zipfile.ZipFile(ctat3["fmi3"]) as zf:
        for name in (n for n in zf.namelist() if n.endswith(".fmu")):
            with zf.open(name) as fmu, zipfile.ZipFile(fmu) as inner:
                md = inner.read("modelDescription.xml").decode()
            assert 'fmiVersion="3.0"' in md, name


@pytest.mark.parametrize("parameters", [{}, KICK], ids=["trimmed", "kicked"])
def test_ctat_fmi3_flies_as_the_fmi2_system(ctat3, parameters):
    a, names2, v2 = _flight(ctat3["fmi2"], parameters)
    b, names3, v3 = _flight(ctat3["fmi3"], parameters)
    assert set(v2) == {"2.0"} and set(v3) == {"3.0"} and len(v3) == 6
    assert names3 == names2 and b.shape == a.shape == (round(FLIGHT_T / 0.01) + 1, 1 + len(names2))
    assert _scaled(a, b) <= SAME
    if parameters:  # the kick moved the flight (the comparison is not of two constants)
        q = names2.index("airframe.q")
        assert np.ptp(a[:, 1 + q]) > 0.03


def test_a_mixed_ctat_system_flies_as_the_fmi2_system(ctat3):
    """The FMI 3.0 Airframe swapped into the FMI 2.0 system (the rest FMI 2.0)."""
    a, names, _ = _flight(ctat3["fmi2"], KICK)
    b, names_m, versions = _flight(ctat3["fmi2"], KICK, {"airframe": ctat3["airframe3"]})
    assert sorted(versions) == ["2.0"] * 5 + ["3.0"] and names_m == names
    assert _scaled(a, b) <= SAME


def test_the_cruise_trim_on_the_fmi3_system(ctat3):
    """ftv.trim on the FMI 3.0 FMUs: the FMI 2.0 system's trim (same residuals, same
    Newton path), within 1e-12 scaled."""
    from ftv.builder.cruise import CRUISE_ALTITUDE_M, CRUISE_SPEED_M_S
    from ftv.trim import api

    got = {}
    for k in ("fmi2", "fmi3"):
        with CoSimSystem(ctat3[k]) as system:
            res = api.trim_phase(system, "cruise", V=CRUISE_SPEED_M_S, h=CRUISE_ALTITUDE_M)
        assert res.feasible, res.message
        got[k] = np.array([*res.controls.values(), *res.state])
    assert _scaled(got["fmi2"], got["fmi3"]) <= SAME


def test_ftv_simulate_runs_the_fmi3_archive(ctat3, tmp_path, capsys):
    from ftv.cli import main

    out = tmp_path / "fmi3.csv"
    assert main(["simulate", str(ctat3["fmi3"]), "--stop-time", "0.5", "--out", str(out)]) == 0
    meta = json.loads(out.with_name(out.name + ".meta.json").read_text())
    assert {f["fmi_version"] for f in meta["fmus"]} == {"3.0"}
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows.shape[0] == 51  # 0 to 0.5 s at the archive's 10 ms


def test_fmi3_enumeration_boolean_and_int32_parameters_of_the_editions(ctat3):
    """The FMI 3.0 types of the editions set through the master as the FMI 2.0 ones:
    the nozzle's Enumeration by its item's name (an fmi3SetInt64), the engine's Boolean
    (fmi3SetBoolean), the closed loop's Int32 mode (fmi3SetInt32) and String schedule;
    each run gives the FMI 2.0 system's numbers, and the FMUs hold the values set."""
    par = {"nozzle.thrust_turned": "net", "engine.start_steady": "false",
           "engine.spool_L_0": 0.7}  # fmt: skip
    rows = {}
    for k in ("fmi2", "fmi3"):
        with CoSimSystem(ctat3[k], parameters=par) as s:
            rows[k] = np.array(s.simulate(0.5, step=0.01, progress=False)["rows"])
            held = s.provenance()["parameters"]
        assert held["nozzle.thrust_turned"] == 2 and held["engine.start_steady"] is False
    assert _scaled(rows["fmi2"], rows["fmi3"]) <= SAME
    closed = {}
    for k in ("fmi2", "fmi3"):
        with CoSimSystem(ctat3[k], "closed-loop", parameters={"autopilot.vertical_mode": 2}) as s:
            closed[k] = np.array(s.simulate(0.5, step=0.01, progress=False)["rows"])
            assert s.get("autopilot.vertical_mode") == 2.0
    assert _scaled(closed["fmi2"], closed["fmi3"]) <= SAME


def test_the_cofmupy_configuration_of_the_fmi3_editions_sets_values_by_type(ctat3, tmp_path):
    """cofmupy sets an FMI 3.0 initialization value with the setter of its type: the
    engine's Boolean goes in as a bool, true here, the trim's start (in FMI 2.0 it is
    refused unless it is the start, false); an Enumeration it has no setter for: left out
    at the FMU's start, else refused."""
    from ftv.master.cofmupy import CofmupyConfigError, configuration
    from ftv.ssp.archive import extract_ssp

    cfg = configuration(ctat3["dir"], start_inputs=False,
                        parameters={"engine.start_steady": True,
                                    "nozzle.thrust_turned": "gross"})  # fmt: skip
    init = {f["id"]: f["initialization"] for f in cfg["fmus"]}
    assert init["engine"]["start_steady"] is True
    assert "thrust_turned" not in init["nozzle"]  # gross = 1, the start value
    with pytest.raises(CofmupyConfigError, match=r"nozzle\.thrust_turned = 2 \(Enumeration\)"):
        configuration(ctat3["dir"], start_inputs=False, parameters={"nozzle.thrust_turned": 2})
    fmi2 = extract_ssp(ctat3["fmi2"], tmp_path / "fmi2")
    with pytest.raises(CofmupyConfigError, match=r"engine\.start_steady = True \(Boolean\).*"
                                                 r"or give the FMI 3\.0 editions"):  # fmt: skip
        configuration(fmi2, start_inputs=False, parameters={"engine.start_steady": True})
